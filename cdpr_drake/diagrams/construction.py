"""Simulating a build: the cable robot's diagram follows the build sequence, picking and laying bricks.

The diagram is :func:`build_diagram` on the sequence's whole trajectory,
its feed-forward planned with the payload schedule. The simulation stops at
every pick and release:
  * pick: the gripper closes on the brick the feeder presents (at the supply,
    turned to its wall's heading, on the feeder table), wherever the
    simulated platform then is, so a pick error carries into the placement;
    the platform body's spatial inertia in the plant's context becomes the
    platform's plus the brick's;
  * release: the brick is laid where the simulated platform holds it,
    X_WB = X_WP X_PB; the platform's inertia is its own again.
Laid bricks, the carried brick and the mortar beads are drawn in Meshcat
(and into the recording), so placement errors show where they are.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.framework import System

from cdpr_drake.construction.sequence import BuildSequence
from cdpr_drake.diagrams.loop import ControllerFactory, LoopOptions, build_diagram, make_simulator
from cdpr_drake.diagrams.simulation import SimulationLog, limit_violations, run
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.settings.simulation import SimulationConfig, default_settings
from cdpr_drake.systems.bricks import brick_path
from cdpr_drake.views.meshcat_scene import BRICK_RGBA, FEEDER_RGBA, MORTAR_RGBA, add_box, box_pose

BUILD_VISUAL_FPS = 10.0  # a build lasts minutes: 10 frames a second keeps the recording to tens of MB


@dataclass
class BuildResult:
    """A simulated build: where each brick was laid (in the sequence's order) and the run's log."""

    sequence: BuildSequence
    log: SimulationLog
    placed_pose: np.ndarray  # (K, 4) [x, y, z, yaw] of each laid brick (m, rad); NaN if never released
    planned_pose: np.ndarray  # (K, 4)
    wall_seconds: float
    robot: CableRobot | None = None  # the robot that laid them (its limits judge the report's targets)

    @property
    def position_errors(self) -> np.ndarray:
        return np.linalg.norm(self.placed_pose[:, :3] - self.planned_pose[:, :3], axis=1)

    @property
    def yaw_errors(self) -> np.ndarray:
        """|yaw_sim - yaw_plan| modulo a half turn (a brick turned by pi is the same brick), rad."""
        d = self.placed_pose[:, 3] - self.planned_pose[:, 3]
        return np.abs((d + np.pi / 2) % np.pi - np.pi / 2)


def _brick_inertia(mass: float, size: np.ndarray, X_PB: RigidTransform) -> SpatialInertia:
    """A solid brick's spatial inertia about Po, expressed in P."""
    M_BBo_B = SpatialInertia.SolidBoxWithMass(mass, *size)
    return M_BBo_B.ReExpress(X_PB.rotation()).Shift(-X_PB.translation())


def simulate_build(
    robot: CableRobot,
    sequence: BuildSequence,
    config: SimulationConfig | None = None,
    *,
    meshcat=None,
    record: bool = False,
    progress=None,
    t_final: float | None = None,
    generator: RandomGenerator | None = None,
    controller: System | ControllerFactory | None = None,
) -> BuildResult:
    """Runs the build in the Drake station and returns where each brick was laid (see the module docstring).

    ``t_final``: stop there (s; default: the sequence's end); bricks not yet released stay NaN.
    ``generator``: draws the station's random parts (encoder noise, stiffness spread) as in
    :func:`~cdpr_drake.diagrams.loop.make_simulator`; without one they keep their defaults.
    ``controller``: a user's controller System, or its factory (:func:`~cdpr_drake.diagrams.loop.build_diagram`)."""
    config = config or default_settings(robot, build=True)
    if meshcat is not None and config.logging.visual_fps > BUILD_VISUAL_FPS:
        config = config.replace(logging=config.logging.replace(visual_fps=BUILD_VISUAL_FPS))
    wall0 = time.perf_counter()
    plan = sequence.plan
    station = build_diagram(
        robot,
        sequence.trajectory,
        config,
        LoopOptions(
            meshcat=meshcat, record=record, payload_mass=sequence.payload, tool_length=sequence.settings.tool_length
        ),
        space="task",
        controller=controller,
        t_final=t_final,
    )
    plant, platform, gripper = station.plant, station.platform, station.gripper
    assert gripper is not None
    M_platform = platform.default_spatial_inertia()
    K = len(sequence.bricks)
    planned = np.array([[*b.center, b.yaw] for b in sequence.bricks]).reshape(-1, 4)
    placed = np.full((K, 4), np.nan)
    held: dict[int, RigidTransform] = {}
    h = plan.brick.height

    if meshcat is not None:
        table = sequence.settings.feeder_height
        size = [1.5 * plan.brick.length, 1.5 * plan.brick.length, table]
        add_box(meshcat, "/build/feeder", size, box_pose(np.r_[sequence.supply, table / 2], 0.0), FEEDER_RGBA, None)

    def bead_done(k: int):
        def callback(context):
            bead = sequence.beads[k]
            mid = (bead.run.p_start + bead.run.p_end) / 2
            u = bead.run.segment.direction
            add_box(
                meshcat,
                f"/build/mortar/layer{bead.layer + 1}/{k:03d}",
                [bead.run.length, 0.6 * plan.brick.width, bead.thickness],
                box_pose(np.r_[mid, bead.z_bottom + bead.thickness / 2], float(np.arctan2(u[1], u[0]))),
                MORTAR_RGBA,
                context.get_time() if record else None,
            )

        return callback

    def pick(k: int):
        def callback(context):
            brick = sequence.bricks[k]
            plant_context = plant.GetMyMutableContextFromRoot(context)
            X_WP = plant.EvalBodyPoseInWorld(plant_context, platform)
            X_WB_feeder = box_pose(np.r_[sequence.supply, sequence.settings.feeder_height + h / 2], brick.yaw)
            X_PB = X_WP.inverse() @ X_WB_feeder
            held[k] = X_PB
            mass = float(sequence.payload.mass[k])
            size = np.array([brick.length, brick.width, brick.height])
            M = M_platform.Shift(np.zeros(3))  # a copy
            M += _brick_inertia(mass, size, X_PB)
            platform.SetSpatialInertiaInBodyFrame(plant_context, M)
            gripper.hold(context, size, X_PB)

        return callback

    def release(k: int):
        def callback(context):
            brick = sequence.bricks[k]
            plant_context = plant.GetMyMutableContextFromRoot(context)
            X_WB = plant.EvalBodyPoseInWorld(plant_context, platform) @ held[k]
            rpy = RollPitchYaw(X_WB.rotation())
            placed[k] = np.r_[X_WB.translation(), rpy.yaw_angle()]
            platform.SetSpatialInertiaInBodyFrame(plant_context, M_platform)
            gripper.release(context)
            if meshcat is not None:
                add_box(
                    meshcat,
                    brick_path(brick.layer, brick.index),
                    [brick.length, brick.width, brick.height],
                    X_WB,
                    BRICK_RGBA,
                    context.get_time() if record else None,
                )

        return callback

    events = [(float(t), pick(k)) for k, t in enumerate(sequence.pick_times)]
    events += [(float(t), release(k)) for k, t in enumerate(sequence.release_times)]
    if meshcat is not None:  # a bead is drawn once traced (created while recording, so hidden before)
        events += [(float(b.t_end), bead_done(k)) for k, b in enumerate(sequence.beads)]
    log = run(
        station,
        t_final,
        progress=progress,
        chunks=max(50, int(sequence.duration)),
        events=events,
        simulator=make_simulator(station, generator),
    )
    return BuildResult(sequence, log, placed, planned, time.perf_counter() - wall0, robot)


def build_report(result: BuildResult) -> dict:
    """The numbers of build_report.json (SI units), with its ``targets`` and ``violations`` when the result
    knows its robot (:func:`simulate_build`'s does)."""
    seq, log = result.sequence, result.log
    done = np.isfinite(result.placed_pose[:, 0])
    err, yaw_err = result.position_errors[done], result.yaw_errors[done]
    m = log.metrics
    per_layer = [sum(1 for b in c.bricks) for c in seq.courses]
    placed_per_layer = [int(np.sum(done & np.array([b.layer == c.layer for b in seq.bricks]))) for c in seq.courses]
    report = {
        "plan": seq.plan.name,
        "robot": m["robot"],
        "layers": len(seq.courses),
        "bricks_planned": len(seq.bricks),
        "bricks_placed": int(done.sum()),
        "bricks_per_layer": per_layer,
        "bricks_placed_per_layer": placed_per_layer,
        "cut_bricks": int(sum(1 for b in seq.bricks if b.length < seq.plan.brick.length - 1e-9)),
        "mortar_length_m": seq.mortar_length,
        "mortar_laid_m": float(sum(b.run.length for b in seq.beads if b.t_end <= log.t[-1] + 1e-9)),
        "placement_error_rms_m": float(np.sqrt(np.mean(err**2))) if err.size else None,
        "placement_error_max_m": float(err.max()) if err.size else None,
        "yaw_error_max_rad": float(yaw_err.max()) if yaw_err.size else None,
        "slack_events": m["slack_events"],
        "min_tension_n": m["min_tension_n"],
        "max_tension_n": m["max_tension_n"],
        "tracking_error_rms_m": m["rms_position_error_m"],
        "tracking_error_max_m": m["max_position_error_m"],
        "sim_seconds": m["sim_seconds"],
        "wall_seconds": result.wall_seconds,
        "sim_seconds_per_wall_second": m["sim_seconds"] / result.wall_seconds if result.wall_seconds > 0 else None,
        "interrupted": log.interrupted,
    }
    robot = result.robot
    report["bricks_per_hour"] = (
        3600.0 * report["bricks_placed"] / report["sim_seconds"] if report["sim_seconds"] > 0 else None
    )
    if robot is not None:
        report["targets"] = build_targets(report, robot)
        report["violations"] = limit_violations(report["slack_events"], report["max_tension_n"], robot)
    return report


def build_targets(report: dict, robot: CableRobot) -> dict[str, bool]:
    """The build's targets (build_report.json's ``targets``): every brick laid, within 1 mm and 1 deg of plan,
    no slack cable, every tension within the robot's [f_min, f_max]."""
    return {
        "placement_within_1mm": bool(
            report["placement_error_max_m"] is not None and report["placement_error_max_m"] <= 1e-3
        ),
        "yaw_within_1deg": bool(
            report["yaw_error_max_rad"] is not None and report["yaw_error_max_rad"] <= np.radians(1.0)
        ),
        "no_slack": report["slack_events"] == 0,
        "tensions_within_limits": bool(
            report["min_tension_n"] >= float(robot.f_min.min()) and report["max_tension_n"] <= float(robot.f_max.max())
        ),
        "all_bricks_placed": report["bricks_placed"] == report["bricks_planned"],
    }

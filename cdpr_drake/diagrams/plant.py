"""The MultibodyPlant of a cable robot: ground (frame and pulleys) and the platform.

Model instances (the paper's Simscape blocks in brackets):
  * ``ground`` [Ground]: the frame's edges and the pulleys, visual geometry welded to the world;
  * ``platform``: the end effector, a free body with the robot's mass and inertia.

The winches [Joint Connections] are not bodies of the plant: each spool is a
1-DoF rotor coupled to the platform only through its cable's tension, so
:class:`cdpr_drake.systems.Winches` steps them with the cables and applies the
cables' force to the platform through the plant's applied generalized force
port (6: [tau_Po_W; f_Po_W]). A 6-DoF plant costs less than half a 14-DoF one
per step (docs/simulation.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box, Sphere
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import (
    QuaternionFloatingJoint,
    RigidBody,
    RotationalInertia,
    SpatialInertia,
)

from cdpr_drake.model.robot import CableRobot

FRAME_RGBA = np.array((0.65, 0.67, 0.7, 1.0))
PULLEY_RGBA = np.array((0.15, 0.15, 0.15, 1.0))
PLATFORM_RGBA = np.array((0.95, 0.55, 0.15, 1.0))


@dataclass(frozen=True)
class CdprPlant:
    """Handles to the plant's parts."""

    plant: MultibodyPlant
    scene_graph: object  # None when built without geometry
    platform: RigidBody


def _frame_edges(box: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The 12 edges of an axis-aligned box as (centre, size) pairs, size 0 along the thickness."""
    lo, hi = box
    c, s = (lo + hi) / 2, hi - lo
    edges = []
    for axis in range(3):
        others = [a for a in range(3) if a != axis]
        for u in (lo[others[0]], hi[others[0]]):
            for v in (lo[others[1]], hi[others[1]]):
                centre = c.copy()
                centre[others[0]], centre[others[1]] = u, v
                size = np.zeros(3)
                size[axis] = s[axis]
                edges.append((centre, size))
    return edges


def add_cdpr_plant(builder, robot: CableRobot, pose0: np.ndarray | None = None, geometry: bool = True) -> CdprPlant:
    """Adds the continuous MultibodyPlant and SceneGraph of ``robot`` to ``builder`` (finalized).

    The platform's default pose is ``pose0`` (6,) (default: home), at rest. ``geometry=False``: the plant
    alone, no SceneGraph and no visual geometry (nothing to draw; each Drake system the simulation carries
    costs every step, see docs/simulation.md).
    """
    if geometry:
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    else:
        plant, scene_graph = builder.AddSystem(MultibodyPlant(time_step=0.0)), None
    plant.AddModelInstance("ground")  # the frame's geometry is on the world body
    platform_instance = plant.AddModelInstance("platform")

    if geometry:
        _add_frame_geometry(plant, robot)

    # The platform: a free body, P at the platform origin Po.
    inertia = SpatialInertia.MakeFromCentralInertia(
        robot.mass,
        robot.p_PoPcm_P,
        RotationalInertia(*np.diag(robot.I_PPcm_P), robot.I_PPcm_P[0, 1], robot.I_PPcm_P[0, 2], robot.I_PPcm_P[1, 2]),
    )
    platform = plant.AddRigidBody("platform", platform_instance, inertia)
    free = plant.AddJoint(QuaternionFloatingJoint("platform_free", plant.world_frame(), platform.body_frame()))
    pose0 = robot.home_pose if pose0 is None else np.asarray(pose0, float)
    free.SetDefaultPose(RigidTransform(RollPitchYaw(pose0[3:]), pose0[:3]))
    if geometry:
        lo, hi = robot.platform_box
        plant.RegisterVisualGeometry(
            platform, RigidTransform((lo + hi) / 2), Box(*(hi - lo)), "platform/box", PLATFORM_RGBA
        )

    plant.Finalize()
    _check_state_layout(plant, free)
    return CdprPlant(plant, scene_graph, platform)


def _add_frame_geometry(plant: MultibodyPlant, robot: CableRobot) -> None:
    """The ground's visual geometry on the world body: the frame's edges (beams) and the pulleys."""
    world = plant.world_body()
    size = robot.frame_box[1] - robot.frame_box[0]
    beam = min(float(size.min()) / 15, 0.1)  # the seed's 20 mm extrusions
    inner = robot.frame_box + np.array([[1.0], [-1.0]]) * beam / 2
    for j, (centre, extent) in enumerate(_frame_edges(inner)):
        dims = np.where(extent > 0, extent, beam)
        plant.RegisterVisualGeometry(world, RigidTransform(centre), Box(*dims), f"ground/beam_{j}", FRAME_RGBA)
    pulley_r = max(float(np.max(robot.pulley_radii)), 0.6 * beam / 2)
    for i, name in enumerate(robot.cable_names):
        plant.RegisterVisualGeometry(
            world, RigidTransform(robot.frame_anchors[i]), Sphere(pulley_r), f"ground/pulley_{name}", PULLEY_RGBA
        )


def _check_state_layout(plant: MultibodyPlant, free: QuaternionFloatingJoint) -> None:
    """The cable kernels assume x = [q_WP (w, x, y, z); p_WPo; w_WP; v_WPo] (13)."""
    ok = plant.num_positions() == 7 and plant.num_velocities() == 6 and free.position_start() == 0
    if not ok:
        raise RuntimeError("unexpected MultibodyPlant state layout; the cable kernels need updating")

"""Running the diagram: simulate(), its logs and the metrics of metrics.json."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context
from pydrake.trajectories import PiecewisePolynomial

from cdpr_drake.common import input_checks, interrupts
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.diagrams.loop import CdprLoop, LoopOptions, build_diagram, make_simulator, poses_at
from cdpr_drake.kinematics.loop_closure import inverse_kinematics
from cdpr_drake.kinematics.pose import quaternion_wxyz_to_rpy, rotation_error
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.settings.controllers import controller_variant
from cdpr_drake.settings.fault_schedule import KINDS, FaultSchedule
from cdpr_drake.settings.scenario import MAX_T_FINAL
from cdpr_drake.settings.simulation import SimulationConfig
from cdpr_drake.statics.workspace import cable_failure_margins


@dataclass
class SimulationLog:
    """What a simulation recorded (SI units; times in s)."""

    t: np.ndarray  # (T,)
    actual_pose: np.ndarray  # (T, 6) simulated platform pose [p; rpy]
    planned_pose: np.ndarray  # (T, 6) the plan at the same times (FK of the lengths in cable space)
    planned_lengths: np.ndarray  # (T, n)
    spool_angles: np.ndarray  # (T, n)
    torques: np.ndarray  # (T, n) commanded spool torques
    t_tension: np.ndarray  # (Tt,)
    tensions: np.ndarray  # (Tt, n)
    t_estimate: np.ndarray  # (Te,) the instants the estimates describe
    estimated_pose: np.ndarray  # (Te, 6)
    metrics: dict = field(default_factory=dict)
    interrupted: bool = False
    graphviz: str = ""


def _poses_from_states(states: np.ndarray) -> np.ndarray:
    """(T, 6) poses [p; rpy] from platform states (T, 13): quaternion (w, x, y, z) and position."""
    return np.c_[states[:, 4:7], quaternion_wxyz_to_rpy(states[:, 0:4])]


def poses_from_states(states: np.ndarray) -> np.ndarray:
    """(T, 6) poses [p; rpy] from logged platform states (T, 13) (the station's plant_state)."""
    return _poses_from_states(np.atleast_2d(states))


def _planned(station: CdprLoop, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    poses, values = poses_at(station.robot, station.trajectory, station.space, t)
    return poses, inverse_kinematics(station.robot, poses) if station.space == "task" else values


def limit_violations(
    slack_events: int,
    max_tension: float,
    robot: CableRobot,
    max_position_error: float | None = None,
    tracking_tolerance: float | None = None,
) -> list[str]:
    """The robot's limits a run broke, in words: a cable that went slack, a tension above f_max, or a
    position error beyond the run's tracking tolerance (:attr:`SimulationConfig.tracking_tolerance`).

    A dip below f_min (the planning minimum, a margin against slack) with the
    cables taut is not a violation; the commands note it.
    """
    out = []
    if max_position_error is not None and tracking_tolerance is not None and max_position_error > tracking_tolerance:
        out.append(
            f"position error up to {max_position_error * 1e3:.3g} mm, beyond the tracking tolerance "
            f"{tracking_tolerance * 1e3:.3g} mm"
        )
    if slack_events:
        out.append(f"{slack_events} slack events (a cable went slack)")
    if max_tension > float(robot.f_max.max()):
        out.append(f"tension up to {max_tension:.2f} N, above f_max {robot.f_max.max():g} N")
    return out


def slack_events(tensions: np.ndarray) -> int:
    """How many times any cable goes from taut to slack (tension exactly 0) in the log."""
    slack = tensions <= 0.0
    return int(np.sum(slack[1:] & ~slack[:-1])) + int(np.sum(slack[0]))


def _nearest(t: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Index (Q,) of the sample of sorted times t (T,) nearest each query time."""
    k = np.clip(np.searchsorted(t, query), 1, max(t.size - 1, 1))
    if t.size < 2:
        return np.zeros(query.size, dtype=int)
    return np.where(np.abs(t[k - 1] - query) <= np.abs(t[k] - query), k - 1, k)


def compute_metrics(log: SimulationLog, station: CdprLoop, wall: float) -> dict:
    dp = np.linalg.norm(log.actual_pose[:, :3] - log.planned_pose[:, :3], axis=1)
    da = rotation_error(log.actual_pose[:, 3:], log.planned_pose[:, 3:])
    sim = float(log.t[-1] - log.t[0]) if log.t.size else 0.0
    de = np.linalg.norm(log.estimated_pose[:, :3] - log.actual_pose[_nearest(log.t, log.t_estimate), :3], axis=1)
    cfg = station.config
    return {
        "robot": station.robot.name,
        "space": station.space,
        "rms_position_error_m": float(np.sqrt(np.mean(dp**2))),
        "max_position_error_m": float(dp.max()),
        "rms_orientation_error_rad": float(np.sqrt(np.mean(da**2))),
        "max_orientation_error_rad": float(da.max()),
        "rms_estimator_error_m": float(np.sqrt(np.mean(de**2))) if de.size else None,
        "min_tension_n": float(log.tensions.min()),
        "max_tension_n": float(log.tensions.max()),
        "slack_events": slack_events(log.tensions),
        "sim_seconds": sim,
        "wall_seconds": wall,
        "realtime_factor": sim / wall if wall > 0 else None,
        "integrator": cfg.integrator,
        "cable_model": cfg.plant.cable_model,
        "time_step_s": cfg.time_step,
        "control_period_s": cfg.control_period,
        "feedforward": cfg.feedforward,
        "ea_error": cfg.plant.ea_error,
        "ea_uncertainty": cfg.plant.ea_uncertainty,
        "coulomb_friction": cfg.plant.coulomb_friction,
        "encoder_counts": cfg.encoders.counts,
        "encoder_noise_rad": cfg.encoders.noise,
        "controller": station.controller_kind,
        "gains": None if station.controller_kind == "custom" else controller_variant(cfg.controller).gains_of(cfg),
        "tracking_tolerance_m": cfg.tracking_tolerance,
        "loop": _loop_metrics(station),
        "interrupted": log.interrupted,
    }


def _loop_metrics(station: CdprLoop) -> dict | None:
    """The checked loop's figures over its checked poses (metrics.json's ``loop``): the smallest gain margin,
    the largest spectral radius, the least damped mode of any pose and the smallest dampings; each
    pose's own figures are in ``reports``."""
    if station.controller_kind == "custom":
        return {
            "checked": False,
            "reason": "a user's System: the loop check knows the registered controllers (ControllerVariant)",
        }
    if station.loop is None:
        return None
    reports = station.loop.reports
    least = min((r.least_damped for r in reports), key=lambda mode: mode.damping)
    return {
        "checked": True,
        "targets_met": station.loop.met,
        "stable_time_step_s": station.loop.stable_step,
        "gain_margin": min(r.gain_margin for r in reports),
        "spectral_radius": max(r.spectral_radius for r in reports),
        "platform_damping_min": min(r.platform_damping for r in reports),
        "other_damping_min": min(r.other_damping for r in reports),
        "least_damped_hz": least.hz,
        "least_damped_damping": least.damping,
        "checked_poses": len(reports),
        "control_rate_hz": 1.0 / station.config.number("control_period"),
        "control_rate_chosen": bool(station.loop.rates),
        "rate_choice": station.loop.rate_choice or "the control_period given",
        "rates_tried": [t.as_dict() for t in station.loop.rates],
    }


def run(
    station: CdprLoop,
    t_final: float | None = None,
    progress=None,
    chunks: int = 50,
    events: Sequence[tuple[float, Callable[[Context], None]]] = (),
    simulator: Simulator | None = None,
) -> SimulationLog:
    """Simulates a station to ``t_final`` (default: the trajectory's end plus 0.5 s, or the ``t_final`` the
    station was built for, which a run may not pass).

    ``events`` are (time, callback) pairs: the simulation stops at each time
    and calls callback(root context), which may change parameters or state
    (a payload picked up, say) before it goes on. Ctrl-C stops the run early;
    the log then holds everything up to the interruption and ``interrupted``
    is True. ``simulator``: one from :func:`make_simulator` (default: a new one,
    every state at its default).
    """
    input_checks.instance(station, CdprLoop, "run: station (build_diagram's result)")
    loggers = station.loggers
    if station.estimator is None or None in (loggers.plant_state, loggers.spool_state, loggers.cable_tensions):
        raise ConfigError(
            "run(): this loop has no simulated plant (the hardware interface): step it with a Simulator against the "
            "drives, or against the driver simulator with cdpr_drake.diagrams.lcm_loop.run_over_lcm"
        )
    assert loggers.plant_state and loggers.spool_state and loggers.cable_tensions and loggers.spool_torques
    assert loggers.estimated_pose
    traj = station.trajectory
    if t_final is None:
        t_end = traj.end_time() + 0.5 if station.t_final is None else station.t_final
    else:
        t_end = float(t_final)
    if not math.isfinite(t_end) or t_end <= traj.start_time():
        raise ConfigError(f"run(): t_final {t_end:.6g} s: expected a finite time after the plan's start")
    latest = max(MAX_T_FINAL, traj.end_time() + 0.5)  # 1e308 ran on for ever
    if t_end > latest:
        raise ConfigError(f"run(): t_final {t_end:.6g} s is past {latest:.6g} s (the plan's end and 1e6 s)")
    if station.t_final is not None and t_end > station.t_final:
        raise ConfigError(
            f"run(): t_final {t_end:.6g} s is past the {station.t_final:.6g} s this loop was built to run to "
            "(build_diagram's t_final: its plan ends there); build it with a later t_final or none"
        )
    simulator = simulator or make_simulator(station)
    context = simulator.get_mutable_context()
    recorder = station.visualizer if station.record else None
    if recorder is not None:
        recorder.StartRecording(set_transforms_while_recording=station.live)
    wall0 = time.perf_counter()
    simulator.Initialize()
    interrupted = False
    t0 = traj.start_time()
    stops: list[tuple[float, Callable[[Context], None] | None]] = [
        (t0 + (t_end - t0) * k / chunks, None) for k in range(1, chunks + 1)
    ]
    stops += [(float(t), fn) for t, fn in events if t0 < t <= t_end]
    stops.sort(key=lambda stop: stop[0])
    try:
        for t_stop, callback in stops:
            simulator.AdvanceTo(t_stop)
            interrupts.raise_if_received()  # a signal compiled code swallowed stops the run here
            if callback is not None:
                callback(context)
            elif progress:
                progress((t_stop - t0) / (t_end - t0))
    except (KeyboardInterrupt, Exception) as e:
        if not interrupts.caused(e):
            raise
        interrupted = True
    wall = time.perf_counter() - wall0
    if recorder is not None:
        recorder.StopRecording()
        recorder.PublishRecording()
    state = loggers.plant_state.FindLog(context)
    t = state.sample_times()
    states = state.data().T
    spools = loggers.spool_state.FindLog(context).data().T
    planned, planned_lengths = _planned(station, t)
    n = station.robot.n_cables
    estimates = loggers.estimated_pose.FindLog(context)
    tension_log = loggers.cable_tensions.FindLog(context)
    log = SimulationLog(
        t=t,
        actual_pose=_poses_from_states(states),
        planned_pose=planned,
        planned_lengths=planned_lengths,
        spool_angles=spools[:, :n],
        torques=loggers.spool_torques.FindLog(context).data().T,
        # The winches' tensions, logged: those that acted over the cable step that ended at each sample.
        t_tension=tension_log.sample_times(),
        tensions=tension_log.data().T,
        # An estimate is published one estimator period after the sample it was computed from.
        t_estimate=estimates.sample_times()[1:] - station.config.estimator_period,
        estimated_pose=estimates.data().T[1:],
        interrupted=interrupted,
        graphviz=station.diagram.GetGraphvizString(max_depth=2),
    )
    log.metrics = compute_metrics(log, station, wall)
    # Warm FK solves the estimator had to redo globally (its state, read at the end of the run).
    estimator = station.estimator
    restarts = estimator.GetOutputPort("cold_restarts").Eval(estimator.GetMyContextFromRoot(context))
    log.metrics["estimator_cold_restarts"] = int(restarts[0])
    if station.faults is not None:
        log.metrics.update(fault_metrics(station, context, log, station.faults))
    return log


def fault_metrics(station: CdprLoop, context: Context, log: SimulationLog, faults: FaultSchedule) -> dict:
    """faults_injected, faults_detected (with delays), the supervisor's stop and the final state."""
    n = station.robot.n_cables
    loggers = station.loggers
    assert loggers.fault_detections and loggers.stopped_at and loggers.supervisor_action, "built without faults"
    times = loggers.fault_detections.FindLog(context).data().T[-1].reshape(len(KINDS), n)
    names = station.robot.cable_names
    detected = [
        {"kind": kind, "cable": names[i], "time_s": float(times[r, i])}
        for r, kind in enumerate(KINDS)
        for i in range(n)
        if np.isfinite(times[r, i])
    ]
    detected.sort(key=lambda d: d["time_s"])
    injected = []
    for f in faults.faults:
        t_detect = times[KINDS.index(f.kind), f.cable]
        entry = {
            "kind": f.kind,
            "cable": names[f.cable],
            "time_s": f.time,
            "value": f.value,
            "detected": bool(np.isfinite(t_detect)),
            "detection_delay_s": float(t_detect - f.time) if np.isfinite(t_detect) else None,
        }
        if f.kind == "cable_break":  # can the other cables hold the platform where it broke?
            pose = log.actual_pose[min(int(np.searchsorted(log.t, f.time)), len(log.t) - 1)]
            margin = float(cable_failure_margins(station.robot, pose[None])[f.cable, 0])
            entry.update(static_hold_margin_n=margin, static_hold_feasible=margin >= 0)
        injected.append(entry)
    stopped = float(loggers.stopped_at.FindLog(context).data().T[-1, 0])
    speed = (
        np.linalg.norm(np.diff(log.actual_pose[-6:, :3], axis=0), axis=1).max() / max(log.t[-1] - log.t[-2], 1e-12)
        if log.t.size > 6
        else float("nan")
    )
    return {
        "faults_injected": injected,
        "faults_detected": detected,
        "supervisor_stopped_at_s": stopped if np.isfinite(stopped) else None,
        "supervisor_action": ["running", "hold", "lower"][
            int(loggers.supervisor_action.FindLog(context).data().T[-1, 0])
        ],
        "final_state": {
            "pose": log.actual_pose[-1].tolist(),
            "speed_mps": float(speed),
            "tensions_n": log.tensions[-1].tolist(),
            "at_rest": bool(speed < 1e-3),
        },
    }


def simulate(
    robot: CableRobot,
    trajectory: PiecewisePolynomial,
    config: SimulationConfig | None = None,
    *,
    space: str | None = None,
    t_final: float | None = None,
    meshcat=None,
    record: bool = False,
    progress=None,
    faults=None,
) -> SimulationLog:
    """Builds the diagram (:func:`build_diagram`) and runs it; returns the logs with their metrics."""
    if faults is not None:
        faults.check(robot.n_cables, trajectory.end_time() + 0.5 if t_final is None else float(t_final))
    station = build_diagram(
        robot,
        trajectory,
        config,
        LoopOptions(meshcat=meshcat, record=record, faults=faults),
        space=space,
        t_final=t_final,
    )
    return run(station, t_final, progress)


__all__ = [
    "SimulationLog",
    "compute_metrics",
    "limit_violations",
    "poses_from_states",
    "run",
    "simulate",
    "slack_events",
]

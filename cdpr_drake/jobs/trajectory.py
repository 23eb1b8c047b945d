"""The trajectory job (``cdpr-drake trajectory``): plan through waypoints, check, write the CSV and plots.

Writes ``cable_trajectory.csv`` (t, l_i, l_dot_i in SI: a winch controller's
input), ``trajectory_check.json``, ``cable_lengths.png`` and ``platform_xyz.png``.
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.common.files import staged_results, write_json_atomic, write_text_atomic
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.planning.checks import TrajectoryReport, check_trajectory
from cdpr_drake.planning.overshoot import waypoint_overshoot
from cdpr_drake.planning.timing import TimingLimits
from cdpr_drake.planning.waypoints import WaypointPlan, build_trajectory, timing_limits
from cdpr_drake.views import plots


def write_cable_csv(path: str, robot: CableRobot, t: np.ndarray, lengths: np.ndarray, rates: np.ndarray) -> None:
    """CSV of t, l_i and l_dot_i (SI), the input of a winch controller; written atomically."""
    header = ["t_s"] + [f"l_{c}_m" for c in robot.cable_names] + [f"ldot_{c}_mps" for c in robot.cable_names]
    rows = np.c_[t, lengths, rates]
    body = "\n".join(",".join(f"{v:.9g}" for v in row) for row in rows)
    write_text_atomic(path, ",".join(header) + "\n" + body + "\n")


@dataclasses.dataclass(frozen=True)
class PlannedMotion:
    """A waypoint file made a trajectory, and the limits it is checked against.

    Attributes:
        trajectory, space: the plan ("task" or "cable").
        v_max, a_max: the winch speed and acceleration it is checked against (m/s, m/s^2; None: none).
        limits: the limits an optimal timing met (None: the file's or the waypoints' own times).
    """

    trajectory: PiecewisePolynomial
    space: str
    v_max: float | None
    a_max: float | None
    limits: TimingLimits | None


def plan_waypoints(
    robot: CableRobot,
    plan: WaypointPlan,
    *,
    mode: str | None = None,
    space: str | None = None,
    time_optimal: bool = False,
    v_max: float | None = None,
    a_max: float | None = None,
    tension_margin: float | None = None,
) -> PlannedMotion:
    """``plan`` made a trajectory for ``robot``: its own times, or (``time_optimal``, or the file's
    ``timing: optimal``) the fastest within ``v_max``, ``a_max`` and ``tension_margin`` (the file's limits
    fill in what these leave out); then checked against the limits it was timed to.

    Raises ConfigError for a limit outside (0, 1e6], a tension margin without an optimal timing, and an
    optimal timing of a cable-space plan.
    """
    for name, value in (("v-max", v_max), ("a-max", a_max)):
        if value is not None and not 0 < value <= 1e6:
            raise ConfigError(f"--{name}: expected a limit in (0, 1e6], got {value:g}")
    optimal = time_optimal or plan.timing == "optimal"
    if tension_margin is not None and not optimal:
        raise ConfigError("--tension-margin: only an optimal timing keeps a margin; add --time-optimal")
    limits = None
    if optimal:
        limits = timing_limits(plan, winch_speed=v_max, winch_acceleration=a_max, tension_margin=tension_margin)
        if space == "cable":
            raise ConfigError("--time-optimal times a task-space path; drop --space cable")
        space, v_max, a_max = "task", limits.winch_speed, limits.winch_acceleration  # checked to what it was timed to
    timing = "optimal" if time_optimal else None
    traj, space = build_trajectory(robot, plan, mode=mode, space=space, timing=timing, limits=limits)
    return PlannedMotion(traj, space, v_max, a_max, limits)


CHECK_RATE_HZ = 100.0
"""The least rate (Hz) a plan is checked at, whatever rate its CSV is written at."""


def trajectory_job(
    robot: CableRobot,
    traj: PiecewisePolynomial,
    space: str,
    out: str,
    rate_hz: float = 100.0,
    v_max: float | None = None,
    a_max: float | None = None,
    waypoints: np.ndarray | None = None,
) -> TrajectoryReport:
    """Checks ``traj`` against the robot's limits and writes the job's files into ``out``; the report.

    The plan is checked at ``rate_hz`` or :data:`CHECK_RATE_HZ`, whichever is higher (at 1e-9 Hz a check
    saw 2 samples and said OK of a plan that fails at 100 Hz); the CSV has ``rate_hz``'s rows.
    The files replace an earlier set in ``out`` only once all are written (``trajectory_check.json`` last;
    :func:`cdpr_drake.common.files.staged_results`): a full disk leaves the earlier set whole.
    ``waypoints`` (K, 3; m): the plan's, marked on ``platform_xyz.png``; the path's overshoot past them is in
    ``trajectory_check.json`` (``overshoot_m``, ``overshoot_warning``) and, when large, in the report's
    ``notes``."""
    report = check_trajectory(robot, traj, space, rate_hz=max(rate_hz, CHECK_RATE_HZ), v_max=v_max, a_max=a_max)
    rows = report if rate_hz >= CHECK_RATE_HZ else check_trajectory(robot, traj, space, rate_hz=rate_hz)
    overshoot = None if waypoints is None else waypoint_overshoot(report.poses[:, :3], waypoints)
    with staged_results(out, "trajectory_check.json") as staging:  # an earlier set stays whole until this one is
        write_cable_csv(os.path.join(staging, "cable_trajectory.csv"), robot, rows.times, rows.lengths, rows.rates)
        finite = np.isfinite(report.tensions).any()
        summary = {
            "robot": robot.name,
            "space": space,
            "duration_s": float(traj.end_time() - traj.start_time()),
            "rate_hz": rate_hz,
            "checked_at_hz": max(rate_hz, CHECK_RATE_HZ),
            "ok": report.ok,
            "violations": [dataclasses.asdict(v) for v in report.violations],
            "max_rate_mps": float(np.abs(report.rates).max()),
            "min_tension_n": float(np.nanmin(report.tensions)) if finite else None,
            "max_tension_n": float(np.nanmax(report.tensions)) if finite else None,
        }
        if overshoot is not None:
            summary["overshoot_m"] = overshoot.distance
            summary["overshoot_warning"] = overshoot.describe() if overshoot.warned else None
        write_json_atomic(os.path.join(staging, "trajectory_check.json"), summary)
        plots.time_series(
            report.times,
            [(report.lengths, "-", "")],
            "cable length (m)",
            f"{robot.name}: cable lengths ({space} space)",
            os.path.join(staging, "cable_lengths.png"),
            labels=robot.cable_names,
        )
        plots.time_series(
            report.times,
            [(report.poses[:, :3], "-", "")],
            "platform position (m)",
            f"{robot.name}: planned platform position" + ("" if overshoot is None else " (o: the waypoints)"),
            os.path.join(staging, "platform_xyz.png"),
            labels=["x", "y", "z"],
            markers=None if overshoot is None else (overshoot.sample_index, "waypoints"),
        )
    if overshoot is not None and overshoot.warned:
        report = dataclasses.replace(report, notes=(*report.notes, overshoot.describe()))
    return report

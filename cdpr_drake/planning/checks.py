"""Feasibility of a trajectory, and the shortest durations limits allow.

:func:`check_trajectory` samples a cable-space or task-space trajectory and
reports, with times, every cable length limit, winch speed or acceleration
limit, slack or over-tension (tension distribution with the inertial wrench of
the motion) and any pose outside the frame.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from cdpr_drake.cables.sag import sag_tension_distribution
from cdpr_drake.common.errors import TrajectoryError
from cdpr_drake.kinematics.loop_closure import forward_kinematics, inverse_kinematics, jacobian
from cdpr_drake.kinematics.pose import angular_velocity_from_rpy_rate, rotation_error
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.planning.trajectories import sample_times, space_of
from cdpr_drake.statics.payload import PayloadSchedule, motion_wrench
from cdpr_drake.statics.tensions import tension_distribution
from cdpr_drake.statics.workspace import pose_inside_frame


@dataclass(frozen=True)
class Violation:
    """A run of samples breaking one limit: first time, worst value and its limit."""

    kind: str  # "length", "speed", "acceleration", "torque", "tracking", "inconsistent_lengths", "slack",
    # "over_tension", "outside_frame"
    item: str  # a cable name, or "platform"
    time: float  # s, first sample of the run
    value: float  # the worst value in the run (SI)
    limit: float  # the limit it breaks (SI)
    samples: int  # how many samples break it

    def __str__(self) -> str:
        unit, what, change = VIOLATION_WORDS.get(self.kind, ("", self.kind, ""))
        where = f"t = {self.time:.3f} s: {what} of {self.item}"
        count = f"{self.samples} samples"
        if self.kind == "slack":  # no value: no tensions within the limits balance the wrench there
            text = (
                f"{where}: no tensions of at least f_min {self.limit:.6g} N balance the platform's wrench there "
                f"(a cable would go slack) ({count})"
            )
        elif self.kind == "outside_frame":
            text = f"{where}: the platform leaves the frame box ({count})"
        else:
            text = f"{where}: {self.value:.6g} {unit} against limit {self.limit:.6g} {unit} ({count})"
        return f"{text}; {change}" if change else text


VIOLATION_WORDS: dict[str, tuple[str, str, str]] = {
    "length": ("m", "cable length", "keep the waypoints where the cables reach (nearer the workspace's centre)"),
    "speed": ("m/s", "cable speed", "slow the move (a longer duration) or give the winches' real speed limit"),
    "acceleration": (
        "m/s^2",
        "cable acceleration",
        "slow the move, or time it optimally (trajectory --time-optimal, or timing: optimal in the waypoint file)",
    ),
    "torque": ("N m", "winch torque", "slow the move, or a pose where the tensions are lower"),
    "tracking": (
        "m",
        "predicted following error",
        "slow the move (a longer duration): the loop lags its accelerations",
    ),
    "inconsistent_lengths": (
        "m",
        "cable-length mismatch",
        "plan in task space (--space task): no rigid pose has these lengths",
    ),
    "slack": (
        "N",
        "slack",
        "slow the move, or move the waypoint where the cables hold the platform (cdpr-drake workspace)",
    ),
    "over_tension": ("N", "tension", "slow the move, or a pose nearer the workspace's centre"),
    "outside_frame": ("", "pose", "keep the waypoints inside the frame"),
}
"""Each violation kind's unit, its words and what to change (:meth:`Violation.__str__`)."""


@dataclass(frozen=True)
class TrajectoryReport:
    """What :func:`check_trajectory` found; arrays are per sample time."""

    ok: bool
    violations: list[Violation]
    times: np.ndarray  # (T,)
    poses: np.ndarray  # (T, 6)
    lengths: np.ndarray  # (T, n)
    rates: np.ndarray  # (T, n) l_dot
    accelerations: np.ndarray  # (T, n) l_ddot
    tensions: np.ndarray  # (T, n), NaN where infeasible
    settings: dict = field(default_factory=dict)
    max_sag: float = 0.0  # m: the largest sag of any cable at any sample (0 for straight cables)
    notes: tuple[str, ...] = ()  # warnings that break no limit (a path overshooting its waypoints)

    def summary(self) -> str:
        warnings = "".join(f"\nwarning: {note}" for note in self.notes)
        if self.ok:
            return f"trajectory OK: {self.times.size} samples over {self.times[-1] - self.times[0]:.3f} s" + warnings
        return "trajectory NOT feasible:\n  " + "\n  ".join(str(v) for v in self.violations) + warnings


def _runs(t: np.ndarray, bad: np.ndarray, value: np.ndarray, worst: Callable) -> list[tuple[float, float, int]]:
    """(first time, worst value, count) of every run of True in ``bad``."""
    out: list[tuple[float, float, int]] = []
    idx = np.flatnonzero(bad)
    if idx.size == 0:
        return out
    splits = np.flatnonzero(np.diff(idx) > 1) + 1
    for run in np.split(idx, splits):
        out.append((float(t[run[0]]), float(worst(value[run])), int(run.size)))
    return out


def trajectory_space(robot: CableRobot, traj: PiecewisePolynomial, space: str | None = None) -> str:
    """ "task" or "cable": ``space``, else the space the trajectory was planned in (every planner of
    :mod:`cdpr_drake.planning.trajectories` marks its own), checked against the rows.

    A trajectory built by hand (no planner's mark) and no ``space`` is read by its rows only where they
    say one thing: 6 rows of an n != 6 robot are a pose, n rows are lengths; for a 6-cable robot give space=.
    """
    planned = space_of(traj)
    if space is not None and planned is not None and space != planned:
        raise TrajectoryError(f"space: the trajectory was planned in {planned} space, not {space}")
    space = space or planned
    rows = traj.rows()
    if space is None:
        if rows == robot.n_cables == 6:
            raise TrajectoryError(
                "space: a hand-built 6-row trajectory of a 6-cable robot could be poses or lengths; give space= "
                "(or mark it with cdpr_drake.planning.trajectories.with_space)"
            )
        space = "cable" if rows == robot.n_cables else "task" if rows == 6 else ""
    if (
        space not in ("cable", "task")
        or (space == "cable" and rows != robot.n_cables)
        or (space == "task" and rows != 6)
    ):
        raise TrajectoryError(
            f"trajectory: {rows} rows fit neither {robot.n_cables} cable lengths nor a 6-row pose (space={space!r})"
        )
    return space


def sample_motion(robot: CableRobot, traj: PiecewisePolynomial, space: str | None = None, rate_hz: float = 200.0):
    """Samples (t, poses, twists, accelerations, l, l_dot, l_ddot, mismatch) of a trajectory.

    Cable space: poses by tracking FK (the least-squares pose where the lengths
    are inconsistent), twists by J's pseudo-inverse, and ``mismatch`` the
    largest |l_i(pose) - l_i| (m): how far the n lengths are from any rigid pose.
    Task space: lengths by IK, rates by J, mismatch 0. Accelerations by
    central differences of the twists.
    """
    space = trajectory_space(robot, traj, space)
    t = sample_times(traj, rate_hz)
    d1, d2 = traj.derivative(1), traj.derivative(2)
    mismatch = np.zeros(t.size)
    if space == "cable":
        lengths, rates, accel = traj.vector_values(t).T, d1.vector_values(t).T, d2.vector_values(t).T
        start = forward_kinematics(robot, lengths[0])
        # Cable-space lengths belong to no rigid pose mid-move (that is what this measures): follow the
        # least-squares pose along the path, never a global restart at every inconsistent sample.
        poses = forward_kinematics(robot, lengths, initial_guess=start.pose, track=True, fallback=False).pose
        mismatch = np.abs(inverse_kinematics(robot, poses) - lengths).max(axis=1)
        J = jacobian(robot, poses)
        twists = np.array([np.linalg.lstsq(J[j], rates[j], rcond=None)[0] for j in range(t.size)])
    else:
        poses = traj.vector_values(t).T
        dp = d1.vector_values(t).T
        twists = np.c_[dp[:, :3], angular_velocity_from_rpy_rate(poses[:, 3:], dp[:, 3:])]
        lengths = inverse_kinematics(robot, poses)
        J = jacobian(robot, poses)
        rates = np.einsum("tij,tj->ti", J, twists)
        accel = np.gradient(rates, t, axis=0) if t.size > 1 else np.zeros_like(rates)
    spatial_accel = np.gradient(twists, t, axis=0) if t.size > 1 else np.zeros_like(twists)
    return t, poses, twists, spatial_accel, lengths, rates, accel, mismatch


def check_trajectory(
    robot: CableRobot,
    traj: PiecewisePolynomial,
    space: str | None = None,
    *,
    rate_hz: float = 200.0,
    v_max: float | None = None,
    a_max: float | None = None,
    payload_mass: float | PayloadSchedule = 0.0,
    include_inertia: bool = True,
    length_tolerance: float = 1e-5,
    loop_bandwidth_hz: float | None = 24.0,
    max_following_error: float = 1.5e-3,
    cable_model: str = "straight",
) -> TrajectoryReport:
    """Checks a trajectory against the robot's limits at ``rate_hz`` samples.

    Besides the kinematic limits and the tensions (with the inertial wrench),
    the winch torque rho f + J theta_ddot + b theta_dot must stay within
    ``torque_max``: a fast move can need more to spin the drums than to pull.

    Args:
        robot: the robot.
        traj: cable space (n rows) or task space (6 rows).
        space: "cable" or "task"; inferred from the rows when None.
        v_max, a_max: winch limits on |l_dot| (m/s) and |l_ddot| (m/s^2), if any.
        payload_mass: extra mass carried (kg), or a :class:`PayloadSchedule` of payloads picked
            up and put down along the way.
        include_inertia: add the inertial wrench of the motion to gravity.
        length_tolerance: cable-space lengths further than this (m) from every
            rigid pose are flagged "inconsistent_lengths" (10 um is about 0.5 N
            of tension in the seed robot's cables).
        loop_bandwidth_hz, max_following_error: the controller lags a motion by
            about e = |a| / (2 pi loop_bandwidth_hz)^2; samples whose e exceeds
            ``max_following_error`` (m) are flagged "tracking" (millimetres of lag
            stretch or slacken stiff cables far beyond their tension margin). The
            default 24 Hz is the default controller's, fitted to the seed robot's
            simulated following errors (e / a = 3.4e-5 to 5.6e-5 s^2 over 24 moves;
            every move that went slack had e >= 2.3 mm). None disables the check.
        cable_model: "catenary" plans the tensions on the sagging cables' end tangents
            (:func:`cdpr_drake.cables.sag.sag_tension_distribution`; both ends within the limits,
            the winch torque from the frame-end tension); "straight" on the chords.
    """

    t, poses, twists, acc, lengths, rates, accel, mismatch = sample_motion(robot, traj, space, rate_hz)
    violations: list[Violation] = []

    def add(kind, item, bad, value, limit, worst):
        for t0, v, count in _runs(t, bad, value, worst):
            violations.append(Violation(kind, item, t0, v, float(limit), count))

    for i, name in enumerate(robot.cable_names):
        add("length", name, lengths[:, i] < robot.length_min[i], lengths[:, i], robot.length_min[i], np.min)
        add("length", name, lengths[:, i] > robot.length_max[i], lengths[:, i], robot.length_max[i], np.max)
        if v_max is not None:
            add("speed", name, np.abs(rates[:, i]) > v_max, np.abs(rates[:, i]), v_max, np.max)
        if a_max is not None:
            add("acceleration", name, np.abs(accel[:, i]) > a_max, np.abs(accel[:, i]), a_max, np.max)
    if loop_bandwidth_hz is not None:
        following = np.linalg.norm(acc[:, :3], axis=1) / (2 * np.pi * loop_bandwidth_hz) ** 2
        add("tracking", "platform", following > max_following_error, following, max_following_error, np.max)
    # Lengths no rigid pose has: cables fight or slacken (the paper's shaky tracking).
    add("inconsistent_lengths", "cables", mismatch > length_tolerance, mismatch, length_tolerance, np.max)
    inside = pose_inside_frame(robot, poses)
    add("outside_frame", "platform", ~inside, np.zeros(t.size), 0.0, np.max)

    wrench = motion_wrench(robot, t, poses, twists, acc, payload_mass, include_inertia)
    max_sag = 0.0
    if cable_model == "catenary":
        sag = sag_tension_distribution(robot, poses, wrench)
        feasible = sag.feasible
        tensions = sag.tensions
        winch_side = np.where(feasible[:, None], sag.tensions_A, np.nan)
        max_sag = float(np.max(sag.sag, initial=0.0))
    else:
        result = tension_distribution(robot, poses, wrench, method="qp", compute_violation=False)
        feasible = result.feasible
        winch_side = tensions = np.where(feasible[:, None], result.tensions, np.nan)
    bad = ~feasible
    if bad.any():
        # Slack if even unbounded tensions cannot help; over-tension otherwise.
        loose = tension_distribution(
            robot, poses[bad], wrench[bad], method="qp", f_max=np.full(robot.n_cables, 1e9), compute_violation=False
        )
        slack = np.zeros(t.size, bool)
        over = np.zeros(t.size, bool)
        slack[np.flatnonzero(bad)[~loose.feasible]] = True
        over[np.flatnonzero(bad)[loose.feasible]] = True
        peak = np.zeros(t.size)
        peak[np.flatnonzero(bad)[loose.feasible]] = loose.tensions[loose.feasible].max(axis=1)
        add("slack", "platform", slack, np.zeros(t.size), float(robot.f_min.min()), np.max)
        add("over_tension", "platform", over, peak, float(robot.f_max.max()), np.max)
    # The winch must produce tau = rho f + J theta_ddot + b theta_dot (theta = (L_ref - l0) / rho).
    rho = robot.spool_radius
    torque = (
        rho * np.nan_to_num(winch_side, nan=0.0)
        + robot.rotor_inertia * (-accel / rho)
        + (robot.spool_viscous_friction * (-rates / rho))
    )
    for i, name in enumerate(robot.cable_names):
        add(
            "torque",
            name,
            np.abs(torque[:, i]) > robot.torque_max[i],
            np.abs(torque[:, i]),
            robot.torque_max[i],
            np.max,
        )
    violations.sort(key=lambda v: v.time)
    settings = {
        "rate_hz": rate_hz,
        "v_max": v_max,
        "a_max": a_max,
        "payload_mass": payload_mass,
        "cable_model": cable_model,
    }
    return TrajectoryReport(not violations, violations, t, poses, lengths, rates, accel, tensions, settings, max_sag)


def minimum_duration(
    robot: CableRobot,
    make: Callable[[float], PiecewisePolynomial],
    v_max: float,
    a_max: float,
    *,
    check_tensions: bool = True,
    space: str | None = None,
    payload_mass: float = 0.0,
    rel_tol: float = 1e-3,
) -> float:
    """The shortest duration T for which ``make(T)`` meets the speed, acceleration and tension limits.

    ``make(T)`` builds the move lasting T seconds (e.g. ``lambda T:
    cable_space_cubic(robot, p0, p1, 0, T)``). A time-scaled path has
    l_dot ~ 1/T and l_ddot ~ 1/T^2, so the kinematic limits give T in closed
    form from the move at T = 1; the tension limits then by bisection on T
    (slower is never harder on the cables' inertial wrench).
    """
    if not (v_max > 0 and a_max > 0):
        raise TrajectoryError("v_max and a_max must be positive")
    unit = make(1.0)
    _, _, _, _, _, rates, accel, _ = sample_motion(robot, unit, space, rate_hz=2000.0)
    T = max(np.abs(rates).max() / v_max, np.sqrt(np.abs(accel).max() / a_max), 1e-3)
    if not check_tensions:
        return float(T)

    def feasible(duration: float) -> bool:
        report = check_trajectory(
            robot, make(duration), space, rate_hz=max(50.0, 200.0 / duration), payload_mass=payload_mass
        )
        return not any(
            v.kind in ("slack", "over_tension", "outside_frame", "length", "inconsistent_lengths")
            for v in report.violations
        )

    if feasible(T):
        return float(T)
    hi = 2 * T
    while not feasible(hi):
        hi *= 2
        if hi > 1e3 * T:
            raise TrajectoryError("the move is infeasible at any speed: its path leaves the static workspace")
    lo = T
    while hi - lo > rel_tol * hi:
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if feasible(mid) else (mid, hi)
    return float(hi)


@dataclass(frozen=True)
class CableSpaceDeviation:
    """How far a cable-space move is from the straight task-space line between its poses.

    Attributes:
        max_length_mismatch: largest |l_i(pose) - l_i(t)| over the move (m):
            the lengths are those of no rigid pose.
        max_position_deviation: largest distance of the least-squares pose
            from the segment p0 -> p1 (m).
        max_rotation: largest rotation of the least-squares pose from the
            geodesic between the end orientations (rad).
    """

    max_length_mismatch: float
    max_position_deviation: float
    max_rotation: float


def cable_space_deviation(
    robot: CableRobot, traj: PiecewisePolynomial, pose0, pose1, rate_hz: float = 200.0
) -> CableSpaceDeviation:
    """Quantifies how a cable-space trajectory strays from the straight line pose0 -> pose1."""

    t, poses, *_, mismatch = sample_motion(robot, traj, "cable", rate_hz)
    p0, p1 = np.asarray(pose0, float), np.asarray(pose1, float)
    d = p1[:3] - p0[:3]
    s = np.clip((poses[:, :3] - p0[:3]) @ d / max(d @ d, 1e-300), 0.0, 1.0)
    off_line = np.linalg.norm(poses[:, :3] - (p0[:3] + s[:, None] * d), axis=1)
    # Both ends share an orientation in the paper's moves; otherwise compare with the nearer end.
    rot = np.minimum(
        rotation_error(poses[:, 3:], np.tile(p0[3:], (t.size, 1))),
        rotation_error(poses[:, 3:], np.tile(p1[3:], (t.size, 1))),
    )
    return CableSpaceDeviation(float(mismatch.max()), float(off_line.max()), float(rot.max()))

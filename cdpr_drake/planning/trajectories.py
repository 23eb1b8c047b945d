"""Trajectories as Drake PiecewisePolynomials, ready for a TrajectorySource.

Two kinds, each trajectory marked with its own by the planner that made it
(:func:`with_space`, :func:`space_of`):
  * cable space: n rows, the cable lengths l(t) (m);
  * task space: 6 rows, the pose [p_WPo; rpy](t) (m, rad).

The paper's point-to-point move (eqs. 5-7) is :func:`cable_space_cubic`;
:func:`cable_space_spline` and :func:`task_space_path` go through many
waypoints, each of which either stops or carries velocity through.
"""

from __future__ import annotations

import itertools
import weakref
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.math import RotationMatrix
from pydrake.polynomial import Polynomial
from pydrake.trajectories import PiecewisePolynomial

from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import ArgumentError, TrajectoryError
from cdpr_drake.control.design import linearize, locked_stiffness_eigenvalues
from cdpr_drake.kinematics.loop_closure import inverse_kinematics, jacobian
from cdpr_drake.kinematics.pose import (
    PoseLike,
    angular_velocity_from_rpy_rate,
    as_pose_array,
    rotation_matrices,
    rpy_from_rotation_matrices,
    rpy_rate_from_angular_velocity,
)
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.statics.workspace import capacity_margin, pose_inside_frame

SPACES = ("task", "cable")
_SPACE_OF: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def with_space(trajectory: PiecewisePolynomial, space: str) -> PiecewisePolynomial:
    """``trajectory``, marked as planned in ``space`` ("task" or "cable"); every planner here marks its own,
    so the space is part of the plan (:func:`space_of`) and never told from the rows."""
    if space not in SPACES:
        raise TrajectoryError(f"space: expected task or cable, got {space!r}")
    _SPACE_OF[trajectory] = space
    return trajectory


def space_of(trajectory: PiecewisePolynomial) -> str | None:
    """The space ``trajectory`` was planned in ("task" or "cable"), or None for one no planner here made."""
    return _SPACE_OF.get(trajectory)


MODES = ("stop", "through")
TIME_SCALINGS = ("cubic", "quintic")
MAX_TIME = 1e6
"""The latest waypoint time (s): 11.6 days, longer than any job; beyond it a time is a typo."""
MAX_SAMPLES = 2e6
"""The most samples a trajectory is checked or written at (a 2e6-row CSV is about 300 MB)."""
MIN_DURATION = 1e-3
"""The shortest time between two waypoints (s): one control period (Drake's splines need it well conditioned)."""


@dataclass(frozen=True)
class Waypoint:
    """A pose to reach at ``time`` (s); ``mode`` "stop" (zero velocity) or "through"."""

    pose: np.ndarray
    time: float
    mode: str = "stop"
    name: str = ""

    def __post_init__(self) -> None:
        label = self.name or f"at t = {self.time:g} s"
        object.__setattr__(self, "pose", as_pose_array(self.pose, f"waypoint {label}"))
        if self.pose.ndim != 1:
            raise TrajectoryError(f"waypoint {label}: expected one pose")
        if self.mode not in MODES:
            raise TrajectoryError(f"waypoint {label}: mode must be stop or through, got {self.mode!r}")
        if not (isinstance(self.time, int | float | np.floating) and abs(self.time) <= MAX_TIME):
            raise TrajectoryError(f"waypoint {label}: time must be a number within +-{MAX_TIME:g} s")

    @property
    def label(self) -> str:
        return self.name or f"at t = {self.time:g} s"


# ------------------------------------------------------------- paper eqs. 5-7
def cubic_coefficients(L0: np.ndarray, L1: np.ndarray, t0: float, tf: float) -> np.ndarray:
    """Coefficients [a0, a1, a2, a3] (n, 4) of l_i(t) = a0 + a1 t + a2 t^2 + a3 t^3 (paper eq. 6).

    Solves the paper's 4 x 4 system (eq. 7): l(t0) = L0, l_dot(t0) = 0,
    l(tf) = L1, l_dot(tf) = 0, in absolute time t.
    """
    if not tf > t0:
        raise TrajectoryError(f"tf ({tf}) must be after t0 ({t0})")
    M = np.array(
        [
            [1.0, t0, t0**2, t0**3],
            [0.0, 1.0, 2 * t0, 3 * t0**2],
            [1.0, tf, tf**2, tf**3],
            [0.0, 1.0, 2 * tf, 3 * tf**2],
        ]
    )  # paper eq. (7)
    rhs = np.stack([np.asarray(L0, float), np.zeros_like(L0), np.asarray(L1, float), np.zeros_like(L1)])
    return np.linalg.solve(M, rhs).T


def cable_space_cubic(robot: CableRobot, pose0: PoseLike, pose1: PoseLike, t0: float, tf: float) -> PiecewisePolynomial:
    """The paper's move: IK of both poses (eq. 5), a cubic per cable (eqs. 6-7), zero end velocities.

    Returns an n-row PiecewisePolynomial of cable lengths on [t0, tf]. Its
    cubic is the one whose coefficients :func:`cubic_coefficients` gives.
    """
    L0, L1 = inverse_kinematics(robot, pose0), inverse_kinematics(robot, pose1)  # paper eq. (5)
    if not tf > t0:
        raise TrajectoryError(f"tf ({tf}) must be after t0 ({t0})")
    zeros = np.zeros((robot.n_cables, 2))
    # The Hermite cubic with zero end slopes is eq. 6 with eq. 7's coefficients.
    return with_space(PiecewisePolynomial.CubicHermite([t0, tf], np.c_[L0, L1], zeros), "cable")


# ------------------------------------------------------------ many waypoints
def _check_times(waypoints: Sequence[Waypoint]) -> None:
    if len(waypoints) < 2:
        raise TrajectoryError("a trajectory needs at least two waypoints")
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        if not b.time >= a.time + MIN_DURATION:
            raise TrajectoryError(
                f"waypoint {b.label}: its time must be at least {MIN_DURATION:g} s after the previous waypoint's"
            )


def stop_runs(waypoints: Sequence[Waypoint]) -> list[list[int]]:
    """Index runs between stops; the first and last waypoints always stop."""
    stops = [0] + [i for i in range(1, len(waypoints) - 1) if waypoints[i].mode == "stop"] + [len(waypoints) - 1]
    return [list(range(a, b + 1)) for a, b in zip(stops[:-1], stops[1:], strict=True)]


def _spline_through(times: np.ndarray, values: np.ndarray) -> PiecewisePolynomial:
    """C2 cubic spline through values (rows, K) with zero velocity at both ends."""
    zero = np.zeros((values.shape[0], 1))
    if times.size == 2:
        return PiecewisePolynomial.CubicHermite(times, values, np.zeros_like(values))
    return PiecewisePolynomial.CubicWithContinuousSecondDerivatives(times, values, zero, zero)


def _concatenate(pieces: list[PiecewisePolynomial]) -> PiecewisePolynomial:
    out = pieces[0]
    for piece in pieces[1:]:
        out.ConcatenateInTime(piece)
    return out


def cable_space_spline(robot: CableRobot, waypoints: Sequence[Waypoint]) -> PiecewisePolynomial:
    """Cable lengths through the IK of every waypoint (n rows).

    Between two stops the lengths follow one C2 cubic spline (continuous
    velocity and acceleration through the "through" waypoints); at a stop the
    velocity is zero. With two waypoints this is the paper's cubic.
    """
    _check_times(waypoints)
    times = np.array([w.time for w in waypoints])
    lengths = inverse_kinematics(robot, np.array([w.pose for w in waypoints])).T
    return with_space(
        _concatenate([_spline_through(times[idx], lengths[:, idx]) for idx in stop_runs(waypoints)]), "cable"
    )


def time_scaling(tau: np.ndarray, kind: str = "quintic") -> tuple[np.ndarray, np.ndarray]:
    """s(tau) and ds/dtau on tau in [0, 1], with zero end velocity (and acceleration for quintic)."""
    if kind == "cubic":
        return 3 * tau**2 - 2 * tau**3, 6 * tau - 6 * tau**2
    if kind == "quintic":
        return 10 * tau**3 - 15 * tau**4 + 6 * tau**5, 30 * tau**2 - 60 * tau**3 + 30 * tau**4
    raise TrajectoryError(f"time_scaling: expected cubic or quintic, got {kind!r}")


LINE_TOLERANCE = 1e-9
"""How closely (m, rad) a line's cubic Hermite samples follow the line and its geodesic between samples."""
MIN_LINE_SAMPLES, MAX_LINE_SAMPLES = 9, 1025


def _line_segment(pose0, pose1, t0, tf, kind, samples=None):
    """Cubic Hermite samples of the straight line p0 -> p1 with orientation on SO(3)'s geodesic.

    ``samples``: how many; None: as few as keep the samples within :data:`LINE_TOLERANCE` of the line at
    every midpoint (a grid doubled until they do; a short move needs tens, a 10 m one a few hundred).
    """
    tau, values, rates = _line_samples(pose0, pose1, tf - t0, kind, samples)
    return PiecewisePolynomial.CubicHermite(t0 + tau * (tf - t0), values, rates)


def _line_samples(pose0, pose1, T, kind, samples=None):
    """tau (n,) in [0, 1], values (6, n) and rates (6, n) (per second) of the line of :func:`_line_segment`."""
    if samples is not None:
        tau = np.linspace(0.0, 1.0, samples)
        return (tau, *_line_values(pose0, pose1, T, kind, tau))
    # A first grid from the quintic's bound, |f| h^4 / 384 with f up to 360 times the move (m, or rad
    # for the turn; a cubic time scaling's is smaller); the midpoint check below has the last word.
    R0, R1 = rotation_matrices(np.stack([pose0[3:], pose1[3:]]))
    move = max(float(np.linalg.norm(pose1[:3] - pose0[:3])), RotationMatrix(R0.T @ R1).ToAngleAxis().angle())
    n = int(np.clip(1 + np.ceil((move * 360 / 384 / LINE_TOLERANCE) ** 0.25), MIN_LINE_SAMPLES, MAX_LINE_SAMPLES))
    tau = np.linspace(0.0, 1.0, n)
    values, rates = _line_values(pose0, pose1, T, kind, tau)
    while n < MAX_LINE_SAMPLES:
        mid = (tau[:-1] + tau[1:]) / 2
        mid_values, mid_rates = _line_values(pose0, pose1, T, kind, mid)
        h = T / (n - 1)
        # The cubic Hermite at each midpoint: the mean of its ends plus h (r0 - r1) / 8.
        hermite = (values[:, :-1] + values[:, 1:]) / 2 + h * (rates[:, :-1] - rates[:, 1:]) / 8
        mid_values[3:] += 2 * np.pi * np.round((hermite[3:] - mid_values[3:]) / (2 * np.pi))  # the grid's branch
        if np.max(np.abs(hermite - mid_values)) <= LINE_TOLERANCE:
            break
        n = 2 * n - 1
        tau = np.linspace(0.0, 1.0, n)
        values, rates = _interleave(values, mid_values), _interleave(rates, mid_rates)
    return tau, values, rates


def _interleave(grid: np.ndarray, mid: np.ndarray) -> np.ndarray:
    """Columns of ``grid`` (r, n) with those of ``mid`` (r, n - 1) between them: (r, 2 n - 1)."""
    out = np.empty((grid.shape[0], 2 * grid.shape[1] - 1))
    out[:, 0::2], out[:, 1::2] = grid, mid
    return out


def _line_values(pose0, pose1, T, kind, tau):
    """Values (6, n) and rates (6, n) of the line at tau (n,), all samples at once."""
    s, ds = time_scaling(tau, kind)
    dp = pose1[:3] - pose0[:3]
    values, rates = np.empty((6, tau.size)), np.empty((6, tau.size))
    values[:3] = pose0[:3, None] + np.outer(dp, s)
    rates[:3] = np.outer(dp, ds / T)
    R0, R1 = rotation_matrices(np.stack([pose0[3:], pose1[3:]]))
    axis_angle = RotationMatrix(R0.T @ R1).ToAngleAxis()
    theta, k = axis_angle.angle(), axis_angle.axis()
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    a = s * theta  # Rodrigues: R0 exp(K a) at every sample
    R = R0 @ (np.eye(3) + np.sin(a)[:, None, None] * K + (1.0 - np.cos(a))[:, None, None] * (K @ K))
    rpy = rpy_from_rotation_matrices(R)
    w_W = (R0 @ k) * theta  # the angular velocity per unit ds, in W
    rates[3:] = rpy_rate_from_angular_velocity(rpy, np.outer(ds / T, w_W)).T
    values[3:] = np.unwrap(rpy.T, axis=1)
    # Start on the waypoint's own branch (yaw 190 deg stays 190, not -170) when it is a multiple of 2 pi away.
    turns = 2 * np.pi * np.round((pose0[3:] - values[3:, 0]) / (2 * np.pi))
    if np.allclose(values[3:, 0] + turns, pose0[3:], rtol=0.0, atol=1e-9):
        values[3:] += turns[:, None]
    return values, rates


def task_space_path(
    robot: CableRobot,
    waypoints: Sequence[Waypoint],
    time_scaling_kind: str = "quintic",
    samples_per_segment: int | None = None,
) -> PiecewisePolynomial:
    """A pose trajectory [p; rpy] (6 rows) through the waypoints.

    Runs between stops: with two waypoints, a straight line in task space with
    cubic or quintic time scaling and the orientation on SO(3)'s geodesic
    (exactly on the line; the rpy rows are dense cubic Hermite samples of the
    geodesic; as many samples as keep them within :data:`LINE_TOLERANCE` of the line at every
    midpoint, or ``samples_per_segment``). A run through "through" waypoints is a
    C2 cubic spline in position and roll-pitch-yaw (smooth, not straight).
    """
    input_checks.instance(robot, CableRobot, "task_space_path: robot")
    if not isinstance(waypoints, list | tuple) or not all(isinstance(w, Waypoint) for w in waypoints):
        raise ArgumentError("task_space_path: waypoints: expected a list of Waypoint")
    if time_scaling_kind not in TIME_SCALINGS:
        raise TrajectoryError(f"time_scaling: expected cubic or quintic, got {time_scaling_kind!r}")
    _check_times(waypoints)
    check_waypoints_reachable(robot, waypoints)
    pieces: list[PiecewisePolynomial] = []
    turning: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # consecutive lines that turn: one Hermite
    straight: list[tuple[np.ndarray, float, float]] = []  # consecutive lines that do not: exact polynomials

    def flush() -> None:
        if turning:
            pieces.append(_hermite_of(turning))
            turning.clear()
        if straight:
            pieces.append(
                PiecewisePolynomial([m for m, _, _ in straight], [straight[0][1]] + [t for *_, t in straight])
            )
            straight.clear()

    for idx in stop_runs(waypoints):
        a, b = waypoints[idx[0]], waypoints[idx[-1]]
        if len(idx) == 2 and samples_per_segment is None and np.array_equal(a.pose[3:], b.pose[3:]):
            if turning:
                flush()
            straight.append((_straight_line(a.pose, b.pose, b.time - a.time, time_scaling_kind), a.time, b.time))
        elif len(idx) == 2:
            if straight:
                flush()
            tau, values, rates = _line_samples(a.pose, b.pose, b.time - a.time, time_scaling_kind, samples_per_segment)
            first = 1 if turning else 0  # the previous line ended here, at rest, at the same pose
            turning.append((a.time + tau[first:] * (b.time - a.time), values[:, first:], rates[:, first:]))
        else:
            flush()
            times = np.array([waypoints[i].time for i in idx])
            poses = np.array([waypoints[i].pose for i in idx]).T
            poses[3:] = np.unwrap(poses[3:], axis=1)
            pieces.append(_spline_through(times, poses))
    flush()
    return with_space(_concatenate(pieces), "task")


_SCALING_COEFFICIENTS = {"cubic": [0.0, 0.0, 3.0, -2.0], "quintic": [0.0, 0.0, 0.0, 10.0, -15.0, 6.0]}
"""s(tau) of :func:`time_scaling` as polynomial coefficients, lowest power first."""


def _straight_line(pose0: np.ndarray, pose1: np.ndarray, T: float, kind: str) -> np.ndarray:
    """The (6, 1) polynomials, in time from the line's start, of a line that does not turn: exact (the
    position is p0 + (p1 - p0) s(t / T); the angles are pose0's)."""
    scale = np.array(_SCALING_COEFFICIENTS[kind]) / T ** np.arange(len(_SCALING_COEFFICIENTS[kind]))
    rows = [
        Polynomial(np.r_[p0 + dp * scale[0], dp * scale[1:]])
        for p0, dp in zip(pose0[:3], pose1[:3] - pose0[:3], strict=True)
    ]
    rows += [Polynomial([float(angle)]) for angle in pose0[3:]]
    return np.array(rows, dtype=object).reshape(6, 1)


def _hermite_of(lines: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> PiecewisePolynomial:
    """One cubic Hermite through the (times, values, rates) samples of consecutive lines."""
    values = np.hstack([v for _, v, _ in lines])
    values[3:] = np.unwrap(values[3:], axis=1)  # one branch of the angles along the whole run of lines
    return PiecewisePolynomial.CubicHermite(
        np.concatenate([t for t, _, _ in lines]), values, np.hstack([r for _, _, r in lines])
    )


def stop_and_go_path(
    poses: np.ndarray, times: np.ndarray, time_scaling_kind: str = "quintic", rate_hz: float = 100.0
) -> PiecewisePolynomial:
    """Straight task-space lines through poses (K, 6) at times (K,), stopping at every pose.

    The same path as :func:`task_space_path` with every waypoint a stop, built
    in one piece for long sequences (a build has thousands of moves): each
    line is sampled at ``rate_hz`` (at least 20 samples) as a cubic Hermite
    of the time-scaled line, with exact rates; lines that turn the platform
    follow SO(3)'s geodesic. No reachability check: check the result with
    :func:`cdpr_drake.planning.checks.check_trajectory`.
    """
    if time_scaling_kind not in TIME_SCALINGS:
        raise TrajectoryError(f"time_scaling: expected cubic or quintic, got {time_scaling_kind!r}")
    poses = as_pose_array(poses, "poses")
    times = np.asarray(times, float)
    if poses.ndim != 2 or times.shape != (poses.shape[0],) or times.size < 2:
        raise TrajectoryError("stop_and_go_path: expected poses (K, 6) and times (K,) with K >= 2")
    if np.any(np.diff(times) <= 0):
        k = int(np.flatnonzero(np.diff(times) <= 0)[0]) + 1
        raise TrajectoryError(f"stop_and_go_path: time {k} ({times[k]:g} s) is not after the one before")
    t_all, v_all, r_all = [], [], []
    for k in range(times.size - 1):
        p0, p1, T = poses[k], poses[k + 1], times[k + 1] - times[k]
        samples = max(20, int(np.ceil(T * rate_hz)) + 1)
        if np.allclose(p0[3:], p1[3:], atol=1e-12):
            tau = np.linspace(0.0, 1.0, samples)
            s, ds = time_scaling(tau, time_scaling_kind)
            values = p0[:, None] + np.outer(p1 - p0, s)
            rates = np.outer(p1 - p0, ds / T)
            t = times[k] + tau * T
        else:
            tau, values, rates = _line_samples(p0, p1, T, time_scaling_kind, samples)
            t = times[k] + tau * T
        first = 0 if k == 0 else 1  # the previous line ended here, at rest
        t_all.append(t[first:])
        v_all.append(values[:, first:])
        r_all.append(rates[:, first:])
    values = np.hstack(v_all)
    values[3:] = np.unwrap(values[3:], axis=1)
    return with_space(PiecewisePolynomial.CubicHermite(np.concatenate(t_all), values, np.hstack(r_all)), "task")


def task_to_cable(robot: CableRobot, pose_traj: PiecewisePolynomial, rate_hz: float = 200.0) -> PiecewisePolynomial:
    """Cable lengths of a pose trajectory: IK at ``rate_hz`` samples, cubic Hermite with exact rates J twist."""

    t = sample_times(pose_traj, rate_hz)
    poses = pose_traj.vector_values(t).T
    d = pose_traj.derivative(1).vector_values(t).T
    twists = np.c_[d[:, :3], angular_velocity_from_rpy_rate(poses[:, 3:], d[:, 3:])]
    rates = np.einsum("tij,tj->ti", jacobian(robot, poses), twists)
    return with_space(PiecewisePolynomial.CubicHermite(t, inverse_kinematics(robot, poses).T, rates.T), "cable")


WINDOW_PAD = 1.0
"""How far past a run's end (s) :func:`plan_window` keeps the plan: the feed-forward's samples near the end
then have both neighbours (its accelerations are central differences), so a windowed run plans exactly what
the whole plan would up to its end."""


def plan_window(traj: PiecewisePolynomial, t_final: float | None, pad: float = WINDOW_PAD) -> PiecewisePolynomial:
    """The part of ``traj`` that a run to ``t_final`` (s) reads: its whole segments from the start through
    t_final + ``pad``; ``traj`` itself when that reaches its end, or when ``t_final`` is None.

    A run over the first minutes of an hour-long plan (a build's first bricks) then samples, plans and
    holds only those minutes: the feed-forward, its margin search and the reference cost as much as the
    simulation does, not as much as the whole plan's.
    """
    if t_final is None:
        return traj
    t_stop = float(t_final) + pad
    if not np.isfinite(t_stop) or t_stop >= traj.end_time():
        return traj
    if t_stop <= traj.start_time():
        raise TrajectoryError(f"t_final: {t_final:.6g} s is before the plan starts ({traj.start_time():.6g} s)")
    return traj.slice(0, traj.get_segment_index(t_stop) + 1)


def sample_times(traj: PiecewisePolynomial, rate_hz: float) -> np.ndarray:
    """Times from start to end of ``traj`` at ``rate_hz``, the end time included."""
    if not 0 < rate_hz <= 1e6:
        raise TrajectoryError(f"rate: expected a rate in (0, 1e6] Hz, got {rate_hz:.6g}")
    t0, tf = traj.start_time(), traj.end_time()
    if (tf - t0) * rate_hz > MAX_SAMPLES:
        raise TrajectoryError(
            f"rate: {rate_hz:g} Hz over {tf - t0:.6g} s is more than {MAX_SAMPLES:g} samples; lower the rate"
        )
    count = int(np.floor((tf - t0) * rate_hz + 1e-9)) + 1
    t = t0 + np.arange(count) / rate_hz
    return t if np.isclose(t[-1], tf) else np.r_[t, tf]


def check_waypoints_reachable(robot: CableRobot, waypoints: Sequence[Waypoint]) -> None:
    """Raises TrajectoryError naming the first waypoint the robot cannot hold statically."""

    poses = np.array([w.pose for w in waypoints])
    margin, _ = capacity_margin(robot, poses)
    inside = pose_inside_frame(robot, poses)
    lengths = inverse_kinematics(robot, poses)
    for i, w in enumerate(waypoints):
        rpy = np.round(np.rad2deg(w.pose[3:]), 3).tolist()
        where = f"waypoint {w.label} (xyz {np.round(w.pose[:3], 4).tolist()} m, rpy {rpy} deg)"
        if not inside[i]:
            raise TrajectoryError(f"{where}: the platform would leave the frame")
        bad = np.flatnonzero((lengths[i] < robot.length_min) | (lengths[i] > robot.length_max))
        if bad.size:
            raise TrajectoryError(
                f"{where}: cable {robot.cable_names[bad[0]]} length {lengths[i, bad[0]]:.4f} m is outside its limits"
            )
        if margin[i] < 0:
            cause = ""
            if np.any(w.pose[3:] != 0):  # would it hold level? Then the orientation is what it cannot hold
                level = float(capacity_margin(robot, np.r_[w.pose[:3], 0.0, 0.0, 0.0][None])[0][0])
                if level >= 0:
                    cause = f"; level at the same xyz it would hold (margin {level:.3g} N): the rpy is the cause"
            short = (
                f"short by {-margin[i]:.3g} N: the capacity margin" if np.isfinite(margin[i]) else "no wrench at all"
            )
            raise TrajectoryError(
                f"{where}: unreachable, no tensions within [f_min, f_max] hold it against gravity ({short}){cause}"
            )


def waypoints_from_poses(poses: Sequence, times: Sequence[float], mode: str = "stop") -> list[Waypoint]:
    """Waypoints from poses (K, 6) and their times (K,), all of one mode."""
    return [
        Waypoint(np.asarray(p, float), float(t), mode, f"{i}")
        for i, (p, t) in enumerate(zip(poses, times, strict=True))
    ]


DEFAULT_MOVE = (
    np.array([-0.10, -0.06, 0.12, 0.0, 0.0, 0.0]),
    np.array([0.10, 0.06, 0.18, 0.0, 0.0, 0.0]),
)
"""The default point-to-point move of the seed robot: P0 and P1 (paper's Fig. 10/11 move)."""


def holding_pose(robot: CableRobot, margin_fraction: float = 0.05) -> np.ndarray:
    """A pose (6,) where the cables hold the platform: home if they do there, else the nearest such pose.

    Held: inside the frame, with a capacity margin of at least ``margin_fraction``
    of the platform's weight, and in a stable equilibrium on locked winches
    (:func:`holds_stably`). The search: home, then a 9 x 9 x 9 grid of the frame
    box (level platform), nearest to home first.
    """
    need = margin_fraction * robot.mass * 9.81
    home = robot.home_pose
    if _holds(robot, home[None], need)[0] and holds_stably(robot, home):
        return home.copy()
    lo, hi = robot.frame_box
    axes = [np.linspace(lo[k], hi[k], 11)[1:-1] for k in range(3)]
    grid = np.array(np.meshgrid(*axes, indexing="ij")).reshape(3, -1).T
    poses = np.c_[grid, np.tile(home[3:], (grid.shape[0], 1))]
    poses = poses[np.argsort(np.linalg.norm(grid - home[:3], axis=1))]
    for pose in poses[_holds(robot, poses, need)]:
        if holds_stably(robot, pose):
            return pose
    raise TrajectoryError(f"robot '{robot.name}': the cables hold the platform nowhere in the frame")


def holds_stably(robot: CableRobot, pose: np.ndarray) -> bool:
    """True if the platform at ``pose`` (6,), held by the tension distribution on locked winches, is a stable
    equilibrium (:func:`cdpr_drake.control.design.locked_stiffness_eigenvalues` all positive)."""
    return bool(locked_stiffness_eigenvalues(linearize(robot, pose)).min() > 0.0)


def _holds(robot: CableRobot, poses: np.ndarray, need: float) -> np.ndarray:
    margin, _ = capacity_margin(robot, poses)
    return (margin > need) & pose_inside_frame(robot, poses)


def _move_directions() -> np.ndarray:
    axes = [np.eye(3)[axis] * sign for axis in range(3) for sign in (1.0, -1.0)]
    diagonals = [np.array(d, float) for d in itertools.product((-1, 0, 1), repeat=3) if sum(map(abs, d)) >= 2]
    diagonals.sort(key=lambda d: (int(np.abs(d).sum()), tuple(-d)))
    return np.array(axes + [d / np.linalg.norm(d) for d in diagonals])


MOVE_DIRECTIONS = _move_directions()
"""(26, 3) the unit directions :func:`workspace_move` tries, in order: the six axes, then the diagonals."""


def workspace_move(
    robot: CableRobot, fraction: float = 0.02, duration: float = 3.0, hold: float = 0.5, start: np.ndarray | None = None
) -> PiecewisePolynomial:
    """A straight move of ``fraction`` of the frame's diagonal in ``duration`` s, held ``hold`` s at both ends.

    From ``start`` (default :func:`holding_pose`) along the first of +x, -x,
    +y, -y, +z, -z, then of the 20 diagonals (of two and of three axes), whose
    whole line the cables hold (capacity margin of 5 % of the weight at 11
    samples, a stable equilibrium at the end); waypoints "start" and "end".
    """
    p0 = holding_pose(robot) if start is None else as_pose_array(start)
    step = fraction * float(np.linalg.norm(robot.frame_box[1] - robot.frame_box[0]))
    need = 0.05 * robot.mass * 9.81
    for direction in MOVE_DIRECTIONS:
        p1 = p0.copy()
        p1[:3] += step * direction
        line = p0 + np.linspace(0.0, 1.0, 11)[:, None] * (p1 - p0)
        if _holds(robot, line, need).all() and holds_stably(robot, p1):
            break
    else:
        raise TrajectoryError(
            f"robot '{robot.name}': no straight move of {step:.3g} m from the start pose stays where the cables hold it"
        )
    return _held_move(robot, p0, p1, duration, hold, ("start", "end"))


def _held_move(robot, p0, p1, duration: float, hold: float, names: tuple[str, str]) -> PiecewisePolynomial:
    """Hold at p0, a straight line to p1 in ``duration`` s, hold at p1 (``hold`` s each)."""
    waypoints = [
        Waypoint(p0, 0.0, "stop", names[0]),
        Waypoint(p0, hold, "stop", f"{names[0]} (hold)"),
        Waypoint(p1, hold + duration, "stop", names[1]),
        Waypoint(p1, 2 * hold + duration, "stop", f"{names[1]} (hold)"),
    ]
    return task_space_path(robot, waypoints)


DEFAULT_MOVE_FRACTION = 0.05
"""The default move of a robot other than the seed robots: this fraction of its frame's diagonal."""


def default_trajectory(robot: CableRobot, duration: float = 3.0, hold: float = 0.5) -> PiecewisePolynomial:
    """The demo's move: hold, a straight quintic line in ``duration`` s, hold.

    For the seed robots the poses are :data:`DEFAULT_MOVE` (the paper's P0 and
    P1); for another robot, :func:`workspace_move` of :data:`DEFAULT_MOVE_FRACTION`
    of its frame from its own home pose (or the nearest pose its cables hold).
    """
    input_checks.instance(robot, CableRobot, "default_trajectory: robot")
    if robot.name not in ("seed", "seed_crossed"):
        return workspace_move(robot, DEFAULT_MOVE_FRACTION, duration, hold)
    return _held_move(robot, *DEFAULT_MOVE, duration, hold, ("P0", "P1"))

"""Time-optimal timing of a task-space path within every cable limit (TOPP-RA).

A path q(s), s in [0, 1], poses [p_WPo; rpy] (6,), is timed by s(t): with
u = s_ddot and x = s_dot^2 the platform's twist is V = v_s(s) sqrt(x) and its
acceleration a_s(s) x + v_s(s) u, so the wrench the cables must balance
(gravity, the d'Alembert terms, a held payload) is affine in (u, x):
w = C(s) + Au(s) u + Bx(s) x. At each grid point s_k of the path the
admissible (u, x) form a convex polygon:

* tensions within [f_min + margin, f_max - margin] that balance w: every facet
  c of the wrench-feasible zonotope {A f : lo <= f <= hi} (hyperplane shifting,
  :mod:`cdpr_drake.statics._workspace_kernels`) is one half-plane in (u, x);
* every winch's cable speed |l_i'| sqrt(x) <= v_max and acceleration
  |l_i' u + l_i'' x| <= a_max (l' = dl/ds, l'' = d2l/ds2);
* every winch's torque |rho f + J_r theta_ddot + b theta_dot + c_coulomb| <= tau_max,
  as a tighter tension limit hi_i = (tau_max - J_r a_max / rho - b v_max / rho - c_coulomb) / rho
  (exact where the winch runs at its speed and acceleration limits, conservative elsewhere);
* a path speed |p'| sqrt(x) <= v_path (a process limit: a slow approach, a mortar bead).

Reachability analysis (Pham and Pham, "A new approach to time-optimal path
parameterization based on reachability analysis", IEEE T-RO 2018) then finds the
fastest s(t) from rest to rest: backward, the controllable sets K_k (the x from
which the end can still be reached at rest); forward, the largest u at each
step that stays in them. u is constant on each grid interval and admissible at
both of its ends, so s(t) is piecewise quadratic and the pose trajectory a cubic
Hermite exact at the grid; each interval's u is then checked at its middle (the
grid refined where it fails). A moving average of the profile (``smoothing``)
makes the acceleration continuous. docs/trajectories.md says why the tensions enter as the zonotope's facets
rather than as a linear program per grid point.
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.trajectories import PiecewisePolynomial

from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import TrajectoryError
from cdpr_drake.kinematics.loop_closure import jacobian, structure_matrix
from cdpr_drake.kinematics.pose import angular_velocity_from_rpy_rate, as_pose_array
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.planning import _timing_kernels as TK
from cdpr_drake.planning.trajectories import stop_runs, with_space
from cdpr_drake.statics.payload import PayloadSchedule, motion_wrench

DEFAULT_GRID = 64
"""Grid intervals along a path (a 10 m move: one every 16 cm; the constraints hold at the grid points)."""
REST_MARGIN_SHARE = 0.5
"""Where the path's own static margin (the most that the tensions can keep from their limits with the
platform at rest, N) is below about twice the asked margin, the timing keeps this share of it instead:
the full static margin would leave no acceleration to start or stop with."""
MIDPOINT_MARGIN_SHARE = 0.9
"""At an interval's middle the held u must keep the speed and acceleration limits themselves (the grid
points aim at :data:`LIMIT_SHARE` of them) and this share of the tension margin; else the grid is
refined. On the full house's 2,003 distinct moves none was (nor on the default house's 284)."""
MIDPOINT_TOLERANCE = 1e-9
"""Rounding allowed in the midpoint test (the polygons' scaled units span about 1)."""
LIMIT_SHARE = 0.99
"""The timing aims at this share of the speed and acceleration limits: they are kept at the grid points,
and between them a cable's rate drifts with the geometry (by up to 4e-5 of the limit on the build's moves)
and a smoothed profile's acceleration by up to 0.13 % (the default house's moves, checked at 100 Hz)."""
_FD_STEP = 1e-4
"""Central-difference step in s for d2l/ds2 and the angular acceleration per unit s."""

KINDS = {
    TK.BOX_U: "acceleration bound",
    TK.BOX_X: "coming to rest",
    TK.TENSION: "tensions",
    TK.WINCH_SPEED: "winch speed",
    TK.WINCH_ACCELERATION: "winch acceleration",
    TK.PATH_SPEED: "path speed",
    TK.REACH: "braking for a later limit",
}
"""What each constraint kind is called in a :class:`Timing`'s ``limiting``."""


@dataclass(frozen=True)
class TimingLimits:
    """The limits a timing keeps (SI units).

    winch_speed, winch_acceleration: every winch's cable speed (m/s) and acceleration (m/s^2) limit.
    tension_margin: every tension stays within [f_min + margin, f_max - margin] (N).
    path_speed: the platform origin's speed limit (m/s), or None.
    """

    winch_speed: float
    winch_acceleration: float
    tension_margin: float = 0.0
    path_speed: float | None = None

    def __post_init__(self) -> None:
        check = input_checks.number
        check(self.winch_speed, "winch_speed", TrajectoryError, 0.0, 1e3, "m/s", lo_open=True)
        check(self.winch_acceleration, "winch_acceleration", TrajectoryError, 0.0, 1e4, "m/s^2", lo_open=True)
        check(self.tension_margin, "tension_margin", TrajectoryError, 0.0, 1e9, "N")
        if self.path_speed is not None:
            check(self.path_speed, "path_speed", TrajectoryError, 0.0, 1e3, "m/s", lo_open=True)

    def replace(self, **changes) -> TimingLimits:
        return dataclasses.replace(self, **changes)


# ----------------------------------------------------------------- paths
class LinePath:
    """The straight line pose0 -> pose1 (6,), s in [0, 1]; the orientation on SO(3)'s geodesic."""

    def __init__(self, pose0, pose1) -> None:
        self.pose0 = as_pose_array(pose0, "pose0").astype(float)
        self.pose1 = as_pose_array(pose1, "pose1").astype(float)
        if self.pose0.shape != (6,) or self.pose1.shape != (6,):
            raise TrajectoryError("line path: expected two poses (6,)")
        self.turns = not np.allclose(self.pose0[3:], self.pose1[3:], atol=1e-12)
        if self.turns:
            R0 = RotationMatrix(RollPitchYaw(self.pose0[3:]))
            aa = (R0.inverse() @ RotationMatrix(RollPitchYaw(self.pose1[3:]))).ToAngleAxis()
            self._R0, self._theta, self._k = R0, aa.angle(), aa.axis()
            self._w = R0.matrix() @ self._k * self._theta  # w_WP per unit s, constant on the geodesic

    def sample(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(q (K, 6), dq/ds (K, 6) in pose coordinates, v_s (K, 6) twist per unit s, a_s (K, 6))."""
        s = np.asarray(s, float)
        d = self.pose1[:3] - self.pose0[:3]
        q = np.empty((s.size, 6))
        dq = np.zeros((s.size, 6))
        q[:, :3] = self.pose0[:3] + np.outer(s, d)
        dq[:, :3] = d
        v = np.zeros((s.size, 6))
        v[:, :3] = d
        if not self.turns:
            q[:, 3:] = self.pose0[3:]
            return q, dq, v, np.zeros((s.size, 6))
        for j, sj in enumerate(s):
            rpy = RollPitchYaw(self._R0 @ RotationMatrix(AngleAxis(sj * self._theta, self._k)))
            q[j, 3:] = rpy.vector()
            dq[j, 3:] = rpy.CalcRpyDtFromAngularVelocityInParent(self._w)
        q[:, 3:] = np.unwrap(q[:, 3:], axis=0)
        v[:, 3:] = self._w
        return q, dq, v, np.zeros((s.size, 6))


class CurvePath:
    """A task-space PiecewisePolynomial (6 rows) as a geometric path: s in [0, 1] over its time span."""

    def __init__(self, trajectory: PiecewisePolynomial) -> None:
        if trajectory.rows() != 6 or trajectory.cols() != 1:
            raise TrajectoryError(f"curve path: expected a 6-row pose trajectory, got {trajectory.rows()} rows")
        self.trajectory = trajectory
        self._t0, self._T = trajectory.start_time(), trajectory.end_time() - trajectory.start_time()
        self._d1, self._d2 = trajectory.derivative(1), trajectory.derivative(2)

    def _at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = self._t0 + np.clip(np.atleast_1d(s), 0.0, 1.0) * self._T
        q = self.trajectory.vector_values(t).T
        dq = self._d1.vector_values(t).T * self._T
        return q, dq

    def _omega(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        return angular_velocity_from_rpy_rate(np.atleast_2d(q)[:, 3:], np.atleast_2d(dq)[:, 3:])

    def sample(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        s = np.asarray(s, float)
        q, dq = self._at(s)
        ddp = self._d2.vector_values(np.atleast_1d(self._t0 + s * self._T)).T[:, :3] * self._T**2
        w = self._omega(q, dq)
        sp, sm = np.minimum(s + _FD_STEP, 1.0), np.maximum(s - _FD_STEP, 0.0)  # one-sided at the ends
        qp, dqp = self._at(sp)
        qm, dqm = self._at(sm)
        alpha = (self._omega(qp, dqp) - self._omega(qm, dqm)) / (sp - sm)[:, None]
        return q, dq, np.c_[dq[:, :3], w], np.c_[ddp, alpha]


def as_path(path) -> LinePath | CurvePath:
    """A path object from a (pose0, pose1) pair, a task-space PiecewisePolynomial or a path object."""
    if isinstance(path, LinePath | CurvePath):
        return path
    if isinstance(path, PiecewisePolynomial):
        return CurvePath(path)
    if isinstance(path, tuple | list) and len(path) == 2:
        return LinePath(*path)
    raise TrajectoryError(f"path: expected (pose0, pose1), a 6-row PiecewisePolynomial or a path, got {type(path)}")


# ----------------------------------------------------------------- result
@dataclass
class Timing:
    """The fastest timing of a path: grid (K,) s, s_dot^2 x (K,), s_ddot u (K - 1,) on each interval,
    times t (K,) s from 0, and the constraint that bounds each interval's u (``labels``, :attr:`limiting`).

    With ``smoothing`` tau > 0 (s) the timing is s_f(t) = (1 / tau) int_{t - tau}^{t} s, the profile through
    a moving average of tau: its acceleration is continuous (the mean of the optimal one over the last
    tau, so within the same limits where they change little over tau) and the move takes tau longer.
    """

    path: LinePath | CurvePath
    limits: TimingLimits
    s: np.ndarray
    x: np.ndarray
    u: np.ndarray
    t: np.ndarray
    labels: np.ndarray
    tension_margin: float  # N, the margin kept (the asked one, or a share of the path's own static margin)
    smoothing: float = 0.0
    verified: bool = True  # every interval's u also admissible at the interval's middle (time_optimal)

    @property
    def duration(self) -> float:
        return float(self.t[-1]) + self.smoothing

    @property
    def s_dot(self) -> np.ndarray:
        return np.sqrt(np.maximum(self.x, 0.0))

    @property
    def limiting(self) -> list[str]:
        """Per interval (K - 1): what bounds its acceleration, e.g. "winch speed (cable 3)"."""
        out = []
        for label in self.labels:
            kind, index = divmod(int(label), TK.LABEL_BASE)
            name = KINDS.get(kind, "unknown")
            out.append(f"{name} (cable {index})" if kind in (TK.WINCH_SPEED, TK.WINCH_ACCELERATION) else name)
        return out

    def _raw(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(s, s_dot, int_0^t s) of the optimal profile at times t (any: 0 before, at rest at 1 after)."""
        t = np.asarray(t, float)
        r, u = self.s_dot, self.u
        dt = np.diff(self.t)
        S = np.r_[0.0, np.cumsum(self.s[:-1] * dt + r[:-1] * dt**2 / 2 + u * dt**3 / 6)]
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, u.size - 1)
        tau = np.clip(t, 0.0, self.t[-1]) - self.t[k]
        s = self.s[k] + r[k] * tau + u[k] * tau**2 / 2
        s_dot = r[k] + u[k] * tau
        integral = S[k] + self.s[k] * tau + r[k] * tau**2 / 2 + u[k] * tau**3 / 6 + np.maximum(t - self.t[-1], 0.0)
        before = t <= 0
        return (
            np.where(before, 0.0, s),
            np.where(before | (t >= self.t[-1]), 0.0, s_dot),
            np.where(before, 0.0, integral),
        )

    def profile(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(s, s_dot) at times t (s from 0) of the timing (smoothed when it is)."""
        s, s_dot, integral = self._raw(t)
        if self.smoothing == 0:
            return s, s_dot
        s_past, s_dot_past, integral_past = self._raw(np.asarray(t, float) - self.smoothing)
        return (integral - integral_past) / self.smoothing, (s - s_past) / self.smoothing

    def knot_times(self) -> np.ndarray:
        """The times (from 0) where the profile's pieces meet: the grid's, and tau later when smoothed."""
        if self.smoothing == 0:
            return self.t.copy()
        t = np.unique(np.r_[self.t, self.t + self.smoothing])
        # A grid time within a nanosecond of another one tau later is one knot (a nanosecond piece of a
        # spline is ill-conditioned); the end stays.
        keep = np.r_[True, np.diff(t) > 1e-9]
        if not keep[-1]:
            last = int(np.flatnonzero(keep)[-1])
            keep[last] = last == 0
            keep[-1] = True
        return t[keep]

    def samples(self, t0: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(times (M,), poses (6, M), pose rates (6, M)) from t0 at :meth:`knot_times`: the knots of
        :meth:`trajectory`."""
        t = self.knot_times()
        s, s_dot = self.profile(t)
        q, dq, _, _ = self.path.sample(np.clip(s, 0.0, 1.0))
        return t0 + t, q.T, (dq * s_dot[:, None]).T

    def trajectory(self, t0: float = 0.0) -> PiecewisePolynomial:
        """The timed path as a task-space cubic Hermite through the knots (exact for a line: s(t) is
        piecewise quadratic, and piecewise cubic smoothed)."""
        return with_space(PiecewisePolynomial.CubicHermite(*self.samples(t0)), "task")


# ----------------------------------------------------------------- timing
def _combos(n: int) -> np.ndarray:
    return np.array(list(itertools.combinations(range(n), 5)), dtype=np.int64).reshape(-1, 5)


def tension_limits(robot: CableRobot, limits: TimingLimits, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) (n,) N: the tension limits with the margin and the winch torque folded in."""
    rho = robot.spool_radius
    spare = (
        robot.torque_max
        - robot.rotor_inertia * limits.winch_acceleration / rho
        - robot.spool_viscous_friction * limits.winch_speed / rho
        - robot.spool_coulomb_friction
    )
    return robot.f_min + margin, np.minimum(robot.f_max - margin, spare / rho)


def _wrench_terms(robot: CableRobot, q: np.ndarray, v: np.ndarray, a: np.ndarray, payload_mass: float,
                  p_PoPayload_P) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """C, Au, Bx (K, 6): w = C + Au u + Bx x along the path, with the payload held at p_PoPayload_P."""
    K = q.shape[0]
    t = np.zeros(K)
    payload: float | PayloadSchedule = 0.0
    if payload_mass > 0:
        p = np.zeros(3) if p_PoPayload_P is None else np.asarray(p_PoPayload_P, float)
        payload = PayloadSchedule(np.array([-1.0]), np.array([1.0]), np.array([payload_mass]), p[None])
    zero = np.zeros((K, 6))
    C = motion_wrench(robot, t, q, zero, zero, payload)
    return C, motion_wrench(robot, t, q, zero, v, payload) - C, motion_wrench(robot, t, q, v, a, payload) - C


@dataclass
class _Terms:
    """The constraint data of grid points s (K,): poses, structure matrices, cable rates per unit s and
    their derivatives, the wrench's terms, the speed limits on x."""

    q: np.ndarray
    A: np.ndarray
    dl: np.ndarray
    ddl: np.ndarray
    C: np.ndarray
    Au: np.ndarray
    Bx: np.ndarray
    x_speed: np.ndarray
    path_x: np.ndarray


def _terms(robot, path, s, limits, payload_mass, p_PoPayload_P, share: float = LIMIT_SHARE) -> _Terms:
    q, _, v, a = path.sample(s)
    dl = np.einsum("kij,kj->ki", jacobian(robot, q), v)
    sp, sm = np.minimum(s + _FD_STEP, 1.0), np.maximum(s - _FD_STEP, 0.0)  # one-sided at the ends
    qp, _, vp, _ = path.sample(sp)
    qm, _, vm, _ = path.sample(sm)
    ddl = (np.einsum("kij,kj->ki", jacobian(robot, qp), vp) - np.einsum("kij,kj->ki", jacobian(robot, qm), vm)) / (
        sp - sm
    )[:, None]
    C, Au, Bx = _wrench_terms(robot, q, v, a, payload_mass, p_PoPayload_P)
    with np.errstate(divide="ignore"):
        x_speed = (share * limits.winch_speed / dl) ** 2
        p_speed = np.linalg.norm(v[:, :3], axis=1)
        path_x = np.full(s.size, np.inf) if limits.path_speed is None else (share * limits.path_speed / p_speed) ** 2
    A = np.ascontiguousarray(structure_matrix(robot, q))
    return _Terms(q, A, dl, ddl, C, Au, Bx, x_speed, path_x)


def _polygons(robot, limits, terms: _Terms, margin: float, U0: float, X0: float, share: float = LIMIT_SHARE):
    """(poly_u, poly_x, poly_lab, sizes, rest margins) of the grid points of ``terms``."""
    lo, hi = tension_limits(robot, limits, margin)
    combos = _combos(robot.n_cables)
    K, V = terms.q.shape[0], 2 * combos.shape[0] + 3 * robot.n_cables + 8
    out = (np.empty((K, V)), np.empty((K, V)), np.empty((K, V), np.int64), np.empty(K, np.int64), np.empty(K))
    TK.build_polygons(terms.A, lo, hi, terms.C, terms.Au, terms.Bx, terms.dl, terms.ddl, terms.x_speed,
                      terms.path_x, share * limits.winch_acceleration, combos, U0, X0, *out)  # fmt: skip
    return out


MAX_GRID = 4096
"""The finest grid a timing refines to (:func:`time_optimal`)."""


def time_optimal(
    robot: CableRobot,
    path,
    limits: TimingLimits,
    *,
    payload_mass: float = 0.0,
    p_PoPayload_P: np.ndarray | None = None,
    grid: int = DEFAULT_GRID,
    smoothing: float = 0.0,
) -> Timing:
    """The fastest rest-to-rest timing of ``path`` within ``limits`` (see the module docstring).

    The constraints are imposed at the grid points (at both ends of each interval, for the interval's
    constant u), then checked at every interval's midpoint (the limits themselves and
    :data:`MIDPOINT_MARGIN_SHARE` of the margin); where a midpoint fails, the grid is made four times
    finer (up to :data:`MAX_GRID`) and the path timed again. :attr:`Timing.verified` says
    whether the final timing passed that check.

    Args:
        path: (pose0, pose1) for a straight line, a task-space PiecewisePolynomial (its time is only the
            path's parameter), or a :class:`LinePath` / :class:`CurvePath`.
        payload_mass: a payload (kg) held at p_PoPayload_P (3,) in P (default: at Po).
        grid: grid intervals along the path (the first try).
        smoothing: the moving average's length tau (s) that makes the acceleration continuous (:class:`Timing`).

    Raises TrajectoryError, naming the pose, where no timing can hold the path: a pose the tensions
    cannot hold at rest, or one the winch limits cannot pass.
    """
    path = as_path(path)
    grid = input_checks.integer(grid, "grid", TrajectoryError, 2, MAX_GRID)
    payload_mass = input_checks.number(payload_mass, "payload_mass", TrajectoryError, 0.0, 1e6, "kg")
    smoothing = input_checks.number(smoothing, "smoothing", TrajectoryError, 0.0, 10.0, "s")
    margin = None
    while True:
        timing = _solve(robot, path, limits, payload_mass, p_PoPayload_P, grid, smoothing, margin)
        margin = timing.tension_margin  # a finer grid keeps the margin the first one found
        if timing.verified or grid >= MAX_GRID:
            return timing
        grid = min(4 * grid, MAX_GRID)


def _solve(robot, path, limits, payload_mass, p_PoPayload_P, grid, smoothing, margin) -> Timing:
    lo, hi = tension_limits(robot, limits, 0.0)
    if np.any(hi <= lo):
        i = int(np.argmin(hi - lo))
        raise TrajectoryError(
            f"the winch of {robot.cable_names[i]}: its torque, spinning the drum at {limits.winch_acceleration:g} "
            f"m/s^2 and {limits.winch_speed:g} m/s of cable, leaves {hi[i]:.6g} N of tension at most, not above "
            f"f_min {lo[i]:.6g} N: lower the winch limits"
        )
    s = np.linspace(0.0, 1.0, grid + 1)
    K = s.size
    terms = _terms(robot, path, s, limits, payload_mass, p_PoPayload_P)
    x_cap = np.minimum(terms.x_speed.min(axis=1), terms.path_x)  # (K,) each grid point's own speed limit
    if not np.all(np.isfinite(x_cap)):
        raise TrajectoryError("path: no cable length changes along it (a zero-length move); nothing to time")
    X0 = 1.01 * float(x_cap.max())  # the box stays above every point's own limit, which bounds it
    # |l_j' u| <= a_max + |l_j''| x for the cable j that moves most bounds |u|: the box, twice that, never binds.
    a_winch = LIMIT_SHARE * limits.winch_acceleration
    U0 = 2 * float(np.max((a_winch + np.abs(terms.ddl).max(axis=1) * X0) / np.abs(terms.dl).max(axis=1)))
    if margin is None:
        margin = float(limits.tension_margin)
        poly_u, poly_x, poly_lab, sizes, rest = _polygons(robot, limits, terms, margin, U0, X0)
        if margin > 0 and rest.min() < margin:  # the path's static margin is below about twice the asked one
            rest0 = _polygons(robot, limits, terms, 0.0, U0, X0)[4]
            margin = min(margin, REST_MARGIN_SHARE * float(rest0.min()))
            if margin > 0:
                poly_u, poly_x, poly_lab, sizes, rest = _polygons(robot, limits, terms, margin, U0, X0)
    else:
        poly_u, poly_x, poly_lab, sizes, rest = _polygons(robot, limits, terms, margin, U0, X0)
    if rest.min() <= 0 or margin < 0:
        k = int(np.argmin(rest))
        raise TrajectoryError(
            f"path: the tensions cannot hold the platform at rest at s = {s[k]:.3f}, pose "
            f"{np.array2string(terms.q[k], precision=4)} (the limits, with the winch torque, leave no margin)"
        )
    ratio = 2 * np.diff(s) * U0 / X0
    TK.hold_to_next(poly_u, poly_x, poly_lab, sizes, ratio)
    K_lo, K_hi, x, u, labels = np.empty(K), np.empty(K), np.empty(K), np.empty(K - 1), np.empty(K - 1, np.int64)
    stuck = TK.reachability(poly_u, poly_x, poly_lab, sizes, ratio, 1e-12, K_lo, K_hi, x, u, labels)
    if stuck >= 0:
        raise TrajectoryError(
            f"path: no timing within the limits passes s = {s[stuck]:.3f}, pose "
            f"{np.array2string(terms.q[stuck], precision=4)} (the winches' speed or acceleration limits, or the "
            "tensions, close it)"
        )
    x[-1] = 0.0
    # Each interval's u, held over it, at the interval's middle (x is linear in s on an interval).
    mid = _terms(robot, path, (s[:-1] + s[1:]) / 2, limits, payload_mass, p_PoPayload_P, share=1.0)
    mu, mx, _, msizes, _ = _polygons(robot, limits, mid, MIDPOINT_MARGIN_SHARE * margin, U0, X0, share=1.0)
    u_held = np.diff(x) / ratio
    verified = bool(TK.inside(mu, mx, msizes, u_held, (x[:-1] + x[1:]) / 2, MIDPOINT_TOLERANCE).all())
    x = x * X0
    root = np.sqrt(np.maximum(x, 0.0))
    dt = 2 * np.diff(s) / np.maximum(root[:-1] + root[1:], 1e-300)
    # The u the profile holds: the forward pass's, to the clamps into the controllable sets and the stop.
    return Timing(path, limits, s, x, u_held * U0, np.r_[0.0, np.cumsum(dt)], labels, margin, smoothing, verified)


# ----------------------------------------------------------------- waypoints
ROTATION_LENGTH = 0.1
"""m per rad: how much a turn counts against a move when a path through waypoints is parametrised by its
length (a turn of 1 rad counts as 10 cm)."""


def waypoint_path(poses: np.ndarray) -> LinePath | CurvePath:
    """The geometric path through poses (K, 6) from rest to rest: a straight line for two, else a C2 cubic
    spline parametrised by length (position plus :data:`ROTATION_LENGTH` per rad), its end tangents along
    the first and last chords (a path needs a non-zero tangent where it starts and stops)."""
    poses = np.array(poses, float)
    if poses.shape[0] == 2:
        return LinePath(poses[0], poses[1])
    poses[:, 3:] = np.unwrap(poses[:, 3:], axis=0)
    step = np.linalg.norm(np.diff(poses[:, :3], axis=0), axis=1) + ROTATION_LENGTH * np.linalg.norm(
        np.diff(poses[:, 3:], axis=0), axis=1
    )
    if np.any(step < 1e-9):
        k = int(np.flatnonzero(step < 1e-9)[0])
        raise TrajectoryError(f"path: waypoints {k} and {k + 1} are the same pose; a path needs distinct ones")
    s = np.r_[0.0, np.cumsum(step)]
    d0 = (poses[1] - poses[0]) / step[0]
    d1 = (poses[-1] - poses[-2]) / step[-1]
    spline = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(s, poses.T, d0[:, None], d1[:, None])
    return CurvePath(spline)


def time_waypoints(
    robot: CableRobot, waypoints, limits: TimingLimits, *, grid: int = DEFAULT_GRID, smoothing: float = 0.0
) -> tuple[PiecewisePolynomial, list[Timing]]:
    """The fastest task-space trajectory through waypoints (``Waypoint`` objects; their times are not used):
    each run between two stops timed by :func:`time_optimal` on :func:`waypoint_path` (a run through k
    waypoints on ``grid`` intervals per waypoint gap), the runs one after another. Returns the trajectory
    and the runs' timings."""
    timings: list[Timing] = []
    knots: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    t0 = 0.0
    for idx in stop_runs(waypoints):
        poses = np.array([waypoints[i].pose for i in idx])
        timing = time_optimal(robot, waypoint_path(poses), limits, grid=grid * (len(idx) - 1), smoothing=smoothing)
        t, values, rates = timing.samples(t0)
        first = 0 if not knots else 1
        knots.append((t[first:], values[:, first:], rates[:, first:]))
        timings.append(timing)
        t0 = float(t[-1])
    values = np.hstack([k[1] for k in knots])
    values[3:] = np.unwrap(values[3:], axis=1)
    traj = PiecewisePolynomial.CubicHermite(
        np.concatenate([k[0] for k in knots]), values, np.hstack([k[2] for k in knots])
    )
    return with_space(traj, "task"), timings


__all__ = [
    "DEFAULT_GRID",
    "KINDS",
    "LIMIT_SHARE",
    "MIDPOINT_MARGIN_SHARE",
    "ROTATION_LENGTH",
    "CurvePath",
    "LinePath",
    "Timing",
    "TimingLimits",
    "as_path",
    "time_optimal",
    "time_waypoints",
    "waypoint_path",
]

"""Cable tension distribution: tensions f that balance a wrench within limits.

Equilibrium of the platform (see :func:`cdpr_drake.kinematics.loop_closure.structure_matrix`):

    A(x) f + w = 0,    f_min <= f <= f_max,

with w the external wrench on the platform, [force; torque about Po] in W:
gravity on the platform (and payload), any applied wrench, and the inertial
(d'Alembert) wrench of a given acceleration.

Methods (``method=``):
  * ``"closed_form"``: f = f_m + A^+ (-w - A f_m), f_m = (f_min + f_max)/2 (Pott).
    Exact equilibrium, batched; conservative: it may call a feasible pose infeasible.
  * ``"improved_closed_form"``: the closed form, fixing the most violated
    tension at its bound and solving again for the others (Pott 2009), batched.
    Less conservative, still not exact.
  * ``"qp"``: minimum 2-norm tensions. Exact verdict: infeasible only if no tensions
    exist. For n - 6 <= 2 (the seed and most CASPR robots) solved exactly in the
    wrench's null space by a compiled kernel (microseconds per pose); otherwise, and at
    singular poses, through Drake's MathematicalProgram (Clarabel by default, or OSQP).
  * ``"linprog"``: minimum 1-norm (total tension) through scipy's HiGHS. Exact verdict.
Every solver result is polished on its active set so that A f + w = 0 holds to
machine precision; infeasible results carry ``violation``, the least uniform
widening of the tension limits (N) that would make the wrench feasible.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver
from scipy.optimize import linprog

from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import StaticsError
from cdpr_drake.kinematics.loop_closure import inverse_kinematics, jacobian, structure_matrix
from cdpr_drake.kinematics.pose import PoseLike, as_pose_array, rotation_matrices
from cdpr_drake.model.robot import GRAVITY_W, CableRobot
from cdpr_drake.statics import _tension_kernels as K

METHODS = ("closed_form", "improved_closed_form", "qp", "linprog")
_BOUND_TOL = 1e-9  # N, relative to the tension scale: bound violations below this are round-off


@dataclass(frozen=True)
class TensionResult:
    """Tensions for one pose (arrays gain a leading N axis for a batch).

    Attributes:
        tensions: (n,) cable tensions f (N).
        feasible: the method found tensions within limits that balance the wrench.
        residual: |A f + w|_inf relative to the wrench and tension scale.
        violation: 0 when feasible, else the least uniform widening of
            [f_min, f_max] (N) that makes the wrench feasible (0 too for a
            conservative method's false alarm), NaN where not computed.
        method: the method used.
        diagnostics: the method's own figures (iterations, solver status...).
    """

    tensions: np.ndarray
    feasible: Any
    residual: Any
    violation: Any
    method: str
    diagnostics: dict = field(default_factory=dict)


# ----------------------------------------------------------------- wrenches
def gravity_wrench(
    robot: CableRobot,
    poses: PoseLike,
    payload_mass: float = 0.0,
    p_PoPayload_P: np.ndarray | None = None,
    gravity_W: np.ndarray = GRAVITY_W,
) -> np.ndarray:
    """Gravity on the platform and payload as a wrench about Po in W: (6,) or (N, 6)."""
    x = as_pose_array(poses)
    xb = np.atleast_2d(x)
    R = rotation_matrices(xb[:, 3:])
    m = robot.mass + payload_mass
    if payload_mass < 0:
        raise StaticsError(f"payload_mass: must not be negative, got {payload_mass}")
    p_payload = np.zeros(3) if p_PoPayload_P is None else np.asarray(p_PoPayload_P, float)
    p_cm_P = (robot.mass * robot.p_PoPcm_P + payload_mass * p_payload) / m
    c = R @ p_cm_P  # p_PoPcm in W, (N, 3)
    g = m * np.asarray(gravity_W, float)
    w = np.empty((c.shape[0], 6))
    w[:, :3] = g
    w[:, 3] = c[:, 1] * g[2] - c[:, 2] * g[1]
    w[:, 4] = c[:, 2] * g[0] - c[:, 0] * g[2]
    w[:, 5] = c[:, 0] * g[1] - c[:, 1] * g[0]
    return w if x.ndim > 1 else w[0]


def inertial_wrench(
    robot: CableRobot, pose: PoseLike, acceleration: np.ndarray, twist: np.ndarray | None = None
) -> np.ndarray:
    """The d'Alembert wrench -(dh/dt) of the platform, about Po in W (6,).

    Args:
        acceleration: [a_WPo; alpha_WP] (6,), the platform origin's acceleration
            and the angular acceleration, in W.
        twist: [v_WPo; w_WP] (6,); only the angular velocity matters.
    """
    x = as_pose_array(pose)
    a = np.asarray(acceleration, float)
    twist6 = np.zeros(6) if twist is None else np.asarray(twist, float)
    if a.shape != (6,) or not np.all(np.isfinite(a)):
        raise StaticsError("acceleration: expected 6 finite numbers [a_WPo; alpha_WP]")
    return inertial_wrenches(robot, x[None], a[None], twist6[None])[0]


def inertial_wrenches(
    robot: CableRobot, poses: np.ndarray, accelerations: np.ndarray, twists: np.ndarray
) -> np.ndarray:
    """:func:`inertial_wrench` batched: poses, accelerations and twists (N, 6) -> (N, 6)."""
    x = np.atleast_2d(as_pose_array(poses))
    a = np.atleast_2d(np.asarray(accelerations, float))
    w = np.atleast_2d(np.asarray(twists, float))[:, 3:]
    R = rotation_matrices(x[:, 3:])
    r = R @ robot.p_PoPcm_P
    I_W = R @ robot.I_PPcm_P @ np.swapaxes(R, 1, 2)
    a_cm = a[:, :3] + np.cross(a[:, 3:], r) + np.cross(w, np.cross(w, r))
    F = robot.mass * a_cm
    Iw = np.einsum("nij,nj->ni", I_W, w)
    tau_cm = np.einsum("nij,nj->ni", I_W, a[:, 3:]) + np.cross(w, Iw)
    return -np.c_[F, tau_cm + np.cross(r, F)]


def _checked(value, name: str, shape, lo: float, hi: float, unit: str = "") -> np.ndarray:
    """``value`` as a finite array in [lo, hi]; a scalar fills ``shape`` when it is a vector shape."""
    return input_checks.array(value, name, StaticsError, shape, lo, hi, unit, broadcast=shape is not None)


def _total_wrench(robot, x, wrench, applied_wrench, acceleration, twist, payload_mass, p_payload):
    if wrench is None:
        w = gravity_wrench(robot, x, payload_mass, p_payload)
    else:
        shape = np.atleast_2d(x)[:, :6].shape
        try:
            w = np.array(np.broadcast_to(np.asarray(wrench, float), shape))
        except ValueError:
            want = "(6,)" if shape[0] == 1 else f"(6,) or ({shape[0]}, 6), one per pose"
            raise StaticsError(f"wrench: expected shape {want}, got {np.shape(wrench)}") from None
        if x.ndim == 1:
            w = w[0]
        if not np.all(np.isfinite(w)):
            raise StaticsError("wrench: contains a non-finite number")
    if applied_wrench is not None:
        try:
            w = w + np.asarray(applied_wrench, float)
        except ValueError:
            raise StaticsError(f"applied_wrench: shape {np.shape(applied_wrench)} does not match the poses") from None
    if acceleration is not None:
        if x.ndim > 1:
            raise StaticsError("acceleration: give one pose at a time")
        w = w + inertial_wrench(robot, x, acceleration, twist)
    return w


# --------------------------------------------------------------- the solvers
def _relative_residual(A: np.ndarray, f: np.ndarray, w: np.ndarray) -> np.ndarray:
    err = np.abs(np.einsum("...ij,...j->...i", A, f) + w).max(axis=-1)
    scale = np.maximum(np.abs(w).max(axis=-1), np.abs(f).max(axis=-1))
    return err / np.maximum(scale, 1e-300)


def _min_norm_solve(A, rhs, base, free):
    """base + A_F^T (A_F A_F^T)^-1 (rhs - A base) over the free columns (batched).

    Returns the tensions and, per pose, whether they meet A f = rhs (False
    where the free columns do not span the wrench space).
    """
    A_F = A * free[..., None, :]
    M = A_F @ np.swapaxes(A_F, -1, -2)
    # A relative 1e-13 ridge keeps singular sets solvable; they fail the check below.
    ridge = 1e-13 * np.trace(M, axis1=-2, axis2=-1)[..., None, None] + 1e-300
    resid = rhs - np.einsum("...ij,...j->...i", A, base)
    y = np.linalg.solve(M + ridge * np.eye(6), resid[..., None])[..., 0]
    f = base + np.einsum("...ji,...j->...i", A_F, y)
    ok = _relative_residual(A, f, -rhs) < 1e-9
    return f, ok


def _closed_form(A, w, fmin, fmax):
    fm = np.broadcast_to((fmin + fmax) / 2, (A.shape[0], fmin.shape[0]))
    free = np.ones(fm.shape, dtype=bool)
    f, ok = _min_norm_solve(A, -w, fm, free)
    tol = _BOUND_TOL * fmax.max()
    feasible = ok & np.all((f >= fmin - tol) & (f <= fmax + tol), axis=-1)
    return f, feasible, {}


def _improved_closed_form(A, w, fmin, fmax):
    n = fmin.shape[0]
    fm = (fmin + fmax) / 2
    shape = (A.shape[0], n)
    fixed = np.zeros(shape, dtype=bool)
    fval = np.broadcast_to(fm, shape).copy()
    tol = _BOUND_TOL * fmax.max()
    done = np.zeros(shape[:-1], dtype=bool)
    feasible = np.zeros(shape[:-1], dtype=bool)
    f = fval.copy()
    iterations = np.zeros(shape[:-1], dtype=int)
    for _ in range(n - 5):
        f_new, ok = _min_norm_solve(A, -w, fval, ~fixed)
        active = ~done
        f = np.where(active[..., None], f_new, f)
        iterations += active
        below, above = fmin - f, f - fmax
        viol = np.where(fixed, 0.0, np.maximum(below, above))
        worst = viol.max(axis=-1)
        good = active & ok & (worst <= tol)
        feasible |= good
        failed = active & ~ok
        done |= good | failed
        step = ~done
        if not step.any():
            break
        # Fix the most violated cable at its bound and solve again for the rest.
        j = np.argmax(viol, axis=-1)
        rows = np.flatnonzero(step)
        cols = j[rows]
        fixed[rows, cols] = True
        fval[rows, cols] = np.clip(f[rows, cols], fmin[cols], fmax[cols])
        done |= step & ((~fixed).sum(axis=-1) < 6)
    return f, feasible, {"iterations": iterations}


class _ProgramCache:
    """One MathematicalProgram per (robot, solver), reused across poses."""

    def __init__(self) -> None:
        self._cache: dict[tuple[int, str], Any] = {}

    def get(self, n: int, fmin: np.ndarray, fmax: np.ndarray, solver: str):

        key = (n, solver)
        if key not in self._cache:
            prog = MathematicalProgram()
            f = prog.NewContinuousVariables(n, "f")
            prog.AddQuadraticCost(2.0 * np.eye(n), np.zeros(n), f, is_convex=True)
            eq = prog.AddLinearEqualityConstraint(np.zeros((6, n)), np.zeros(6), f)
            bounds = prog.AddBoundingBoxConstraint(fmin, fmax, f)
            impl = {"clarabel": ClarabelSolver, "osqp": OsqpSolver}[solver]()
            self._cache[key] = (prog, f, eq, bounds, impl)
        prog, f, eq, bounds, impl = self._cache[key]
        bounds.evaluator().UpdateLowerBound(fmin)
        bounds.evaluator().UpdateUpperBound(fmax)
        return prog, f, eq, impl


_PROGRAMS = _ProgramCache()


def _polish(A, w, f, fmin, fmax):
    """Moves f minimally so that A f + w = 0 to round-off, keeping its active set (one pose).

    A (6, n), w (6,), f (n,): the solver's tensions, accurate to its tolerance.
    Tensions already within the limits and in equilibrium to 1e-9 are kept.
    Otherwise cables within 1e-6 (relative) of a bound are put exactly on it and the
    others corrected by least squares, whatever their number; if that does not
    restore equilibrium, all cables are corrected. Returns (f, ok): ok is False
    when neither restores equilibrium within 1e-9 inside the limits.
    """
    tol = 1e-6 * max(1.0, float(fmax.max()))
    f = np.minimum(np.maximum(f, fmin), fmax)
    if np.abs(A @ f + w).max() <= 1e-9 * max(np.abs(w).max(), f.max()):
        return f, True  # already in equilibrium within the limits: nothing to polish
    at_min, at_max = f <= fmin + tol, f >= fmax - tol
    base = np.where(at_min, fmin, np.where(at_max, fmax, f))
    for free in (~(at_min | at_max), np.ones_like(at_min)):
        if not free.any():
            continue
        g = base.copy()
        g[free] += np.linalg.lstsq(A[:, free], -w - A @ base, rcond=None)[0]
        g = np.minimum(np.maximum(g, fmin), fmax)
        if np.abs(A @ g + w).max() <= 1e-9 * max(np.abs(w).max(), g.max()):
            return g, True
    return f, False


def _qp_one(A, w, fmin, fmax, solver):
    prog, fvar, eq, impl = _PROGRAMS.get(fmin.shape[0], fmin, fmax, solver)
    eq.evaluator().UpdateCoefficients(A, -w)
    result = impl.Solve(prog, None, None)
    status = result.get_solution_result().name
    if not result.is_success():
        return np.full(fmin.shape, np.nan), False, status
    f, ok = _polish(A, w, result.GetSolution(fvar), fmin, fmax)
    return f, ok, status if ok else f"{status}, not polished to equilibrium"


def _min_norm(A, w, fmin, fmax, solver):
    """Minimum 2-norm tensions of every pose: exact in the null space for n - 6 <= 2
    (:func:`cdpr_drake.statics._tension_kernels.min_norm_tensions`, polished like a solver's result if the
    final clip left a residual), Drake's QP solver for the others (and for singular poses)."""
    N, n = A.shape[0], A.shape[2]
    f = np.empty((N, n))
    codes = np.empty(N, np.int64)
    K.min_norm_tensions_batch(np.ascontiguousarray(A), np.ascontiguousarray(w), fmin, fmax, f, codes)
    feasible = codes == 1
    status = np.where(codes == 1, "exact (null space)", "infeasible (null space)").astype(object)
    with np.errstate(invalid="ignore"):
        residual = np.abs(np.einsum("kij,kj->ki", A, f) + w).max(axis=1)
        scale = np.maximum(np.abs(w).max(axis=1), f.max(axis=1))
    for j in np.flatnonzero(feasible & (residual > 1e-9 * scale)):
        f[j], feasible[j] = _polish(A[j], w[j], f[j], fmin, fmax)
    for j in np.flatnonzero(codes < 0):
        f[j], feasible[j], status[j] = _qp_one(A[j], w[j], fmin, fmax, solver)
    return f, feasible, {"status": list(status)}


def min_norm_tensions_for(
    A: np.ndarray, wrench: np.ndarray, f_min: np.ndarray, f_max: np.ndarray, solver: str = "clarabel"
) -> tuple[np.ndarray, np.ndarray]:
    """Minimum 2-norm tensions (N, n) in [f_min, f_max] with A f + w = 0 for given structure matrices
    A (N, 6, n) and wrenches (N, 6), and where they exist (N,) (as ``method="qp"`` solves them).

    The limits are (n,), or (N, n): each pose its own.
    """
    A = np.ascontiguousarray(A, float)
    w = np.ascontiguousarray(wrench, float)
    lo, hi = np.asarray(f_min, float), np.asarray(f_max, float)
    if lo.ndim == 1 and hi.ndim == 1:
        f, feasible, _ = _min_norm(A, w, np.ascontiguousarray(lo), np.ascontiguousarray(hi), solver)
        return f, feasible
    N, n = A.shape[0], A.shape[2]
    lo = np.ascontiguousarray(np.broadcast_to(lo, (N, n)))
    hi = np.ascontiguousarray(np.broadcast_to(hi, (N, n)))
    f = np.empty((N, n))
    codes = np.empty(N, np.int64)
    K.min_norm_tensions_batch_bounds(A, w, lo, hi, f, codes)
    feasible = codes == 1
    with np.errstate(invalid="ignore"):
        residual = np.abs(np.einsum("kij,kj->ki", A, f) + w).max(axis=1)
        scale = np.maximum(np.abs(w).max(axis=1), f.max(axis=1))
    for j in np.flatnonzero(feasible & (residual > 1e-9 * scale)):
        f[j], feasible[j] = _polish(A[j], w[j], f[j], lo[j], hi[j])
    for j in np.flatnonzero(codes < 0):
        f[j], feasible[j], _ = _qp_one(A[j], w[j], lo[j], hi[j], solver)
    return f, feasible


def _linprog_one(A, w, fmin, fmax):
    res = linprog(np.ones(fmin.shape[0]), A_eq=A, b_eq=-w, bounds=np.c_[fmin, fmax], method="highs")
    if res.status != 0:
        return np.full(fmin.shape, np.nan), False, res.message
    f, ok = _polish(A, w, res.x, fmin, fmax)
    return f, ok, res.message if ok else f"{res.message}, not polished to equilibrium"


def limit_violation(A: np.ndarray, w: np.ndarray, fmin: np.ndarray, fmax: np.ndarray) -> float:
    """The least t >= 0 such that A f + w = 0 has f in [f_min - t, f_max + t] (N).

    An LP (HiGHS). Tensions stay >= 0 however far the limits widen; inf if no
    non-negative tensions balance w at all.
    """
    n = fmin.shape[0]
    c = np.r_[np.zeros(n), 1.0]
    A_eq = np.c_[A, np.zeros(6)]
    eye = np.eye(n)
    A_ub = np.r_[np.c_[eye, -np.ones(n)], np.c_[-eye, -np.ones(n)]]
    b_ub = np.r_[fmax, -fmin]
    bounds = [(0.0, None)] * n + [(0.0, None)]
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=-w, bounds=bounds, method="highs")
    return float(res.x[-1]) if res.status == 0 else float("inf")


def tension_distribution(
    robot: CableRobot,
    pose: PoseLike,
    wrench: np.ndarray | None = None,
    method: str = "qp",
    *,
    applied_wrench: np.ndarray | None = None,
    acceleration: np.ndarray | None = None,
    twist: np.ndarray | None = None,
    payload_mass: float = 0.0,
    p_PoPayload_P: np.ndarray | None = None,
    f_min: np.ndarray | None = None,
    f_max: np.ndarray | None = None,
    solver: str = "clarabel",
    compute_violation: bool = True,
) -> TensionResult:
    """Tensions that hold the platform at ``pose`` against ``wrench``.

    Args:
        robot: the robot.
        pose: (6,) pose, or (N, 6) for a batch.
        wrench: external wrench on the platform [force; torque about Po] in W,
            (6,) or (N, 6). None: gravity on the platform and payload.
        method: one of :data:`METHODS` (see the module docstring).
        applied_wrench: an extra wrench added to ``wrench``.
        acceleration, twist: add the inertial wrench of this acceleration
            [a_WPo; alpha_WP] at this twist [v_WPo; w_WP] (one pose only).
        payload_mass, p_PoPayload_P: a payload carried by the platform (kg, m in P).
        f_min, f_max: override the robot's tension limits (N).
        solver: ``"clarabel"`` or ``"osqp"`` for the QP.
        compute_violation: compute ``violation`` for infeasible results (an LP each).

    Returns:
        TensionResult; for a batch its arrays have a leading N axis.
    """
    input_checks.instance(robot, CableRobot, "tension_distribution: robot")
    if method not in METHODS:
        raise StaticsError(f"method: unknown '{method}'; choose one of {', '.join(METHODS)}")
    if solver not in ("clarabel", "osqp"):
        raise StaticsError(f"solver: unknown '{solver}'; choose clarabel or osqp")
    x = as_pose_array(pose)
    n = (robot.n_cables,)
    fmin = robot.f_min if f_min is None else _checked(f_min, "f_min", n, 0.0, 1e12, "N")
    fmax = robot.f_max if f_max is None else _checked(f_max, "f_max", n, 0.0, 1e12, "N")
    if np.any(fmin >= fmax):
        raise StaticsError("f_min, f_max: need 0 <= f_min < f_max")
    # Everything reaches Drake's solvers checked: a NaN there aborts the process (no exception).
    wrench = None if wrench is None else _checked(wrench, "wrench", None, -1e9, 1e9, "N or N m")
    applied_wrench = None if applied_wrench is None else _checked(applied_wrench, "applied_wrench", None, -1e9, 1e9)
    acceleration = None if acceleration is None else _checked(acceleration, "acceleration", (6,), -1e6, 1e6)
    twist = None if twist is None else _checked(twist, "twist", (6,), -1e6, 1e6)
    payload_mass = input_checks.number(payload_mass, "payload_mass", StaticsError, 0.0, 1e6, "kg")
    if p_PoPayload_P is not None:
        p_PoPayload_P = _checked(p_PoPayload_P, "p_PoPayload_P", (3,), -1e3, 1e3, "m")
    w = _total_wrench(robot, x, wrench, applied_wrench, acceleration, twist, payload_mass, p_PoPayload_P)
    single = x.ndim == 1
    A = structure_matrix(robot, np.atleast_2d(x))  # (N, 6, n)
    w = np.atleast_2d(w)
    diagnostics: dict = {}
    if method == "closed_form":
        f, feasible, diagnostics = _closed_form(A, w, fmin, fmax)
    elif method == "improved_closed_form":
        f, feasible, diagnostics = _improved_closed_form(A, w, fmin, fmax)
    elif method == "qp":
        f, feasible, diagnostics = _min_norm(A, w, fmin, fmax, solver)
    else:
        rows = [_linprog_one(A[j], w[j], fmin, fmax) for j in range(A.shape[0])]
        f = np.array([r[0] for r in rows])
        feasible = np.array([r[1] for r in rows])
        diagnostics = {"status": [r[2] for r in rows]}
    with np.errstate(invalid="ignore"):
        residual = _relative_residual(A, f, w)
    violation = np.where(feasible, 0.0, np.nan)
    if compute_violation:
        for j in np.flatnonzero(~feasible):
            violation[j] = limit_violation(A[j], w[j], fmin, fmax)
    if single:
        diagnostics = {k: v[0] for k, v in diagnostics.items()}
        return TensionResult(f[0], bool(feasible[0]), float(residual[0]), float(violation[0]), method, diagnostics)
    return TensionResult(f, feasible, residual, violation, method, diagnostics)


def stiffness_matrix(robot: CableRobot, pose: PoseLike) -> np.ndarray:
    """The elastic stiffness K = J^T diag(EA_i / l_i) J (6, 6) of the platform at ``pose``.

    Maps a small twist displacement [dp; dtheta] (m, rad, in W) to the restoring
    wrench (N, N m). The geometric term (tension over length, ~1e-4 of this for
    the seed robot's cables) is left out.
    """

    J = jacobian(robot, pose)
    k = robot.cable_EA / inverse_kinematics(robot, pose)
    return J.T @ (k[:, None] * J)

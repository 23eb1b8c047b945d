"""Statics and kinematics with sagging cables (Irvine's elastic catenary, :mod:`cdpr_drake.cables.catenary`).

A heavy cable pulls its platform end B along the catenary's end tangent, not
along the chord U_i B_i, and a tension T_B at B needs an unstretched length
L0 that the straight law does not give. Here:

  * :func:`sag_tension_distribution`: the minimum-norm tensions (at the
    platform ends) that hold a pose against a wrench when each cable pulls
    along its end tangent. Solved by fixed-point iteration: the tangents of
    the current tensions give a structure matrix A(f), whose minimum-norm QP
    gives the next tensions (the straight QP's tensions start it), within
    limits that keep both ends of every cable in [f_min, f_max]; a heavier
    cable sags less under more tension, so the map contracts and a few
    iterations reach 1e-5 of f_max.
  * :func:`sag_inverse_kinematics`: the unstretched lengths L0 (m) to command
    for poses under given platform-end tensions.
  * :func:`sag_forward_kinematics`: the pose where cables of given unstretched
    lengths hold the platform and its load in equilibrium (Newton-type least
    squares on the wrench balance, from the straight FK).

With zero cable weight each reduces to the straight elastic cable:
:func:`cdpr_drake.statics.tensions.tension_distribution`, L0 = l / (1 + f / EA)
(:func:`cdpr_drake.cables.winch_law.unstretched_length`) and the equilibrium of
straight springs. The frame anchors are taken as points (a pulley's radius is
neglected: the catenary starts at its swivel point U_i).

Shapes: poses (N, 6) [p_WPo; rpy], tensions and lengths (N, n), wrenches
(N, 6) [force; torque about Po] in W.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from scipy.optimize import least_squares

from cdpr_drake.cables.catenary import catenary_for_tension, catenary_point, catenary_sag, catenary_solve
from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import KinematicsError, StaticsError
from cdpr_drake.kinematics._kernels import rpy_to_R
from cdpr_drake.kinematics.loop_closure import forward_kinematics, inverse_kinematics, structure_matrix
from cdpr_drake.kinematics.pose import PoseLike, as_pose_array, rotation_matrices
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.statics.tensions import gravity_wrench, min_norm_tensions_for

_JIT = dict(cache=True, nogil=True, error_model="numpy")


MIN_LENGTH = 1e-6
"""The shortest unstretched length (m) the sag FK takes: a micrometre of cable is a typo."""


def _broadcast(
    name: str, value, shape: tuple[int, int], limit: float, unit: str, lo: float | None = None
) -> np.ndarray:
    """``value`` checked (finite, within [lo or -limit, limit]) and broadcast to ``shape``, or StaticsError."""
    a = input_checks.array(value, name, StaticsError, None, -limit if lo is None else lo, limit, unit)
    try:
        return np.broadcast_to(a, shape)
    except ValueError:
        raise StaticsError(f"{name}: expected shape ({shape[1]},) or ({shape[0]}, {shape[1]}), got {a.shape}") from None


@njit(parallel=True, **_JIT)
def sag_columns(U, S, EA, w, poses, tensions, A, L0, T_A, sag, ok, warm):
    """Per pose j and cable i at platform-end tension tensions[j, i] (N): the structure matrix column
    A[j, :, i] = [u; b x u] (u the unit force on the platform), L0, the frame-end tension T_A, the sag.
    ``warm`` (N, n, 3): each catenary's [H, V, L0], the warm start in (zeros: none) and the solution out."""
    N, n = poses.shape[0], U.shape[0]
    for j in prange(N):
        R = np.empty((3, 3))
        rpy_to_R(poses[j, 3], poses[j, 4], poses[j, 5], R)
        for i in range(n):
            b0 = R[0, 0] * S[i, 0] + R[0, 1] * S[i, 1] + R[0, 2] * S[i, 2]
            b1 = R[1, 0] * S[i, 0] + R[1, 1] * S[i, 1] + R[1, 2] * S[i, 2]
            b2 = R[2, 0] * S[i, 0] + R[2, 1] * S[i, 1] + R[2, 2] * S[i, 2]
            d0, d1, d2 = poses[j, 0] + b0 - U[i, 0], poses[j, 1] + b1 - U[i, 1], poses[j, 2] + b2 - U[i, 2]
            h = math.sqrt(d0 * d0 + d1 * d1)
            c = math.sqrt(h * h + d2 * d2)
            T = tensions[j, i]
            HVL = warm[j, i]
            it = catenary_for_tension(h, d2, T, EA[i], w[i], HVL) if T > 0.0 else -1
            ok[j, i] = it >= 0
            if it >= 0:
                H, V, L = HVL[0], HVL[1], HVL[2]
                ex, ey = (d0 / h, d1 / h) if h > 0.0 else (0.0, 0.0)
                u0, u1, u2 = -H * ex / T, -H * ey / T, -V / T
                L0[j, i] = L
                T_A[j, i] = math.sqrt(H * H + (V - w[i] * L) ** 2)
                sag[j, i] = catenary_sag(h, d2, H, V, L, EA[i], w[i])
            else:  # no tension: along the chord, the straight law
                HVL[0], HVL[1], HVL[2] = 0.0, 0.0, 0.0
                u0, u1, u2 = -d0 / c, -d1 / c, -d2 / c
                L0[j, i] = c / (1.0 + max(T, 0.0) / EA[i])
                T_A[j, i] = T
                sag[j, i] = 0.0
            A[j, 0, i], A[j, 1, i], A[j, 2, i] = u0, u1, u2
            A[j, 3, i] = b1 * u2 - b2 * u1
            A[j, 4, i] = b2 * u0 - b0 * u2
            A[j, 5, i] = b0 * u1 - b1 * u0


@njit(**_JIT)
def sag_wrench(U, S, EA, w, pose, L0, HV, out):
    """The wrench (6,) [force; torque about Po] in W that cables of unstretched lengths L0 (n,) exert
    on the platform at ``pose``; HV (n, 2) holds each catenary's (H, V), warm start in, solution out.
    Returns the number of cables whose catenary failed."""
    n = U.shape[0]
    R = np.empty((3, 3))
    rpy_to_R(pose[3], pose[4], pose[5], R)
    sol = np.empty(2)
    failed = 0
    for a in range(6):
        out[a] = 0.0
    for i in range(n):
        b0 = R[0, 0] * S[i, 0] + R[0, 1] * S[i, 1] + R[0, 2] * S[i, 2]
        b1 = R[1, 0] * S[i, 0] + R[1, 1] * S[i, 1] + R[1, 2] * S[i, 2]
        b2 = R[2, 0] * S[i, 0] + R[2, 1] * S[i, 1] + R[2, 2] * S[i, 2]
        d0, d1, d2 = pose[0] + b0 - U[i, 0], pose[1] + b1 - U[i, 1], pose[2] + b2 - U[i, 2]
        h = math.sqrt(d0 * d0 + d1 * d1)
        if catenary_solve(h, d2, L0[i], EA[i], w[i], HV[i, 0], HV[i, 1], sol) < 0:
            failed += 1
        HV[i, 0], HV[i, 1] = sol[0], sol[1]
        ex, ey = (d0 / h, d1 / h) if h > 0.0 else (0.0, 0.0)
        f0, f1, f2 = -sol[0] * ex, -sol[0] * ey, -sol[1]
        out[0] += f0
        out[1] += f1
        out[2] += f2
        out[3] += b1 * f2 - b2 * f1
        out[4] += b2 * f0 - b0 * f2
        out[5] += b0 * f1 - b1 * f0
    return failed


def _arrays(robot: CableRobot) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    g = robot.geometry
    return g.U, g.S, np.ascontiguousarray(robot.cable_EA, float), np.ascontiguousarray(robot.cable_weight, float)


@dataclass(frozen=True)
class SagColumns:
    """The sagging cables of poses (N) at platform-end tensions (N, n) (arrays (N, ...))."""

    A: np.ndarray  # (N, 6, n) structure matrix of the end tangents
    unstretched_lengths: np.ndarray  # (N, n) L0 (m)
    tensions_A: np.ndarray  # (N, n) tension at the frame end (N)
    sag: np.ndarray  # (N, n) (m)
    solved: np.ndarray  # (N, n) bool: the catenary was found


def sag_columns_at(
    robot: CableRobot, poses: PoseLike, tensions: np.ndarray, warm: np.ndarray | None = None
) -> SagColumns:
    """The catenaries of ``robot``'s cables at ``poses`` (N, 6) under platform-end ``tensions`` (N, n);
    ``warm`` (N, n, 3), nearby catenaries' [H, V, L0], is updated in place."""
    x = np.atleast_2d(as_pose_array(poses))
    f = np.ascontiguousarray(_broadcast("tensions", tensions, (x.shape[0], robot.n_cables), 1e9, "N", 0.0))
    N, n = f.shape
    A, L0, TA, sag = np.empty((N, 6, n)), np.empty((N, n)), np.empty((N, n)), np.empty((N, n))
    ok = np.empty((N, n), np.bool_)
    warm = np.zeros((N, n, 3)) if warm is None else warm
    sag_columns(*_arrays(robot), np.ascontiguousarray(x, float), f, A, L0, TA, sag, ok, warm)
    return SagColumns(A, L0, TA, sag, ok)


@dataclass(frozen=True)
class SagTensionResult:
    """Tensions that hold poses with sagging cables (arrays with a leading N axis).

    Attributes:
        tensions: (N, n) at the platform ends (N); NaN where infeasible.
        tensions_A: (N, n) at the frame ends (N).
        unstretched_lengths: (N, n) L0 to command (m).
        sag: (N, n) each cable's sag (m).
        feasible: (N,) tensions within [f_min, f_max] at both ends balance the wrench.
        converged: (N,) the fixed point moved less than ``tol`` times f_max in its last iteration.
        iterations: the fixed-point iterations taken (all poses together).
    """

    tensions: np.ndarray
    tensions_A: np.ndarray
    unstretched_lengths: np.ndarray
    sag: np.ndarray
    feasible: np.ndarray
    converged: np.ndarray
    iterations: int


def sag_tension_distribution(
    robot: CableRobot,
    poses: PoseLike,
    wrench: np.ndarray | None = None,
    *,
    f_min: np.ndarray | None = None,
    f_max: np.ndarray | None = None,
    tol: float = 1e-5,
    max_iterations: int = 30,
) -> SagTensionResult:
    """Minimum-norm platform-end tensions in [f_min, f_max] holding ``poses`` against ``wrench`` with the
    cables pulling along their catenaries' end tangents (fixed-point iteration, see the module docstring),
    until no tension moves by more than ``tol`` times the largest f_max.

    ``wrench``: (N, 6) external wrench (None: gravity on the platform). ``f_min``, ``f_max``: (n,) or
    (N, n), each pose its own limits (default: the robot's).
    """
    x = np.atleast_2d(as_pose_array(poses))
    shape = (x.shape[0], robot.n_cables)
    w = gravity_wrench(robot, x) if wrench is None else _broadcast("wrench", wrench, (x.shape[0], 6), 1e9, "N, N m")
    fmin = _broadcast("f_min", robot.f_min if f_min is None else f_min, shape, 1e8, "N", 0.0)
    fmax = _broadcast("f_max", robot.f_max if f_max is None else f_max, shape, 1e8, "N", 0.0)
    f0, ok0 = min_norm_tensions_for(structure_matrix(robot, x), w, fmin, fmax)
    f = np.where(ok0[:, None], f0, (fmin + fmax) / 2)
    active = np.ones(x.shape[0], bool)
    converged = np.zeros(x.shape[0], bool)
    feasible = ok0.copy()
    iterations = 0
    scale = tol * float(np.max(fmax, initial=0.0))
    warm = np.zeros((x.shape[0], robot.n_cables, 3))
    chords = inverse_kinematics(robot, x)
    weights = np.asarray(robot.cable_weight, float)
    while active.any() and iterations < max_iterations:
        iterations += 1
        idx = np.flatnonzero(active)
        sub = warm[idx]
        cols = sag_columns_at(robot, x[idx], f[idx], sub)
        warm[idx] = sub
        # Both ends within the limits: the platform end's bounds shifted by T_A - T_B of the current
        # catenaries (a cable rising from the platform is tighter at its frame end, one falling to a
        # low anchor slacker). A cable with no catenary at its tension (too light to hold its own
        # hanging weight) is asked for its weight more.
        d = np.where(cols.solved, cols.tensions_A - f[idx], 0.0)
        lo = np.maximum(fmin[idx], fmin[idx] - d)
        hi = np.minimum(fmax[idx], fmax[idx] - d)
        lo = np.where(cols.solved, lo, np.maximum(lo, f[idx] + weights * chords[idx]))
        room = np.all(lo <= hi, axis=1)
        f_new, ok = min_norm_tensions_for(cols.A, w[idx], np.minimum(lo, hi), hi)
        ok &= room
        f_new = np.where(ok[:, None], f_new, f[idx])
        moved = np.abs(f_new - f[idx]).max(axis=1)
        f[idx] = f_new
        feasible[idx] = ok
        done = ((moved <= scale) & cols.solved.all(axis=1)) | ~ok
        converged[idx[done & ok]] = True
        active[idx[done]] = False
    final = sag_columns_at(robot, x, f, warm)
    slack = 10 * scale  # the last iteration's bounds used the tangents before it
    ends_ok = np.all((final.tensions_A >= fmin - slack) & (final.tensions_A <= fmax + slack), axis=1)
    feasible &= ends_ok & converged & final.solved.all(axis=1)
    return SagTensionResult(
        np.where(feasible[:, None], f, np.nan),
        final.tensions_A,
        final.unstretched_lengths,
        final.sag,
        feasible,
        converged,
        iterations,
    )


def cable_curve(robot: CableRobot, pose: np.ndarray, cable: int, tension: float, segments: int) -> np.ndarray:
    """Points (segments + 1, 3) in W along cable ``cable``'s catenary from U_i to B_i at ``pose`` under the
    platform-end ``tension`` (N), evenly spaced in unstretched length."""
    U = robot.frame_anchors[cable]
    R = rotation_matrices(np.asarray(pose, float)[3:])
    B = np.asarray(pose, float)[:3] + R @ robot.platform_anchors[cable]
    d = B - U
    h = float(np.hypot(d[0], d[1]))
    HVL = np.zeros(3)
    EA, w = float(robot.cable_EA[cable]), float(robot.cable_weight[cable])
    s = np.linspace(0.0, 1.0, segments + 1)
    if tension <= 0 or catenary_for_tension(h, float(d[2]), float(tension), EA, w, HVL) < 0:
        return U + s[:, None] * d
    H, V, L0 = HVL
    e_h = d[:2] / h if h > 0 else np.zeros(2)
    xz = np.array([catenary_point(H, V, L0, EA, w, si * L0) for si in s])
    return np.c_[U[0] + xz[:, 0] * e_h[0], U[1] + xz[:, 0] * e_h[1], U[2] + xz[:, 1]]


def sag_inverse_kinematics(robot: CableRobot, poses: PoseLike, tensions: np.ndarray) -> np.ndarray:
    """The unstretched lengths L0 (N, n) (m) to pay out for ``poses`` under platform-end ``tensions`` (N)."""
    single = np.asarray(poses).ndim == 1
    L0 = sag_columns_at(robot, poses, tensions).unstretched_lengths
    return L0[0] if single else L0


@dataclass(frozen=True)
class SagFKResult:
    """The equilibrium pose of cables of given unstretched lengths (6,), its wrench residual (N, N m)."""

    pose: np.ndarray
    residual: float
    tensions: np.ndarray  # (n,) at the platform ends (N)
    converged: bool
    evaluations: int


def sag_forward_kinematics(
    robot: CableRobot,
    unstretched_lengths: np.ndarray,
    *,
    payload_mass: float = 0.0,
    wrench: np.ndarray | None = None,
    initial_guess: PoseLike | None = None,
    tol: float = 1e-7,
) -> SagFKResult:
    """The pose (6,) where cables of ``unstretched_lengths`` (n,) (m) hold the platform (and a payload of
    ``payload_mass`` kg at Po, or against a fixed external ``wrench`` (6,)) in static equilibrium.

    Least squares on the wrench balance (forces in N, torques in N m, the torques divided by the
    platform's size), from ``initial_guess`` or the straight FK of the stretched lengths.
    ``converged``: the balance holds to ``tol`` times the weight carried. Cables heavy enough to hang
    loose can hold a platform in more than one pose; this is the one the iteration reaches from the guess.
    """
    n = robot.n_cables
    L0 = input_checks.array(unstretched_lengths, "unstretched_lengths", KinematicsError, (n,), MIN_LENGTH, 1e5, "m")
    L0 = np.ascontiguousarray(L0)
    payload_mass = input_checks.number(payload_mass, "payload_mass", KinematicsError, 0.0, 1e6, "kg")
    if wrench is not None:
        wrench = input_checks.array(wrench, "wrench", KinematicsError, (6,), -1e9, 1e9, "N, N m")
    U, S, EA, w = _arrays(robot)
    if initial_guess is None:
        x0 = forward_kinematics(robot, L0 * (1 + robot.f_min / robot.cable_EA)).pose
    else:
        x0 = as_pose_array(initial_guess)
    size = max(float(np.ptp(robot.platform_anchors, axis=0).max()), 1e-3)
    HV = np.full((robot.n_cables, 2), -1.0)
    count = [0]

    def external(pose):
        if wrench is not None:
            return np.asarray(wrench, float)
        return gravity_wrench(robot, pose, payload_mass)

    def residual(pose):
        count[0] += 1
        out = np.empty(6)
        sag_wrench(U, S, EA, w, np.ascontiguousarray(pose), L0, HV, out)
        r = out + external(pose)
        r[3:] /= size
        return r

    if not np.all(np.isfinite(residual(x0))):  # no catenary of these lengths reaches the start: no pose
        return SagFKResult(x0, math.inf, np.full(n, np.nan), False, count[0])
    res = least_squares(residual, x0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
    r = residual(res.x)
    weight = float(np.linalg.norm(external(res.x)[:3])) or 1.0
    tensions = np.hypot(HV[:, 0], HV[:, 1])
    norm = float(np.linalg.norm(r))
    ok = bool(norm <= tol * weight and np.all(np.isfinite(res.x)) and np.all(np.isfinite(tensions)))
    return SagFKResult(res.x, norm, tensions, ok, count[0])


__all__ = [
    "SagColumns",
    "SagFKResult",
    "SagTensionResult",
    "cable_curve",
    "sag_columns",
    "sag_columns_at",
    "sag_forward_kinematics",
    "sag_inverse_kinematics",
    "sag_tension_distribution",
    "sag_wrench",
]

"""Inverse, velocity and forward kinematics of a cable robot.

Conventions (see docs/conventions.md):
  * pose x = [p_WPo; rpy] (6,), R_WP = Rz(yaw) Ry(pitch) Rx(roll); batches (N, 6).
  * n_i is the unit vector along cable i from the frame (U_i, or the pulley's
    tangent point) to the platform anchor B_i = p_WPo + R_WP S_i.
  * J (n, 6) maps the platform twist to cable rates: l_dot = J [v_WPo; w_WP],
    both in W, rows [n_i^T, (R S_i x n_i)^T] (paper eq. 2).
  * A = -J^T (6, n) maps tensions f (n,) to the wrench the cables exert on the
    platform, [force; torque about Po] in W.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np

from cdpr_drake.common.errors import KinematicsError
from cdpr_drake.kinematics import _kernels as K
from cdpr_drake.kinematics.pose import PoseLike, as_pose_array
from cdpr_drake.model.robot import CableRobot

_PARALLEL_MIN = 20_000  # batches at least this large use every core
_FK_STEP_TOL = 1e-11  # m or rad: LM stops once its step is this small
_FK_CONSISTENT_REL = 1e-9  # of the frame diagonal: above this RMS residual, no pose has the lengths
# The most Levenberg-Marquardt starts of one global (cold) solve: every start below the highest
# frame anchor (9 positions x 10 orientations); 180 searches above it too (no gravity).
FK_MAX_STARTS = 90
_FK_CHUNK = 1024  # rows of a batch FK per compiled call (Ctrl-C is handled between calls)


MAX_LENGTH = 1e5
"""The longest cable length (m) the kinematics take (the robot file's length_max range)."""


def _arrays(robot: CableRobot):
    return robot.geometry.arrays


def inverse_kinematics(robot: CableRobot, poses: PoseLike, *, return_units: bool = False):
    """Cable lengths at one pose or a batch (paper eq. 1, U_i - O - R S_i - l_i = 0).

    Args:
        robot: the robot.
        poses: (6,) pose, (N, 6) poses, a RigidTransform X_WP or a list of them.
        return_units: also return the unit cable vectors n_i (frame -> platform, W).

    Returns:
        l (n,) or (N, n) in m; with ``return_units``, (l, n) with n (n, 3) or (N, n, 3).
        With pulleys, l is the free length plus the arc wrapped on the pulley.
    """
    x = as_pose_array(poses)
    batch = np.ascontiguousarray(np.atleast_2d(x))
    N, m = batch.shape[0], robot.n_cables
    lengths = np.empty((N, m))
    units = np.empty((N, m, 3))
    kernel = K.ik_batch_parallel if N >= _PARALLEL_MIN else K.ik_batch_serial
    kernel(*_arrays(robot), batch, lengths, units)
    if x.ndim == 1:
        lengths, units = lengths[0], units[0]
    return (lengths, units) if return_units else lengths


def jacobian(robot: CableRobot, poses: PoseLike) -> np.ndarray:
    """The velocity Jacobian J, l_dot = J [v_WPo; w_WP] (paper eq. 2).

    Returns (n, 6) for one pose, (N, n, 6) for a batch. Row i is
    [n_i^T, (R_WP S_i x n_i)^T], n_i the unit vector from the frame to the
    platform anchor, so a positive l_dot_i pays out cable i.
    """
    x = as_pose_array(poses)
    batch = np.ascontiguousarray(np.atleast_2d(x))
    J = np.empty((batch.shape[0], robot.n_cables, 6))
    K.jacobian_batch(*_arrays(robot), batch, J)
    return J if x.ndim > 1 else J[0]


def structure_matrix(robot: CableRobot, poses: PoseLike) -> np.ndarray:
    """The structure (wrench) matrix A = -J^T: (6, n), or (N, 6, n) for a batch.

    A @ f is the wrench [force; torque about Po] in W that tensions f (n,), N,
    exert on the platform.
    """
    J = jacobian(robot, poses)
    return -np.swapaxes(J, -1, -2)


def pose_velocity(robot: CableRobot, pose: PoseLike, l_dot: np.ndarray) -> np.ndarray:
    """The platform twist [v_WPo; w_WP] (6,) from cable rates l_dot (n,), m/s.

    Uses the pseudo-inverse of J (the paper's), the least-squares twist when
    the n > 6 rates are not consistent.
    """
    l_dot = np.asarray(l_dot, dtype=float)
    if l_dot.shape != (robot.n_cables,) or not np.all(np.isfinite(l_dot)):
        raise KinematicsError(f"l_dot: expected {robot.n_cables} finite cable rates, got shape {l_dot.shape}")
    return np.linalg.pinv(jacobian(robot, pose)) @ l_dot


@dataclass(frozen=True)
class FKResult:
    """Forward kinematics of one set of cable lengths.

    Attributes:
        pose: (6,) the pose found (the best least-squares pose when no pose has the lengths).
        residual: RMS of l(pose) - lengths (m).
        converged: the pose has the given lengths: RMS residual <= :func:`fk_tolerance`
            (about 1e-9 of the frame's diagonal). False for inconsistent lengths
            and for a solve that did not find the pose; ``message`` says which.
        iterations: Levenberg-Marquardt iterations, over all starts.
        message: what happened, in words.
        starts: Levenberg-Marquardt starts used (1 when the first one succeeded).
    """

    pose: np.ndarray
    residual: float
    converged: bool
    iterations: int
    message: str
    starts: int = 1


@dataclass(frozen=True)
class FKBatchResult:
    """Forward kinematics of (N, n) lengths: arrays of FKResult's fields (see :class:`FKResult`)."""

    pose: np.ndarray  # (N, 6)
    residual: np.ndarray  # (N,) m RMS
    converged: np.ndarray  # (N,) bool: residual <= fk_tolerance(robot)
    iterations: np.ndarray  # (N,) int
    starts: np.ndarray  # (N,) int

    def __len__(self) -> int:
        return self.pose.shape[0]


def frame_diagonal(robot: CableRobot) -> float:
    """The diagonal (m) of the bounding box of the frame anchors and the frame box: the robot's size."""
    points = np.vstack([robot.frame_anchors, robot.frame_box])
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))


def fk_tolerance(robot: CableRobot) -> float:
    """The RMS length residual (m) under which FK calls a pose consistent: 1e-9 of :func:`frame_diagonal`.

    Double precision reaches about 1e-15 of it, so the bound is loose for a
    pose that has the lengths and tight for one that does not.
    """
    return _FK_CONSISTENT_REL * frame_diagonal(robot)


@dataclass(frozen=True)
class _FKConstants:
    arrays: tuple
    rpy_home: np.ndarray
    z_top: float
    tol: float


_CONSTANTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _fk_constants(robot: CableRobot) -> _FKConstants:
    """What every FK solve of ``robot`` passes the kernel (robots are immutable: computed once)."""
    c = _CONSTANTS.get(robot)
    if c is None:
        c = _FKConstants(
            _arrays(robot),
            np.ascontiguousarray(robot.home_pose[3:]),
            float(robot.frame_anchors[:, 2].max()),
            fk_tolerance(robot),
        )
        _CONSTANTS[robot] = c
    return c


def _validate_lengths(robot: CableRobot, lengths) -> np.ndarray:
    lm = np.asarray(lengths, dtype=float)
    if lm.shape[-1:] != (robot.n_cables,) or lm.ndim > 2:
        raise KinematicsError(f"lengths: expected shape ({robot.n_cables},) or (N, {robot.n_cables}), got {lm.shape}")
    if not np.isfinite(lm).all():
        raise KinematicsError("lengths: contains a non-finite number")
    if (lm < 0).any():
        raise KinematicsError("lengths: cable lengths must not be negative")
    if (lm > MAX_LENGTH).any():
        raise KinematicsError(f"lengths: a length of {lm.max():.4g} m is beyond {MAX_LENGTH:g} m; not a cable's")
    return lm


def _message(status: int, residual: float, tol: float, starts: int) -> str:
    if status == K.FK_EMPTY_BOX:
        return "no pose has these lengths: the bounding boxes |p - U_i| <= l_i + |S_i| do not intersect"
    if residual <= tol:
        return "converged"
    if status == K.FK_MAX_ITERATIONS:
        return (
            f"not converged: the solve did not find a pose with these lengths within the iteration limit "
            f"({starts} starts, best RMS residual {residual:.3g} m)"
        )
    return (
        f"inconsistent lengths: no pose found has them; least-squares pose with RMS residual {residual:.3g} m "
        f"(tolerance {tol:.3g} m, {starts} starts)"
    )


def forward_kinematics(
    robot: CableRobot,
    lengths,
    initial_guess: PoseLike | None = None,
    *,
    track: bool = False,
    fallback: bool = True,
    max_iterations: int = 100,
    max_starts: int = FK_MAX_STARTS,
):
    """The pose that has the given cable lengths (paper eq. 3), by Levenberg-Marquardt.

    Args:
        robot: the robot.
        lengths: (n,) cable lengths, or (N, n) for a batch (m).
        initial_guess: a pose (6,) or RigidTransform (or (N, 6) for a batch) to
            warm-start from (tracking). Without one the solve is global in
            practice: it starts at the centre of the intersection of the boxes
            |p - U_i| <= l_i + |S_i| (Pott's real-time method) below the
            highest frame anchor, at the home orientation, and restarts from
            the box's octants and other orientations (deterministic, at most
            ``max_starts``) until a start reaches a pose with the lengths.
            Lengths that no pose has cost every start (about 2 ms).
        track: for a batch along a path, start each row from the previous
            row's solution (row 0 from ``initial_guess`` or the global search).
        fallback: a warm solve that does not reach a pose with the lengths is
            redone by the global search and the better fit kept. False keeps
            the least-squares pose nearest the guess (the one a robot reaches
            continuously from there).
        max_iterations: the iteration limit of one start.
        max_starts: the most starts of one global search.

    Returns:
        FKResult for (n,) lengths, FKBatchResult for (N, n). ``converged`` is
        True only when the pose has the lengths (RMS residual <= :func:`fk_tolerance`);
        otherwise the pose is the best least-squares pose found.
    """
    lm = _validate_lengths(robot, lengths)
    if max_iterations < 1 or max_starts < 1:
        raise KinematicsError("max_iterations and max_starts must be at least 1")
    c = _fk_constants(robot)
    settings = (c.rpy_home, c.z_top, int(max_starts), int(max_iterations), _FK_STEP_TOL, c.tol)
    if lm.ndim == 1:  # one solve: the kernels directly (the batch path costs tens of us more)
        out = np.empty(6)
        lm = np.ascontiguousarray(lm)
        if initial_guess is None:
            st, it, rr, ns = K.fk_global(*c.arrays, lm, *settings, out)
        else:
            guess = as_pose_array(initial_guess, "initial_guess")
            if guess.shape != (6,) or not guess.flags.c_contiguous:
                guess = np.ascontiguousarray(guess.reshape(6))
            st, it, rr, ns = K.fk_warm(*c.arrays, lm, guess, fallback, *settings, out)
        ok = st != K.FK_EMPTY_BOX and rr <= c.tol
        return FKResult(out, float(rr), bool(ok), int(it), _message(int(st), float(rr), c.tol, int(ns)), int(ns))
    batch = np.ascontiguousarray(lm)
    N = batch.shape[0]
    cold = initial_guess is None
    x0s = np.zeros((N, 6))
    if not cold:
        guess = as_pose_array(initial_guess, "initial_guess")
        x0s[:] = guess if guess.ndim == 1 or track else guess.reshape(N, 6)
    out = np.empty((N, 6))
    status = np.empty(N, dtype=np.int64)
    iters = np.empty(N, dtype=np.int64)
    res = np.empty(N)
    starts = np.empty(N, dtype=np.int64)
    # In chunks: a signal is handled between two (a compiled call cannot be interrupted), and a chunk
    # of lengths no pose has costs at most ~2 ms a row.
    for a in range(0, N, _FK_CHUNK):
        b = min(N, a + _FK_CHUNK)
        x0 = x0s[a:b]
        if track and a > 0:  # the chunk goes on from the previous one's last pose
            x0 = np.ascontiguousarray(x0s[a:b])
            x0[0] = out[a - 1]
        K.fk_batch(*c.arrays, batch[a:b], x0, cold and not (track and a > 0), track, fallback, *settings,
                   out[a:b], status[a:b], iters[a:b], res[a:b], starts[a:b])  # fmt: skip
    converged = (status != K.FK_EMPTY_BOX) & (res <= c.tol)
    return FKBatchResult(out, res, converged, iters, starts)


@dataclass(frozen=True)
class PoseTracker:
    """What a pose estimator's warm-started FK needs of the robot, computed once (see :func:`track_pose`)."""

    U: np.ndarray
    S: np.ndarray
    r: np.ndarray
    k: np.ndarray
    rpy_home: np.ndarray  # (3,) the global search's orientation starts are around it
    z_top: float  # m, the highest frame anchor
    tolerance: float  # m, the RMS length residual above which a warm solve is redone globally

    @staticmethod
    def of(robot: CableRobot, tolerance: float) -> PoseTracker:
        return PoseTracker(
            *robot.geometry.arrays,
            np.ascontiguousarray(robot.home_pose[3:]),
            float(robot.frame_anchors[:, 2].max()),
            float(tolerance),
        )


def track_pose(
    tracker: PoseTracker,
    lengths: np.ndarray,
    guess: np.ndarray,
    max_iterations: int = 50,
    step_tolerance: float = _FK_STEP_TOL,
) -> tuple[np.ndarray, bool]:
    """One warm-started FK solve for a pose estimator: (pose (6,), restarted globally).

    Levenberg-Marquardt from ``guess`` (6,) on ``lengths`` (n,) (m, already
    checked by the caller: a simulation's own signals); if the RMS length
    residual stays above the tracker's tolerance (m) the global cold search is
    run as well and the better fit kept, and ``restarted`` is True.
    """
    t = tracker
    pose = np.empty((1, 6))
    status, iters, res, starts = (np.empty(1, np.int64), np.empty(1, np.int64), np.empty(1), np.empty(1, np.int64))
    K.fk_batch(
        t.U,
        t.S,
        t.r,
        t.k,
        np.ascontiguousarray(lengths, dtype=float).reshape(1, -1),
        np.ascontiguousarray(guess, dtype=float).reshape(1, 6),
        False,
        False,
        True,
        t.rpy_home,
        t.z_top,
        FK_MAX_STARTS,
        max_iterations,
        step_tolerance,
        t.tolerance,
        pose,
        status,
        iters,
        res,
        starts,
    )
    return pose[0], bool(starts[0] > 1)

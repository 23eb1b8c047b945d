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

from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import KinematicsError
from cdpr_drake.kinematics import _kernels as K
from cdpr_drake.kinematics.pose import POSE_LIMIT, PoseLike, as_pose_array
from cdpr_drake.model.robot import CableRobot

_PARALLEL_MIN = 20_000  # batches at least this large use every core
_FK_STEP_TOL = 1e-11  # m or rad: LM stops once its step is this small
_FK_CONSISTENT_REL = 1e-9  # of the frame diagonal: above this RMS residual, no pose has the lengths
# The most Levenberg-Marquardt starts of one global (cold) solve: every start below the highest
# frame anchor (9 positions x 10 orientations); 180 searches above it too (no gravity).
FK_MAX_STARTS = 90
_FK_CHUNK = 1024  # rows of a batch FK per compiled call (Ctrl-C is handled between calls)
_FK_PARALLEL_ROWS = 64  # rows from which an untracked batch runs on every core (threads cost ~20 us to start)


MAX_LENGTH = 1e5
"""The longest cable length (m) the kinematics take (the robot file's length_max range)."""


def _arrays(robot: CableRobot):
    _check_robot(robot)
    return robot.geometry.arrays


def _check_robot(robot: object) -> None:
    if not isinstance(robot, CableRobot):
        input_checks.instance(robot, CableRobot, "robot")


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
    _check_robot(robot)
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


_HOME_LENGTHS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def home_lengths(robot: CableRobot) -> np.ndarray:
    """(n,) the cable lengths at ``robot``'s home pose (m): the spools' reference L_ref, where theta = 0.

    Computed once per robot (the station, its controllers, the estimator and the fault monitor all read
    it); the array is read-only.
    """
    _check_robot(robot)
    lengths = _HOME_LENGTHS.get(robot)
    if lengths is None:
        lengths = np.array(inverse_kinematics(robot, robot.home_pose), float)
        lengths.setflags(write=False)
        _HOME_LENGTHS[robot] = lengths
    return lengths


def jacobian(robot: CableRobot, poses: PoseLike) -> np.ndarray:
    """The velocity Jacobian J, l_dot = J [v_WPo; w_WP] (paper eq. 2).

    Returns (n, 6) for one pose, (N, n, 6) for a batch. Row i is
    [n_i^T, (R_WP S_i x n_i)^T], n_i the unit vector from the frame to the
    platform anchor, so a positive l_dot_i pays out cable i.
    """
    _check_robot(robot)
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
    _check_robot(robot)
    J = jacobian(robot, poses)
    return -np.swapaxes(J, -1, -2)


def pose_velocity(robot: CableRobot, pose: PoseLike, l_dot: np.ndarray) -> np.ndarray:
    """The platform twist [v_WPo; w_WP] (6,) from cable rates l_dot (n,), m/s.

    Uses the pseudo-inverse of J (the paper's), the least-squares twist when
    the n > 6 rates are not consistent.
    """
    _check_robot(robot)
    l_dot = np.asarray(l_dot, dtype=float)
    if l_dot.shape != (robot.n_cables,) or not np.all(np.isfinite(l_dot)):
        raise KinematicsError(f"l_dot: expected {robot.n_cables} finite cable rates, got shape {l_dot.shape}")
    return np.linalg.pinv(jacobian(robot, pose)) @ l_dot


class FKResult:
    """Forward kinematics of one set of cable lengths.

    Attributes:
        pose: (6,) the pose found (the best least-squares pose when no pose has the lengths).
        residual: RMS of l(pose) - lengths (m).
        converged: the pose has the given lengths: RMS residual <= :func:`fk_tolerance`
            (about 1e-9 of the frame's diagonal). False for inconsistent lengths
            and for a solve that did not find the pose; ``message`` says which.
        iterations: Levenberg-Marquardt iterations, over all starts.
        message: what happened, in words (made when read).
        starts: Levenberg-Marquardt starts used (1 when the first one succeeded).

    A plain class with slots, not a frozen dataclass: made on every single
    call, its construction is part of what the call costs (0.3 us against 1 to
    2 us). Treat it as read-only.
    """

    __slots__ = ("pose", "residual", "converged", "iterations", "starts", "_status", "_tolerance")

    def __init__(self, pose, residual, converged, iterations, status, tolerance, starts=1):
        self.pose, self.residual, self.converged, self.iterations = pose, residual, converged, iterations
        self.starts, self._status, self._tolerance = starts, status, tolerance

    @property
    def message(self) -> str:
        return _message(self._status, self.residual, self._tolerance, self.starts)

    def __repr__(self) -> str:
        return (
            f"FKResult(pose={self.pose!r}, residual={self.residual!r}, converged={self.converged!r}, "
            f"iterations={self.iterations!r}, starts={self.starts!r}, message={self.message!r})"
        )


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
    one_shape: tuple[int]  # (n,): the lengths of one solve
    no_guess: np.ndarray  # (6,) passed where no guess is (the cold kernel does not read it)


_CONSTANTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _fk_constants(robot: CableRobot) -> _FKConstants:
    """What every FK solve of ``robot`` passes the kernel (robots are immutable: computed once)."""
    _check_robot(robot)
    c = _CONSTANTS.get(robot)
    if c is None:
        c = _FKConstants(
            _arrays(robot),
            np.ascontiguousarray(robot.home_pose[3:]),
            float(robot.frame_anchors[:, 2].max()),
            fk_tolerance(robot),
            (robot.n_cables,),
            np.zeros(6),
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


def _fk_single(robot: CableRobot, c: _FKConstants, lm: np.ndarray, initial_guess, fallback: bool, settings) -> FKResult:
    """One solve by the kernels directly, the lengths checked there (the batch path costs tens of us more)."""
    out = np.empty(6)
    lm = lm if lm.flags.c_contiguous else np.ascontiguousarray(lm)
    g = initial_guess
    if g is None:
        guess = c.no_guess
    elif type(g) is np.ndarray and g.shape == (6,) and g.dtype == np.float64 and g.flags.c_contiguous:
        guess = g  # checked in the kernel
    else:
        guess = np.ascontiguousarray(as_pose_array(g, "initial_guess").reshape(6))
    warm = g is not None
    check, st, it, rr, ns = K.fk_one(*c.arrays, lm, guess, warm, fallback, *settings, MAX_LENGTH, POSE_LIMIT, out)
    if check != K.VALUES_OK:  # the error naming the fault
        _validate_lengths(robot, lm)
        as_pose_array(guess, "initial_guess")
    return FKResult(out, rr, st != K.FK_EMPTY_BOX and rr <= c.tol, it, st, c.tol, ns)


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
    _check_robot(robot)
    if max_iterations < 1 or max_starts < 1:
        raise KinematicsError("max_iterations and max_starts must be at least 1")
    c = _fk_constants(robot)
    settings = (c.rpy_home, c.z_top, int(max_starts), int(max_iterations), _FK_STEP_TOL, c.tol)
    if type(lengths) is np.ndarray and lengths.shape == c.one_shape and lengths.dtype == np.float64:
        return _fk_single(
            robot, c, lengths, initial_guess, fallback, settings
        )  # the common case, checked in the kernel
    lm = _validate_lengths(robot, lengths)
    if lm.ndim == 1:
        return _fk_single(robot, c, lm, initial_guess, fallback, settings)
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
        if track or b - a < _FK_PARALLEL_ROWS:
            K.fk_batch(*c.arrays, batch[a:b], x0, cold and not (track and a > 0), track, fallback, *settings,
                       out[a:b], status[a:b], iters[a:b], res[a:b], starts[a:b])  # fmt: skip
        else:  # independent rows: on every core
            K.fk_batch_parallel(*c.arrays, batch[a:b], np.ascontiguousarray(x0), cold, fallback, *settings,
                                out[a:b], status[a:b], iters[a:b], res[a:b], starts[a:b])  # fmt: skip
    converged = (status != K.FK_EMPTY_BOX) & (res <= c.tol)
    return FKBatchResult(out, res, converged, iters, starts)


def fk_with_anchors(
    robot: CableRobot, U_W: np.ndarray, S_P: np.ndarray, lengths: np.ndarray, guess: np.ndarray, max_iterations: int
) -> np.ndarray:
    """Least-squares FK poses (N, 6) of ``robot`` with its anchors replaced, warm from ``guess`` (N, 6).

    For an identification's inner loop, which changes the anchors every
    evaluation: U_W (n, 3) frame anchors, S_P (n, 3) platform anchors, lengths
    (N, n), all already checked by the caller; no CableRobot is built, nothing
    is validated, no global search (the pose nearest the guess is the one
    wanted).
    """
    c = _fk_constants(robot)
    _, _, r, k = c.arrays
    N = lengths.shape[0]
    U, S = np.array(U_W, float), np.array(S_P, float)
    U.flags.writeable = S.flags.writeable = False  # as the robot's own: the kernel's compiled signature
    out = np.empty((N, 6))
    status, iters, res, starts = np.empty(N, np.int64), np.empty(N, np.int64), np.empty(N), np.empty(N, np.int64)
    K.fk_batch(U, S, r, k,
               np.ascontiguousarray(lengths, float), np.ascontiguousarray(guess, float), False, False, False,
               c.rpy_home, c.z_top, FK_MAX_STARTS, int(max_iterations), _FK_STEP_TOL, c.tol,
               out, status, iters, res, starts)  # fmt: skip
    return out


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
    pose = np.empty(6)
    lm = lengths if lengths.flags.c_contiguous and lengths.dtype == np.float64 else np.ascontiguousarray(lengths, float)
    x0 = guess if guess.flags.c_contiguous and guess.dtype == np.float64 else np.ascontiguousarray(guess, float)
    # The warm kernel itself (the lean path): no validation, no result object, one allocation.
    _, _, _, starts = K.fk_warm(
        t.U, t.S, t.r, t.k, lm, x0, True, t.rpy_home, t.z_top, FK_MAX_STARTS, max_iterations, step_tolerance,
        t.tolerance, pose,
    )  # fmt: skip
    return pose, bool(starts > 1)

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

from dataclasses import dataclass

import numpy as np

from cdpr_drake import _kernels as K
from cdpr_drake.errors import KinematicsError
from cdpr_drake.pose import PoseLike, as_pose_array
from cdpr_drake.robot import CableRobot

_PARALLEL_MIN = 20_000  # batches at least this large use every core
_FK_STEP_TOL = 1e-11  # m or rad: LM stops once its step is this small
_FK_CONSISTENT_TOL = 1e-9  # m RMS: above this, lengths are called inconsistent


def _arrays(robot: CableRobot):
    return robot.frame_anchors, robot.platform_anchors, robot.pulley_radii, robot.pulley_axes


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
        pose: (6,) the pose found (the least-squares pose if lengths are inconsistent).
        residual: RMS of l(pose) - lengths (m).
        converged: the solver converged; False also when no pose can have the lengths.
        iterations: Levenberg-Marquardt iterations.
        message: what happened, in words.
    """

    pose: np.ndarray
    residual: float
    converged: bool
    iterations: int
    message: str


@dataclass(frozen=True)
class FKBatchResult:
    """Forward kinematics of (N, n) lengths: arrays of FKResult's fields."""

    pose: np.ndarray  # (N, 6)
    residual: np.ndarray  # (N,)
    converged: np.ndarray  # (N,) bool
    iterations: np.ndarray  # (N,) int

    def __len__(self) -> int:
        return self.pose.shape[0]


def _validate_lengths(robot: CableRobot, lengths) -> np.ndarray:
    lm = np.asarray(lengths, dtype=float)
    if lm.shape[-1:] != (robot.n_cables,) or lm.ndim > 2:
        raise KinematicsError(f"lengths: expected shape ({robot.n_cables},) or (N, {robot.n_cables}), got {lm.shape}")
    if not np.all(np.isfinite(lm)):
        raise KinematicsError("lengths: contains a non-finite number")
    if np.any(lm < 0):
        raise KinematicsError("lengths: cable lengths must not be negative")
    return lm


def _message(status: int, residual: float) -> str:
    if status == K.FK_EMPTY_BOX:
        return "no pose has these lengths: the bounding boxes |p - U_i| <= l_i + |S_i| do not intersect"
    if status == K.FK_MAX_ITERATIONS:
        return f"not converged within the iteration limit (RMS residual {residual:.3g} m)"
    if residual > _FK_CONSISTENT_TOL:
        return f"least-squares pose: the lengths are inconsistent (RMS residual {residual:.3g} m)"
    return "converged"


# Extra starting orientations tried, cold, when the box start ends in a local
# minimum (rare; costs nothing when the first start succeeds).
_RETRY_RPY = np.deg2rad(
    [[0, 0, 20], [0, 0, -20], [20, 0, 0], [-20, 0, 0], [0, 20, 0], [0, -20, 0], [0, 0, 45], [0, 0, -45]]
).astype(float)


def forward_kinematics(
    robot: CableRobot,
    lengths,
    initial_guess: PoseLike | None = None,
    *,
    track: bool = False,
    max_iterations: int = 100,
):
    """The pose that has the given cable lengths (paper eq. 3), by Levenberg-Marquardt.

    Args:
        robot: the robot.
        lengths: (n,) cable lengths, or (N, n) for a batch (m).
        initial_guess: a pose (6,) or RigidTransform (or (N, 6) for a batch) to
            warm-start from (tracking). Without one, each solve starts at the
            centre of the intersection of the boxes |p - U_i| <= l_i + |S_i|
            (Pott's real-time method) with zero orientation.
        track: for a batch along a path, start each row from the previous
            row's solution (row 0 from ``initial_guess`` or the box).
        max_iterations: the iteration limit of one solve.

    Returns:
        FKResult for (n,) lengths, FKBatchResult for (N, n). Inconsistent
        lengths give the least-squares pose and its residual; lengths that no
        pose can have give converged=False and a message.
    """
    lm = _validate_lengths(robot, lengths)
    batch = np.ascontiguousarray(np.atleast_2d(lm))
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
    rpy0 = np.zeros(3)
    args = (*_arrays(robot),)
    if track and not cold:
        # Row 0 from the guess, then each row from the previous solution.
        K.fk_batch(
            *args,
            batch[:1],
            x0s[:1],
            False,
            False,
            rpy0,
            max_iterations,
            _FK_STEP_TOL,
            out[:1],
            status[:1],
            iters[:1],
            res[:1],
        )
        if N > 1:
            x0s[1] = out[0]
            K.fk_batch(
                *args,
                batch[1:],
                x0s[1:],
                False,
                True,
                rpy0,
                max_iterations,
                _FK_STEP_TOL,
                out[1:],
                status[1:],
                iters[1:],
                res[1:],
            )
    else:
        K.fk_batch(*args, batch, x0s, cold, track, rpy0, max_iterations, _FK_STEP_TOL, out, status, iters, res)
    if cold:
        _retry_local_minima(robot, batch, out, status, iters, res, max_iterations)
    if lm.ndim == 1:
        return FKResult(
            out[0],
            float(res[0]),
            bool(status[0] == K.FK_CONVERGED),
            int(iters[0]),
            _message(int(status[0]), float(res[0])),
        )
    return FKBatchResult(out, res, status == K.FK_CONVERGED, iters)


def _retry_local_minima(robot, batch, out, status, iters, res, max_iterations) -> None:
    """Restarts cold solves that stopped with a large residual from other orientations."""
    suspect = np.flatnonzero((status != K.FK_EMPTY_BOX) & ~(res <= _FK_CONSISTENT_TOL))
    pose = np.empty(6)
    for j in suspect:
        for rpy0 in _RETRY_RPY:
            st, it, rr = K.fk_cold(*_arrays(robot), batch[j], rpy0, max_iterations, _FK_STEP_TOL, pose)
            iters[j] += it
            if rr < res[j] and st != K.FK_EMPTY_BOX:
                out[j], status[j], res[j] = pose, st, rr
            if res[j] <= _FK_CONSISTENT_TOL:
                break

"""Platform poses: ``[x, y, z, roll, pitch, yaw]`` arrays and Drake RigidTransforms.

A pose vector holds p_WPo (the platform origin in W, m) and Drake's
RollPitchYaw angles (rad) of R_WP = Rz(yaw) Ry(pitch) Rx(roll). A batch of
poses is an (N, 6) array. Every function of the package that takes a pose also
takes a :class:`pydrake.math.RigidTransform` X_WP or a list of them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, TypeAlias

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from cdpr_drake.common.errors import KinematicsError
from cdpr_drake.kinematics._kernels import rotation_batch

POSE_LIMIT = 1e4
"""The largest magnitude of a pose coordinate: 10 km (m) or 10,000 rad. Beyond it a pose is not a cable
robot's (and sin, cos of 1e300 rad have no digits left); :func:`as_pose_array` refuses it."""

PoseLike: TypeAlias = "np.ndarray | Sequence[float] | RigidTransform | Sequence[RigidTransform]"


def pose_from_rigid_transform(X_WP: RigidTransform) -> np.ndarray:
    """Returns the (6,) pose vector of X_WP."""
    rpy = RollPitchYaw(X_WP.rotation()).vector()
    return np.r_[X_WP.translation(), rpy]


def rigid_transform_from_pose(pose: Any) -> RigidTransform:
    """Returns X_WP for a (6,) pose vector."""
    x = as_pose_array(pose)
    if x.ndim != 1:
        raise KinematicsError("rigid_transform_from_pose takes one pose, got a batch")
    return RigidTransform(RollPitchYaw(x[3:]), x[:3])


def as_pose_array(pose: PoseLike, name: str = "pose") -> np.ndarray:
    """Validates ``pose`` and returns it as a float array, (6,) or (N, 6).

    Raises:
        KinematicsError: wrong shape, a non-finite entry or one beyond :data:`POSE_LIMIT`.
    """
    if type(pose) is np.ndarray and pose.dtype == np.float64 and pose.shape == (6,):  # the hot path
        if not (np.abs(pose) <= POSE_LIMIT).all():  # False for NaN too
            _refuse(pose, name)
        return pose
    if isinstance(pose, RigidTransform):
        return pose_from_rigid_transform(pose)
    if isinstance(pose, (list, tuple)) and pose and isinstance(pose[0], RigidTransform):
        return np.array([pose_from_rigid_transform(X) for X in pose])
    try:
        x = np.asarray(pose)
        complex_ = x.dtype.kind == "c"
        x = x if complex_ else np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise KinematicsError(f"{name}: expected numbers, got {type(pose).__name__}") from None
    if complex_:
        raise KinematicsError(f"{name}: expected real numbers, got complex ones (the imaginary parts would be lost)")
    if x.shape[-1:] != (6,) or x.ndim > 2:
        raise KinematicsError(f"{name}: expected shape (6,) or (N, 6) [x, y, z, roll, pitch, yaw], got {x.shape}")
    if not (np.abs(x) <= POSE_LIMIT).all():
        _refuse(x, name)
    return x


def _refuse(x: np.ndarray, name: str) -> None:
    if not np.isfinite(x).all():
        raise KinematicsError(f"{name}: contains a non-finite number")
    raise KinematicsError(
        f"{name}: a coordinate of {np.abs(x).max():.4g} is beyond {POSE_LIMIT:g} (m or rad); not a cable robot's pose"
    )


def rotation_matrices(rpy: np.ndarray) -> np.ndarray:
    """R_WP for each row of rpy (N, 3) -> (N, 3, 3); also (3,) -> (3, 3)."""

    rpy = np.asarray(rpy, dtype=float)
    batch = np.ascontiguousarray(np.atleast_2d(rpy))
    R = np.empty((batch.shape[0], 3, 3))
    rotation_batch(batch, R)
    return R if rpy.ndim > 1 else R[0]


def angular_velocity_from_rpy_rate(rpy: np.ndarray, rpy_dot: np.ndarray) -> np.ndarray:
    """w_WP in W from RollPitchYaw angles and their rates: (3,) from (3,) and (3,), or (N, 3) from rows (N, 3).

    R = Rz(y) Ry(p) Rx(r) gives w = [cy cp r' - sy p', sy cp r' + cy p', y' - sp r'], as Drake's
    ``RollPitchYaw.CalcAngularVelocityInParentFromRpyDt`` (one sample), for all rows at once.
    """
    rpy, rpy_dot = np.asarray(rpy, float), np.asarray(rpy_dot, float)
    if rpy.ndim == 1:
        return RollPitchYaw(rpy).CalcAngularVelocityInParentFromRpyDt(rpy_dot)
    p, y = rpy[:, 1], rpy[:, 2]
    dr, dp, dy = rpy_dot[:, 0], rpy_dot[:, 1], rpy_dot[:, 2]
    cp, sp, cy, sy = np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.stack([cy * cp * dr - sy * dp, sy * cp * dr + cy * dp, dy - sp * dr], axis=1)


def rpy_rate_from_angular_velocity(rpy: np.ndarray, w_W: np.ndarray) -> np.ndarray:
    """RollPitchYaw rates (N, 3) from rows of rpy (N, 3) and w_WP in W (N, 3): the inverse of
    :func:`angular_velocity_from_rpy_rate`, as Drake's ``CalcRpyDtFromAngularVelocityInParent`` (one sample),
    for all rows at once: r' = (cy wx + sy wy) / cp, p' = cy wy - sy wx, y' = wz + sp r'. Pitch at +-pi/2
    (gimbal lock) has no rates; those rows are not finite."""
    rpy, w_W = np.atleast_2d(np.asarray(rpy, float)), np.atleast_2d(np.asarray(w_W, float))
    p, y = rpy[:, 1], rpy[:, 2]
    cp, sp, cy, sy = np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    with np.errstate(divide="ignore", invalid="ignore"):
        dr = (cy * w_W[:, 0] + sy * w_W[:, 1]) / cp
    return np.stack([dr, cy * w_W[:, 1] - sy * w_W[:, 0], w_W[:, 2] + sp * dr], axis=1)


def rpy_from_rotation_matrices(R: np.ndarray) -> np.ndarray:
    """RollPitchYaw angles (N, 3) of rotation matrices (N, 3, 3), R = Rz(y) Ry(p) Rx(r), with pitch in
    [-pi/2, pi/2] and roll and yaw in (-pi, pi], as Drake's ``RollPitchYaw(RotationMatrix)`` away from
    gimbal lock."""
    R = np.asarray(R, float)
    pitch = np.arctan2(-R[:, 2, 0], np.hypot(R[:, 0, 0], R[:, 1, 0]))
    return np.stack([np.arctan2(R[:, 2, 1], R[:, 2, 2]), pitch, np.arctan2(R[:, 1, 0], R[:, 0, 0])], axis=1)


def rotation_error(rpy_a: np.ndarray, rpy_b: np.ndarray) -> Any:
    """Angle (rad) of R_a^T R_b for rows of rpy (N, 3) (or (3,)): the geodesic distance."""
    Ra, Rb = rotation_matrices(np.atleast_2d(rpy_a)), rotation_matrices(np.atleast_2d(rpy_b))
    E = np.einsum("nji,njk->nik", Ra, Rb)  # R_a^T R_b
    # atan2 of the sine (from the skew part) and cosine keeps small angles exact.
    vee = np.stack([E[:, 2, 1] - E[:, 1, 2], E[:, 0, 2] - E[:, 2, 0], E[:, 1, 0] - E[:, 0, 1]], 1)
    cos = (np.trace(E, axis1=1, axis2=2) - 1.0) / 2.0
    angle = np.arctan2(np.linalg.norm(vee, axis=1) / 2.0, cos)
    return angle if np.ndim(rpy_a) > 1 or np.ndim(rpy_b) > 1 else float(angle[0])


def quaternion_wxyz_to_rpy(q: np.ndarray) -> np.ndarray:
    """Roll-pitch-yaw (N, 3) of quaternions (N, 4) in (w, x, y, z) order, normalised first; R = Rz Ry Rx."""
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arctan2(2 * (w * y - z * x), np.sqrt(np.maximum(0.0, 1 - (2 * (w * y - z * x)) ** 2)))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.c_[roll, pitch, yaw]

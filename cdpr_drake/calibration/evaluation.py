"""How good a calibration is: the frame aligned to the truth, and the pose errors it leaves."""

from __future__ import annotations

import numpy as np

from cdpr_drake.kinematics.loop_closure import forward_kinematics, inverse_kinematics
from cdpr_drake.model.robot import CableRobot


def align_frame(estimated: np.ndarray, true: np.ndarray, dims: str = "planar") -> np.ndarray:
    """``estimated`` (n, 3) moved by the rigid motion (planar: x, y, yaw; spatial: SE(3)) that best fits ``true``."""
    ce, ct = estimated.mean(axis=0), true.mean(axis=0)
    A, B = estimated - ce, true - ct
    if dims == "planar":
        angle = np.arctan2(np.sum(A[:, 0] * B[:, 1] - A[:, 1] * B[:, 0]), np.sum(A[:, 0] * B[:, 0] + A[:, 1] * B[:, 1]))
        Rz = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
        out = A @ Rz.T + np.r_[ct[:2], ce[2]]
        return out
    U_, _, Vt = np.linalg.svd(A.T @ B)
    D = np.diag([1, 1, np.sign(np.linalg.det(Vt.T @ U_.T))])
    return A @ (Vt.T @ D @ U_.T).T + ct


def pose_errors(
    model: CableRobot,
    true_robot: CableRobot,
    poses: np.ndarray,
    length_offsets_model: np.ndarray | None = None,
    length_offsets_true: np.ndarray | None = None,
) -> np.ndarray:
    """Position error (m) per pose when ``model`` commands the true robot to ``poses`` (N, 6)."""
    L = inverse_kinematics(model, poses) - (0.0 if length_offsets_model is None else length_offsets_model)
    actual = L + (0.0 if length_offsets_true is None else length_offsets_true)
    reached = forward_kinematics(true_robot, actual, initial_guess=poses, fallback=False).pose
    return np.linalg.norm(reached[:, :3] - poses[:, :3], axis=1)

"""Small helpers shared by several modules."""

from __future__ import annotations

import numpy as np


def Quaternion_wxyz_to_rpy(q: np.ndarray) -> np.ndarray:
    """Roll-pitch-yaw (N, 3) of unit quaternions (N, 4) in (w, x, y, z) order, R = Rz Ry Rx."""
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arctan2(2 * (w * y - z * x), np.sqrt(np.maximum(0.0, 1 - (2 * (w * y - z * x)) ** 2)))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.c_[roll, pitch, yaw]

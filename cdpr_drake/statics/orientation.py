"""How far the platform can turn: the largest roll, pitch and yaw the cables hold at a pose.

A rotation is held when the cables balance gravity with every tension within [f_min, f_max] (the
capacity margin of :func:`cdpr_drake.statics.workspace.capacity_margin` is >= 0). Along each axis alone,
each way, the angle is found by a scan at :data:`SCAN_STEP` from the pose and a bisection in the last
step: the first angle where the rotation stops being held, so a held set with a gap beyond it is not
reported past the gap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import WorkspaceError
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.statics.workspace import capacity_margin

SCAN_STEP = np.deg2rad(0.5)
"""The scan's step (rad) before the bisection: a held interval narrower than this could be missed."""
MAX_ANGLE = np.deg2rad(60.0)
"""The largest angle (rad) looked for along an axis: beyond it the report says "at least"."""


@dataclass(frozen=True)
class OrientationCapability:
    """The rotations held at ``pose`` (6,).

    Attributes:
        pose: (6,) [x, y, z, roll, pitch, yaw] (m, rad) the angles are measured from.
        held: the pose itself is held.
        limits: (3, 2) for roll, pitch and yaw, the largest angle (rad) held each way, [negative, positive],
            as magnitudes; :data:`MAX_ANGLE` means at least that.
        tilt: the largest angle (rad) of roll and pitch together (the same angle about both, each sign
            pair), the platform tilting along a diagonal.
    """

    pose: np.ndarray
    held: bool
    limits: np.ndarray
    tilt: float

    def describe(self) -> str:
        """One line for ``cdpr-drake info``."""
        if not self.held:
            return "orientation: the pose itself is not held with the tensions within limits"

        def angle(a: float) -> str:
            return f"{np.rad2deg(MAX_ANGLE):.0f} or more" if a >= MAX_ANGLE else f"{np.rad2deg(a):.1f}"

        def axis(name: str, lo: float, hi: float) -> str:
            same = abs(lo - hi) < np.deg2rad(0.05)
            return f"{name} +-{angle(hi)}" if same else f"{name} -{angle(lo)} / +{angle(hi)}"

        axes = ", ".join(
            axis(name, lo, hi) for name, (lo, hi) in zip(("roll", "pitch", "yaw"), self.limits, strict=True)
        )
        return (
            f"orientation held (tensions within limits, each axis alone): {axes} deg; roll and pitch together "
            f"{angle(self.tilt)} deg"
        )


def _held(robot: CableRobot, pose: np.ndarray, direction: np.ndarray, angles: np.ndarray) -> np.ndarray:
    poses = np.repeat(pose[None], angles.size, axis=0)
    poses[:, 3:] += angles[:, None] * direction[None]
    margin, _ = capacity_margin(robot, poses)  # a suspended robot holds gravity without wrench closure
    return np.isfinite(margin) & (margin >= 0.0)


def _largest(robot: CableRobot, pose: np.ndarray, direction: np.ndarray) -> float:
    """The first angle (rad) along ``direction`` (3,) in rpy where the rotation stops being held."""
    steps = np.arange(1, int(np.ceil(MAX_ANGLE / SCAN_STEP)) + 1) * SCAN_STEP
    held = _held(robot, pose, direction, np.minimum(steps, MAX_ANGLE))
    if held.all():
        return float(MAX_ANGLE)
    first = int(np.argmin(held))  # the first step not held
    lo, hi = (0.0 if first == 0 else float(steps[first - 1])), float(steps[first])
    for _ in range(20):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _held(robot, pose, direction, np.array([mid]))[0] else (lo, mid)
    return lo


def orientation_capability(robot: CableRobot, pose: np.ndarray | None = None) -> OrientationCapability:
    """The roll, pitch and yaw the cables hold at ``pose`` (6,; default: the robot's home), each axis alone
    and both ways, and roll and pitch together (see the module docstring)."""
    pose = robot.home_pose if pose is None else input_checks.array(pose, "pose", WorkspaceError, (6,))
    pose = np.asarray(pose, float)
    if not _held(robot, pose, np.zeros(3), np.zeros(1))[0]:
        return OrientationCapability(pose, False, np.zeros((3, 2)), 0.0)
    limits = np.array([[_largest(robot, pose, sign * np.eye(3)[axis]) for sign in (-1.0, 1.0)] for axis in range(3)])
    tilt = min(_largest(robot, pose, np.array([a, b, 0.0])) for a in (-1.0, 1.0) for b in (-1.0, 1.0))
    return OrientationCapability(pose, True, limits, tilt)


__all__ = ["MAX_ANGLE", "SCAN_STEP", "OrientationCapability", "orientation_capability"]

"""cdpr-drake: cable-driven parallel robots in Drake.

The mathematics (model, kinematics, statics, workspace, trajectories,
calibration, construction planning) lives in this package and never builds a
Diagram; :mod:`cdpr_drake.systems` wraps it as Drake LeafSystems and
:mod:`cdpr_drake.diagrams` wires those into the simulation station, and
:mod:`cdpr_drake.jobs` holds what each ``cdpr-drake`` command does.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from cdpr_drake.common.errors import CdprError, KinematicsError, RobotFileError, RobotModelError
    from cdpr_drake.kinematics.loop_closure import (
        FKBatchResult,
        FKResult,
        forward_kinematics,
        inverse_kinematics,
        jacobian,
        pose_velocity,
        structure_matrix,
    )
    from cdpr_drake.kinematics.pose import pose_from_rigid_transform, rigid_transform_from_pose
    from cdpr_drake.model.robot import GRAVITY_W, CableRobot
    from cdpr_drake.planning.timing import TimingLimits, time_optimal

__version__ = "0.1.0"

_LAZY = {
    "cdpr_drake.common.errors": ("CdprError", "KinematicsError", "RobotFileError", "RobotModelError"),
    "cdpr_drake.kinematics.loop_closure": (
        "FKBatchResult",
        "FKResult",
        "forward_kinematics",
        "inverse_kinematics",
        "jacobian",
        "pose_velocity",
        "structure_matrix",
    ),
    "cdpr_drake.kinematics.pose": ("pose_from_rigid_transform", "rigid_transform_from_pose"),
    "cdpr_drake.model.robot": ("GRAVITY_W", "CableRobot"),
    "cdpr_drake.planning.timing": ("TimingLimits", "time_optimal"),
}
"""The names the package exports, by module. They are imported on first use, so that ``import cdpr_drake``
(and the command line, which installs its signal handlers first) does not wait ~2 s for numba and Drake."""

_MODULE_OF = {name: module for module, names in _LAZY.items() for name in names}


def __getattr__(name: str) -> Any:
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'cdpr_drake' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_MODULE_OF])


__all__ = [
    "GRAVITY_W",
    "CableRobot",
    "CdprError",
    "FKBatchResult",
    "FKResult",
    "KinematicsError",
    "RobotFileError",
    "RobotModelError",
    "TimingLimits",
    "forward_kinematics",
    "inverse_kinematics",
    "jacobian",
    "pose_from_rigid_transform",
    "pose_velocity",
    "rigid_transform_from_pose",
    "structure_matrix",
    "time_optimal",
]

"""cdpr-drake: cable-driven parallel robots in Drake.

The mathematics (model, kinematics, statics, workspace, trajectories,
calibration, construction planning) lives in this package and never builds a
Diagram; :mod:`cdpr_drake.systems` wraps it as Drake LeafSystems and
:mod:`cdpr_drake.diagrams` wires those into the simulation station, and
:mod:`cdpr_drake.jobs` holds what each ``cdpr-drake`` command does.
"""

from cdpr_drake.errors import CdprError, KinematicsError, RobotFileError, RobotModelError
from cdpr_drake.kinematics import (
    FKBatchResult,
    FKResult,
    forward_kinematics,
    inverse_kinematics,
    jacobian,
    pose_velocity,
    structure_matrix,
)
from cdpr_drake.pose import pose_from_rigid_transform, rigid_transform_from_pose
from cdpr_drake.robot import GRAVITY_W, CableRobot

__version__ = "0.1.0"


__all__ = [
    "GRAVITY_W",
    "CableRobot",
    "CdprError",
    "FKBatchResult",
    "FKResult",
    "KinematicsError",
    "RobotFileError",
    "RobotModelError",
    "forward_kinematics",
    "inverse_kinematics",
    "jacobian",
    "pose_from_rigid_transform",
    "pose_velocity",
    "rigid_transform_from_pose",
    "structure_matrix",
]

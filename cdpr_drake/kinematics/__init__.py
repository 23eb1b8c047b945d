"""Kinematics: the platform's pose, inverse, velocity and forward kinematics, conditioning.

  * :mod:`~cdpr_drake.kinematics.pose`: poses [p_WPo; rpy], rotations, RigidTransforms;
  * :mod:`~cdpr_drake.kinematics.loop_closure`: IK by vector loop closure (paper eq. 1), the
    Jacobian (eq. 2), FK by Levenberg-Marquardt (eq. 3) with Pott's box, pose tracking;
  * :mod:`~cdpr_drake.kinematics.conditioning`: how well the cables resist each motion;
  * ``_kernels``: their compiled inner loops (numba), private to the mathematics.

The names of :mod:`~cdpr_drake.kinematics.loop_closure` are re-exported here.
"""

from cdpr_drake.kinematics.loop_closure import (
    FK_MAX_STARTS,
    MAX_LENGTH,
    FKBatchResult,
    FKResult,
    PoseTracker,
    fk_tolerance,
    forward_kinematics,
    frame_diagonal,
    home_lengths,
    inverse_kinematics,
    jacobian,
    pose_velocity,
    structure_matrix,
    track_pose,
)

__all__ = [
    "FKBatchResult",
    "FKResult",
    "FK_MAX_STARTS",
    "MAX_LENGTH",
    "PoseTracker",
    "fk_tolerance",
    "forward_kinematics",
    "frame_diagonal",
    "home_lengths",
    "inverse_kinematics",
    "jacobian",
    "pose_velocity",
    "structure_matrix",
    "track_pose",
]

"""PlatformPose: the platform's true pose [p_WPo; rpy] from the plant's state."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from cdpr_drake.cables.winch_law import PLATFORM_STATE_SIZE
from cdpr_drake.kinematics.pose import quaternion_wxyz_to_rpy


class PlatformPose(LeafSystem):
    """Input port plant_state (13); output port platform_pose (6): [x, y, z, roll, pitch, yaw] (m, rad)."""

    def __init__(self) -> None:
        super().__init__()
        self._state_port = self.DeclareVectorInputPort("plant_state", PLATFORM_STATE_SIZE)
        self.DeclareVectorOutputPort("platform_pose", 6, self._calc)

    def _calc(self, context, output: BasicVector) -> None:
        x = self._state_port.Eval(context)
        output.SetFromVector(np.r_[x[4:7], quaternion_wxyz_to_rpy(x[None, :4])[0]])

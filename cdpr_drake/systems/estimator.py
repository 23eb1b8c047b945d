"""ForwardKinematicsEstimator: the platform pose from measured cable lengths (paper eq. 3)."""

from __future__ import annotations

from pydrake.systems.framework import LeafSystem

from cdpr_drake._kernels import fk_solve
from cdpr_drake.robot import CableRobot


class ForwardKinematicsEstimator(LeafSystem):
    """Levenberg-Marquardt FK every ``period`` s, warm-started from its last estimate.

    The measured (unstretched) lengths are corrected by the planned stretch
    f l / EA before the solve.

    Input ports:
        cable_lengths (n): measured unstretched lengths (m).
        feedforward_tensions (n): planned tensions (N).
    Output port:
        estimated_pose (6): [p_WPo; rpy], held between updates.
    """

    def __init__(self, robot: CableRobot, period: float) -> None:
        super().__init__()
        n = robot.n_cables
        self._robot = robot
        self._args = (robot.frame_anchors, robot.platform_anchors, robot.pulley_radii, robot.pulley_axes)
        self._lengths_port = self.DeclareVectorInputPort("cable_lengths", n)
        self._ff_port = self.DeclareVectorInputPort("feedforward_tensions", n)
        self._pose_index = self.DeclareDiscreteState(6)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("estimated_pose", self._pose_index)

    def _update(self, context, discrete_state) -> None:
        l0 = self._lengths_port.Eval(context)
        f = self._ff_port.Eval(context)
        lengths = l0 * (1 + f / self._robot.cable_EA)  # l = l0 + f l0 / EA
        guess = context.get_discrete_state(self._pose_index).get_value()
        out = discrete_state.get_mutable_vector(self._pose_index).get_mutable_value()
        # The compiled solver directly: the inputs are the simulation's own, already valid.
        fk_solve(*self._args, lengths, guess, 50, 1e-11, out)

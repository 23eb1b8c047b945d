"""ForwardKinematicsEstimator: the platform pose from measured cable lengths (paper eq. 3)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from cdpr_drake._kernels import fk_batch
from cdpr_drake.kinematics import FK_MAX_STARTS, frame_diagonal
from cdpr_drake.robot import CableRobot

_STEP_TOL = 1e-11  # m or rad: a warm solve stops once its step is this small
_MAX_ITERATIONS = 50


class ForwardKinematicsEstimator(LeafSystem):
    """Levenberg-Marquardt FK every ``period`` s, warm-started from its last estimate.

    The measured (unstretched) lengths are corrected by the planned stretch
    f l / EA before the solve. Measured lengths are never exactly consistent
    (encoder quantisation, the stretch of tensions that differ from the
    planned ones), so a warm solve counts as on the right branch when its RMS
    length residual is within ``consistency_tolerance``; above it the solve
    is redone by the global cold search (which never stays on a mirrored or
    other wrong branch) and the better fit kept, and ``cold_restarts`` counts it.

    Args:
        robot: the robot.
        period: the update period (s).
        consistency_tolerance: RMS length residual (m) above which a warm solve
            is redone globally; default 1e-3 of the frame's diagonal (0.9 mm on
            the seed robot), far above the measurement's inconsistency (about
            10 um) and far below a wrong branch's (centimetres).

    Input ports:
        cable_lengths (n): measured unstretched lengths (m).
        feedforward_tensions (n): planned tensions (N).
    Output ports:
        estimated_pose (6): [p_WPo; rpy], held between updates.
        cold_restarts (1): warm solves redone by the global search so far.
    State:
        discrete group 0, the estimate (6); group 1, the restart count (1).
    """

    def __init__(self, robot: CableRobot, period: float, consistency_tolerance: float | None = None) -> None:
        super().__init__()
        n = robot.n_cables
        self._robot = robot
        self._args = (robot.frame_anchors, robot.platform_anchors, robot.pulley_radii, robot.pulley_axes)
        self._rpy_home = np.ascontiguousarray(robot.home_pose[3:])
        self._z_top = float(robot.frame_anchors[:, 2].max())
        self._tol = 1e-3 * frame_diagonal(robot) if consistency_tolerance is None else float(consistency_tolerance)
        self._lengths_port = self.DeclareVectorInputPort("cable_lengths", n)
        self._ff_port = self.DeclareVectorInputPort("feedforward_tensions", n)
        self._pose_index = self.DeclareDiscreteState(6)
        self._restarts_index = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("estimated_pose", self._pose_index)
        self.DeclareStateOutputPort("cold_restarts", self._restarts_index)

    def _update(self, context, discrete_state) -> None:
        l0 = self._lengths_port.Eval(context)
        f = self._ff_port.Eval(context)
        lengths = (l0 * (1 + f / self._robot.cable_EA))[None]  # l = l0 + f l0 / EA
        guess = context.get_discrete_state(self._pose_index).get_value()[None]
        out = discrete_state.get_mutable_vector(self._pose_index).get_mutable_value()
        status, iters, res, starts = (np.empty(1, np.int64), np.empty(1, np.int64), np.empty(1), np.empty(1, np.int64))
        pose = np.empty((1, 6))
        # The compiled solver directly: the inputs are the simulation's own, already valid.
        fk_batch(
            *self._args,
            lengths,
            guess,
            False,
            False,
            True,
            self._rpy_home,
            self._z_top,
            FK_MAX_STARTS,
            _MAX_ITERATIONS,
            _STEP_TOL,
            self._tol,
            pose,
            status,
            iters,
            res,
            starts,
        )
        out[:] = pose[0]
        restarts = context.get_discrete_state(self._restarts_index).get_value()[0] + (starts[0] > 1)
        discrete_state.get_mutable_vector(self._restarts_index).SetAtIndex(0, restarts)

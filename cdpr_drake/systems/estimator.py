"""ForwardKinematicsEstimator: the platform pose from measured cable lengths (paper eq. 3)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from cdpr_drake.cables.winch_law import stretched_length
from cdpr_drake.kinematics.loop_closure import PoseTracker, frame_diagonal, track_pose
from cdpr_drake.model.robot import CableRobot


class ForwardKinematicsEstimator(LeafSystem):
    """Levenberg-Marquardt FK every ``period`` s, warm-started from its last estimate.

    The measured (unstretched) lengths are stretched by the planned tensions
    (:func:`cdpr_drake.cables.winch_law.stretched_length`, the exact law, nominal EA)
    before the solve. Measured lengths are never exactly consistent (encoder
    quantisation, the stretch of tensions that differ from the planned ones),
    so a warm solve counts as on the right branch when its RMS length residual
    is within ``consistency_tolerance``; above it the solve is redone by the
    global cold search (which never stays on a mirrored or other wrong branch)
    and the better fit kept, and ``cold_restarts`` counts it.

    Args:
        robot: the robot.
        period: the update period (s).
        pose0: (6,) the default estimate (the start pose).
        default_tensions: (n,) the tensions (N) used while ``feedforward_tensions`` is unconnected
            (default: none, the input must be connected).
        consistency_tolerance: RMS length residual (m) above which a warm solve
            is redone globally; default 1e-3 of the frame's diagonal (0.9 mm on
            the seed robot), far above the measurement's inconsistency (about
            10 um) and far below a wrong branch's (centimetres).

    Input ports:
        cable_lengths (n): measured unstretched lengths (m).
        feedforward_tensions (n): planned tensions (N); may stay unconnected with ``default_tensions``.
    Output ports:
        estimated_pose (6): [p_WPo; rpy], held between updates.
        cold_restarts (1): warm solves redone by the global search so far.
    State: discrete groups ``estimated_pose`` (6) and ``cold_restarts`` (1).
    """

    def __init__(
        self,
        robot: CableRobot,
        period: float,
        pose0: np.ndarray,
        default_tensions: np.ndarray | None = None,
        consistency_tolerance: float | None = None,
    ) -> None:
        super().__init__()
        n = robot.n_cables
        self._robot = robot
        tol = 1e-3 * frame_diagonal(robot) if consistency_tolerance is None else float(consistency_tolerance)
        self._tracker = PoseTracker.of(robot, tol)
        self._EA = np.ascontiguousarray(robot.cable_EA, dtype=float)
        self._default_tensions = None if default_tensions is None else np.asarray(default_tensions, float)
        self._lengths_port = self.DeclareVectorInputPort("cable_lengths", n)
        self._ff_port = self.DeclareVectorInputPort("feedforward_tensions", n)
        self._pose_index = self.DeclareDiscreteState(np.asarray(pose0, float))
        self._restarts_index = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("estimated_pose", self._pose_index)
        self.DeclareStateOutputPort("cold_restarts", self._restarts_index)

    def _update(self, context, discrete_state) -> None:
        l0 = self._lengths_port.Eval(context)
        port = self._ff_port
        tensions = port.Eval(context) if self._default_tensions is None or port.HasValue(context) else None
        lengths = stretched_length(l0, self._default_tensions if tensions is None else tensions, self._EA)
        guess = context.get_discrete_state(self._pose_index).get_value()
        pose, restarted = track_pose(self._tracker, lengths, guess)
        discrete_state.set_value(self._pose_index, pose)
        if restarted:
            restarts = context.get_discrete_state(self._restarts_index).get_value()[0] + 1
            discrete_state.set_value(self._restarts_index, [restarts])

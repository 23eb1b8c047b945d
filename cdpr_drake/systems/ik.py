"""The paper's "MATLAB Code" block: the plan turned into cable lengths and spool angles."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from cdpr_drake import _kernels as K
from cdpr_drake.robot import CableRobot


class _SpoolReference(LeafSystem):
    """Shared part: desired cable lengths -> desired spool state, stretch-compensated.

    The spool must pay out the unstretched length l0 = l - f / k (k = EA / l,
    the nominal stiffness, f the planned tension), so theta = (L_ref - l0) / rho
    and theta_dot = -l_dot / rho.
    """

    def __init__(self, robot: CableRobot, L_ref: np.ndarray) -> None:
        super().__init__()
        self._robot = robot
        self._n = robot.n_cables
        self._L_ref = np.asarray(L_ref, float)
        self._rho = robot.spool_radius
        self._EA = robot.cable_EA
        self._ff_port = self.DeclareVectorInputPort("feedforward_tensions", self._n)
        self._l = np.empty(self._n)
        self._ldot = np.empty(self._n)
        self._out = np.empty(2 * self._n)
        # theta = (L_ref - l (1 - f / EA)) / rho, theta_dot = -l_dot / rho
        self._inv_rho = 1.0 / self._rho
        self._inv_EA = 1.0 / self._EA

    def _lengths(self, context) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _calc_lengths(self, context, output: BasicVector) -> None:
        l, ldot = self._lengths(context)
        n = self._n
        self._out[:n] = l
        self._out[n:] = ldot
        output.SetFromVector(self._out)

    def _calc_spool(self, context, output: BasicVector) -> None:
        l, ldot = self._lengths(context)
        f = self._ff_port.Eval(context)
        n = self._n
        self._out[:n] = (self._L_ref - l * (1.0 - f * self._inv_EA)) * self._inv_rho
        self._out[n:] = -ldot * self._inv_rho
        output.SetFromVector(self._out)


class InverseKinematicsSystem(_SpoolReference):
    """IK of a pose plan (paper eq. 1) with cable rates (eq. 2).

    Input ports:
        pose_trajectory (12): [pose; pose_dot], pose = [p_WPo; rpy], from a TrajectorySource.
        feedforward_tensions (n): planned tensions (N), for the stretch compensation.
    Output ports:
        cable_lengths (2n): [l; l_dot] (m, m/s).
        spool_state (2n): desired [theta; theta_dot] of the spools (rad, rad/s).
        desired_pose (6): the planned pose.
    """

    def __init__(self, robot: CableRobot, L_ref: np.ndarray) -> None:
        super().__init__(robot, L_ref)
        n = self._n
        self._pose_port = self.DeclareVectorInputPort("pose_trajectory", 12)
        self.DeclareVectorOutputPort("cable_lengths", 2 * n, self._calc_lengths)
        self.DeclareVectorOutputPort("spool_state", 2 * n, self._calc_spool)
        self.DeclareVectorOutputPort("desired_pose", 6, self._calc_pose)
        self._args = (robot.frame_anchors, robot.platform_anchors, robot.pulley_radii, robot.pulley_axes)

    def _lengths(self, context) -> tuple[np.ndarray, np.ndarray]:
        x = self._pose_port.Eval(context)
        K.ik_with_rates(*self._args, x[:6], x[6:], self._l, self._ldot)
        return self._l, self._ldot

    def _calc_spool(self, context, output: BasicVector) -> None:
        # The hot path (once per control step): one compiled call.
        x = self._pose_port.Eval(context)
        K.spool_reference(
            *self._args,
            x[:6],
            x[6:],
            self._L_ref,
            self._inv_rho,
            self._inv_EA,
            self._ff_port.Eval(context),
            self._l,
            self._ldot,
            self._out,
        )
        output.SetFromVector(self._out)

    def _calc_pose(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._pose_port.Eval(context)[:6])


class CableSpaceReference(_SpoolReference):
    """A cable-length plan (the paper's cable-space cubics) passed to the spools.

    Input ports:
        cable_trajectory (2n): [l; l_dot] from a TrajectorySource.
        feedforward_tensions (n).
    Output ports: cable_lengths (2n), spool_state (2n) as :class:`InverseKinematicsSystem`.
    """

    def __init__(self, robot: CableRobot, L_ref: np.ndarray) -> None:
        super().__init__(robot, L_ref)
        n = self._n
        self._traj_port = self.DeclareVectorInputPort("cable_trajectory", 2 * n)
        self.DeclareVectorOutputPort("cable_lengths", 2 * n, self._calc_lengths)
        self.DeclareVectorOutputPort("spool_state", 2 * n, self._calc_spool)

    def _lengths(self, context) -> tuple[np.ndarray, np.ndarray]:
        x = self._traj_port.Eval(context)
        return x[: self._n], x[self._n :]

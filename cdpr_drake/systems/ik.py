"""The paper's "MATLAB Code" block: the plan turned into desired spool angles."""

from __future__ import annotations

from pydrake.systems.framework import BasicVector, LeafSystem

from cdpr_drake.cables.winch_law import WinchModel, length_references, pack, spool_reference_packed


class InverseKinematicsSystem(LeafSystem):
    """IK of a pose plan (paper eq. 1) with cable rates (eq. 2), stretch-compensated.

    The spools pay out the nominal model's unstretched length under the planned
    tensions (:func:`cdpr_drake.cables.winch_law.nominal_unstretched_length`).

    Args:
        model: the controller's (nominal) winch model.
        corrected: adds the ``length_correction`` input (the catenary nominal model's).

    Input ports:
        desired_pose (12): [pose; pose_dot], pose = [p_WPo; rpy], from a TrajectorySource.
        feedforward_tensions (n): planned tensions (N), for the stretch compensation.
        length_correction (n): added to the unstretched lengths paid out (m): the sag's
            (:class:`cdpr_drake.planning.feedforward.FeedforwardPlan`); only with ``corrected``.
    Output ports:
        spool_state (2n): desired [theta; theta_dot] of the spools (rad, rad/s).
        planned_pose (6): the plan's pose [p_WPo; rpy] at the tick (what a task-space controller linearises at).
    """

    def __init__(self, model: WinchModel, corrected: bool = False) -> None:
        super().__init__()
        n = model.n
        self._model = model
        self._P = pack(model)
        self._pose_port = self.DeclareVectorInputPort("desired_pose", 12)
        self._ff_port = self.DeclareVectorInputPort("feedforward_tensions", n)
        self._correction_port = self.DeclareVectorInputPort("length_correction", n) if corrected else None
        inputs = {self.all_input_ports_ticket()}  # not the time or the state: one evaluation per plan sample
        self.DeclareVectorOutputPort("spool_state", 2 * n, self._calc_spool, prerequisites_of_calc=inputs)
        self.DeclareVectorOutputPort("planned_pose", 6, self._calc_pose, prerequisites_of_calc=inputs)

    def _calc_spool(self, context, output: BasicVector) -> None:
        # Once a control tick: each input read once, one compiled call on plain arrays, the output in place.
        out = output.get_mutable_value()
        spool_reference_packed(self._P, self._pose_port.Eval(context), self._ff_port.Eval(context), out)
        if self._correction_port is not None:
            out[: self._model.n] -= self._correction_port.Eval(context) / self._model.rho

    def _calc_pose(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._pose_port.Eval(context)[:6])


class CableSpaceReference(LeafSystem):
    """A cable-length plan (the paper's cable-space cubics) passed to the spools, stretch-compensated.

    Input ports:
        desired_cable_lengths (2n): [l; l_dot] from a TrajectorySource.
        feedforward_tensions (n).
        length_correction (n): only with ``corrected``, as :class:`InverseKinematicsSystem`.
    Output port: spool_state (2n), as :class:`InverseKinematicsSystem`.
    """

    def __init__(self, model: WinchModel, corrected: bool = False) -> None:
        super().__init__()
        n = model.n
        self._model, self._n = model, n
        self._P = pack(model)
        self._traj_port = self.DeclareVectorInputPort("desired_cable_lengths", 2 * n)
        self._ff_port = self.DeclareVectorInputPort("feedforward_tensions", n)
        self._correction_port = self.DeclareVectorInputPort("length_correction", n) if corrected else None
        inputs = {self.all_input_ports_ticket()}
        self.DeclareVectorOutputPort("spool_state", 2 * n, self._calc_spool, prerequisites_of_calc=inputs)

    def _calc_spool(self, context, output: BasicVector) -> None:
        n = self._n
        x = self._traj_port.Eval(context)
        f = self._ff_port.Eval(context)
        length_references(self._P, x[None], f[None], output.get_mutable_value()[None])
        if self._correction_port is not None:
            output.get_mutable_value()[:n] -= self._correction_port.Eval(context) / self._model.rho

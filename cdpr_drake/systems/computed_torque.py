"""ComputedTorqueController: the task-space computed-torque law as a system.

The law is in :mod:`cdpr_drake.control.computed_torque`.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import Value
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from cdpr_drake.control.computed_torque import TaskGains, error_map
from cdpr_drake.kinematics.loop_closure import jacobian
from cdpr_drake.model.robot import CableRobot


class ComputedTorqueController(LeafSystem):
    """The wrench of a task-space PID on the pose error through the platform's inertia, as cable tensions,
    on an inner cable-space PD.

    The law is :mod:`cdpr_drake.control.computed_torque`'s. The pose error's integral is
    state, stepped every ``control_period``; the torque is computed from the
    inputs when the drivers latch it.

    Input ports (the PID's, so the station wires either):
        desired_spool_state (2n): the stretch-compensated [theta_d; theta_dot_d] (rad, rad/s).
        measured_spool_state (2n): the encoders' [theta_m; omega_m].
        feedforward_torque (n): the feed-forward's torques tau_ff (N m).
        feedforward_tensions (n): its tensions f_ff (N).
        planned_pose (6): the plan's pose, where J and M are evaluated.
    Output port:
        spool_torque (n): the command (N m), before the drivers' limit.
    State: the integral of e_x (6) (m s, rad s), stepped from the encoders' sample and the plan of the
    tick it was taken at, and that plan's spool angles (n; default ``theta0``, rad). Cache: the error maps
    (P, G) at the planned pose.
    """

    def __init__(
        self, robot: CableRobot, gains: TaskGains, control_period: float, theta0: np.ndarray | None = None
    ) -> None:
        super().__init__()
        n = robot.n_cables
        self._robot = robot
        self._gains = gains
        self._rho = np.asarray(robot.spool_radius, float)
        self._f_min, self._f_max = np.asarray(robot.f_min, float), np.asarray(robot.f_max, float)
        self._desired = self.DeclareVectorInputPort("desired_spool_state", 2 * n)
        self._measured = self.DeclareVectorInputPort("measured_spool_state", 2 * n)
        self._tau_ff = self.DeclareVectorInputPort("feedforward_torque", n)
        self._f_ff = self.DeclareVectorInputPort("feedforward_tensions", n)
        self._pose = self.DeclareVectorInputPort("planned_pose", 6)
        self._integral = self.DeclareDiscreteState(6)
        # The plan's spool angles at the last tick (default theta0: the loop starts at rest there). The
        # encoders' sample read at a tick was taken at the tick before, so the integral compares it with the
        # plan of that tick, as the PID's does: against the current plan it integrated a sample's travel.
        self._last = self.DeclareDiscreteState(np.zeros(n) if theta0 is None else np.asarray(theta0, float))
        J = jacobian(robot, robot.home_pose)
        self._scale = float(np.linalg.eigvalsh(J.T @ J)[-1])  # J's largest singular value squared, at home
        # (P, G) at the planned pose, shared by the update and the output (one Jacobian a control step)
        self._maps = self.DeclareCacheEntry(
            "error_maps",
            ValueProducer(allocate=Value[object]((None, None)).Clone, calc=self._calc_maps),
            {self.input_port_ticket(self._pose.get_index())},
        )
        self.DeclareVectorOutputPort("spool_torque", n, self._calc_torque)
        self._h = float(control_period)
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)

    def _calc_maps(self, context, value) -> None:
        value.set_value(error_map(self._robot, self._pose.Eval(context), self._gains.regularization, scale=self._scale))

    def _errors(self, context) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        P, G = self._maps.Eval(context)
        n = self._robot.n_cables
        d, m = self._desired.Eval(context), self._measured.Eval(context)
        return P @ (m[:n] - d[:n]), P @ (m[n:] - d[n:]), G

    def _update(self, context, discrete_state) -> None:
        P, _ = self._maps.Eval(context)
        n = self._robot.n_cables
        measured = self._measured.Eval(context)[:n]
        last = context.get_discrete_state(self._last).get_value()
        value = discrete_state.get_mutable_vector(self._integral).get_mutable_value()
        value += self._h * (P @ (measured - last))
        discrete_state.get_mutable_vector(self._last).SetFromVector(self._desired.Eval(context)[:n])

    def _calc_torque(self, context, output: BasicVector) -> None:
        e_x, e_v, G = self._errors(context)
        g = self._gains
        z = context.get_discrete_state(self._integral).get_value()
        da = -(g.kp * e_x + g.kd * e_v + g.ki * z)
        f_ff = self._f_ff.Eval(context)
        f = np.clip(f_ff + (G @ da) / self._rho, self._f_min, self._f_max)
        n = self._robot.n_cables
        d, m = self._desired.Eval(context), self._measured.Eval(context)
        output.SetFromVector(
            self._tau_ff.Eval(context)
            + self._rho * (f - f_ff)
            + g.inner_kp * (d[:n] - m[:n])
            + g.inner_kd * (d[n:] - m[n:])
        )

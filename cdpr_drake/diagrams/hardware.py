"""The station's hardware interface over LCM, and a driver simulator that answers it.

The interface (:func:`make_station_interface`; ``build_diagram(..., hardware=True)`` uses it) has the
station's command port and its measured outputs; it publishes the command and subscribes to the
winch drivers' status:

| channel (default)   | message (cdpr_drake/lcmtypes)  | from -> to           | content                        |
|---------------------|--------------------------------|----------------------|--------------------------------|
| ``CDPR_COMMAND``    | ``cdpr_command_t``             | controller -> drives | spool_torque (n; N m)          |
| ``CDPR_STATUS``     | ``cdpr_status_t``              | drives -> controller | spool_angle, spool_velocity,   |
|                     |                                |                      | spool_torque (n each)          |

The command is published every control period; a real driver latches the
latest command at its own control tick, clips it to its limit and answers with
one status per tick (the encoders' angle, their filtered speed and the torque
it applies). :func:`make_driver_simulator` is that driver, played by the
simulated station: the loop runs against it over ``memq://`` in one process
(:func:`cdpr_drake.diagrams.lcm_loop.run_over_lcm`), exactly as it would against the drives over UDP multicast.

Ports of the interface: input ``spool_torque`` (n), and ``feedforward_tensions`` (n) with the
estimator; outputs ``measured_spool_state`` (2n), ``cable_lengths`` (n), ``spool_torques`` (n),
``command_timed_out`` (1: the drivers' status says they stopped hearing commands) and, with the
estimator, ``estimated_pose`` (6). A real robot has no ``plant_state`` or ``cable_tensions``.

Command timeout: when no new command arrives for ``command_timeout_periods`` control periods (a
setting, default 20), the drivers stop using the last torque, command the holding torques of the static
tensions at the pose their encoders measure then (the model has no brake), and say so in every status
(``command_timed_out``) until commands come again. The driver simulator does this; a real driver must.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import BasicVector, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.lcm import LcmInterfaceSystem, LcmPublisherSystem, LcmSubscriberSystem

from cdpr_drake.common.errors import CdprError
from cdpr_drake.diagrams.station import STATION_OUTPUTS, make_station, rest_state, station_settings
from cdpr_drake.kinematics.loop_closure import forward_kinematics, home_lengths
from cdpr_drake.lcmtypes import cdpr_command_t, cdpr_status_t
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.planning.feedforward import static_tensions
from cdpr_drake.settings.simulation import SimulationConfig
from cdpr_drake.systems import ForwardKinematicsEstimator

COMMAND_CHANNEL = "CDPR_COMMAND"
STATUS_CHANNEL = "CDPR_STATUS"
STATUS_OFFSET = 0.05
"""The drivers answer 0.05 of a control period after their tick (the tick's encoder sample and torque)."""
COMMAND_OFFSET = 0.95
"""The interface publishes its command 0.95 of a period after the tick, from the tick's status: the drivers
latch it at the next tick, one sample after the encoders were read, as in the simulated station. (At 0.25 and
0.75 the driver simulator's loop lost its cables on the default move, docs/simulation.md.)"""


class CommandSender(LeafSystem):
    """Input spool_torque (n) -> output command (abstract ``cdpr_command_t``)."""

    def __init__(self, n: int) -> None:
        super().__init__()
        self._n = n
        self._torque = self.DeclareVectorInputPort("spool_torque", n)
        self.DeclareAbstractOutputPort("command", lambda: AbstractValue.Make(cdpr_command_t()), self._calc)

    def _calc(self, context, output) -> None:
        msg = cdpr_command_t()
        msg.utime = int(round(context.get_time() * 1e6))
        msg.num_cables = self._n
        msg.spool_torque = [float(v) for v in self._torque.Eval(context)]
        output.set_value(msg)


class CommandReceiver(LeafSystem):
    """Inputs command (abstract ``cdpr_command_t``), measured_spool_state (2n) -> outputs spool_torque (n),
    command_timed_out (1).

    The torque is the latest command's (``default`` until the first). At each driver tick (every
    ``period`` s) the receiver notes whether a new command (a new ``utime``) came; when none has come for
    ``timeout`` s, it stops using the last one and commands ``hold(theta)``, the holding torques of the
    static tensions at the pose the encoders measure then (the model has no brake), until commands come
    again. ``command_timed_out`` is 1 while it holds.
    """

    def __init__(
        self,
        n: int,
        default: np.ndarray,
        period: float,
        timeout: float,
        hold: Callable[[np.ndarray], np.ndarray],
    ) -> None:
        super().__init__()
        self._n, self._default = n, np.asarray(default, float)
        self._timeout, self._hold = float(timeout), hold
        self._msg = self.DeclareAbstractInputPort("command", AbstractValue.Make(cdpr_command_t()))
        self._spools = self.DeclareVectorInputPort("measured_spool_state", 2 * n)
        # [last utime seen, the time it was seen (s), timed out (0/1), the holding torques (n)]
        self._state = self.DeclareDiscreteState(np.r_[-1.0, 0.0, 0.0, self._default])
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "spool_torque", n, self._calc, prerequisites_of_calc={self.xd_ticket(), self._msg.ticket()}
        )
        self.DeclareVectorOutputPort("command_timed_out", 1, self._calc_timed_out, {self.xd_ticket()})

    def _command(self, context):
        msg = self._msg.Eval(context)
        if msg.num_cables not in (0, self._n):
            raise ValueError(f"{COMMAND_CHANNEL}: a command for {msg.num_cables} cables, the robot has {self._n}")
        return msg

    def _update(self, context, discrete_state) -> None:
        x = context.get_discrete_state(self._state).get_value().copy()
        msg, t = self._command(context), context.get_time()
        if msg.num_cables and msg.utime != x[0]:  # a new command: commands flow (again)
            x[0], x[1], x[2] = msg.utime, t, 0.0
        elif not x[2] and t - x[1] > self._timeout + 1e-9:
            theta = self._spools.Eval(context)[: self._n]
            x[2], x[3:] = 1.0, self._hold(theta)
        discrete_state.set_value(self._state, x)

    def _calc(self, context, output: BasicVector) -> None:
        x = context.get_discrete_state(self._state).get_value()
        if x[2]:
            output.SetFromVector(x[3:])
            return
        msg = self._command(context)
        output.SetFromVector(self._default if msg.num_cables == 0 else msg.spool_torque)

    def _calc_timed_out(self, context, output: BasicVector) -> None:
        output.SetFromVector([context.get_discrete_state(self._state).get_value()[2]])


def holding_torques_at_measured_pose(
    robot: CableRobot, config: SimulationConfig, L_ref: np.ndarray, fallback: np.ndarray
) -> Callable[[np.ndarray], np.ndarray]:
    """theta (n,) -> the holding torques (n,) of the static tensions at the pose FK finds from the encoders'
    lengths L_ref - rho theta; ``fallback`` when FK finds none or no tensions hold it."""

    def hold(theta: np.ndarray) -> np.ndarray:
        try:
            fk = forward_kinematics(robot, L_ref - robot.spool_radius * np.asarray(theta, float))
            f = static_tensions(robot, np.asarray(fk.pose, float)[None], float(config.tension_margin))[0]
        except CdprError:
            return np.asarray(fallback, float)
        return robot.spool_radius * f if np.all(np.isfinite(f)) else np.asarray(fallback, float)

    return hold


class StatusSender(LeafSystem):
    """Inputs measured_spool_state (2n), spool_torques (n) -> output status (abstract ``cdpr_status_t``)."""

    def __init__(self, n: int) -> None:
        super().__init__()
        self._n = n
        self._spools = self.DeclareVectorInputPort("measured_spool_state", 2 * n)
        self._torques = self.DeclareVectorInputPort("spool_torques", n)
        self._timed_out = self.DeclareVectorInputPort("command_timed_out", 1)
        self.DeclareAbstractOutputPort("status", lambda: AbstractValue.Make(cdpr_status_t()), self._calc)

    def _calc(self, context, output) -> None:
        n = self._n
        x = self._spools.Eval(context)
        msg = cdpr_status_t()
        msg.utime = int(round(context.get_time() * 1e6))
        msg.num_cables = n
        msg.spool_angle = [float(v) for v in x[:n]]
        msg.spool_velocity = [float(v) for v in x[n:]]
        msg.spool_torque = [float(v) for v in self._torques.Eval(context)]
        msg.command_timed_out = bool(self._timed_out.Eval(context)[0])
        output.set_value(msg)


class StatusReceiver(LeafSystem):
    """Input status (abstract ``cdpr_status_t``) -> measured_spool_state (2n), spool_torques (n),
    cable_lengths (n; L_ref - rho theta); the defaults (theta0 at rest, the holding torques) until the first."""

    def __init__(self, L_ref: np.ndarray, rho: np.ndarray, theta0: np.ndarray, torque0: np.ndarray) -> None:
        super().__init__()
        n = len(L_ref)
        self._n = n
        self._L_ref, self._rho = np.asarray(L_ref, float), np.asarray(rho, float)
        self._theta0, self._torque0 = np.asarray(theta0, float), np.asarray(torque0, float)
        self._msg = self.DeclareAbstractInputPort("status", AbstractValue.Make(cdpr_status_t()))
        self.DeclareVectorOutputPort("measured_spool_state", 2 * n, self._calc_spools)
        self.DeclareVectorOutputPort("spool_torques", n, self._calc_torques)
        self.DeclareVectorOutputPort("cable_lengths", n, self._calc_lengths)
        self.DeclareVectorOutputPort("command_timed_out", 1, self._calc_timed_out)

    def _status(self, context):
        msg = self._msg.Eval(context)
        if msg.num_cables == 0:
            return None
        if msg.num_cables != self._n:
            raise ValueError(f"{STATUS_CHANNEL}: a status of {msg.num_cables} cables, the robot has {self._n}")
        return msg

    def _calc_spools(self, context, output: BasicVector) -> None:
        msg = self._status(context)
        if msg is None:
            output.SetFromVector(np.r_[self._theta0, np.zeros(self._n)])
        else:
            output.SetFromVector(np.r_[msg.spool_angle, msg.spool_velocity])

    def _calc_torques(self, context, output: BasicVector) -> None:
        msg = self._status(context)
        output.SetFromVector(self._torque0 if msg is None else np.asarray(msg.spool_torque, float))

    def _calc_lengths(self, context, output: BasicVector) -> None:
        msg = self._status(context)
        theta = self._theta0 if msg is None else np.asarray(msg.spool_angle, float)
        output.SetFromVector(self._L_ref - self._rho * theta)

    def _calc_timed_out(self, context, output: BasicVector) -> None:
        msg = self._status(context)
        output.SetFromVector([0.0 if msg is None else float(msg.command_timed_out)])


def _holding(robot: CableRobot, config: SimulationConfig, pose0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(static tensions (n,), holding torques (n,)) at pose0."""
    f = static_tensions(robot, pose0[None], float(config.tension_margin))[0]
    return f, robot.spool_radius * f


INTERFACE_OUTPUTS = {
    **{name: STATION_OUTPUTS[name] for name in ("measured_spool_state", "cable_lengths", "spool_torques")},
    "command_timed_out": "1 while the drivers hold the static tensions for want of a new command, else 0 (1)",
    **{name: STATION_OUTPUTS[name] for name in ("estimated_pose", "estimator_cold_restarts")},
}
"""The hardware interface's output ports: the measured signals of :data:`STATION_OUTPUTS`, and the drivers'
command timeout (the estimator's two with ``estimator``)."""


def _publish(builder, bus, sender, name: str, channel: str, lcm_type, period: float, offset: float) -> None:
    """Adds an LcmPublisherSystem ``name`` of ``sender``'s message on ``channel`` every ``period`` s, at
    ``offset`` periods after each tick."""
    publisher = builder.AddNamedSystem(
        name, LcmPublisherSystem.Make(channel, lcm_type, bus, publish_period=period, publish_offset=offset * period)
    )
    builder.Connect(sender.get_output_port(), publisher.get_input_port())


def make_station_interface(
    robot: CableRobot,
    config: SimulationConfig | None = None,
    *,
    lcm: DrakeLcm | None = None,
    pose0: np.ndarray | None = None,
    theta0: np.ndarray | None = None,
    estimator: bool = True,
    command_channel: str = COMMAND_CHANNEL,
    status_channel: str = STATUS_CHANNEL,
) -> Diagram:
    """The Diagram ``cdpr_station`` that talks to the winch drivers over LCM (see the module docstring).

    ``config``: its "auto" settings are resolved at pose0. ``lcm``: the DrakeLcm
    (default: a new one on the environment's LCM_DEFAULT_URL); the command is published every
    ``config.number("control_period")``. pose0, theta0: the pose and the spools' angles the outputs report until the
    first status arrives (default: at rest at home).
    """
    pose0 = robot.home_pose if pose0 is None else np.asarray(pose0, float)
    config = station_settings(robot, config, pose0)
    lcm = lcm or DrakeLcm()
    n = robot.n_cables
    L_ref = home_lengths(robot)
    f0, tau0 = _holding(robot, config, pose0)
    b = DiagramBuilder()
    bus = b.AddNamedSystem("lcm", LcmInterfaceSystem(lcm))
    sender = b.AddNamedSystem("command_sender", CommandSender(n))
    _publish(
        b,
        bus,
        sender,
        "command_publisher",
        command_channel,
        cdpr_command_t,
        config.number("control_period"),
        COMMAND_OFFSET,
    )
    b.ExportInput(sender.get_input_port(), "spool_torque")
    subscriber = b.AddNamedSystem("status_subscriber", LcmSubscriberSystem.Make(status_channel, cdpr_status_t, bus))
    receiver = b.AddNamedSystem(
        "status_receiver",
        StatusReceiver(
            L_ref,
            robot.spool_radius,
            rest_state(robot, pose0, float(config.tension_margin), L_ref) if theta0 is None else theta0,
            tau0,
        ),
    )
    b.Connect(subscriber.get_output_port(), receiver.get_input_port())
    for name in ("measured_spool_state", "cable_lengths", "spool_torques", "command_timed_out"):
        b.ExportOutput(receiver.GetOutputPort(name), name)  # the first four of INTERFACE_OUTPUTS
    if estimator:
        fk = b.AddNamedSystem("estimator", ForwardKinematicsEstimator(robot, config.estimator_period, pose0, f0))
        b.Connect(receiver.GetOutputPort("cable_lengths"), fk.GetInputPort("cable_lengths"))
        b.ExportInput(fk.GetInputPort("feedforward_tensions"), "feedforward_tensions")
        b.ExportOutput(fk.GetOutputPort("estimated_pose"), "estimated_pose")
        b.ExportOutput(fk.GetOutputPort("cold_restarts"), "estimator_cold_restarts")
    diagram = b.Build()
    diagram.set_name("cdpr_station")
    return diagram


def make_driver_simulator(
    robot: CableRobot,
    config: SimulationConfig,
    lcm: DrakeLcm,
    *,
    pose0: np.ndarray | None = None,
    theta0: np.ndarray | None = None,
    command_channel: str = COMMAND_CHANNEL,
    status_channel: str = STATUS_CHANNEL,
) -> Diagram:
    """The winch drivers played by the simulated station: subscribes to the command, publishes the status
    every control period. Exports the station's outputs but the measured ones (``plant_state``, ...)."""
    pose0 = robot.home_pose if pose0 is None else np.asarray(pose0, float)
    n = robot.n_cables
    config = station_settings(robot, config, pose0)
    _, tau0 = _holding(robot, config, pose0)
    b = DiagramBuilder()
    bus = b.AddNamedSystem("lcm", LcmInterfaceSystem(lcm))
    station = b.AddSystem(make_station(robot, config, pose0=pose0, theta0=theta0, estimator=False))
    subscriber = b.AddNamedSystem("command_subscriber", LcmSubscriberSystem.Make(command_channel, cdpr_command_t, bus))
    hold = holding_torques_at_measured_pose(robot, config, home_lengths(robot), tau0)
    timeout = config.command_timeout_periods * config.number("control_period")
    receiver = b.AddNamedSystem(
        "command_receiver", CommandReceiver(n, tau0, config.number("control_period"), timeout, hold)
    )
    b.Connect(subscriber.get_output_port(), receiver.GetInputPort("command"))
    b.Connect(station.GetOutputPort("measured_spool_state"), receiver.GetInputPort("measured_spool_state"))
    b.Connect(receiver.GetOutputPort("spool_torque"), station.GetInputPort("spool_torque"))
    sender = b.AddNamedSystem("status_sender", StatusSender(n))
    b.Connect(station.GetOutputPort("measured_spool_state"), sender.GetInputPort("measured_spool_state"))
    b.Connect(station.GetOutputPort("spool_torques"), sender.GetInputPort("spool_torques"))
    b.Connect(receiver.GetOutputPort("command_timed_out"), sender.GetInputPort("command_timed_out"))
    b.ExportOutput(receiver.GetOutputPort("command_timed_out"), "command_timed_out")
    _publish(
        b,
        bus,
        sender,
        "status_publisher",
        status_channel,
        cdpr_status_t,
        config.number("control_period"),
        STATUS_OFFSET,
    )
    for name in ("plant_state", "platform_pose", "cable_tensions", "spool_state"):
        b.ExportOutput(station.GetOutputPort(name), name)
    diagram = b.Build()
    diagram.set_name("driver_simulator")
    return diagram


__all__ = [
    "INTERFACE_OUTPUTS",
    "COMMAND_CHANNEL",
    "STATUS_CHANNEL",
    "make_driver_simulator",
    "make_station_interface",
]

"""The controllers, each its own Diagram outside the station: the paper's IK + cable-space PID, and computed torque.

    desired_pose --> ik --> pid (a discrete AffineSystem: PID + feed-forward) --> torque_limit --> spool_torque
                             ^ measured_spool_state, feedforward_torque

| part (GetSubsystemByName) | kind                                          | paper's Simscape block |
|---------------------------|-----------------------------------------------|------------------------|
| ik                        | InverseKinematicsSystem / CableSpaceReference | MATLAB Code (cdprIK)   |
| pid_inputs, pid           | Multiplexer and a discrete AffineSystem (the  | Cable Controller       |
|                           | integral at the control period, the gains and |                        |
|                           | the feed-forward torque in its C and D)       |                        |
| torque_limit              | Saturation at the winches' torque limits      |                        |

The integral is a discrete state stepped every control period from the
error at the tick, exactly the sampled loop :mod:`cdpr_drake.control.design`
analyses; so the IK, which only the PID reads, is evaluated once per control
step (when the drivers latch the command), never at the plant's integrator steps.

Every controller's ports are named after the signals that feed them
(:data:`CONTROLLER_INPUTS`): :func:`cdpr_drake.diagrams.loop.build_diagram`
connects each input a controller declares to the reference's or the station's
output of the same name, so a user's controller (any System with a
``spool_torque`` output) declares just the inputs it reads.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder, System
from pydrake.systems.primitives import AffineSystem, Multiplexer, Saturation

from cdpr_drake.cables.winch_law import WinchModel
from cdpr_drake.common.errors import CdprError, ConfigError
from cdpr_drake.common.input_checks import short
from cdpr_drake.control.computed_torque import TaskGains
from cdpr_drake.diagrams.station import rest_state
from cdpr_drake.kinematics.loop_closure import home_lengths
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.settings.controllers import ControllerVariant, controller_variant, import_user_module
from cdpr_drake.settings.simulation import SimulationConfig
from cdpr_drake.systems import CableSpaceReference, InverseKinematicsSystem
from cdpr_drake.systems.computed_torque import ComputedTorqueController

CONTROLLER_INPUTS = {
    "desired_pose": "the reference's [pose; pose_dot] (12; m, rad, m/s, rad/s), pose = [p_WPo; rpy] (task-space plans)",
    "desired_cable_lengths": "the reference's [l; l_dot] (2n; m, m/s) (cable-space plans)",
    "feedforward_tensions": "the reference's planned tensions (n; N)",
    "feedforward_torque": "the reference's feed-forward motor torques (n; N m)",
    "length_correction": "the reference's sag correction of the unstretched lengths (n; m), catenary nominal model",
    "measured_spool_state": "the station's encoder [theta; theta_dot] (2n; rad, rad/s)",
    "desired_spool_state": "the reference's desired spool [theta; theta_dot] (2n; rad, rad/s), the IK sampled "
    "before the run (settings ik: precomputed; the PID then has no IK)",
}
"""The inputs the project's controllers declare (a user's may declare any reference or station output)."""

CONTROLLER_OUTPUT = "spool_torque"
"""Every controller's output: the torque command (n; N m) for the station's ``spool_torque``."""


def controller_factory(spec: str) -> Callable:
    """A user's controller factory named ``package.module:function``, called as function(robot, config) -> System.

    Raises ConfigError naming the spec for a malformed name, a missing module or function, and a module
    that fails at import (its error shown as the user's, not the project's).
    """
    module_name, _, name = spec.partition(":")
    if not module_name or not name or module_name.startswith("."):
        raise ConfigError(f"controller {short(spec)}: expected package.module:function, e.g. my_lab.control:make_pd")
    module = import_user_module(spec, module_name)
    factory = getattr(module, name, None)
    if isinstance(factory, ControllerVariant):
        raise ConfigError(
            f"controller {short(spec)}: is a ControllerVariant, not a factory of a System; name it in the settings "
            f"instead (a scenario's settings: {{controller: {spec}}}; simulate --controller {spec} without --scenario)"
        )
    if not callable(factory):
        raise ConfigError(f"controller {short(spec)}: {module_name} has no function {short(name)}")

    def made(robot: CableRobot, config: SimulationConfig) -> System:
        return factory(robot, config)

    made.__qualname__ = spec  # the loop's messages name the spec
    return made


def add_discrete_pid(
    builder: DiagramBuilder, kp: np.ndarray, ki: np.ndarray, kd: np.ndarray, period: float, theta0: np.ndarray
) -> tuple[Multiplexer, AffineSystem]:
    """Adds a per-cable PID on spool states plus a feed-forward, one discrete Drake ``AffineSystem`` of period T
    (named ``pid``) behind a Multiplexer of its inputs (``pid_inputs``); returns both.

    u = kp (theta_d - theta_m) + kd (theta_dot_d - theta_dot_m) + ki z + tau_ff, with the integral stepped
    every period, z[k+1] = z[k] + T (theta_d[k-1] - theta_m[k]). The encoders' sample theta_m[k] read at
    tick k was taken at tick k - 1 (the drivers' one sample of delay), so the integral compares it with
    the plan at that time: the error it drives to zero is the spools' true lag, and a moving plan leaves
    no offset of a sample's travel. The last plan sample is state too, kept as s = theta_d[k-1] - theta0
    so that the default state (zero) starts the loop at rest at the spools' start angles theta0.

    State x = [z; s] (2n), input w = [theta_d; theta_dot_d; theta_m; theta_dot_m; tau_ff] (5n):
    z+ = z + T s - T theta_m + T theta0,  s+ = theta_d - theta0,  y = [diag(ki) 0] x + D w,
    D = [diag(kp) diag(kd) -diag(kp) -diag(kd) I].

    The Multiplexer's inputs: 0 desired_state (2n), 1 measured_state (2n), 2 feedforward_torque (n); the
    AffineSystem's output: the command (n), before the torque limit.
    """
    kp, ki, kd, theta0 = (np.asarray(k, float) for k in (kp, ki, kd, theta0))
    n = kp.size
    eye, zero = np.eye(n), np.zeros((n, n))
    b = builder
    mux = b.AddNamedSystem("pid_inputs", Multiplexer([2 * n, 2 * n, n]))
    A = np.block([[eye, period * eye], [zero, zero]])
    B = np.block([[zero, zero, -period * eye, zero, zero], [eye, zero, zero, zero, zero]])
    f0 = np.r_[period * theta0, -theta0]
    C = np.block([[np.diag(ki), zero]])
    D = np.block([[np.diag(kp), np.diag(kd), -np.diag(kp), -np.diag(kd), eye]])
    law = b.AddNamedSystem("pid", AffineSystem(A, B, f0, C, D, np.zeros(n), period))
    b.Connect(mux.get_output_port(), law.get_input_port())
    return mux, law


def _start_angles(robot: CableRobot, config: SimulationConfig, theta0: np.ndarray | None) -> np.ndarray:
    """(n,) the spools' start angles a controller's state starts at rest at: ``theta0``, or at rest at home."""
    if theta0 is not None:
        return np.asarray(theta0, float)
    return rest_state(robot, robot.home_pose, float(config.number("tension_margin")), home_lengths(robot))


def _add_pid(b: DiagramBuilder, robot: CableRobot, config: SimulationConfig, theta0, sat) -> System:
    """The PID + feed-forward into ``sat``, its measured and feed-forward inputs exported; returns its input
    multiplexer, whose port 0 (the desired spool state) the caller connects."""
    kp, ki, kd = (np.asarray(config.per_cable(f"pid.{k}"), float) for k in ("kp", "ki", "kd"))
    theta0 = _start_angles(robot, config, theta0)
    mux, pid = add_discrete_pid(b, kp, ki, kd, config.number("control_period"), theta0)
    b.Connect(pid.get_output_port(), sat.get_input_port())
    b.ExportInput(mux.get_input_port(1), "measured_spool_state")
    b.ExportInput(mux.get_input_port(2), "feedforward_torque")
    return mux


def _add_ik(b: DiagramBuilder, robot: CableRobot, space: str, corrected: bool) -> System:
    """The IK (the paper's MATLAB Code block) with its plan, tension and correction inputs exported."""
    nominal = WinchModel.from_robot(robot, home_lengths(robot), coulomb=False)
    ik = b.AddNamedSystem(
        "ik",
        InverseKinematicsSystem(nominal, corrected) if space == "task" else CableSpaceReference(nominal, corrected),
    )
    plan = "desired_pose" if space == "task" else "desired_cable_lengths"
    b.ExportInput(ik.GetInputPort(plan), plan)
    b.ExportInput(ik.GetInputPort("feedforward_tensions"), "feedforward_tensions")
    if corrected:
        b.ExportInput(ik.GetInputPort("length_correction"), "length_correction")
    return ik


def _finish(b: DiagramBuilder, sat: System) -> Diagram:
    b.ExportOutput(sat.get_output_port(), CONTROLLER_OUTPUT)
    diagram = b.Build()
    diagram.set_name("cable_controller")
    return diagram


def make_pid_controller(
    robot: CableRobot,
    config: SimulationConfig,
    space: str = "task",
    corrected: bool = False,
    theta0: np.ndarray | None = None,
) -> Diagram:
    """The paper's IK + cable-space PID + feed-forward as the Diagram ``cable_controller`` (the module docstring).

    With ``ik: precomputed`` the reference brings the sampled IK (``desired_spool_state``): the PID alone.
    Arguments as :func:`make_cable_controller`.
    """
    b = DiagramBuilder()
    sat = b.AddNamedSystem("torque_limit", Saturation(-robot.torque_max, robot.torque_max))
    mux = _add_pid(b, robot, config, theta0, sat)
    if config.ik == "precomputed":
        b.ExportInput(mux.get_input_port(0), "desired_spool_state")
    else:
        b.Connect(_add_ik(b, robot, space, corrected).GetOutputPort("spool_state"), mux.get_input_port(0))
    return _finish(b, sat)


def make_computed_torque_controller(
    robot: CableRobot,
    config: SimulationConfig,
    space: str = "task",
    corrected: bool = False,
    theta0: np.ndarray | None = None,
) -> Diagram:
    """The task-space computed-torque controller (:mod:`cdpr_drake.control.computed_torque`) on the paper's IK,
    as the Diagram ``cable_controller``; task space only. Arguments as :func:`make_cable_controller`."""
    if space != "task":
        raise ConfigError("controller 'computed_torque': needs a task-space plan (the cable-space plan has no pose)")
    b = DiagramBuilder()
    sat = b.AddNamedSystem("torque_limit", Saturation(-robot.torque_max, robot.torque_max))
    ik = _add_ik(b, robot, space, corrected)
    ct = b.AddNamedSystem(
        "computed_torque",
        ComputedTorqueController(
            robot, TaskGains.from_config(config), config.number("control_period"), _start_angles(robot, config, theta0)
        ),
    )
    b.Connect(ik.GetOutputPort("spool_state"), ct.GetInputPort("desired_spool_state"))
    b.Connect(ik.GetOutputPort("planned_pose"), ct.GetInputPort("planned_pose"))
    b.Connect(ct.GetOutputPort("spool_torque"), sat.get_input_port())
    b.ExportInput(ct.GetInputPort("measured_spool_state"), "measured_spool_state")
    b.ExportInput(ct.GetInputPort("feedforward_torque"), "feedforward_torque")
    b.ConnectInput("feedforward_tensions", ct.GetInputPort("feedforward_tensions"))
    return _finish(b, sat)


def controller_builder(variant: ControllerVariant, key: str | None = None) -> Callable:
    """The Diagram builder of ``variant``: its function, or the ``module:function`` it names, imported.
    ``key``: its name in the registry, for the messages (default: its own name)."""
    label = short(key or variant.name)
    if callable(variant.builder):
        return variant.builder
    module_name, _, name = str(variant.builder).partition(":")
    try:
        builder = getattr(importlib.import_module(module_name), name)
    except (ImportError, AttributeError) as e:
        raise ConfigError(f"controller {label}: its builder {short(variant.builder)}: {e}") from None
    if not callable(builder):
        raise ConfigError(f"controller {label}: its builder {short(variant.builder)} is not a function")
    return builder


def make_cable_controller(
    robot: CableRobot,
    config: SimulationConfig,
    space: str = "task",
    corrected: bool = False,
    theta0: np.ndarray | None = None,
) -> System:
    """The controller of ``config.controller`` (its :class:`cdpr_drake.settings.controllers.ControllerVariant`'s
    builder) as the System ``cable_controller``.

    Args:
        robot: the nominal robot (the controller's model; its EA, no friction).
        config: resolved settings (:func:`cdpr_drake.settings.resolution.checked_loop`): gains one number per cable.
        space: "task" (input ``desired_pose``) or "cable" (``desired_cable_lengths``).
        corrected: add the ``length_correction`` input (the catenary nominal model's sag correction).
        theta0: (n,) the spools' start angles (rad) the PID's default state starts at rest at (default: at
            rest at the home pose, :func:`cdpr_drake.diagrams.station.rest_state`).

    Input ports: see :data:`CONTROLLER_INPUTS` (``desired_pose`` or ``desired_cable_lengths``,
    ``feedforward_tensions``, ``feedforward_torque``, ``measured_spool_state``, and ``length_correction``
    when corrected). Output port: ``spool_torque`` (n; N m), saturated at the winches' limits.
    """
    name = short(config.controller)
    variant = controller_variant(config.controller)
    if space not in ("task", "cable"):
        raise ConfigError(f"space {space!r}: must be 'task' or 'cable'")
    if space not in variant.spaces:
        wanted = " or ".join(variant.spaces)
        raise ConfigError(
            f"controller {name}: follows a {wanted}-space plan, not a {space}-space one (plan the move in {wanted} "
            f"space: a waypoint file's space: {variant.spaces[0]}, or --space {variant.spaces[0]})"
        )
    if config.ik == "precomputed" and not variant.precomputed_ik:
        raise ConfigError(
            f"controller {name}: takes no precomputed IK (ik: precomputed feeds the pid's spool reference); set "
            "ik: online"
        )
    try:
        system = controller_builder(variant, config.controller)(robot, config, space, corrected, theta0)
    except CdprError:
        raise
    except Exception as e:  # the variant's own code
        raise ConfigError(f"controller {name}: its builder failed: {type(e).__name__}: {str(e)[:200]}") from None
    if not isinstance(system, System):
        raise ConfigError(f"controller {name}: its builder returned {type(system).__name__}, not a System")
    if system.HasOutputPort(CONTROLLER_OUTPUT) and system.GetOutputPort(CONTROLLER_OUTPUT).size() != robot.n_cables:
        size = system.GetOutputPort(CONTROLLER_OUTPUT).size()
        raise ConfigError(
            f"controller {name}: its output {CONTROLLER_OUTPUT!r} has size {size}, for {robot.n_cables} cables"
        )
    if system.get_name() != "cable_controller":
        system.set_name("cable_controller")
    return system


__all__ = [
    "CONTROLLER_INPUTS",
    "CONTROLLER_OUTPUT",
    "add_discrete_pid",
    "controller_builder",
    "controller_factory",
    "make_cable_controller",
    "make_computed_torque_controller",
    "make_pid_controller",
]

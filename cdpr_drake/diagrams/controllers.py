"""The controllers, each its own Diagram outside the station: the paper's IK + cable-space PID, and computed torque.

    desired_pose --> ik --> pid (discrete, Drake primitives) --> + --> torque_limit --> spool_torque
                             ^ measured_spool_state              ^ feedforward_torque

| part (GetSubsystemByName) | kind                                          | paper's Simscape block |
|---------------------------|-----------------------------------------------|------------------------|
| ik                        | InverseKinematicsSystem / CableSpaceReference | MATLAB Code (cdprIK)   |
| pid                       | Diagram of Drake primitives: the PD gains on  | Cable Controller       |
|                           | the error, a DiscreteTimeIntegrator at the    |                        |
|                           | control period, the integral gains            |                        |
| torque_limit              | Saturation at the winches' torque limits      |                        |

The integral is a discrete state stepped every control period from the
error at the tick, exactly the sampled loop :mod:`cdpr_drake.control_design`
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
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, DiscreteTimeIntegrator, Gain, MatrixGain, Multiplexer, Saturation

from cdpr_drake.cable_model import WinchModel
from cdpr_drake.computed_torque import TaskGains
from cdpr_drake.errors import ConfigError
from cdpr_drake.kinematics import inverse_kinematics
from cdpr_drake.robot import CableRobot
from cdpr_drake.sim_config import SimulationConfig
from cdpr_drake.systems import CableSpaceReference, InverseKinematicsSystem
from cdpr_drake.systems.computed_torque import ComputedTorqueController
from cdpr_drake.validation import short

CONTROLLER_INPUTS = {
    "desired_pose": "the reference's [pose; pose_dot] (12; m, rad, m/s, rad/s), pose = [p_WPo; rpy] (task-space plans)",
    "desired_cable_lengths": "the reference's [l; l_dot] (2n; m, m/s) (cable-space plans)",
    "feedforward_tensions": "the reference's planned tensions (n; N)",
    "feedforward_torque": "the reference's feed-forward motor torques (n; N m)",
    "length_correction": "the reference's sag correction of the unstretched lengths (n; m), catenary nominal model",
    "measured_spool_state": "the station's encoder [theta; theta_dot] (2n; rad, rad/s)",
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
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as e:
        raise ConfigError(
            f"controller {short(spec)}: no module {short(e.name or module_name)} on the Python path"
        ) from None
    except Exception as e:  # the user's module failed at import: their error, shown as theirs
        raise ConfigError(
            f"controller {short(spec)}: importing {module_name} failed: {type(e).__name__}: {e}"
        ) from None
    factory = getattr(module, name, None)
    if not callable(factory):
        raise ConfigError(f"controller {short(spec)}: {module_name} has no function {short(name)}")
    return factory


def discrete_pid(kp: np.ndarray, ki: np.ndarray, kd: np.ndarray, period: float) -> Diagram:
    """A per-cable PID on spool states from Drake's primitives, its integral stepped every ``period`` s.

    u = kp (theta_d - theta_m) + kd (theta_dot_d - theta_dot_m) + ki z,  z[k+1] = z[k] + period (theta_d - theta_m)[k].

    Input ports: desired_state (2n), measured_state (2n). Output port: control (n). State: z (n).
    """
    kp, ki, kd = (np.asarray(k, float) for k in (kp, ki, kd))
    n = kp.size
    b = DiagramBuilder()
    mux = b.AddNamedSystem("states", Multiplexer([2 * n, 2 * n]))
    eye = np.eye(n)
    zero = np.zeros((n, n))
    pd = b.AddNamedSystem("pd", MatrixGain(np.block([[np.diag(kp), np.diag(kd), -np.diag(kp), -np.diag(kd)]])))
    error = b.AddNamedSystem("angle_error", MatrixGain(np.block([[eye, zero, -eye, zero]])))
    integral = b.AddNamedSystem("integral", DiscreteTimeIntegrator(n, period))
    gain = b.AddNamedSystem("ki", Gain(ki))
    add = b.AddNamedSystem("sum", Adder(2, n))
    b.Connect(mux.get_output_port(), pd.get_input_port())
    b.Connect(mux.get_output_port(), error.get_input_port())
    b.Connect(error.get_output_port(), integral.get_input_port())
    b.Connect(integral.get_output_port(), gain.get_input_port())
    b.Connect(pd.get_output_port(), add.get_input_port(0))
    b.Connect(gain.get_output_port(), add.get_input_port(1))
    b.ExportInput(mux.get_input_port(0), "desired_state")
    b.ExportInput(mux.get_input_port(1), "measured_state")
    b.ExportOutput(add.get_output_port(), "control")
    diagram = b.Build()
    diagram.set_name("pid")
    return diagram


def make_cable_controller(
    robot: CableRobot, config: SimulationConfig, space: str = "task", corrected: bool = False
) -> Diagram:
    """The controller of ``config.controller`` as the Diagram ``cable_controller`` (see the module docstring).

    ``"pid"``: the paper's IK + cable-space PID + feed-forward. ``"computed_torque"``: the task-space
    computed-torque controller (:mod:`cdpr_drake.computed_torque`) on the same IK; task space only.

    Args:
        robot: the nominal robot (the controller's model; its EA, no friction).
        config: resolved settings (:func:`cdpr_drake.loop_setup.setup_loop`): gains one number per cable.
        space: "task" (input ``desired_pose``) or "cable" (``desired_cable_lengths``).
        corrected: add the ``length_correction`` input (the catenary nominal model's sag correction).

    Input ports: see :data:`CONTROLLER_INPUTS` (``desired_pose`` or ``desired_cable_lengths``,
    ``feedforward_tensions``, ``feedforward_torque``, ``measured_spool_state``, and ``length_correction``
    when corrected). Output port: ``spool_torque`` (n; N m), saturated at the winches' limits.
    """
    if space not in ("task", "cable"):
        raise ConfigError(f"space {space!r}: must be 'task' or 'cable'")
    if config.controller == "computed_torque" and space != "task":
        raise ConfigError("controller 'computed_torque': needs a task-space plan (the cable-space plan has no pose)")
    n = robot.n_cables
    nominal = WinchModel.from_robot(robot, inverse_kinematics(robot, robot.home_pose), coulomb=False)
    b = DiagramBuilder()
    ik = b.AddNamedSystem(
        "ik",
        InverseKinematicsSystem(nominal, corrected) if space == "task" else CableSpaceReference(nominal, corrected),
    )
    b.ExportInput(ik.GetInputPort("pose_trajectory" if space == "task" else "cable_trajectory"),
                  "desired_pose" if space == "task" else "desired_cable_lengths")  # fmt: skip
    sat = b.AddNamedSystem("torque_limit", Saturation(-robot.torque_max, robot.torque_max))
    if config.controller == "computed_torque":
        ct = b.AddNamedSystem(
            "computed_torque",
            ComputedTorqueController(robot, TaskGains.from_config(config), config.control_period),
        )
        b.Connect(ik.GetOutputPort("spool_state"), ct.GetInputPort("desired_spool_state"))
        b.Connect(ik.GetOutputPort("desired_pose"), ct.GetInputPort("desired_pose"))
        b.Connect(ct.GetOutputPort("spool_torque"), sat.get_input_port())
        b.ExportInput(ct.GetInputPort("measured_spool_state"), "measured_spool_state")
        b.ExportInput(ct.GetInputPort("feedforward_torque"), "feedforward_torque")
        b.ExportInput(ik.GetInputPort("feedforward_tensions"), "feedforward_tensions")
        b.ConnectInput("feedforward_tensions", ct.GetInputPort("feedforward_tensions"))
    elif config.controller == "pid":
        kp, ki, kd = (np.asarray(config.per_cable(k), float) for k in ("kp", "ki", "kd"))
        pid = b.AddSystem(discrete_pid(kp, ki, kd, config.control_period))
        add = b.AddNamedSystem("add_feedforward", Adder(2, n))
        b.Connect(ik.GetOutputPort("spool_state"), pid.GetInputPort("desired_state"))
        b.Connect(pid.GetOutputPort("control"), add.get_input_port(0))
        b.Connect(add.get_output_port(), sat.get_input_port())
        b.ExportInput(pid.GetInputPort("measured_state"), "measured_spool_state")
        b.ExportInput(add.get_input_port(1), "feedforward_torque")
        b.ExportInput(ik.GetInputPort("feedforward_tensions"), "feedforward_tensions")
    else:
        raise ConfigError(f"controller {config.controller!r}: make_cable_controller builds 'pid' or 'computed_torque'")
    if corrected:
        b.ExportInput(ik.GetInputPort("length_correction"), "length_correction")
    b.ExportOutput(sat.get_output_port(), CONTROLLER_OUTPUT)
    diagram = b.Build()
    diagram.set_name("cable_controller")
    return diagram


__all__ = ["CONTROLLER_INPUTS", "CONTROLLER_OUTPUT", "controller_factory", "discrete_pid", "make_cable_controller"]

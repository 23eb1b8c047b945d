"""The closed loop: a reference, a controller and the station, assembled into one Diagram by :func:`build_diagram`.

    reference --> [supervisor] --> controller --> cdpr_station (the robot: winches, plant, estimator)
        |                              ^               |
        |                              +---------------+  (measured_spool_state, cable_lengths, ...)
        +--> feedforward_tensions ---------------------^  (the estimator's stretch)

| part (GetSubsystemByName) | kind                                                    |
|---------------------------|---------------------------------------------------------|
| reference                 | the plan and its feed-forward: TrajectorySources, or    |
|                           | TeleopCommand (outputs :data:`REFERENCE_OUTPUTS`)       |
| cable_controller          | :func:`cdpr_drake.diagrams.controllers.make_cable_controller`, |
|                           | or a user's System with a ``spool_torque`` output       |
| cdpr_station              | :func:`cdpr_drake.diagrams.station.make_station`        |
| supervisor, fault_monitor | with faults: the monitor reads the station's ports and  |
|                           | the command, the supervisor holds or lowers the plan    |

The loggers are added here, outside the station, on the station's outputs.
The assembled Diagram (named ``cdpr_simulation``) re-exports every station
output (:data:`OUTPUT_PORTS`) and ``fault_detections``.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydrake.common import RandomGenerator
from pydrake.geometry import Meshcat, MeshcatVisualizer
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RigidBody
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import Diagram, DiagramBuilder, OutputPort, System
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, TrajectorySource, VectorLogSink
from pydrake.trajectories import PiecewisePolynomial
from pydrake.visualization import MeshcatPoseSliders

from cdpr_drake.cables.laws import check_cable_models
from cdpr_drake.cables.winch_law import WinchModel, nominal_unstretched_length
from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import CdprError, ConfigError
from cdpr_drake.diagrams.controllers import CONTROLLER_OUTPUT, make_cable_controller
from cdpr_drake.diagrams.hardware import INTERFACE_OUTPUTS, make_station_interface
from cdpr_drake.diagrams.station import STATION_OUTPUTS, make_station
from cdpr_drake.kinematics.loop_closure import forward_kinematics, home_lengths, inverse_kinematics
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.planning.checks import trajectory_space
from cdpr_drake.planning.feedforward import FeedforwardPlan, plan_feedforward, sampled_spool_reference
from cdpr_drake.planning.trajectories import plan_window
from cdpr_drake.settings.controllers import ControllerVariant
from cdpr_drake.settings.fault_schedule import KINDS, FaultSchedule
from cdpr_drake.settings.resolution import ResolvedLoop, check_poses, checked_loop, resolve_loop
from cdpr_drake.settings.simulation import SimulationConfig, default_settings
from cdpr_drake.statics.payload import PayloadSchedule
from cdpr_drake.systems import (
    CableSpaceReference,
    CarriedBrickVisualizer,
    FaultMonitor,
    ForwardKinematicsEstimator,
    Gripper,
    HeldBrick,
    InverseKinematicsSystem,
    Supervisor,
    TeleopCommand,
    Winches,
)

SUBSYSTEMS = ("reference", "cable_controller", "cdpr_station")
"""The assembled loop's named parts (the station's own: :data:`cdpr_drake.diagrams.station.STATION_SUBSYSTEMS`)."""

OUTPUT_PORTS = {
    **STATION_OUTPUTS,
    **INTERFACE_OUTPUTS,
    "fault_detections": "first detection time per fault kind (rows: faults.KINDS) and cable (4n; s), inf if none",
}
"""The assembled loop's exported output ports: the station's (or the hardware interface's) and the fault
monitor's; the loop exports those its station has."""

REFERENCE_OUTPUTS = {
    "desired_pose": "[pose; pose_dot] (12), task-space plans",
    "desired_cable_lengths": "[l; l_dot] (2n), cable-space plans",
    "feedforward_tensions": "the planned tensions (n; N)",
    "feedforward_torque": "the feed-forward motor torques (n; N m): rho f_planned, plus the drums' inertia "
    "J theta_ddot and their viscous and Coulomb friction at the planned speeds (planning.feedforward)",
    "length_correction": "the sag correction (n; m), with the catenary nominal model only",
    "desired_spool_state": "the IK of the plan sampled at every control tick (2n; rad, rad/s), with ik: precomputed",
}
"""What a reference offers a controller (a controller input of one of these names is connected to it)."""

RENAMED_SIGNALS = {
    "pose_trajectory": "desired_pose",
    "cable_trajectory": "desired_cable_lengths",
    "feedforward_torques": "feedforward_torque",
}
"""Signal names of earlier releases and the one name each signal has now (a controller's input of an old
name is refused with the new one)."""


@dataclass(frozen=True)
class StationLoggers:
    """The signal loggers on the station's outputs (``run`` reads them; None: the station has no such port,
    as the hardware interface has no plant_state, spool_state or cable_tensions)."""

    plant_state: VectorLogSink | None
    spool_state: VectorLogSink | None
    spool_torques: VectorLogSink | None
    cable_tensions: VectorLogSink | None
    estimated_pose: VectorLogSink | None
    fault_detections: VectorLogSink | None = None
    stopped_at: VectorLogSink | None = None
    supervisor_action: VectorLogSink | None = None
    target_feasible: VectorLogSink | None = None


@dataclass(frozen=True)
class CdprLoop:
    """An assembled loop and the typed handles a simulation needs.

    Attributes:
        diagram: the Drake Diagram ``cdpr_simulation`` (see :data:`OUTPUT_PORTS`, :data:`SUBSYSTEMS`).
        station: its subsystem ``cdpr_station``, the robot (:func:`cdpr_drake.diagrams.station.make_station`).
        controller: its subsystem ``cable_controller`` (the project's or a user's).
        controller_kind: the registered controller's name (``config.controller``), or "custom" (a user's
            System: no loop check).
        robot: the nominal robot (the controller's model).
        config: the simulation settings.
        trajectory, space: the plan ("task": [p; rpy] rows, "cable": n lengths).
        feedforward: the offline feed-forward plan.
        L_ref: (n,) unstretched lengths at theta = 0 (the home pose's), m.
        pose0: (6,) the start pose; theta0: (n,) the spools' start angles (rad).
        plant, platform: the MultibodyPlant and the platform body.
        winches, estimator: the station's parts run() reads after a run (the real plant's cables and
            spools: ``winches.model``, or ``winches.model_in(context)`` with an EA draw); None for the
            hardware interface (plant, platform too).
        loggers: the signal loggers.
        faults: the injected faults (None: no fault monitor or supervisor).
        meshcat, visualizer, record: the drawing (None without Meshcat).
        live: draw in the open browser while recording too (else only into the recording).
        gripper: the build's gripper (None unless built with a tool).
        teleop: the teleoperation command (None unless teleoperated).
        loop: the loop's resolved settings and its check at the plan's poses
            (:class:`cdpr_drake.settings.resolution.ResolvedLoop`; for a custom controller only the settings
            the station uses are meaningful); ``config`` is ``loop.config``.
        t_final: the time the loop was built to run to (None: any); ``trajectory`` is then the plan's window.
    """

    diagram: Diagram
    station: Diagram
    controller: System
    controller_kind: str
    robot: CableRobot
    config: SimulationConfig
    trajectory: PiecewisePolynomial
    space: str
    feedforward: FeedforwardPlan
    L_ref: np.ndarray
    pose0: np.ndarray
    theta0: np.ndarray
    plant: MultibodyPlant
    platform: RigidBody
    winches: Winches | None
    estimator: ForwardKinematicsEstimator | None
    loggers: StationLoggers
    faults: FaultSchedule | None = None
    meshcat: Meshcat | None = None
    visualizer: MeshcatVisualizer | None = None
    record: bool = False
    live: bool = False
    gripper: Gripper | None = None
    teleop: TeleopCommand | None = None
    loop: ResolvedLoop | None = None
    t_final: float | None = None

    def output_port(self, name: str) -> OutputPort:
        """The exported output port ``name`` (one of :data:`OUTPUT_PORTS`)."""
        return self.diagram.GetOutputPort(name)


RENAMED = {"CdprStation": "CdprLoop"}
"""Names of earlier releases: still found for one release, with a DeprecationWarning naming the new one."""


def renamed(name: str, module: str) -> object:
    """The object an earlier release's ``name`` (:data:`RENAMED`) stands for, with a DeprecationWarning on the
    line of the caller's caller (the user's, past the module's ``__getattr__``); AttributeError otherwise."""
    if name not in RENAMED:
        raise AttributeError(f"module {module!r} has no attribute {name!r}")
    warnings.warn(
        f"{module}.{name} is now {RENAMED[name]} (the assembled loop holds the station, it is not one); the old "
        "name goes in the next release",
        DeprecationWarning,
        stacklevel=3,
    )
    return globals()[RENAMED[name]]


def __getattr__(name: str):
    return renamed(name, __name__)


def poses_at(
    robot: CableRobot, trajectory: PiecewisePolynomial, space: str, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(poses (T, 6), values (T, rows)) of the plan at times t (T,), clipped to its span.

    Cable space: the lengths are inconsistent mid-move, so the poses follow the least-squares pose along
    the path (tracking FK from the first sample's), never a global restart at every sample.
    """
    tt = np.clip(np.asarray(t, float), trajectory.start_time(), trajectory.end_time())
    values = np.array([trajectory.value(ti).ravel() for ti in tt])
    if space == "task":
        return values[:, :6], values
    start = forward_kinematics(robot, values[0])
    return forward_kinematics(robot, values, initial_guess=start.pose, track=True, fallback=False).pose, values


def plan_poses(robot: CableRobot, trajectory: PiecewisePolynomial, space: str, samples: int = 60) -> np.ndarray:
    """(samples, 6) poses of the plan at evenly spaced times (:func:`poses_at`)."""
    return poses_at(robot, trajectory, space, np.linspace(trajectory.start_time(), trajectory.end_time(), samples))[0]


def start_state(
    robot: CableRobot, trajectory: PiecewisePolynomial, space: str, feedforward: FeedforwardPlan, L_ref: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The start pose (6,) and the spools' start angles (n,) of a plan.

    The spools start where the controller wants them: at the nominal model's
    unstretched lengths under the planned start tensions.
    """
    t0 = trajectory.start_time()
    x0 = trajectory.value(t0).ravel()
    pose0 = x0[:6] if space == "task" else forward_kinematics(robot, x0).pose
    l = inverse_kinematics(robot, pose0) if space == "task" else x0
    f = feedforward.tensions.value(t0).ravel()
    l0 = nominal_unstretched_length(l, f, robot.cable_EA)
    if feedforward.length_correction is not None:
        l0 = l0 + feedforward.length_correction.value(t0).ravel()
    theta0 = (L_ref - l0) / robot.spool_radius
    return np.asarray(pose0, float), theta0


def _connect_controller(builder: DiagramBuilder, controller: System, sources: dict[str, OutputPort], n: int) -> None:
    """Connects every input ``controller`` declares to the source output of the same name."""
    if not controller.HasOutputPort(CONTROLLER_OUTPUT):
        outputs = [controller.get_output_port(i).get_name() for i in range(controller.num_output_ports())]
        raise ConfigError(
            f"controller {controller.get_name()!r}: has no output port {CONTROLLER_OUTPUT!r} "
            f"(its outputs: {', '.join(outputs) or 'none'})"
        )
    if controller.GetOutputPort(CONTROLLER_OUTPUT).size() != n:
        size = controller.GetOutputPort(CONTROLLER_OUTPUT).size()
        raise ConfigError(
            f"controller {controller.get_name()!r}: its output {CONTROLLER_OUTPUT!r} has size {size}, for {n} cables"
        )
    for i in range(controller.num_input_ports()):
        port = controller.get_input_port(i)
        name = port.get_name()
        if name in RENAMED_SIGNALS and name not in sources:
            raise ConfigError(
                f"controller {controller.get_name()!r}: input {name!r} is now named {RENAMED_SIGNALS[name]!r} "
                "(one name per signal across the reference, the controllers, the station and teleop)"
            )
        if name not in sources:
            raise ConfigError(
                f"controller {controller.get_name()!r}: input {name!r} names no output of the reference or the "
                f"station (they are: {', '.join(sorted(sources))})"
            )
        if port.size() != sources[name].size():
            raise ConfigError(
                f"controller {controller.get_name()!r}: input {name!r} has size {port.size()}, "
                f"the signal of that name has {sources[name].size()}"
            )
        builder.Connect(sources[name], port)


@dataclass(frozen=True)
class LoopOptions:
    """What a loop carries beyond its robot, plan and settings: ``build_diagram``'s ``options``.

    Attributes:
        payload_mass: a payload (kg) carried throughout, part of the plant's platform; or a
            :class:`~cdpr_drake.statics.payload.PayloadSchedule`, which only the feed-forward knows: whoever
            runs the station changes the platform's inertia in the context as payloads are picked and
            released (as :func:`cdpr_drake.diagrams.construction.simulate_build` does).
        faults: faults to inject; adds the fault monitor and the supervisor.
        tool_length: adds a :class:`~cdpr_drake.systems.Gripper` (and, with Meshcat, the tool and the carried
            brick drawn, the tool ``tool_length`` m long).
        meshcat: a pydrake Meshcat to draw in (None: no drawing).
        record: record the drawing (``run`` starts and publishes the recording).
        live: while recording, also draw in the browsers open on ``meshcat`` (costs time; without a browser
            watching it is wasted).
        hardware: the station is the LCM interface to the winch drivers on ``lcm`` (a DrakeLcm;
            :mod:`cdpr_drake.diagrams.hardware`): the same loop, driving the real robot (no plant, no drawing;
            run it with a Simulator, or against the driver simulator with ``run_over_lcm``).
        lcm: the DrakeLcm of ``hardware``.
    """

    payload_mass: float | PayloadSchedule = 0.0
    faults: FaultSchedule | None = None
    tool_length: float | None = None
    meshcat: Meshcat | None = None
    record: bool = False
    live: bool = False
    hardware: bool = False
    lcm: object = None


_OPTION_NAMES = tuple(LoopOptions.__dataclass_fields__)


def _options(options: LoopOptions | None, legacy: dict) -> LoopOptions:
    """``options``, with an earlier release's keywords of build_diagram (``meshcat=``, ``faults=``, ...)
    laid over them, each warned; any other keyword is the TypeError Python would raise."""
    if options is not None:
        input_checks.instance(options, LoopOptions, "build_diagram: options")
    unknown = sorted(set(legacy) - set(_OPTION_NAMES))
    if unknown:
        raise TypeError(f"build_diagram() got an unexpected keyword argument {unknown[0]!r}")
    options = options or LoopOptions()
    if not legacy:
        return options
    warnings.warn(
        f"build_diagram({', '.join(f'{k}=' for k in legacy)}...) is now build_diagram(..., "
        f"options=LoopOptions({', '.join(f'{k}=' for k in legacy)}...)); the keywords go in the next release",
        DeprecationWarning,
        stacklevel=3,
    )
    return dataclasses.replace(options, **legacy)


@dataclass(frozen=True)
class _Plan:
    """A loop's plan as built: the trajectory, its space, the feed-forward and the start state."""

    trajectory: PiecewisePolynomial
    space: str
    feedforward: FeedforwardPlan
    pose0: np.ndarray
    theta0: np.ndarray


@dataclass(frozen=True)
class _Assembled:
    station: Diagram
    controller: System
    loggers: StationLoggers
    gripper: Gripper | None


def _assemble(
    builder: DiagramBuilder,
    robot: CableRobot,
    config: SimulationConfig,
    space: str,
    reference: dict[str, OutputPort],
    controller: System | None,
    station: Diagram,
    theta0: np.ndarray,
    options: LoopOptions,
    target_feasible: OutputPort | None = None,
) -> _Assembled:
    """Adds the station, the controller, with faults the monitor and the supervisor, the loggers and the tool."""
    n = robot.n_cables
    faults, meshcat, tool_length = options.faults, options.meshcat, options.tool_length
    builder.AddSystem(station)
    plan_name = "desired_pose" if space == "task" else "desired_cable_lengths"
    reference = dict(reference)
    supervisor: Supervisor | None = None
    if faults is not None:  # the plan and its feed-forward pass through the supervisor
        supervisor = builder.AddNamedSystem(
            "supervisor", Supervisor(12 if space == "task" else 2 * n, n, config.number("control_period"), robot)
        )
        for name, port in (("plan", plan_name), ("feedforward_tensions",) * 2, ("feedforward_torque",) * 2):
            builder.Connect(reference[port], supervisor.GetInputPort(name))
            reference[port] = supervisor.GetOutputPort(name)
    if controller is None:
        controller = make_cable_controller(
            robot, config, space, corrected="length_correction" in reference, theta0=theta0
        )
    builder.AddSystem(controller)
    if controller.get_name() != "cable_controller":
        controller.set_name("cable_controller")
    sources = {
        **reference,
        **{name: station.GetOutputPort(name) for name in OUTPUT_PORTS if station.HasOutputPort(name)},
    }
    _connect_controller(builder, controller, sources, n)
    command = controller.GetOutputPort(CONTROLLER_OUTPUT)
    builder.Connect(command, station.GetInputPort("spool_torque"))
    if station.HasInputPort("feedforward_tensions"):
        builder.Connect(reference["feedforward_tensions"], station.GetInputPort("feedforward_tensions"))

    if supervisor is not None:  # the monitor reads the command, the plan and the station's encoders
        nominal = WinchModel.from_robot(robot, home_lengths(robot), coulomb=False)
        corrected = "length_correction" in reference
        ik = builder.AddNamedSystem(
            "fault_ik",
            InverseKinematicsSystem(nominal, corrected) if space == "task" else CableSpaceReference(nominal, corrected),
        )
        builder.Connect(reference[plan_name], ik.GetInputPort(plan_name))
        builder.Connect(reference["feedforward_tensions"], ik.GetInputPort("feedforward_tensions"))
        if corrected:
            builder.Connect(reference["length_correction"], ik.GetInputPort("length_correction"))
        monitor = builder.AddNamedSystem("fault_monitor", FaultMonitor(robot, config.number("control_period"), theta0))
        builder.Connect(command, monitor.GetInputPort("torque"))
        builder.Connect(reference["feedforward_torque"], monitor.GetInputPort("feedforward_torque"))
        builder.Connect(reference["feedforward_tensions"], monitor.GetInputPort("feedforward_tensions"))
        builder.Connect(station.GetOutputPort("measured_spool_state"), monitor.GetInputPort("measured_spool_state"))
        builder.Connect(ik.GetOutputPort("spool_state"), monitor.GetInputPort("desired_spool_state"))
        builder.Connect(monitor.GetOutputPort("any_fault"), supervisor.GetInputPort("fault"))
        builder.Connect(monitor.GetOutputPort("detection_times"), supervisor.GetInputPort("detection_times"))
        detections = monitor.GetOutputPort("detection_times")
    else:
        detections = builder.AddNamedSystem(
            "no_fault_monitor", ConstantVectorSource(np.full(len(KINDS) * n, np.inf))
        ).get_output_port()
    for name in OUTPUT_PORTS:
        if station.HasOutputPort(name):
            builder.ExportOutput(station.GetOutputPort(name), name)
    builder.ExportOutput(detections, "fault_detections")

    def log(name: str, port: OutputPort, period: float) -> VectorLogSink:
        logger = LogVectorOutput(port, builder, period)
        logger.set_name(f"log_{name}")
        return logger

    period = config.logging.log_period

    def station_log(name: str, period: float) -> VectorLogSink | None:
        return log(name, station.GetOutputPort(name), period) if station.HasOutputPort(name) else None

    loggers = StationLoggers(
        **{
            name: station_log(name, period)
            for name in ("plant_state", "spool_state", "spool_torques", "cable_tensions")
        },
        estimated_pose=station_log("estimated_pose", config.estimator_period),
        fault_detections=None if supervisor is None else log("fault_detections", detections, period),
        stopped_at=None if supervisor is None else log("stopped_at", supervisor.GetOutputPort("stopped_at"), period),
        supervisor_action=None if supervisor is None else log("action", supervisor.GetOutputPort("action"), period),
        target_feasible=None if target_feasible is None else log("target_feasible", target_feasible, period),
    )
    gripper = builder.AddNamedSystem("gripper", Gripper()) if tool_length is not None else None
    if meshcat is not None and gripper is not None and tool_length is not None and station.HasOutputPort("plant_state"):
        brick = builder.AddNamedSystem(
            "carried_brick_visualizer",
            CarriedBrickVisualizer(
                meshcat,
                1.0 / config.drawing_period(),
                options.record,
                tool_length,
                np.array([0.0, 0.0, robot.platform_box[0][2]]),
                HeldBrick(),
            ),
        )
        builder.Connect(station.GetOutputPort("plant_state"), brick.GetInputPort("plant_state"))
        builder.Connect(gripper.GetOutputPort("held_brick"), brick.GetInputPort("held_brick"))
    return _Assembled(station, controller, loggers, gripper)


ControllerFactory = Callable[[CableRobot, SimulationConfig], System]
"""A user's controller made for a run: factory(robot, config) -> System, given the run's resolved settings."""


def _made(controller: System | ControllerFactory | None, robot: CableRobot, config: SimulationConfig) -> System | None:
    """``controller`` itself, or what its factory makes from the resolved ``config`` (checked to be a System)."""
    if controller is None or isinstance(controller, System):
        return controller
    if isinstance(controller, ControllerVariant):
        raise ConfigError(
            f"controller: a ControllerVariant ({controller.name!r}) is named in the settings, "
            "SimulationConfig(controller='package.module:NAME'), not passed as controller="
        )
    if not callable(controller):
        raise ConfigError(f"controller: {type(controller).__name__} is neither a Drake System nor a factory of one")
    name = getattr(controller, "__qualname__", type(controller).__name__)  # a System class is a factory too
    try:
        system = controller(robot, config)
    except CdprError:
        raise
    except Exception as e:  # the user's code
        raise ConfigError(
            f"controller {name}: called as factory(robot, config), it failed: {type(e).__name__}: {str(e)[:200]}"
        ) from None
    if not isinstance(system, System):
        raise ConfigError(f"controller {name}: the factory returned {type(system).__name__}, not a Drake System")
    return system


def _build(builder: DiagramBuilder) -> Diagram:
    """The loop's Diagram ``cdpr_simulation``; a controller System already built into another Diagram is one
    ConfigError (Drake's own error names no fix)."""
    try:
        diagram = builder.Build()
    except RuntimeError as e:
        if "already been built into a different Diagram" not in str(e):
            raise
        raise ConfigError(
            "controller: a System goes in one Diagram only, and this one is in another loop already; make a new "
            "one for each loop, or pass a factory (controller=lambda robot, config: ...)"
        ) from None
    diagram.set_name("cdpr_simulation")
    return diagram


def controller_kind(config: SimulationConfig, controller: System | None) -> str:
    """The registered controller ``config.controller`` (:mod:`cdpr_drake.settings.controllers`), or "custom"
    (a user's System)."""
    return config.controller if controller is None else "custom"


def _resolved_loop(robot: CableRobot, config: SimulationConfig, poses: np.ndarray, controller: object) -> ResolvedLoop:
    """The loop's settings; checked (and refused when unstable) for the project's controllers only."""
    if controller is None:
        return checked_loop(robot, config, check_poses(robot, poses))
    return resolve_loop(robot, config, check_poses(robot, poses))


def build_diagram(
    robot: CableRobot,
    trajectory: PiecewisePolynomial,
    config: SimulationConfig | None = None,
    options: LoopOptions | None = None,
    *,
    space: str | None = None,
    controller: System | ControllerFactory | None = None,
    t_final: float | None = None,
    **legacy,
) -> CdprLoop:
    """Builds the loop of ``robot`` following ``trajectory``: reference -> controller -> station.

    Args:
        robot: the nominal robot (the controller's model). The plant's cables are
            (1 + config.plant.ea_error) times stiffer and its spools have Coulomb friction.
        trajectory: task space (6 rows, [p; rpy]) or cable space (n rows).
        config: simulation settings (default: the robot's, :func:`default_settings`), resolved once here.
        options: what the loop carries beyond them (:class:`LoopOptions`: payload, faults, tool, drawing,
            the hardware link). An earlier release's keywords (``meshcat=``, ``faults=``, ...) still work
            for one release, with a DeprecationWarning.
        space: "task" or "cable"; told from the rows when None.
        controller: any System with the output ``spool_torque`` (n; N m); each input it declares is
            connected to the reference's or the station's output of the same name (:data:`REFERENCE_OUTPUTS`,
            :data:`OUTPUT_PORTS`). Or a factory, ``factory(robot, config) -> System``, called with the
            settings this run resolved (the same the station uses). None: ``config.controller``'s
            (:func:`make_cable_controller`).
        t_final: the loop is run no further than this (s; None: the plan's end and after). Only the plan's
            part that such a run reads is sampled and planned
            (:func:`cdpr_drake.planning.trajectories.plan_window`): the same plan up to ``t_final``, at the
            cost of those seconds; :func:`cdpr_drake.diagrams.simulation.run` refuses to go past it.
    """
    input_checks.instance(robot, CableRobot, "build_diagram: robot")
    input_checks.instance(trajectory, PiecewisePolynomial, "build_diagram: trajectory")
    if config is not None:
        input_checks.instance(config, SimulationConfig, "build_diagram: config")
    options = _options(options, legacy)
    faults, payload_mass = options.faults, options.payload_mass
    config = config or default_settings(robot)
    space = trajectory_space(robot, trajectory, space)
    # The loop is designed at the whole plan's poses, so that a loop built for a window has the same gains.
    poses = plan_poses(robot, trajectory, space)
    if t_final is not None:
        t_final = input_checks.number(t_final, "t_final", ConfigError, trajectory.start_time(), math.inf, "s", True)
        trajectory = plan_window(trajectory, t_final)
    if faults is not None:
        faults.check(robot.n_cables)
        if config.ik == "precomputed":
            raise ConfigError(
                "ik 'precomputed': the fault supervisor holds or lowers the plan during the run; use 'online'"
            )
    loop_setup = _resolved_loop(robot, config, poses, controller)
    config = loop_setup.config
    controller = _made(controller, robot, config)
    check_cable_models(robot, config.plant.cable_model, config.nominal_cable_model)
    ff = plan_feedforward(
        robot,
        trajectory,
        space,
        rate_hz=config.feedforward_rate_hz,
        enabled=config.feedforward,
        payload_mass=payload_mass,
        tension_margin=config.number("tension_margin"),
        nominal=config.nominal_cable_model,
        coulomb=config.plant.coulomb_friction,
    )
    L_ref = home_lengths(robot)
    pose0, theta0 = start_state(robot, trajectory, space, ff, L_ref)
    spools = None
    if config.ik == "precomputed":
        if controller is not None:
            raise ConfigError("ik 'precomputed': feeds the project's PID; a controller of your own reads the plan")
        spools = sampled_spool_reference(robot, trajectory, space, ff, config.number("control_period"))
    builder = DiagramBuilder()
    reference = builder.AddSystem(make_reference(trajectory, space, ff, spools))
    if options.hardware:
        station = make_station_interface(robot, config, lcm=options.lcm, pose0=pose0, theta0=theta0)
    else:
        station = make_station(
            robot,
            config,
            pose0=pose0,
            theta0=theta0,
            payload_mass=0.0 if isinstance(payload_mass, PayloadSchedule) else float(payload_mass),
            faults=faults,
            meshcat=options.meshcat,
            record=options.record,
        )
    ports = {
        reference.get_output_port(i).get_name(): reference.get_output_port(i)
        for i in range(reference.num_output_ports())
    }
    parts = _assemble(builder, robot, config, space, ports, controller, station, theta0, options)
    diagram = _build(builder)
    plan = _Plan(trajectory, space, ff, pose0, theta0)
    kind = controller_kind(config, controller)
    return _handles(diagram, parts, robot, config, plan, options, kind=kind, loop_setup=loop_setup, t_final=t_final)


def make_reference(
    trajectory: PiecewisePolynomial,
    space: str,
    feedforward: FeedforwardPlan,
    spools: PiecewisePolynomial | None = None,
) -> Diagram:
    """The plan and its feed-forward as the Diagram ``reference`` (outputs: :data:`REFERENCE_OUTPUTS`).

    Task space: ``desired_pose`` (12) from the pose trajectory and its derivative; cable space:
    ``desired_cable_lengths`` (2n); both: ``feedforward_tensions``, ``feedforward_torque`` and, with a
    catenary nominal model, ``length_correction``; with ``spools`` (the IK sampled before the run,
    :func:`cdpr_drake.planning.feedforward.sampled_spool_reference`) also ``desired_spool_state``.
    """
    b = DiagramBuilder()
    plan = b.AddNamedSystem("plan", TrajectorySource(trajectory, output_derivative_order=1))
    b.ExportOutput(plan.get_output_port(), "desired_pose" if space == "task" else "desired_cable_lengths")
    for name, traj in (
        ("feedforward_tensions", feedforward.tensions),
        ("feedforward_torque", feedforward.torques),
        ("length_correction", feedforward.length_correction),
        ("desired_spool_state", spools),
    ):
        if traj is not None:
            b.ExportOutput(b.AddNamedSystem(name, TrajectorySource(traj)).get_output_port(), name)
    diagram = b.Build()
    diagram.set_name("reference")
    return diagram


def _handles(
    diagram: Diagram,
    parts: _Assembled,
    robot: CableRobot,
    config: SimulationConfig,
    plan: _Plan,
    options: LoopOptions,
    *,
    kind: str,
    teleop: TeleopCommand | None = None,
    loop_setup: ResolvedLoop | None = None,
    t_final: float | None = None,
) -> CdprLoop:
    station = parts.station
    plant = station.GetSubsystemByName("plant") if station.HasSubsystemNamed("plant") else None
    return CdprLoop(
        diagram=diagram,
        station=station,
        controller=parts.controller,
        controller_kind=kind,
        robot=robot,
        config=config,
        trajectory=plan.trajectory,
        space=plan.space,
        feedforward=plan.feedforward,
        L_ref=home_lengths(robot),
        pose0=plan.pose0,
        theta0=plan.theta0,
        plant=plant,
        platform=None if plant is None else plant.GetBodyByName("platform"),
        winches=station.GetSubsystemByName("winches") if plant is not None else None,
        estimator=station.GetSubsystemByName("estimator") if station.HasSubsystemNamed("estimator") else None,
        loggers=parts.loggers,
        faults=options.faults,
        meshcat=options.meshcat,
        visualizer=station.GetSubsystemByName("meshcat_visualizer")
        if station.HasSubsystemNamed("meshcat_visualizer")
        else None,
        record=options.record,
        live=options.live,
        gripper=parts.gripper,
        teleop=teleop,
        loop=loop_setup,
        t_final=t_final,
    )


def build_teleop_diagram(
    robot: CableRobot,
    meshcat: Meshcat,
    config: SimulationConfig | None = None,
    controller: System | ControllerFactory | None = None,
) -> CdprLoop:
    """The loop fed by ``MeshcatPoseSliders`` through a :class:`TeleopCommand` (the reference, named "reference").

    The sliders span the frame box in position and +-30 deg in angle; the
    command refuses targets outside the wrench-feasible workspace (its
    ``refusals`` port, exported as ``teleop_refusals``).
    """
    config = config or default_settings(robot)
    if config.ik == "precomputed":
        raise ConfigError(
            "ik 'precomputed' samples a planned trajectory before the run; teleoperation has none: use 'online'"
        )
    home = robot.home_pose
    lo, hi = robot.frame_box
    loop_setup = _resolved_loop(robot, config, home[None], controller)
    config = loop_setup.config
    controller = _made(controller, robot, config)
    builder = DiagramBuilder()
    angle = np.deg2rad(30.0)
    sliders = builder.AddNamedSystem(
        "sliders",
        MeshcatPoseSliders(
            meshcat,
            initial_pose=RigidTransform(RollPitchYaw(home[3:]), home[:3]),
            lower_limit=np.r_[np.full(3, -angle), lo],
            upper_limit=np.r_[np.full(3, angle), hi],
            step=np.r_[np.full(3, 0.002), np.full(3, 0.001)],
        ),
    )
    command = builder.AddNamedSystem(
        "reference", TeleopCommand(robot, config.number("control_period"), meshcat=meshcat)
    )
    builder.Connect(sliders.get_output_port(), command.GetInputPort("target_pose"))
    hold = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.c_[home, home])
    ff = plan_feedforward(robot, hold, "task")
    L_ref = home_lengths(robot)
    pose0, theta0 = start_state(robot, hold, "task", ff, L_ref)
    station = make_station(robot, config, pose0=pose0, theta0=theta0, meshcat=meshcat)
    ports = {
        name: command.GetOutputPort(name) for name in ("desired_pose", "feedforward_tensions", "feedforward_torque")
    }
    options = LoopOptions(meshcat=meshcat, live=True)
    feasible = command.GetOutputPort("target_feasible")
    parts = _assemble(builder, robot, config, "task", ports, controller, station, theta0, options, feasible)
    builder.ExportOutput(command.GetOutputPort("refusals"), "teleop_refusals")
    diagram = _build(builder)
    plan = _Plan(hold, "task", ff, pose0, theta0)
    kind = controller_kind(config, controller)
    return _handles(diagram, parts, robot, config, plan, options, kind=kind, teleop=command, loop_setup=loop_setup)


def simulator_for(diagram: Diagram, config: SimulationConfig) -> Simulator:
    """A Simulator of ``diagram`` with ``config``'s integrator at its fixed cable step, at t = 0."""
    simulator = Simulator(diagram)
    ApplySimulatorConfig(
        SimulatorConfig(integration_scheme=config.integrator, max_step_size=config.time_step, use_error_control=False),
        simulator,
    )
    return simulator


def make_simulator(station: CdprLoop, generator: RandomGenerator | None = None) -> Simulator:
    """A Drake Simulator of the loop, set up by its config (integrator, fixed step), at t = 0.

    Every state starts at its system's default (the plan's start); with
    ``generator``, ``SetRandomContext`` draws the random parts (the encoder
    noise) from it, so that ``RandomSimulation(lambda g: make_simulator(station, g), ...)``
    and ``MonteCarloSimulation`` repeat bit for bit for a seed.
    """
    simulator = simulator_for(station.diagram, station.config)
    if generator is not None:
        station.diagram.SetRandomContext(simulator.get_mutable_context(), generator)
    return simulator


__all__ = [
    "OUTPUT_PORTS",
    "REFERENCE_OUTPUTS",
    "RENAMED_SIGNALS",
    "SUBSYSTEMS",
    "CdprLoop",
    "ControllerFactory",
    "StationLoggers",
    "build_diagram",
    "build_teleop_diagram",
    "controller_kind",
    "make_reference",
    "make_simulator",
    "plan_poses",
    "simulator_for",
    "poses_at",
    "start_state",
]

"""The cable robot as a Drake station: one Diagram named ``cdpr_station``, mirroring the paper's Simscape model.

    trajectory --> ik --> cable_controller --> winches --> plant (ground, platform)
                            ^                   |  ^         |
                            +-- encoders -------+  +---------+   (cable forces, platform state)

| part (GetSubsystemByName) | kind                                      | paper's Simscape block |
|---------------------------|-------------------------------------------|------------------------|
| trajectory                | TrajectorySource (or TeleopCommand)       | (input signals)        |
| ik                        | InverseKinematicsSystem / CableSpaceReference | MATLAB Code (cdprIK) |
| cable_controller          | Diagram: PID + feed-forward, Saturation   | Cable Controller       |
| winches                   | Winches: spools, cables, encoders, 1 kHz  | Joint Connections      |
|                           | torque latch                              |                        |
| plant                     | MultibodyPlant: ground, platform          | Ground (+ the body)    |
| estimator                 | ForwardKinematicsEstimator                | (new)                  |

Exported output ports: see :data:`OUTPUT_PORTS`. Every system sets its own
default state (the platform's default pose, the spools' default angles, the
estimator's first estimate), so :func:`make_simulator` only configures the
integrator, and ``SetRandomContext`` (Drake's Monte Carlo tools) draws the
encoder noise and leaves every other state at its default.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.common import RandomDistribution, RandomGenerator
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RigidBody
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.controllers import PidController
from pydrake.systems.framework import Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    LogVectorOutput,
    RandomSource,
    Saturation,
    TrajectorySource,
    VectorLogSink,
)
from pydrake.trajectories import PiecewisePolynomial
from pydrake.visualization import MeshcatPoseSliders

from cdpr_drake.cable_model import WinchModel, nominal_unstretched_length
from cdpr_drake.computed_torque import TaskGains
from cdpr_drake.diagrams.plant import add_cdpr_plant
from cdpr_drake.errors import ConfigError
from cdpr_drake.faults import KINDS, FaultSchedule
from cdpr_drake.feedforward import FeedforwardPlan, plan_feedforward
from cdpr_drake.kinematics import forward_kinematics, inverse_kinematics
from cdpr_drake.loop_setup import LoopSetup, check_poses, setup_loop
from cdpr_drake.payload import PayloadSchedule
from cdpr_drake.robot import CableRobot
from cdpr_drake.sim_config import SimulationConfig
from cdpr_drake.systems import (
    CableSpaceReference,
    CableVisualizer,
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
from cdpr_drake.systems.computed_torque import ComputedTorqueController
from cdpr_drake.systems.platform_pose import PlatformPose
from cdpr_drake.systems.visualization import frame_the_robot
from cdpr_drake.trajectory_check import trajectory_space

SUBSYSTEMS = ("trajectory", "ik", "cable_controller", "winches", "plant", "estimator")
"""The named parts that mirror the paper's Simscape blocks."""

OUTPUT_PORTS = {
    "plant_state": "the platform's [q_WP (w, x, y, z); p_WPo; w_WP; v_WPo] (13)",
    "platform_pose": "the true pose [x, y, z, roll, pitch, yaw] (6; m, rad)",
    "estimated_pose": "the FK estimator's pose from the encoders (6)",
    "cable_lengths": "the encoders' unstretched cable lengths (n; m)",
    "cable_tensions": "cable tensions (n; N), 0 when slack",
    "spool_state": "the spools' true [theta; theta_dot] (2n; rad, rad/s)",
    "spool_torques": "the latched, limited motor torques (n; N m)",
    "fault_detections": "first detection time per fault kind (rows: faults.KINDS) and cable (4n; s), inf if none",
}
"""The station's exported output ports."""


@dataclass(frozen=True)
class StationLoggers:
    """The signal loggers inside the station (``run`` reads them)."""

    plant_state: VectorLogSink
    spool_state: VectorLogSink
    spool_torques: VectorLogSink
    cable_tensions: VectorLogSink
    estimated_pose: VectorLogSink
    fault_detections: VectorLogSink | None = None
    stopped_at: VectorLogSink | None = None
    supervisor_action: VectorLogSink | None = None
    target_feasible: VectorLogSink | None = None


@dataclass(frozen=True)
class CdprStation:
    """A built station and the typed handles a simulation needs.

    Attributes:
        diagram: the Drake Diagram ``cdpr_station`` (see :data:`OUTPUT_PORTS`, :data:`SUBSYSTEMS`).
        robot: the nominal robot (the controller's model).
        config: the simulation settings.
        trajectory, space: the plan ("task": [p; rpy] rows, "cable": n lengths).
        feedforward: the offline feed-forward plan.
        L_ref: (n,) unstretched lengths at theta = 0 (the home pose's), m.
        pose0: (6,) the start pose; theta0: (n,) the spools' start angles (rad).
        plant, platform: the MultibodyPlant and the platform body.
        winches, estimator: the named parts run() reads after a run (the real plant's cables and
            spools: ``winches.model``, or ``winches.model_in(context)`` with an EA draw).
        loggers: the signal loggers.
        faults: the injected faults (None: no fault monitor or supervisor).
        meshcat, visualizer, record: the drawing (None without Meshcat).
        live: draw in the open browser while recording too (else only into the recording).
        gripper: the build's gripper (None unless built with a tool).
        teleop: the teleoperation command (None unless teleoperated).
        loop: the loop's resolved settings and its check at the plan's poses
            (:class:`cdpr_drake.loop_setup.LoopSetup`); ``config`` is ``loop.config``.
    """

    diagram: Diagram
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
    winches: Winches
    estimator: ForwardKinematicsEstimator
    loggers: StationLoggers
    faults: FaultSchedule | None = None
    meshcat: Meshcat | None = None
    visualizer: MeshcatVisualizer | None = None
    record: bool = False
    live: bool = False
    gripper: Gripper | None = None
    teleop: TeleopCommand | None = None
    loop: LoopSetup | None = None

    def output_port(self, name: str) -> OutputPort:
        """The exported output port ``name`` (one of :data:`OUTPUT_PORTS`)."""
        return self.diagram.GetOutputPort(name)


def _controller(robot: CableRobot, config: SimulationConfig) -> Diagram:
    """The paper's Cable Controller: PID on spool angles plus feed-forward, saturated; or the
    task-space computed-torque controller (``controller: computed_torque``), saturated.

    ``config`` is resolved (:func:`cdpr_drake.loop_setup.setup_loop`): the gains are one number per
    cable. Its torque is latched by the winches' drivers every control period (the zero-order hold): a
    sample of delay from encoder to torque.
    """
    n = robot.n_cables
    b = DiagramBuilder()
    sat = b.AddNamedSystem("torque_limit", Saturation(-robot.torque_max, robot.torque_max))
    if config.controller == "computed_torque":
        ct = b.AddNamedSystem(
            "computed_torque",
            ComputedTorqueController(robot, TaskGains.from_config(config), config.control_period),
        )
        b.Connect(ct.GetOutputPort("spool_torque"), sat.get_input_port())
        b.ExportInput(ct.GetInputPort("desired_spool_state"), "desired_spool_state")
        b.ExportInput(ct.GetInputPort("measured_spool_state"), "measured_spool_state")
        b.ExportInput(ct.GetInputPort("feedforward_torque"), "feedforward_torque")
        b.ExportInput(ct.GetInputPort("feedforward_tensions"), "feedforward_tensions")
        b.ExportInput(ct.GetInputPort("desired_pose"), "desired_pose")
    else:
        pid = b.AddNamedSystem(
            "pid", PidController(*(np.asarray(getattr(config, k), float) for k in ("kp", "ki", "kd")))
        )
        add = b.AddNamedSystem("add_feedforward", Adder(2, n))
        b.Connect(pid.get_output_port_control(), add.get_input_port(0))
        b.Connect(add.get_output_port(), sat.get_input_port())
        b.ExportInput(pid.get_input_port_desired_state(), "desired_spool_state")
        b.ExportInput(pid.get_input_port_estimated_state(), "measured_spool_state")
        b.ExportInput(add.get_input_port(1), "feedforward_torque")
    b.ExportOutput(sat.get_output_port(), "spool_torque")
    diagram = b.Build()
    diagram.set_name("cable_controller")
    return diagram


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


@dataclass(frozen=True)
class _Plan:
    """The ports that feed the closed loop: the plan and its feed-forward."""

    plan: OutputPort
    tensions: OutputPort
    torques: OutputPort
    length_correction: OutputPort | None = None


@dataclass(frozen=True)
class _Loop:
    """What :func:`_add_closed_loop` added, for the station's fields."""

    L_ref: np.ndarray
    plant: MultibodyPlant
    platform: RigidBody
    winches: Winches
    estimator: ForwardKinematicsEstimator
    loggers: StationLoggers
    visualizer: MeshcatVisualizer | None
    gripper: Gripper | None


def _add_closed_loop(
    builder: DiagramBuilder,
    robot: CableRobot,
    config: SimulationConfig,
    space: str,
    source: _Plan,
    pose0: np.ndarray,
    theta0: np.ndarray,
    *,
    meshcat: Meshcat | None,
    record: bool,
    payload_mass: float,
    faults: FaultSchedule | None,
    tool_length: float | None,
    target_feasible: OutputPort | None = None,
) -> _Loop:
    """Adds plant, winches, ik, cable_controller, estimator, loggers, drawing; exports the station's ports."""
    n = robot.n_cables
    L_ref = inverse_kinematics(robot, robot.home_pose)
    real = robot.replace(mass=robot.mass + payload_mass) if payload_mass else robot
    real_winches = WinchModel.from_robot(real, L_ref, ea_scale=1.0 + config.ea_error, coulomb=config.coulomb_friction)
    nominal = WinchModel.from_robot(robot, L_ref, coulomb=False)
    parts = add_cdpr_plant(builder, real, pose0)
    plant = parts.plant
    plant.set_name("plant")
    X_WP0 = RigidTransform(RollPitchYaw(pose0[3:]), pose0[:3])
    q = X_WP0.rotation().ToQuaternion()
    x_P0 = np.r_[q.w(), q.x(), q.y(), q.z(), pose0[:3], np.zeros(6)]
    winches = builder.AddNamedSystem(
        "winches",
        Winches(
            real_winches,
            robot.torque_max,
            config.number("time_step"),
            config.control_period,
            int(config.number("encoder_counts")),
            config.velocity_filter_hz,
            theta0,
            x_P0,
            faults,
            config.encoder_noise,
            config.ea_uncertainty,
            catenary=config.cable_model == "catenary",
        ),
    )
    if winches.HasInputPort("encoder_noise"):
        noise = builder.AddNamedSystem(
            "encoder_noise", RandomSource(RandomDistribution.kGaussian, n, config.control_period)
        )
        builder.Connect(noise.get_output_port(), winches.GetInputPort("encoder_noise"))
    if winches.HasInputPort("ea_draw"):  # one draw per run: the first sample at t = 0, then none
        draw = builder.AddNamedSystem("ea_draw", RandomSource(RandomDistribution.kGaussian, n, 1e12))
        builder.Connect(draw.get_output_port(), winches.GetInputPort("ea_draw"))
    builder.Connect(plant.get_state_output_port(), winches.GetInputPort("plant_state"))
    builder.Connect(winches.GetOutputPort("generalized_force"), plant.get_applied_generalized_force_input_port())

    supervisor: Supervisor | None = None
    plan, ff_tensions, ff_torques = source.plan, source.tensions, source.torques
    if faults is not None:  # the plan and its feed-forward pass through the supervisor
        supervisor = builder.AddNamedSystem(
            "supervisor", Supervisor(12 if space == "task" else 2 * n, n, config.control_period, robot)
        )
        builder.Connect(plan, supervisor.GetInputPort("plan"))
        builder.Connect(ff_tensions, supervisor.GetInputPort("feedforward_tensions"))
        builder.Connect(ff_torques, supervisor.GetInputPort("feedforward_torques"))
        plan = supervisor.GetOutputPort("plan")
        ff_tensions = supervisor.GetOutputPort("feedforward_tensions")
        ff_torques = supervisor.GetOutputPort("feedforward_torques")

    corrected = source.length_correction is not None
    ik = builder.AddNamedSystem(
        "ik",
        InverseKinematicsSystem(nominal, corrected) if space == "task" else CableSpaceReference(nominal, corrected),
    )
    if source.length_correction is not None:
        builder.Connect(source.length_correction, ik.GetInputPort("length_correction"))
    builder.Connect(plan, ik.GetInputPort("pose_trajectory" if space == "task" else "cable_trajectory"))
    builder.Connect(ff_tensions, ik.GetInputPort("feedforward_tensions"))
    controller = builder.AddSystem(_controller(robot, config))
    builder.Connect(ik.GetOutputPort("spool_state"), controller.GetInputPort("desired_spool_state"))
    builder.Connect(winches.GetOutputPort("measured_spool_state"), controller.GetInputPort("measured_spool_state"))
    builder.Connect(ff_torques, controller.GetInputPort("feedforward_torque"))
    if controller.HasInputPort("desired_pose"):
        if space != "task":
            raise ConfigError(
                "controller 'computed_torque': needs a task-space plan (the cable-space plan has no pose)"
            )
        builder.Connect(ff_tensions, controller.GetInputPort("feedforward_tensions"))
        builder.Connect(ik.GetOutputPort("desired_pose"), controller.GetInputPort("desired_pose"))
    builder.Connect(controller.GetOutputPort("spool_torque"), winches.GetInputPort("spool_torque"))

    if supervisor is not None:
        monitor = builder.AddNamedSystem("fault_monitor", FaultMonitor(robot, config.control_period, theta0))
        builder.Connect(controller.GetOutputPort("spool_torque"), monitor.GetInputPort("torque"))
        builder.Connect(ff_torques, monitor.GetInputPort("feedforward_torque"))
        builder.Connect(ff_tensions, monitor.GetInputPort("feedforward_tensions"))
        builder.Connect(winches.GetOutputPort("measured_spool_state"), monitor.GetInputPort("measured_spool_state"))
        builder.Connect(ik.GetOutputPort("spool_state"), monitor.GetInputPort("desired_spool_state"))
        builder.Connect(monitor.GetOutputPort("any_fault"), supervisor.GetInputPort("fault"))
        builder.Connect(monitor.GetOutputPort("detection_times"), supervisor.GetInputPort("detection_times"))
        detections = monitor.GetOutputPort("detection_times")
    else:
        detections = builder.AddNamedSystem(
            "no_fault_monitor", ConstantVectorSource(np.full(len(KINDS) * n, np.inf))
        ).get_output_port()

    estimator = builder.AddNamedSystem("estimator", ForwardKinematicsEstimator(robot, config.estimator_period, pose0))
    builder.Connect(winches.GetOutputPort("cable_lengths"), estimator.GetInputPort("cable_lengths"))
    builder.Connect(ff_tensions, estimator.GetInputPort("feedforward_tensions"))
    pose = builder.AddNamedSystem("platform_pose", PlatformPose())
    builder.Connect(plant.get_state_output_port(), pose.get_input_port())

    for name, port in (
        ("plant_state", plant.get_state_output_port()),
        ("platform_pose", pose.get_output_port()),
        ("estimated_pose", estimator.GetOutputPort("estimated_pose")),
        ("cable_lengths", winches.GetOutputPort("cable_lengths")),
        ("cable_tensions", winches.GetOutputPort("cable_tensions")),
        ("spool_state", winches.GetOutputPort("spool_state")),
        ("spool_torques", winches.GetOutputPort("spool_torques")),
        ("fault_detections", detections),
    ):
        builder.ExportOutput(port, name)

    def log(name: str, port: OutputPort, period: float) -> VectorLogSink:
        logger = LogVectorOutput(port, builder, period)
        logger.set_name(f"log_{name}")
        return logger

    period = config.log_period
    loggers = StationLoggers(
        plant_state=log("plant_state", plant.get_state_output_port(), period),
        spool_state=log("spool_state", winches.GetOutputPort("spool_state"), period),
        spool_torques=log("spool_torques", winches.GetOutputPort("spool_torques"), period),
        cable_tensions=log("cable_tensions", winches.GetOutputPort("cable_tensions"), period),
        estimated_pose=log("estimated_pose", estimator.GetOutputPort("estimated_pose"), config.estimator_period),
        fault_detections=None if supervisor is None else log("fault_detections", detections, period),
        stopped_at=None if supervisor is None else log("stopped_at", supervisor.GetOutputPort("stopped_at"), period),
        supervisor_action=None if supervisor is None else log("action", supervisor.GetOutputPort("action"), period),
        target_feasible=None if target_feasible is None else log("target_feasible", target_feasible, period),
    )

    gripper = builder.AddNamedSystem("gripper", Gripper()) if tool_length is not None else None
    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, parts.scene_graph, meshcat, MeshcatVisualizerParams(publish_period=1.0 / config.visual_fps)
        )
        cables = builder.AddNamedSystem(
            "cable_visualizer", CableVisualizer(meshcat, robot, config.visual_fps, record=record)
        )
        builder.Connect(plant.get_state_output_port(), cables.GetInputPort("plant_state"))
        builder.Connect(winches.GetOutputPort("cable_tensions"), cables.GetInputPort("tensions"))
        builder.Connect(winches.GetOutputPort("spool_state"), cables.GetInputPort("spool_state"))
        frame_the_robot(meshcat, robot)
        if gripper is not None and tool_length is not None:
            brick = builder.AddNamedSystem(
                "carried_brick_visualizer",
                CarriedBrickVisualizer(
                    meshcat,
                    config.visual_fps,
                    record,
                    tool_length,
                    np.array([0.0, 0.0, robot.platform_box[0][2]]),
                    HeldBrick(),
                ),
            )
            builder.Connect(plant.get_state_output_port(), brick.GetInputPort("plant_state"))
            builder.Connect(gripper.GetOutputPort("held_brick"), brick.GetInputPort("held_brick"))
    return _Loop(L_ref, plant, parts.platform, winches, estimator, loggers, visualizer, gripper)


def build_diagram(
    robot: CableRobot,
    trajectory: PiecewisePolynomial,
    config: SimulationConfig | None = None,
    *,
    space: str | None = None,
    meshcat: Meshcat | None = None,
    record: bool = False,
    live: bool = False,
    payload_mass: float | PayloadSchedule = 0.0,
    faults: FaultSchedule | None = None,
    tool_length: float | None = None,
) -> CdprStation:
    """Builds the station of ``robot`` following ``trajectory``.

    Args:
        robot: the nominal robot (the controller's model). The plant's cables are
            (1 + config.ea_error) times stiffer and its spools have Coulomb friction.
        trajectory: task space (6 rows, [p; rpy]) or cable space (n rows).
        config: simulation settings (defaults: :class:`SimulationConfig`).
        space: "task" or "cable"; told from the rows when None.
        meshcat: a pydrake Meshcat to draw in (None: no drawing).
        record: record the drawing (``run`` starts and publishes the recording).
        live: while recording, also draw in the browsers open on ``meshcat``
            (costs time; without a browser watching it is wasted).
        payload_mass: a payload (kg) carried throughout, part of the plant's
            platform; or a :class:`PayloadSchedule`, which only the feed-forward
            knows: whoever runs the station changes the platform's inertia in
            the context as payloads are picked and released (as
            :func:`cdpr_drake.diagrams.build.simulate_build` does).
        faults: faults to inject; adds the fault monitor and the supervisor.
        tool_length: adds a :class:`Gripper` (and, with Meshcat, the tool and
            the carried brick drawn, the tool ``tool_length`` m long).
    """
    config = config or SimulationConfig()
    space = trajectory_space(robot, trajectory, space)
    if faults is not None:
        faults.check(robot.n_cables)
    loop_setup = setup_loop(robot, config, check_poses(robot, plan_poses(robot, trajectory, space)))
    config = loop_setup.config
    if robot.has_pulleys and "catenary" in (config.cable_model, config.nominal_cable_model):
        raise ConfigError(
            f"cable_model 'catenary': robot '{robot.name}' has pulleys, and the catenary law takes point anchors; "
            "use 'straight'"
        )
    ff = plan_feedforward(
        robot,
        trajectory,
        space,
        rate_hz=config.feedforward_rate_hz,
        enabled=config.feedforward,
        payload_mass=payload_mass,
        tension_margin=config.number("tension_margin"),
        nominal=config.nominal_cable_model,
        coulomb=config.coulomb_friction,
    )
    builder = DiagramBuilder()
    source = builder.AddNamedSystem("trajectory", TrajectorySource(trajectory, output_derivative_order=1))
    ff_tensions = builder.AddNamedSystem("feedforward_tensions", TrajectorySource(ff.tensions))
    ff_torques = builder.AddNamedSystem("feedforward_torques", TrajectorySource(ff.torques))
    correction = None
    if ff.length_correction is not None:
        correction = builder.AddNamedSystem("sag_correction", TrajectorySource(ff.length_correction)).get_output_port()
    L_ref = inverse_kinematics(robot, robot.home_pose)
    pose0, theta0 = start_state(robot, trajectory, space, ff, L_ref)
    loop = _add_closed_loop(
        builder,
        robot,
        config,
        space,
        _Plan(source.get_output_port(), ff_tensions.get_output_port(), ff_torques.get_output_port(), correction),
        pose0,
        theta0,
        meshcat=meshcat,
        record=record,
        payload_mass=0.0 if isinstance(payload_mass, PayloadSchedule) else float(payload_mass),
        faults=faults,
        tool_length=tool_length,
    )
    diagram = builder.Build()
    diagram.set_name("cdpr_station")
    return _station(
        diagram, robot, config, trajectory, space, ff, pose0, theta0, loop, faults, meshcat, record, live,
        loop_setup=loop_setup,
    )  # fmt: skip


def _station(diagram, robot, config, trajectory, space, ff, pose0, theta0, loop: _Loop, faults, meshcat, record, live,
             teleop=None, loop_setup=None) -> CdprStation:  # fmt: skip
    return CdprStation(
        diagram=diagram,
        robot=robot,
        config=config,
        trajectory=trajectory,
        space=space,
        feedforward=ff,
        L_ref=loop.L_ref,
        pose0=pose0,
        theta0=theta0,
        plant=loop.plant,
        platform=loop.platform,
        winches=loop.winches,
        estimator=loop.estimator,
        loggers=loop.loggers,
        faults=faults,
        meshcat=meshcat,
        visualizer=loop.visualizer,
        record=record,
        live=live,
        gripper=loop.gripper,
        teleop=teleop,
        loop=loop_setup,
    )


def build_teleop_diagram(robot: CableRobot, meshcat: Meshcat, config: SimulationConfig | None = None) -> CdprStation:
    """The station fed by ``MeshcatPoseSliders`` through a :class:`TeleopCommand` (named "trajectory").

    The sliders span the frame box in position and +-30 deg in angle; the
    command refuses targets outside the wrench-feasible workspace (its
    ``refusals`` port, exported as the station's ``teleop_refusals``).
    """
    config = config or SimulationConfig()
    home = robot.home_pose
    lo, hi = robot.frame_box
    loop_setup = setup_loop(robot, config, home[None])
    config = loop_setup.config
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
    command = builder.AddNamedSystem("trajectory", TeleopCommand(robot, config.control_period, meshcat=meshcat))
    builder.Connect(sliders.get_output_port(), command.GetInputPort("target_pose"))
    hold = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.c_[home, home])
    ff = plan_feedforward(robot, hold, "task")
    L_ref = inverse_kinematics(robot, home)
    pose0, theta0 = start_state(robot, hold, "task", ff, L_ref)
    loop = _add_closed_loop(
        builder,
        robot,
        config,
        "task",
        _Plan(*(command.GetOutputPort(p) for p in ("pose_trajectory", "feedforward_tensions", "feedforward_torques"))),
        pose0,
        theta0,
        meshcat=meshcat,
        record=False,
        payload_mass=0.0,
        faults=None,
        tool_length=None,
        target_feasible=command.GetOutputPort("target_feasible"),
    )
    builder.ExportOutput(command.GetOutputPort("refusals"), "teleop_refusals")
    diagram = builder.Build()
    diagram.set_name("cdpr_station")
    return _station(
        diagram, robot, config, hold, "task", ff, pose0, theta0, loop, None, meshcat, False, True, command, loop_setup
    )


def make_simulator(station: CdprStation, generator: RandomGenerator | None = None) -> Simulator:
    """A Drake Simulator of the station, set up by its config (integrator, fixed step), at t = 0.

    Every state starts at its system's default (the plan's start); with
    ``generator``, ``SetRandomContext`` draws the random parts (the encoder
    noise) from it, so that ``RandomSimulation(lambda g: make_simulator(station, g), ...)``
    and ``MonteCarloSimulation`` repeat bit for bit for a seed.
    """
    cfg = station.config
    simulator = Simulator(station.diagram)
    ApplySimulatorConfig(
        SimulatorConfig(integration_scheme=cfg.integrator, max_step_size=cfg.time_step, use_error_control=False),
        simulator,
    )
    if generator is not None:
        station.diagram.SetRandomContext(simulator.get_mutable_context(), generator)
    return simulator


__all__ = [
    "OUTPUT_PORTS",
    "SUBSYSTEMS",
    "CdprStation",
    "StationLoggers",
    "build_diagram",
    "build_teleop_diagram",
    "make_simulator",
    "start_state",
]

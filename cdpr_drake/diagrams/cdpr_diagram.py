"""The cable robot as a Drake Diagram, mirroring the paper's Simscape model.

    trajectory --> ik --> cable_controller --> plant (ground, platform, winches)
                            ^                     |
                            +---- winches <-------+   (cable forces, encoders)

| name               | kind                          | paper's Simscape block |
|--------------------|-------------------------------|------------------------|
| trajectory         | TrajectorySource              | (input signals)        |
| ik                 | InverseKinematicsSystem       | MATLAB Code (cdprIK)   |
| cable_controller   | Diagram: PID + feed-forward,  | Cable Controller       |
|                    | saturation, zero-order hold   |                        |
| winches            | Diagram: CableForceSystem,    | Joint Connections      |
|                    | SpoolEncoder                  |                        |
| plant              | MultibodyPlant: ground,       | Ground (+ the bodies)  |
|                    | platform, winch spools        |                        |
| estimator          | ForwardKinematicsEstimator    | (new)                  |
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydrake.systems.controllers import PidController
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    LogVectorOutput,
    Saturation,
    TrajectorySource,
    VectorLogSink,
    ZeroOrderHold,
)
from pydrake.trajectories import PiecewisePolynomial

from cdpr_drake.cable_model import CableParameters
from cdpr_drake.diagrams.plant import CdprPlant, add_cdpr_plant
from cdpr_drake.errors import CdprError
from cdpr_drake.faults import FaultSchedule
from cdpr_drake.feedforward import FeedforwardPlan, plan_feedforward
from cdpr_drake.kinematics import forward_kinematics, inverse_kinematics
from cdpr_drake.payload import PayloadSchedule
from cdpr_drake.robot import CableRobot
from cdpr_drake.sim_config import SimulationConfig
from cdpr_drake.systems import (
    CableForceSystem,
    CableSpaceReference,
    CableVisualizer,
    ForwardKinematicsEstimator,
    InverseKinematicsSystem,
    SpoolEncoder,
)
from cdpr_drake.systems.faults import FaultMonitor, FaultyWinches, Supervisor
from cdpr_drake.systems.visualization import frame_the_robot

SUBSYSTEMS = ("trajectory", "ik", "cable_controller", "winches", "plant", "estimator")


@dataclass
class CdprDiagram:
    """A built diagram and the handles a simulation needs."""

    diagram: Diagram
    robot: CableRobot
    plant_parts: CdprPlant
    trajectory: PiecewisePolynomial
    space: str
    config: SimulationConfig
    feedforward: FeedforwardPlan
    L_ref: np.ndarray
    loggers: dict[str, VectorLogSink]
    systems: dict[str, Any]
    cable_params: CableParameters
    visualizer: Any = None
    meshcat: Any = None
    extra: dict = field(default_factory=dict)

    @property
    def plant(self):
        return self.plant_parts.plant

    def start_pose(self) -> np.ndarray:
        """The planned pose at the start of the trajectory."""
        x0 = self.trajectory.value(self.trajectory.start_time()).ravel()
        return x0[:6] if self.space == "task" else forward_kinematics(self.robot, x0).pose

    def set_initial_state(self, context) -> None:
        """Platform at rest at the start pose, spools at their desired angles, estimators there too."""
        from pydrake.math import RigidTransform, RollPitchYaw

        robot, plant = self.robot, self.plant
        t0 = self.trajectory.start_time()
        pose0 = self.start_pose()
        plant_context = plant.GetMyMutableContextFromRoot(context)
        plant.SetFreeBodyPose(
            plant_context, self.plant_parts.platform, RigidTransform(RollPitchYaw(pose0[3:]), pose0[:3])
        )
        l = inverse_kinematics(robot, pose0) if self.space == "task" else self.trajectory.value(t0).ravel()
        f = self.feedforward.tensions.value(t0).ravel()
        theta0 = (self.L_ref - (l - f * l / robot.cable_EA)) / robot.spool_radius
        for joint, theta in zip(self.plant_parts.spool_joints, theta0, strict=True):
            joint.set_angle(plant_context, float(theta))
        encoder = self.systems["encoder"]
        encoder_context = encoder.GetMyMutableContextFromRoot(context)
        encoder_context.SetDiscreteState(encoder.initial_state(theta0))
        estimator = self.systems["estimator"]
        estimator.GetMyMutableContextFromRoot(context).SetDiscreteState(0, pose0)
        if "fault_monitor" in self.systems:
            monitor = self.systems["fault_monitor"]
            monitor.GetMyMutableContextFromRoot(context).SetDiscreteState(
                monitor.initial_state(encoder.initial_state(theta0)[: robot.n_cables])
            )
        if "teleop" in self.systems:
            command = self.systems["teleop"]
            command.GetMyMutableContextFromRoot(context).SetDiscreteState(command.initial_state(pose0))


def _controller(robot: CableRobot, config: SimulationConfig) -> Diagram:
    """The paper's Cable Controller: PID on spool angles plus feed-forward, saturated, sampled and held."""
    n = robot.n_cables
    b = DiagramBuilder()
    pid = b.AddNamedSystem("pid", PidController(np.full(n, config.kp), np.full(n, config.ki), np.full(n, config.kd)))
    add = b.AddNamedSystem("add_feedforward", Adder(2, n))
    sat = b.AddNamedSystem("torque_limit", Saturation(-robot.torque_max, robot.torque_max))
    zoh = b.AddNamedSystem("zero_order_hold", ZeroOrderHold(config.control_period, n))
    b.Connect(pid.get_output_port_control(), add.get_input_port(0))
    b.Connect(add.get_output_port(), sat.get_input_port())
    b.Connect(sat.get_output_port(), zoh.get_input_port())
    b.ExportInput(pid.get_input_port_desired_state(), "desired_spool_state")
    b.ExportInput(pid.get_input_port_estimated_state(), "measured_spool_state")
    b.ExportInput(add.get_input_port(1), "feedforward_torque")
    b.ExportOutput(zoh.get_output_port(), "spool_torque")
    diagram = b.Build()
    diagram.set_name("cable_controller")
    return diagram


def _winches(
    params: CableParameters,
    robot: CableRobot,
    L_ref: np.ndarray,
    config: SimulationConfig,
    faults: FaultSchedule | None = None,
):
    """The paper's Joint Connections: cables between spools and platform, and the spool encoders."""
    n = robot.n_cables
    b = DiagramBuilder()
    breaks = None if faults is None else faults.times("cable_break", n)
    forces = b.AddNamedSystem("cable_forces", CableForceSystem(params, breaks))
    encoder = b.AddNamedSystem(
        "encoders",
        SpoolEncoder(
            n, config.encoder_counts, config.control_period, config.velocity_filter_hz, L_ref, robot.spool_radius
        ),
    )
    if faults is not None:
        enc = encoder
        enc.slip_times, enc.slip_offsets = faults.times("encoder_slip", n), faults.values("encoder_slip", n, 0.0)
        enc.noise_times, enc.noise_std = faults.times("encoder_noise", n), faults.values("encoder_noise", n, 0.0)
    b.ExportInput(forces.get_input_port(0), "plant_state")
    b.ConnectInput("plant_state", encoder.get_input_port(0))
    b.ExportOutput(forces.GetOutputPort("generalized_force"), "generalized_force")
    b.ExportOutput(forces.GetOutputPort("tensions"), "tensions")
    b.ExportOutput(encoder.GetOutputPort("spool_state"), "measured_spool_state")
    b.ExportOutput(encoder.GetOutputPort("cable_lengths"), "measured_cable_lengths")
    diagram = b.Build()
    diagram.set_name("winches")
    return diagram, forces, encoder


def _infer_space(robot: CableRobot, traj: PiecewisePolynomial, space: str | None) -> str:
    if space is not None:
        return space
    if traj.rows() == 6 and robot.n_cables != 6:
        return "task"
    if traj.rows() == robot.n_cables and robot.n_cables != 6:
        return "cable"
    raise CdprError(f"trajectory: cannot tell a {traj.rows()}-row trajectory's space; pass space='task' or 'cable'")


def build_diagram(
    robot: CableRobot,
    trajectory: PiecewisePolynomial,
    config: SimulationConfig | None = None,
    *,
    space: str | None = None,
    meshcat=None,
    record: bool = False,
    payload_mass: float | PayloadSchedule = 0.0,
    faults: FaultSchedule | None = None,
    extra_systems: Callable[[DiagramBuilder, ClosedLoop], None] | None = None,
) -> CdprDiagram:
    """Builds the simulation diagram of ``robot`` following ``trajectory``.

    Args:
        robot: the nominal robot (the controller's model). The plant's cables are
            (1 + config.ea_error) times stiffer and its spools have Coulomb friction.
        trajectory: task space (6 rows, [p; rpy]) or cable space (n rows).
        config: simulation settings (defaults: :class:`SimulationConfig`).
        space: "task" or "cable"; inferred from the rows when None.
        meshcat: a pydrake Meshcat to draw in (None: no drawing).
        record: record the drawing for :meth:`Meshcat.StaticHtml`.
        payload_mass: a payload (kg) carried throughout, part of the plant's
            platform; or a :class:`PayloadSchedule`, which only the feed-forward
            knows: whoever runs the diagram changes the platform's inertia in
            the context as payloads are picked and released (as
            :func:`cdpr_drake.diagrams.build.simulate_build` does).
        faults: faults to inject; adds the fault monitor and the supervisor.
        extra_systems: called with the builder and the closed loop's parts
            before the diagram is built, to add systems of one's own.
    """
    config = config or SimulationConfig()
    space = _infer_space(robot, trajectory, space)
    if faults is not None:
        faults.check(robot.n_cables)
    ff = plan_feedforward(
        robot,
        trajectory,
        space,
        enabled=config.feedforward,
        payload_mass=payload_mass,
        tension_margin=config.tension_margin,
    )
    builder = DiagramBuilder()
    source = builder.AddNamedSystem("trajectory", TrajectorySource(trajectory, output_derivative_order=1))
    ff_tensions = builder.AddNamedSystem("feedforward_tensions", TrajectorySource(ff.tensions))
    ff_torques = builder.AddNamedSystem("feedforward_torques", TrajectorySource(ff.torques))
    parts = add_closed_loop(
        builder,
        robot,
        config,
        space,
        source.get_output_port(),
        ff_tensions.get_output_port(),
        ff_torques.get_output_port(),
        meshcat=meshcat,
        record=record,
        payload_mass=0.0 if isinstance(payload_mass, PayloadSchedule) else payload_mass,
        faults=faults,
    )
    parts.systems["trajectory"] = source
    if extra_systems is not None:
        extra_systems(builder, parts)
    diagram = builder.Build()
    diagram.set_name(f"cdpr_{robot.name}")
    return CdprDiagram(
        diagram,
        robot,
        parts.plant_parts,
        trajectory,
        space,
        config,
        ff,
        parts.L_ref,
        parts.loggers,
        parts.systems,
        parts.cable_params,
        parts.visualizer,
        meshcat,
        extra={"faults": faults},
    )


@dataclass
class ClosedLoop:
    """Handles to the parts :func:`add_closed_loop` added."""

    plant_parts: CdprPlant
    L_ref: np.ndarray
    loggers: dict[str, VectorLogSink]
    systems: dict[str, Any]
    cable_params: CableParameters
    visualizer: Any = None


def add_closed_loop(
    builder: DiagramBuilder,
    robot: CableRobot,
    config: SimulationConfig,
    space: str,
    plan_port,
    feedforward_tensions_port,
    feedforward_torques_port,
    *,
    meshcat=None,
    record: bool = False,
    payload_mass: float = 0.0,
    faults: FaultSchedule | None = None,
) -> ClosedLoop:
    """Adds plant, winches, ik, cable_controller, estimator, loggers (and drawing) fed by the given ports.

    ``plan_port`` gives [pose; pose_dot] (12) in task space or [l; l_dot] (2n) in
    cable space; the feed-forward ports give planned tensions and spool torques (n).
    """
    L_ref = inverse_kinematics(robot, robot.home_pose)
    real = robot.replace(mass=robot.mass + payload_mass) if payload_mass else robot
    params = CableParameters.from_robot(real, L_ref, ea_scale=1.0 + config.ea_error, coulomb=config.coulomb_friction)
    parts = add_cdpr_plant(builder, real)
    plant = parts.plant
    plant.set_name("plant")
    winches, forces, encoder = _winches(params, robot, L_ref, config, faults)
    builder.AddSystem(winches)
    supervisor: Any = None
    if faults is not None:  # the plan and its feed-forward pass through the supervisor
        n = robot.n_cables
        supervisor = builder.AddNamedSystem(
            "supervisor", Supervisor(12 if space == "task" else 2 * n, n, config.control_period, robot)
        )
        builder.Connect(plan_port, supervisor.GetInputPort("plan"))
        builder.Connect(feedforward_tensions_port, supervisor.GetInputPort("feedforward_tensions"))
        builder.Connect(feedforward_torques_port, supervisor.GetInputPort("feedforward_torques"))
        plan_port = supervisor.GetOutputPort("plan")
        feedforward_tensions_port = supervisor.GetOutputPort("feedforward_tensions")
        feedforward_torques_port = supervisor.GetOutputPort("feedforward_torques")
    builder.Connect(plant.get_state_output_port(), winches.GetInputPort("plant_state"))
    builder.Connect(winches.GetOutputPort("generalized_force"), plant.get_applied_generalized_force_input_port())

    ik_system = InverseKinematicsSystem(robot, L_ref) if space == "task" else CableSpaceReference(robot, L_ref)
    ik = builder.AddNamedSystem("ik", ik_system)
    builder.Connect(plan_port, ik.GetInputPort("pose_trajectory" if space == "task" else "cable_trajectory"))
    builder.Connect(feedforward_tensions_port, ik.GetInputPort("feedforward_tensions"))

    controller = builder.AddSystem(_controller(robot, config))
    builder.Connect(ik.GetOutputPort("spool_state"), controller.GetInputPort("desired_spool_state"))
    builder.Connect(winches.GetOutputPort("measured_spool_state"), controller.GetInputPort("measured_spool_state"))
    builder.Connect(feedforward_torques_port, controller.GetInputPort("feedforward_torque"))
    torque_port = controller.GetOutputPort("spool_torque")
    monitor: Any = None
    if faults is not None:
        real_winches = builder.AddNamedSystem("faulty_winches", FaultyWinches(robot, faults))
        builder.Connect(torque_port, real_winches.get_input_port(0))
        builder.Connect(real_winches.get_output_port(0), plant.get_actuation_input_port())
        monitor = builder.AddNamedSystem("fault_monitor", FaultMonitor(robot, config.control_period))
        builder.Connect(torque_port, monitor.GetInputPort("torque"))
        builder.Connect(feedforward_torques_port, monitor.GetInputPort("feedforward_torque"))
        builder.Connect(feedforward_tensions_port, monitor.GetInputPort("feedforward_tensions"))
        builder.Connect(winches.GetOutputPort("measured_spool_state"), monitor.GetInputPort("measured_spool_state"))
        builder.Connect(ik.GetOutputPort("spool_state"), monitor.GetInputPort("desired_spool_state"))
        builder.Connect(monitor.GetOutputPort("any_fault"), supervisor.GetInputPort("fault"))
        builder.Connect(monitor.GetOutputPort("detection_times"), supervisor.GetInputPort("detection_times"))
    else:
        builder.Connect(torque_port, plant.get_actuation_input_port())

    estimator = builder.AddNamedSystem("estimator", ForwardKinematicsEstimator(robot, config.estimator_period))
    builder.Connect(winches.GetOutputPort("measured_cable_lengths"), estimator.GetInputPort("cable_lengths"))
    builder.Connect(feedforward_tensions_port, estimator.GetInputPort("feedforward_tensions"))

    period = config.log_period
    loggers = {
        "state": LogVectorOutput(plant.get_state_output_port(), builder, period),
        "torques": LogVectorOutput(controller.GetOutputPort("spool_torque"), builder, period),
        "estimated_pose": LogVectorOutput(estimator.GetOutputPort("estimated_pose"), builder, config.estimator_period),
    }
    if faults is not None:
        loggers["detection_times"] = LogVectorOutput(monitor.GetOutputPort("detection_times"), builder, period)
        loggers["stopped_at"] = LogVectorOutput(supervisor.GetOutputPort("stopped_at"), builder, period)
        loggers["action"] = LogVectorOutput(supervisor.GetOutputPort("action"), builder, period)
    for name, logger in loggers.items():
        logger.set_name(f"log_{name}")

    visualizer = None
    if meshcat is not None:
        from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams

        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, parts.scene_graph, meshcat, MeshcatVisualizerParams(publish_period=1.0 / config.visual_fps)
        )
        cables = builder.AddNamedSystem(
            "cable_visualizer", CableVisualizer(meshcat, robot, config.visual_fps, record=record)
        )
        builder.Connect(plant.get_state_output_port(), cables.GetInputPort("plant_state"))
        builder.Connect(winches.GetOutputPort("tensions"), cables.GetInputPort("tensions"))
        frame_the_robot(meshcat, robot)
    systems = {
        "ik": ik,
        "cable_controller": controller,
        "winches": winches,
        "cable_forces": forces,
        "encoder": encoder,
        "estimator": estimator,
    }
    if faults is not None:
        systems.update(supervisor=supervisor, fault_monitor=monitor)
    return ClosedLoop(parts, L_ref, loggers, systems, params, visualizer)

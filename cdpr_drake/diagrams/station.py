"""The station is the robot: one Diagram named ``cdpr_station`` with the plant, the winches and the estimator.

    spool_torque --> winches --> plant (ground, platform)
                       ^  |        |
                       |  +--------+--> estimator (FK of the encoders' lengths)
                       +---------------(platform state)

| part (GetSubsystemByName) | kind                                   | paper's Simscape block |
|---------------------------|----------------------------------------|------------------------|
| winches                   | Winches: spools, cables, encoders, the | Joint Connections      |
|                           | motor drivers' torque latch            |                        |
| plant                     | MultibodyPlant: ground, platform       | Ground (+ the body)    |
| estimator                 | ForwardKinematicsEstimator             | (new)                  |

Its ports are :data:`STATION_INPUTS` and :data:`STATION_OUTPUTS`; a
controller (:mod:`cdpr_drake.diagrams.controllers`, or a user's) is built
outside it and drives ``spool_torque``. Unconnected, the station holds its
default state (the platform at its start pose, the spools at rest there);
``FixValue`` on ``spool_torque`` drives it. Every system sets its own default
state, so ``SetRandomContext`` (Drake's Monte Carlo tools) draws only the
random parts (encoder noise, the cables' EA) and leaves the rest at its default.

:func:`cdpr_drake.diagrams.hardware.make_station_interface` is the Diagram with
the same command port that talks to the real winch drivers over LCM.
"""

from __future__ import annotations

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import AffineSystem, Demultiplexer, RandomSource

from cdpr_drake.cables.laws import plant_cable_law
from cdpr_drake.cables.winch_law import WinchModel, nominal_unstretched_length
from cdpr_drake.diagrams.plant import add_cdpr_plant
from cdpr_drake.kinematics.loop_closure import home_lengths, inverse_kinematics
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.planning.feedforward import static_tensions
from cdpr_drake.settings.fault_schedule import FaultSchedule
from cdpr_drake.settings.resolution import resolve_loop
from cdpr_drake.settings.simulation import ResolvedConfig, SimulationConfig, default_settings
from cdpr_drake.systems import CableVisualizer, ForwardKinematicsEstimator, Winches
from cdpr_drake.systems.platform_pose import PlatformPose
from cdpr_drake.views.meshcat_scene import frame_the_robot

STATION_SUBSYSTEMS = ("winches", "plant", "estimator")
"""The named parts of the station that mirror the paper's Simscape blocks."""

STATION_INPUTS = {
    "spool_torque": "the motor drivers' torque command (n; N m), latched every control period and clipped "
    "to the winches' limits; unconnected, the static tensions' torques at the start pose",
    "feedforward_tensions": "optional: the planned tensions (n; N) the estimator stretches the measured lengths "
    "by; unconnected, the static tensions at the start pose",
}
"""The station's input ports."""

STATION_OUTPUTS = {
    "plant_state": "the platform's [q_WP (w, x, y, z); p_WPo; w_WP; v_WPo] (13)",
    "platform_pose": "the true pose [x, y, z, roll, pitch, yaw] (6; m, rad)",
    "estimated_pose": "the FK estimator's pose from the encoders (6)",
    "cable_lengths": "the encoders' unstretched cable lengths (n; m)",
    "cable_tensions": "cable tensions (n; N), 0 when slack",
    "spool_state": "the spools' true [theta; theta_dot] (2n; rad, rad/s)",
    "measured_spool_state": "the encoders' [theta; theta_dot] (2n; rad, rad/s): what a controller reads",
    "spool_torques": "the latched, limited motor torques (n; N m)",
    "estimator_cold_restarts": "the FK estimator's warm solves redone by its global search so far (1)",
}
"""The station's output ports (the simulation's; the hardware interface has the measured ones)."""


def station_settings(robot: CableRobot, config: SimulationConfig | None, pose: np.ndarray) -> ResolvedConfig:
    """``config`` resolved: as given when it already is (a loop resolved it at its plan's poses), else its
    "auto" settings resolved at ``pose``, the start of a run without a plan (a bare station, teleoperation,
    the hardware interface)."""
    config = config or default_settings(robot)
    if not isinstance(config, ResolvedConfig):
        config = resolve_loop(robot, config, np.asarray(pose, float)[None]).config
    return config


def rest_state(robot: CableRobot, pose: np.ndarray, tension_margin: float, L_ref: np.ndarray) -> np.ndarray:
    """(n,) the spools' angles (rad) that hold the platform at rest at ``pose`` (6,) under the static tensions."""
    f = static_tensions(robot, pose[None], tension_margin)[0]
    l0 = nominal_unstretched_length(inverse_kinematics(robot, pose), f, robot.cable_EA)
    return (L_ref - l0) / robot.spool_radius


_WINCH_OUTPUTS = ("cable_lengths", "cable_tensions", "spool_state", "measured_spool_state", "spool_torques")


def _add_winch_outputs(builder: DiagramBuilder, winches: Winches, L_ref: np.ndarray, rho: np.ndarray) -> dict:
    """The winch state cut into its named signals by Drake systems (C++: no Python per evaluation).

    A ``Demultiplexer`` (``winch_outputs``) splits the state into its parts; the encoders' cable lengths
    L_ref - rho theta_m are a state-less ``AffineSystem`` (``encoder_lengths``) of measured_spool_state.
    """
    parts = {name: part for name, part in winches.layout.parts.items() if part.stop > part.start}  # in order
    demux = builder.AddNamedSystem("winch_outputs", Demultiplexer([part.stop - part.start for part in parts.values()]))
    builder.Connect(winches.GetOutputPort("winch_state"), demux.get_input_port())
    ports = {name: demux.get_output_port(i) for i, name in enumerate(parts)}
    n = rho.size
    D = np.hstack([-np.diag(rho), np.zeros((n, n))])
    lengths = builder.AddNamedSystem(
        "encoder_lengths", AffineSystem(np.zeros((0, 0)), np.zeros((0, 2 * n)), np.zeros(0), np.zeros((n, 0)), D,
                                        np.asarray(L_ref, float), 0.0),
    )  # fmt: skip
    builder.Connect(ports["measured_spool_state"], lengths.get_input_port())
    ports["cable_lengths"] = lengths.get_output_port()
    return ports


def make_station(
    robot: CableRobot,
    config: SimulationConfig | None = None,
    *,
    pose0: np.ndarray | None = None,
    theta0: np.ndarray | None = None,
    payload_mass: float = 0.0,
    faults: FaultSchedule | None = None,
    estimator: bool = True,
    meshcat: Meshcat | None = None,
    record: bool = False,
) -> Diagram:
    """The robot as the Diagram ``cdpr_station`` (see the module docstring and :data:`STATION_OUTPUTS`).

    Args:
        robot: the robot; the plant's cables are (1 + config.plant.ea_error) times stiffer than its EA and its
            spools have Coulomb friction when config.plant.coulomb_friction.
        config: simulation settings; its "auto" settings are resolved at the start pose.
        pose0: (6,) the platform's default pose (default: the robot's home pose).
        theta0: (n,) the spools' default angles (rad), zero at the home pose's unstretched lengths (default:
            at rest at pose0 under the static tensions).
        payload_mass: kg carried by the plant's platform throughout.
        faults: faults the winches inject (cable breaks, lowered limits, encoder slips and noise).
        estimator: include the FK estimator (``estimated_pose``).
        meshcat, record: draw the platform and the cables in Meshcat (and into a recording).

    The same ports on a real robot: :func:`cdpr_drake.diagrams.hardware.make_station_interface`.
    """
    pose0 = robot.home_pose if pose0 is None else np.asarray(pose0, float)
    config = station_settings(robot, config, pose0)
    L_ref = home_lengths(robot)
    if theta0 is None:
        theta0 = rest_state(robot, pose0, float(config.tension_margin), L_ref)
    plant_cable_law(config.plant.cable_model).check(robot)
    n = robot.n_cables
    builder = DiagramBuilder()
    real = robot.replace(mass=robot.mass + payload_mass) if payload_mass else robot
    margin = float(config.tension_margin)
    f_rest = static_tensions(robot, pose0[None], margin)[0]  # the estimator's default stretch
    f_hold = static_tensions(real, pose0[None], margin)[0] if payload_mass else f_rest  # the drivers' default
    real_winches = WinchModel.from_robot(
        real, L_ref, ea_scale=1.0 + config.plant.ea_error, coulomb=config.plant.coulomb_friction
    )
    parts = add_cdpr_plant(builder, real, pose0, geometry=meshcat is not None)
    plant = parts.plant
    plant.set_name("plant")
    q = RigidTransform(RollPitchYaw(pose0[3:]), pose0[:3]).rotation().ToQuaternion()
    x_P0 = np.r_[q.w(), q.x(), q.y(), q.z(), pose0[:3], np.zeros(6)]
    winches = builder.AddNamedSystem(
        "winches",
        Winches(
            real_winches,
            torque_limit=robot.torque_max,
            time_step=config.number("time_step"),
            control_period=config.number("control_period"),
            encoder_counts=int(config.number("encoders.counts")),
            filter_hz=config.encoders.velocity_filter_hz,
            theta0=np.asarray(theta0, float),
            x_P0=x_P0,
            faults=faults,
            noise_rms=config.encoders.noise,
            ea_uncertainty=config.plant.ea_uncertainty,
            cable_model=config.plant.cable_model,
            default_torque=robot.spool_radius * f_hold,
        ),
    )
    winch_outputs = _add_winch_outputs(builder, winches, L_ref, robot.spool_radius)
    if winches.HasInputPort("encoder_noise"):
        noise = builder.AddNamedSystem(
            "encoder_noise", RandomSource(RandomDistribution.kGaussian, n, config.number("control_period"))
        )
        builder.Connect(noise.get_output_port(), winches.GetInputPort("encoder_noise"))
    if winches.HasInputPort("ea_draw"):  # one draw per run: the first sample at t = 0, then none
        draw = builder.AddNamedSystem("ea_draw", RandomSource(RandomDistribution.kGaussian, n, 1e12))
        builder.Connect(draw.get_output_port(), winches.GetInputPort("ea_draw"))
    builder.Connect(plant.get_state_output_port(), winches.GetInputPort("plant_state"))
    builder.Connect(winch_outputs["generalized_force"], plant.get_applied_generalized_force_input_port())
    builder.ExportInput(winches.GetInputPort("spool_torque"), "spool_torque")
    pose = builder.AddNamedSystem("platform_pose", PlatformPose())
    builder.Connect(plant.get_state_output_port(), pose.get_input_port())
    outputs = {
        "plant_state": plant.get_state_output_port(),
        "platform_pose": pose.get_output_port(),
        **{name: winch_outputs[name] for name in _WINCH_OUTPUTS},
    }
    if estimator:
        fk = builder.AddNamedSystem(
            "estimator", ForwardKinematicsEstimator(robot, config.estimator_period, pose0, f_rest)
        )
        builder.Connect(winch_outputs["cable_lengths"], fk.GetInputPort("cable_lengths"))
        builder.ExportInput(fk.GetInputPort("feedforward_tensions"), "feedforward_tensions")
        outputs["estimated_pose"] = fk.GetOutputPort("estimated_pose")
        outputs["estimator_cold_restarts"] = fk.GetOutputPort("cold_restarts")
    if meshcat is not None:
        MeshcatVisualizer.AddToBuilder(
            builder, parts.scene_graph, meshcat, MeshcatVisualizerParams(publish_period=config.drawing_period())
        ).set_name("meshcat_visualizer")
        cables = builder.AddNamedSystem(
            "cable_visualizer", CableVisualizer(meshcat, robot, 1.0 / config.drawing_period(), record=record)
        )
        builder.Connect(plant.get_state_output_port(), cables.GetInputPort("plant_state"))
        builder.Connect(winch_outputs["cable_tensions"], cables.GetInputPort("tensions"))
        builder.Connect(winch_outputs["spool_state"], cables.GetInputPort("spool_state"))
        frame_the_robot(meshcat, robot)
    for name in STATION_OUTPUTS:
        if name in outputs:
            builder.ExportOutput(outputs[name], name)
    diagram = builder.Build()
    diagram.set_name("cdpr_station")
    return diagram


__all__ = ["STATION_INPUTS", "STATION_OUTPUTS", "STATION_SUBSYSTEMS", "make_station", "rest_state", "station_settings"]

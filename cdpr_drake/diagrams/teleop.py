"""Teleoperation: Meshcat pose sliders drive the simulated robot, live."""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput
from pydrake.trajectories import PiecewisePolynomial

from cdpr_drake.diagrams.cdpr_diagram import CdprDiagram, add_closed_loop
from cdpr_drake.feedforward import plan_feedforward
from cdpr_drake.robot import CableRobot
from cdpr_drake.sim_config import SimulationConfig
from cdpr_drake.systems.teleop import TeleopCommand


def build_teleop_diagram(robot: CableRobot, meshcat, config: SimulationConfig | None = None) -> CdprDiagram:
    """The closed loop fed by ``MeshcatPoseSliders`` through a :class:`TeleopCommand` (named "teleop").

    The sliders span the frame box in position and +-30 deg in angle; the
    command refuses targets outside the wrench-feasible workspace.
    """
    from pydrake.visualization import MeshcatPoseSliders

    config = config or SimulationConfig()
    home = robot.home_pose
    lo, hi = robot.frame_box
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
    command = builder.AddNamedSystem("teleop", TeleopCommand(robot, config.control_period, meshcat=meshcat))
    builder.Connect(sliders.get_output_port(), command.GetInputPort("target_pose"))
    loop = add_closed_loop(
        builder,
        robot,
        config,
        "task",
        command.GetOutputPort("pose_trajectory"),
        command.GetOutputPort("feedforward_tensions"),
        command.GetOutputPort("feedforward_torques"),
        meshcat=meshcat,
    )
    loop.loggers["target_feasible"] = LogVectorOutput(
        command.GetOutputPort("target_feasible"), builder, config.log_period
    )
    loop.systems.update(teleop=command, sliders=sliders)
    diagram = builder.Build()
    diagram.set_name(f"cdpr_{robot.name}_teleop")
    hold = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.c_[home, home])
    parts = CdprDiagram(
        diagram,
        robot,
        loop.plant_parts,
        hold,
        "task",
        config,
        plan_feedforward(robot, hold, "task"),
        loop.L_ref,
        loop.loggers,
        loop.systems,
        loop.cable_params,
        loop.visualizer,
        meshcat,
    )
    return parts

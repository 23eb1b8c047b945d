"""The loop over LCM against the driver simulator, in one process: the hardware interface's test bench."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput
from pydrake.trajectories import PiecewisePolynomial

from cdpr_drake.diagrams.hardware import make_driver_simulator
from cdpr_drake.diagrams.loop import LoopOptions, build_diagram, poses_at, simulator_for
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.settings.simulation import SimulationConfig


@dataclass
class LcmRun:
    """A loop run over LCM: the driver simulator's true platform pose against the plan.

    Attributes: t (T,), actual_pose (T, 6), planned_pose (T, 6), tensions (T, n), max_position_error_m,
    rms_position_error_m.
    """

    t: np.ndarray
    actual_pose: np.ndarray
    planned_pose: np.ndarray
    tensions: np.ndarray

    @property
    def position_errors(self) -> np.ndarray:
        return np.linalg.norm(self.actual_pose[:, :3] - self.planned_pose[:, :3], axis=1)

    @property
    def max_position_error_m(self) -> float:
        return float(self.position_errors.max())

    @property
    def rms_position_error_m(self) -> float:
        return float(np.sqrt(np.mean(self.position_errors**2)))


def run_over_lcm(
    robot: CableRobot,
    trajectory: PiecewisePolynomial,
    config: SimulationConfig | None = None,
    *,
    url: str = "memq://",
    t_final: float | None = None,
) -> LcmRun:
    """The default loop (reference -> controller -> hardware interface) against the driver simulator, over
    one in-process LCM (``url``), the two Diagrams stepped in lock-step one control period at a time."""
    lcm = DrakeLcm(url)
    loop = build_diagram(robot, trajectory, config, LoopOptions(hardware=True, lcm=lcm))
    cfg = loop.config
    driver = make_driver_simulator(robot, cfg, lcm, pose0=loop.pose0, theta0=loop.theta0)
    # Two Diagrams that share no port, only the LCM channels; one Simulator steps both on one clock (the
    # test's stand-in for the controller's and the drives' real time), so that the order of the
    # messages is the hardware's: status at tick + 0.05 T, command at tick + 0.95 T, latched at the next tick.
    builder = DiagramBuilder()
    builder.AddSystem(loop.diagram)
    drv = builder.AddSystem(driver)
    pose_log = LogVectorOutput(drv.GetOutputPort("platform_pose"), builder, cfg.logging.log_period)
    tension_log = LogVectorOutput(drv.GetOutputPort("cable_tensions"), builder, cfg.logging.log_period)
    simulator = simulator_for(builder.Build(), cfg)
    simulator.Initialize()
    t_end = trajectory.end_time() + 0.5 if t_final is None else float(t_final)
    simulator.AdvanceTo(t_end)
    context = simulator.get_context()
    poses = pose_log.FindLog(context)
    t = poses.sample_times()
    planned = poses_at(robot, trajectory, loop.space, t)[0]
    return LcmRun(t, poses.data().T, planned, tension_log.FindLog(context).data().T)


__all__ = ["LcmRun", "run_over_lcm"]

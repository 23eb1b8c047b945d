"""Stability of the sampled cable-control loop at a static pose: :mod:`cdpr_drake.control.design`'s analysis.

Kept under ``diagrams`` for the name users know; the analysis needs no
Diagram (the plant linearises in numpy, checked against Drake's
MultibodyPlant in the tests).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cdpr_drake.control.design import linearize
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.settings.resolution import resolve_loop
from cdpr_drake.settings.simulation import SimulationConfig, default_settings


@dataclass(frozen=True)
class LoopStability:
    """The linearised sampled loop at one pose.

    Attributes:
        spectral_radius: largest |eigenvalue| of the closed-loop map (< 1: stable).
        gain_margin: the factor on all the gains at which the loop turns unstable.
        gain_margin_db: 20 log10(gain_margin).
        dominant_hz, dominant_damping: frequency (Hz) and damping ratio of the
            least damped closed-loop mode.
        open_loop_hz: undamped frequencies of the plant's modes (Hz), ascending.
    """

    spectral_radius: float
    gain_margin: float
    gain_margin_db: float
    dominant_hz: float
    dominant_damping: float
    open_loop_hz: np.ndarray


def loop_stability(
    robot: CableRobot, config: SimulationConfig | None = None, pose: np.ndarray | None = None
) -> LoopStability:
    """The loop of ``config`` (its "auto" settings resolved) at ``pose`` (default: home), unstable or not."""
    config = config or default_settings(robot)
    pose = robot.home_pose if pose is None else np.asarray(pose, float)
    setup = resolve_loop(robot, config, pose[None])
    report = setup.reports[0]
    mode = report.least_damped
    wn = np.sort(np.abs(np.linalg.eigvals(linearize(robot, pose, 1.0 + config.plant.ea_error).A)))
    return LoopStability(
        report.spectral_radius,
        report.gain_margin,
        float(20 * np.log10(max(report.gain_margin, 1e-300))),
        mode.hz,
        mode.damping,
        np.unique(np.round(wn / (2 * np.pi), 1)),
    )

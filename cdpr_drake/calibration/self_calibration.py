"""Self-calibration from redundant cable lengths alone (no laser)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cdpr_drake.calibration.lasers import BASE_PLANE
from cdpr_drake.calibration.problem import (
    CalibrationResult,
    JointProblem,
    check_lengths,
    gauge_rows,
    parameter_layout,
    require_identifiable,
    solve_and_report,
)
from cdpr_drake.common.errors import CalibrationError
from cdpr_drake.model.robot import CableRobot


def calibrate_self(
    nominal_robot: CableRobot,
    lengths: np.ndarray,
    parameters: Sequence[str] = ("frame_anchors", "length_offsets"),
    *,
    gauge_weight: float = 1e3,
    max_nfev: int = 300,
    accept_rms: float = 2e-4,
    allow_unidentifiable: bool = False,
) -> CalibrationResult:
    """Self-calibration from redundant cable lengths alone (no laser).

    With n > 6 cables each pose gives n - 6 consistency conditions: the
    encoder readings plus their offsets, L_j + delta, must be the lengths of
    one rigid pose. The same joint problem as :func:`calibrate_laser_plane`
    without readings; the frame's rigid motion (6 directions) is the gauge.
    """
    L = check_lengths(nominal_robot, lengths)
    if nominal_robot.n_cables <= 6:
        raise CalibrationError("self-calibration needs redundant cables (n > 6)")
    layout = parameter_layout(parameters, ("frame_anchors", "platform_anchors", "length_offsets"), nominal_robot, 0)
    gauge = gauge_weight * gauge_rows(layout, nominal_robot, "spatial")
    problem = JointProblem(nominal_robot, L, np.zeros((L.shape[0], 0)), [], BASE_PLANE, layout, gauge, 6)
    require_identifiable(problem, allow_unidentifiable, f"{L.shape[0]} poses")
    return solve_and_report(problem, nominal_robot, layout, [], max_nfev, accept_rms, None)

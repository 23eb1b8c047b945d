"""Self-calibration from redundant cable lengths alone (no laser)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cdpr_drake.calibration.lasers import BASE_PLANE
from cdpr_drake.calibration.problem import (
    CalibrationResult,
    JointProblem,
    check_lengths,
    check_noise,
    default_starts,
    gauge_rows,
    parameter_layout,
    require_identifiable,
    solve_and_report,
)
from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import CalibrationError
from cdpr_drake.model.robot import CableRobot


def calibrate_self(
    nominal_robot: CableRobot,
    lengths: np.ndarray,
    parameters: Sequence[str] = ("frame_anchors", "length_offsets"),
    *,
    length_noise: float = 1e-5,
    gauge_weight: float = 1e3,
    max_nfev: int = 300,
    accept_rms: float | None = None,
    allow_unidentifiable: bool = False,
    initial_poses: np.ndarray | None = None,
    progress=None,
) -> CalibrationResult:
    """Self-calibration from redundant cable lengths alone (no laser).

    With n > 6 cables each pose gives n - 6 consistency conditions: the
    encoder readings plus their offsets, L_j + delta, must be the lengths of
    one rigid pose. The same joint problem as
    :func:`~cdpr_drake.calibration.laser_plane.calibrate_laser_plane` without
    readings, from the same starts (the commanded poses first when given);
    the frame's rigid motion (6 directions) is the gauge.

    Args:
        nominal_robot: the model before calibration (n > 6 cables).
        lengths: (M, n) encoder readings at the M poses (every cable taut).
        parameters: among frame_anchors, platform_anchors, length_offsets.
        length_noise: the encoders' standard deviation (m): what "at the noise"
            means for ``fit_ok``.
        gauge_weight: weight of the convention rows fixing the gauge.
        max_nfev: the solver's evaluation budget per start.
        accept_rms: an RMS length residual (m) above which the fit is not to be
            used; default :data:`~cdpr_drake.calibration.problem.ACCEPT_FACTOR`
            times ``length_noise``.
        allow_unidentifiable: return a fit (fit_ok False) instead of raising
            when the poses cannot identify the parameters.
        initial_poses: (M, 6) where the robot was sent (the commanded poses).
        progress: called with the fraction of the work done.
    """
    input_checks.instance(nominal_robot, CableRobot, "calibrate_self: nominal_robot")
    L = check_lengths(nominal_robot, lengths)
    if nominal_robot.n_cables <= 6:
        raise CalibrationError("self-calibration needs redundant cables (n > 6)")
    if initial_poses is not None:
        initial_poses = input_checks.array(initial_poses, "initial_poses", CalibrationError, (L.shape[0], 6),
                                         -input_checks.MAX_COORDINATE, input_checks.MAX_COORDINATE)  # fmt: skip
    _, accept = check_noise(1.0, length_noise, 1.0, accept_rms)  # no readings: only the lengths are held to it
    layout = parameter_layout(parameters, ("frame_anchors", "platform_anchors", "length_offsets"), nominal_robot, 0)
    gauge = gauge_weight * gauge_rows(layout, nominal_robot, "spatial")
    problem = JointProblem(nominal_robot, L, np.zeros((L.shape[0], 0)), [], BASE_PLANE, layout, gauge, 6)
    require_identifiable(problem, allow_unidentifiable, f"{L.shape[0]} poses")
    starts = default_starts(problem, initial_poses, max_nfev)
    return solve_and_report(problem, nominal_robot, layout, [], max_nfev, accept, progress, starts)

"""Laser-to-plane calibration (paper eq. 4, made to work) and the choice of its poses."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cdpr_drake.calibration.lasers import BASE_PLANE, Laser, Plane, check_lasers, check_plane, laser_readings
from cdpr_drake.calibration.problem import (
    PARAMETERS,
    CalibrationResult,
    Identifiability,
    JointProblem,
    check_lengths,
    check_noise,
    default_starts,
    gauge_rows,
    identifiability,
    parameter_layout,
    require_identifiable,
    solve_and_report,
)
from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import CalibrationError
from cdpr_drake.kinematics.loop_closure import inverse_kinematics
from cdpr_drake.model.robot import CableRobot


def calibrate_laser_plane(
    nominal_robot: CableRobot,
    lengths: np.ndarray,
    distances: np.ndarray,
    lasers: Sequence[Laser],
    plane: Plane = BASE_PLANE,
    parameters: Sequence[str] = ("frame_anchors",),
    *,
    fixed_orientation: bool = False,
    reading_noise: float = 1e-4,
    length_noise: float = 1e-5,
    gauge_weight: float = 1e3,
    length_weight: float | None = None,
    max_nfev: int = 200,
    accept_rms: float | None = None,
    allow_unidentifiable: bool = False,
    initial_poses: np.ndarray | None = None,
    progress=None,
) -> CalibrationResult:
    """Identifies ``parameters`` from laser distances to a plane (paper eq. 4, made to work).

    One least-squares problem over the parameters and the M poses together
    (see :class:`~cdpr_drake.calibration.problem.JointProblem`): the readings
    and the cable lengths the true robot has at each pose, each over its
    sensor's noise, with an analytic Jacobian; no pose is recomputed by FK
    inside a residual. It is run from several starts and the lowest cost kept
    (:func:`~cdpr_drake.calibration.problem.default_starts`: the commanded
    poses when given, the nominal model's FK poses from home and its best ones,
    and a fit with the orientation held level first), so the answer does not
    hang on one start's luck.

    Args:
        nominal_robot: the model before calibration.
        lengths: (M, n) encoder readings of the cable lengths at the M poses
            (every cable taut; true lengths = lengths + length offsets).
        distances: (M, k) readings of the k lasers (m).
        lasers: k (origin_P, direction_P) pairs in the platform frame.
        plane: (normal_W, offset) of the plane {x : normal . x = offset}.
        parameters: blocks among :data:`PARAMETERS`.
        fixed_orientation: treat the robot as a 3-DoF Cartesian mechanism whose
            orientation is held at zero (the paper's working case).
        reading_noise, length_noise: the standard deviations of the lasers' and
            the encoders' readings (m): they weight the residuals and set what
            "at the noise" means for ``fit_ok``.
        gauge_weight: weight of the convention rows fixing the gauge.
        length_weight: weight of the length residuals against the readings'
            (default reading_noise / length_noise).
        max_nfev: the solver's evaluation budget per start.
        accept_rms: an RMS reading or length residual (m) above which the fit is
            not to be used; default :data:`ACCEPT_FACTOR` times each noise.
        allow_unidentifiable: return a fit (fit_ok False) when the poses and
            lasers cannot identify the parameters, instead of raising.
        initial_poses: (M, 6) where the robot was sent (the commanded poses):
            the first start.
        progress: called with the fraction of the work done.

    Raises:
        CalibrationError: bad data, or (unless ``allow_unidentifiable``) a setup
            that cannot identify the parameters; the message says what to add.
    """
    input_checks.instance(nominal_robot, CableRobot, "calibrate_laser_plane: nominal_robot")
    L = check_lengths(nominal_robot, lengths)
    if initial_poses is not None:
        initial_poses = input_checks.array(initial_poses, "initial_poses", CalibrationError, (L.shape[0], 6),
                                         -input_checks.MAX_COORDINATE, input_checks.MAX_COORDINATE)  # fmt: skip
    lasers = check_lasers(lasers)
    plane = check_plane(plane)
    limit = input_checks.MAX_COORDINATE
    s_meas = input_checks.array(distances, "distances", CalibrationError, (L.shape[0], len(lasers)), -limit, limit, "m")
    weight, accept = check_noise(reading_noise, length_noise, length_weight, accept_rms)
    layout = parameter_layout(parameters, PARAMETERS, nominal_robot, len(lasers))
    gauge = gauge_weight * gauge_rows(layout, nominal_robot, "planar")
    dof = 3 if fixed_orientation else 6
    problem = JointProblem(nominal_robot, L, s_meas, lasers, plane, layout, gauge, dof, weight)
    require_identifiable(problem, allow_unidentifiable, f"{L.shape[0]} poses and {len(lasers)} laser(s)")
    starts = default_starts(problem, initial_poses, max_nfev)
    return solve_and_report(problem, nominal_robot, layout, lasers, max_nfev, accept, progress, starts)


def observability(
    nominal_robot: CableRobot,
    poses: np.ndarray,
    lasers: Sequence[Laser],
    plane: Plane = BASE_PLANE,
    parameters: Sequence[str] = ("frame_anchors",),
) -> Identifiability:
    """What measurements at ``poses`` (M, 6) can identify of ``parameters``, before any is taken."""
    lasers, plane = check_lasers(lasers), check_plane(plane)
    L = inverse_kinematics(nominal_robot, poses)
    layout = parameter_layout(parameters, PARAMETERS, nominal_robot, len(lasers))
    gauge = gauge_rows(layout, nominal_robot, "planar")
    problem = JointProblem(nominal_robot, L, laser_readings(poses, lasers, plane), lasers, plane, layout, gauge, 6)
    return identifiability(problem.reduced_jacobian(problem.z0), gauge.shape[0], L.shape[0])


def select_poses(
    nominal_robot: CableRobot,
    candidates: np.ndarray,
    count: int,
    lasers: Sequence[Laser],
    plane: Plane = BASE_PLANE,
    parameters: Sequence[str] = ("frame_anchors",),
    start: int | None = None,
) -> np.ndarray:
    """Greedy choice of ``count`` poses from ``candidates`` (C, 6) maximising the observability index.

    Each step adds the candidate whose rows most increase the product of the
    identifiable singular values (log det of J^T J on the identifiable
    subspace, the gauge fixed). Returns the chosen indices.
    """
    lasers, plane = check_lasers(lasers), check_plane(plane)
    L = inverse_kinematics(nominal_robot, candidates)
    layout = parameter_layout(parameters, PARAMETERS, nominal_robot, len(lasers))
    G = gauge_rows(layout, nominal_robot, "planar")
    s = laser_readings(candidates, lasers, plane)
    problem = JointProblem(nominal_robot, L, s, lasers, plane, layout, G, 6)
    rows = problem.reduced_jacobian(problem.z0).reshape(L.shape[0], len(lasers) + nominal_robot.n_cables, -1)
    chosen: list[int] = [] if start is None else [start]
    info = G.T @ G
    for j in chosen:
        info += rows[j].T @ rows[j]
    while len(chosen) < count:
        best, best_score = -1, -np.inf
        for j in range(L.shape[0]):
            if j in chosen:
                continue
            score = np.linalg.slogdet(info + rows[j].T @ rows[j] + 1e-12 * np.eye(info.shape[0]))[1]
            if score > best_score:
                best, best_score = j, score
        chosen.append(best)
        info += rows[best].T @ rows[best]
    return np.array(chosen)

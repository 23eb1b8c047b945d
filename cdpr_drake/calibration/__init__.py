"""Calibration of the kinematic parameters: laser-to-plane (paper eq. 4) and self-calibration.

  * :mod:`~cdpr_drake.calibration.lasers`: the lasers' model, their readings, rigs and simulated data;
  * :mod:`~cdpr_drake.calibration.problem`: the joint identification problem (parameters and poses
    together), its gauge, identifiability report and result;
  * :mod:`~cdpr_drake.calibration.laser_plane`: laser-to-plane calibration, observability, pose choice;
  * :mod:`~cdpr_drake.calibration.self_calibration`: calibration from redundant cable lengths alone;
  * :mod:`~cdpr_drake.calibration.evaluation`: the frame aligned to the truth, the pose errors left;
  * :mod:`~cdpr_drake.calibration.data`: calibration data files.

Point anchors only (pulley radii are ignored by calibration).
"""

from cdpr_drake.calibration.data import MAX_CSV_ROWS, read_calibration_csv
from cdpr_drake.calibration.evaluation import align_frame, pose_errors
from cdpr_drake.calibration.laser_plane import calibrate_laser_plane, observability, select_poses
from cdpr_drake.calibration.lasers import (
    BASE_PLANE,
    Laser,
    Plane,
    laser_readings,
    laser_rig,
    random_laser_rig,
    simulate_laser_measurements,
)
from cdpr_drake.calibration.problem import PARAMETERS, CalibrationResult, Identifiability, identifiability
from cdpr_drake.calibration.self_calibration import calibrate_self
from cdpr_drake.common.errors import CalibrationError

__all__ = [
    "BASE_PLANE",
    "CalibrationError",
    "MAX_CSV_ROWS",
    "PARAMETERS",
    "CalibrationResult",
    "Identifiability",
    "Laser",
    "Plane",
    "align_frame",
    "calibrate_laser_plane",
    "calibrate_self",
    "identifiability",
    "laser_readings",
    "laser_rig",
    "observability",
    "pose_errors",
    "random_laser_rig",
    "read_calibration_csv",
    "select_poses",
    "simulate_laser_measurements",
]

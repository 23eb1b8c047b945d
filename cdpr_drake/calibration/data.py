"""Calibration data files: the encoder lengths, laser distances and (optionally) commanded poses."""

from __future__ import annotations

import numpy as np

from cdpr_drake.common import input_checks
from cdpr_drake.common.errors import CalibrationError
from cdpr_drake.model.robot import CableRobot

MAX_CSV_ROWS = 100_000
"""The most poses a calibration data file may hold."""


def read_calibration_csv(path: str, robot: CableRobot, lasers: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Reads (lengths (M, n), distances (M, k), commanded poses (M, 6) or None) from a CSV (m, deg).

    A header line, then a row per pose: the n encoder lengths and the k laser
    distances, optionally followed by the commanded pose x, y, z (m), roll,
    pitch, yaw (deg), the start of the calibration (recommended: see
    :func:`calibrate_laser_plane`).
    """

    lines = input_checks.read_text(path, CalibrationError).splitlines()
    header = lines[0] if lines else ""
    rows = [line for line in lines[1:] if line.strip()]
    if len(rows) > MAX_CSV_ROWS:
        raise CalibrationError(f"{path}: {len(rows)} rows, more than the {MAX_CSV_ROWS} a calibration reads")
    expected = robot.n_cables + lasers
    if not header.strip():
        raise CalibrationError(f"{path}: empty file; expected a header and rows of {expected} numbers")
    data: list[list[float]] = []
    for number, line in enumerate(rows, start=2):
        cells = line.strip().split(",")
        if len(cells) not in (expected, expected + 6) or (data and len(cells) != len(data[0])):
            raise CalibrationError(
                f"{path}: line {number}: expected {expected} columns ({robot.n_cables} lengths, "
                f"{lasers} distances), or {expected + 6} with the commanded pose, got {len(cells)}"
            )
        parsed = [input_checks.parse_number(c) for c in cells]
        if any(v is None for v in parsed):
            bad = next(c for c, v in zip(cells, parsed, strict=True) if v is None)
            raise CalibrationError(
                f"{path}: line {number}: {input_checks.short(bad.strip())} is not a finite number in ASCII digits"
            )
        values = [float(v) for v in parsed if v is not None]
        if np.any(np.abs(values) > input_checks.MAX_COORDINATE):
            raise CalibrationError(f"{path}: line {number}: a value beyond {input_checks.MAX_COORDINATE:g} (m or deg)")
        data.append(values)
    if len(data) < 2:
        raise CalibrationError(f"{path}: needs at least two rows of data")
    array = np.array(data)
    poses = None
    if array.shape[1] == expected + 6:
        poses = np.c_[array[:, expected : expected + 3], np.deg2rad(array[:, expected + 3 :])]
    return array[:, : robot.n_cables], array[:, robot.n_cables : expected], poses

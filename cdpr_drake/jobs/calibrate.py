"""The calibration job (``cdpr-drake calibrate``): fit the frame anchors to laser data, real or simulated.

Writes ``calibration_report.json`` and ``calibration_report.txt``, and
``calibrated_robot.yaml`` only when the fit is good (an older one in the
folder is removed otherwise: it is not this run's result).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from cdpr_drake import calibration as cal
from cdpr_drake.common.errors import ConfigError
from cdpr_drake.common.files import staged_results, write_json_atomic, write_text_atomic
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.statics.workspace import sample_poses


@dataclass(frozen=True)
class CalibrationJob:
    """What to calibrate: a real data set (``data``, a CSV) or a simulated robot with anchor errors."""

    lasers: str = "three"  # a rig of cdpr_drake.calibration.laser_rig, or "none": self-calibration
    data: str | None = None
    poses: int = 60
    seed: int = 0
    anchor_error: float = 5e-3  # m, std of the simulated anchor errors
    noise: float = 5e-5  # m, std of the simulated laser noise
    reading_noise: float = 1e-4  # m, the lasers' std the fit assumes
    length_noise: float = 1e-5  # m, the encoders' std the fit assumes
    encoder_noise: float = 0.0  # m, std of the simulated encoders' cable-length noise (0: exact encoders)

    def __post_init__(self) -> None:
        for name, first, last in (("poses", 1, 100_000), ("seed", 0, 2**63 - 1)):
            if not first <= getattr(self, name) <= last:
                raise ConfigError(f"--{name}: expected {first} .. {last}, got {getattr(self, name)}")
        for name, lo in (
            ("anchor_error", 0.0),
            ("noise", 0.0),
            ("reading_noise", 1e-9),
            ("length_noise", 1e-9),
            ("encoder_noise", 0.0),
        ):
            value = getattr(self, name)
            if not lo <= value <= 1.0:
                raise ConfigError(f"--{name.replace('_', '-')}: expected {lo:g} .. 1 m, got {value:g}")
        if self.data is not None and self.encoder_noise > 0:
            raise ConfigError("--encoder-noise: simulates noise on simulated data; --data holds measured lengths")
        if self.data is not None and not self.data.strip():
            raise ConfigError("--data: an empty path (give the CSV, or --simulate for a simulated calibration)")


@dataclass(frozen=True)
class CalibrationOutcome:
    """The report written to calibration_report.json, its text lines, and whether the fit is good."""

    report: dict
    lines: list[str]
    fit_ok: bool


def _simulated(nominal: CableRobot, job: CalibrationJob, lasers):
    rng = np.random.default_rng(job.seed)
    errors = rng.normal(0.0, job.anchor_error, nominal.frame_anchors.shape)
    true_robot = nominal.replace(frame_anchors=nominal.frame_anchors + errors)
    commanded = sample_poses(nominal, job.poses, rng, max_angle=np.deg2rad(10))
    # The robot holds poses near those it was sent to: off by the anchor error and 2 deg (sigma).
    held = (
        commanded
        + np.c_[rng.normal(0.0, job.anchor_error, (job.poses, 3)), rng.normal(0.0, np.deg2rad(2), (job.poses, 3))]
    )
    lengths, distances = cal.simulate_laser_measurements(
        true_robot, held, lasers, noise_std=job.noise, rng=rng, length_noise_std=job.encoder_noise
    )
    return true_robot, commanded, lengths, distances


def anchor_table(nominal: CableRobot, result, true_robot: CableRobot | None, lasers) -> tuple[list[str], list[dict]]:
    """The per-anchor table (text lines, and one row per anchor for the report): each frame anchor's fitted
    shift from nominal and its standard deviation from the fit's covariance (mm; "-" for a coordinate the
    fit does not estimate), and with a simulated truth its error after removing the gauge motion (mm)."""
    aligned = None
    if true_robot is not None:
        aligned = cal.align_frame(
            result.robot.frame_anchors, true_robot.frame_anchors, "planar" if lasers else "spatial"
        )
    header = f"  {'anchor':12s} {'dx mm':>8s} {'dy mm':>8s} {'dz mm':>8s}  {'std x':>7s} {'std y':>7s} {'std z':>7s}"
    lines = ["per anchor: the fitted shift from nominal and its standard deviation (mm)"]
    lines.append(header + ("  error mm" if aligned is not None else ""))
    rows = []
    for i, name in enumerate(nominal.cable_names):
        shift = result.robot.frame_anchors[i] - nominal.frame_anchors[i]
        std = [result.std.get(f"f_{name}.{axis}") for axis in "xyz"]
        row: dict = {"anchor": name, "shift_m": shift.tolist(), "std_m": std}
        text = f"  {name[:12]:12s} " + " ".join(f"{v * 1e3:8.3f}" for v in shift) + "  "
        text += " ".join(f"{'-':>7s}" if v is None else f"{v * 1e3:7.3f}" for v in std)
        if aligned is not None and true_robot is not None:
            row["error_m"] = float(np.linalg.norm(aligned[i] - true_robot.frame_anchors[i]))
            text += f"  {row['error_m'] * 1e3:8.3f}"
        rows.append(row)
        lines.append(text)
    return lines, rows


def calibrate_job(nominal: CableRobot, job: CalibrationJob, out: str, progress=None) -> CalibrationOutcome:
    """Calibrates ``nominal`` from the job's data and writes the report (and the robot, if it fits) into ``out``."""
    lasers = [] if job.lasers == "none" else cal.laser_rig(job.lasers, nominal)
    true_robot = None
    if job.data:
        lengths, distances, commanded = cal.read_calibration_csv(job.data, nominal, len(lasers))
    else:
        true_robot, commanded, lengths, distances = _simulated(nominal, job, lasers)
    # An unidentifiable setup is a CalibrationError: one error line, nothing written. The commanded poses,
    # when the data file has them, are the first start of the fit.
    if lasers:
        result = cal.calibrate_laser_plane(
            nominal, lengths, distances, lasers, initial_poses=commanded, progress=progress,
            reading_noise=job.reading_noise, length_noise=job.length_noise,
        )  # fmt: skip
    else:
        result = cal.calibrate_self(
            nominal, lengths, initial_poses=commanded, progress=progress, length_noise=job.length_noise
        )
    report = {
        "robot": nominal.name,
        "lasers": job.lasers,
        "start": result.start,
        "starts_tried": result.starts_tried,
        "poses": int(lengths.shape[0]),
        "residual_rms_before_m": result.residual_rms_before,
        "residual_rms_after_m": result.residual_rms_after,
        "fit_ok": result.fit_ok,
        "identifiability": result.report.summary(),
        "rank": result.report.rank,
        "parameters": result.report.parameters,
        "condition_number": result.report.condition_number,
        "observability_index": result.report.observability_index,
        "estimates_m": result.estimates,
        "std_m": result.std,
    }
    lines = [result.report.summary()]
    if not result.fit_ok:
        lines.append(
            f"ERROR: no robot fits these data (readings RMS {result.readings_rms * 1e3:.4f} mm, lengths RMS "
            f"{result.lengths_rms * 1e3:.4f} mm, above 3 x the stated noise of {job.reading_noise * 1e3:g} and "
            f"{job.length_noise * 1e3:g} mm, "
            + (f"from {result.starts_tried} starts" if result.starts_tried else f"{result.start}, so no fit was run")
            + "): do not use this fit; no calibrated robot was written"
        )
    lines.append(f"residual RMS {result.residual_rms_before * 1e3:.4f} mm -> {result.residual_rms_after * 1e3:.4f} mm")
    if true_robot is not None:
        dims = "planar" if lasers else "spatial"  # the gauge: what the measurements cannot see
        aligned = cal.align_frame(result.robot.frame_anchors, true_robot.frame_anchors, dims)
        anchor_rms = float(np.sqrt(np.mean(np.sum((aligned - true_robot.frame_anchors) ** 2, axis=1))))
        test = sample_poses(nominal, 200, np.random.default_rng(job.seed + 1), max_angle=np.deg2rad(1))
        before = cal.pose_errors(nominal, true_robot, test).mean()
        after = cal.pose_errors(result.robot.replace(frame_anchors=aligned), true_robot, test).mean()
        report.update(
            anchor_error_rms_m=anchor_rms,
            pose_error_mean_before_m=float(before),
            pose_error_mean_after_m=float(after),
            pose_error_reduction=float(1 - after / before) if before > 0 else None,  # no error: nothing to cut
        )
        cut = f"{100 * (1 - after / before):.1f}% less" if before > 0 else "the nominal model had none"
        lines.append(
            f"simulated truth: anchor error {anchor_rms * 1e3:.3f} mm RMS after removing the gauge motion; "
            f"pose error {before * 1e3:.3f} -> {after * 1e3:.3f} mm ({cut})"
        )
    table, rows = anchor_table(nominal, result, true_robot, lasers)
    report["anchors"] = rows
    lines += table
    # The set replaces an earlier one only once it is whole (the report last): a full disk loses nothing.
    with staged_results(out, "calibration_report.json") as staging:
        if result.fit_ok:
            result.robot.replace(name=f"{nominal.name}_calibrated").to_yaml(
                os.path.join(staging, "calibrated_robot.yaml")
            )
        write_json_atomic(os.path.join(staging, "calibration_report.json"), report)
        write_text_atomic(os.path.join(staging, "calibration_report.txt"), "\n".join(lines) + "\n")
    robot_path = os.path.join(out, "calibrated_robot.yaml")
    if not result.fit_ok and os.path.exists(robot_path):
        os.remove(robot_path)  # a robot from an earlier run in this folder is not this run's result
    written = ("calibrated_robot.yaml, " if result.fit_ok else "") + "calibration_report.json, calibration_report.txt"
    return CalibrationOutcome(report, lines + [f"wrote {out}/{written}"], result.fit_ok)

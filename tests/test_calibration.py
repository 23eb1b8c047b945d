"""Calibration: laser-to-plane (paper eq. 4), identifiability and gauge, pose selection, self-calibration."""

from __future__ import annotations

import numpy as np
import pytest

from cdpr_drake import CableRobot, inverse_kinematics
from cdpr_drake import calibration as cal
from cdpr_drake.workspace import sample_poses

SEED = CableRobot.preset("seed")


def _setup(anchor_error: float, count: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    true = SEED.replace(frame_anchors=SEED.frame_anchors + rng.normal(0, anchor_error, (8, 3)))
    poses = sample_poses(SEED, count, rng, max_angle=np.deg2rad(2))
    return true, poses, inverse_kinematics(SEED, poses)


def _anchor_rms(result, true, dims="planar"):
    aligned = cal.align_frame(result.robot.frame_anchors, true.frame_anchors, dims)
    return float(np.sqrt(np.mean(np.sum((aligned - true.frame_anchors) ** 2, axis=1))))


def test_three_lasers_recover_noise_free_anchors_modulo_the_gauge():
    true, poses, L = _setup(2e-3, 40)
    lasers = cal.laser_rig("three", SEED)
    d = cal.simulate_laser_measurements(true, L, lasers, commanded_poses=poses)
    result = cal.calibrate_laser_plane(SEED, L, d, lasers)
    assert result.fit_ok and result.residual_rms_after < 1e-8
    assert _anchor_rms(result, true) < 1e-8
    assert result.report.identifiable and result.report.rank == 21 and result.report.gauge == 3


def test_three_lasers_meet_the_accuracy_target_with_noise():
    true, poses, L = _setup(5e-3, 60, seed=1)
    lasers = cal.laser_rig("three", SEED)
    d = cal.simulate_laser_measurements(
        true, L, lasers, noise_std=5e-5, rng=np.random.default_rng(9), commanded_poses=poses
    )
    result = cal.calibrate_laser_plane(SEED, L, d, lasers)
    assert _anchor_rms(result, true) < 0.5e-3
    test = sample_poses(SEED, 100, np.random.default_rng(10), max_angle=np.deg2rad(1))
    aligned = result.robot.replace(frame_anchors=cal.align_frame(result.robot.frame_anchors, true.frame_anchors))
    assert cal.pose_errors(aligned, true, test).mean() < 0.1 * cal.pose_errors(SEED, true, test).mean()


def test_one_laser_on_the_6dof_robot_leaves_unobservable_directions():
    true, poses, L = _setup(5e-3, 60)
    one = cal.laser_rig("one", SEED)
    d = cal.simulate_laser_measurements(true, L, one, commanded_poses=poses)
    result = cal.calibrate_laser_plane(SEED, L, d, one)
    assert result.report.rank < result.report.parameters
    assert "3 unobservable directions" in result.report.summary()
    three = cal.laser_rig("three", SEED)
    d3 = cal.simulate_laser_measurements(true, L, three, commanded_poses=poses)
    # The same poses observe the anchors several times better with three non-parallel lasers.
    assert cal.calibrate_laser_plane(SEED, L, d3, three).report.observability_index > 3 * (
        result.report.observability_index
    )


def test_one_laser_works_on_the_3dof_cartesian_robot_as_the_paper_found():
    true, poses, _ = _setup(2e-3, 40)
    poses[:, 3:] = 0.0
    L = inverse_kinematics(SEED, poses)
    one = cal.laser_rig("one", SEED)
    d = cal.simulate_laser_measurements(true, L, one, fixed_orientation=True)
    result = cal.calibrate_laser_plane(SEED, L, d, one, fixed_orientation=True)
    # Recovered to a micrometre (the 3-DoF fit converges more slowly: one reading per pose).
    assert result.fit_ok and _anchor_rms(result, true) < 1e-6


def test_pose_selection_beats_random_choices():
    candidates = sample_poses(SEED, 150, np.random.default_rng(3), max_angle=np.deg2rad(2))
    lasers = cal.laser_rig("three", SEED)

    def index(idx):
        L = inverse_kinematics(SEED, candidates[idx])
        d = cal.laser_readings(candidates[idx], lasers, cal.BASE_PLANE)
        problem = cal._LaserProblem(
            SEED, L, d, lasers, cal.BASE_PLANE, cal._Layout(("frame_anchors",), 8, 3), 1.0, False
        )
        _, J = problem.evaluate(np.zeros(24), True)
        return cal.identifiability(J[: 3 * len(idx)], 3, len(idx)).observability_index

    chosen = cal.select_poses(SEED, candidates, 15, lasers)
    rng = np.random.default_rng(4)
    random_best = max(index(rng.choice(150, 15, replace=False)) for _ in range(10))
    assert len(set(chosen.tolist())) == 15
    assert index(chosen) > random_best


def test_self_calibration_identifies_offsets_and_anchors():
    rng = np.random.default_rng(5)
    true = SEED.replace(frame_anchors=SEED.frame_anchors + rng.normal(0, 1e-3, (8, 3)))
    poses = sample_poses(SEED, 40, rng, max_angle=np.deg2rad(2))
    offsets = rng.normal(0, 2e-3, 8)
    readings = inverse_kinematics(true, poses) - offsets  # encoders with zero offsets
    result = cal.calibrate_self(SEED, readings)
    assert result.residual_rms_after < 1e-12
    assert _anchor_rms(result, true, "spatial") < 1e-8
    assert result.report.gauge == 6 and result.report.rank == result.report.parameters - 6


@pytest.mark.parametrize(
    "text, match",
    [
        ("l0,l1\n1,2\n1,2\n", "expected 11 columns"),
        ("h\n" + ",".join(["0.3"] * 10) + ",nan\n" + ",".join(["0.3"] * 11) + "\n", "NaN"),
        ("h\n" + ",".join(["0.3"] * 10) + ",x\n", "not a number"),
        ("", "empty"),
    ],
)
def test_bad_calibration_file_is_a_clear_error(tmp_path, text, match):
    path = tmp_path / "data.csv"
    path.write_text(text)
    with pytest.raises(cal.CalibrationError, match=match):
        cal.read_calibration_csv(str(path), SEED, 3)


def test_bad_lasers_and_data_shapes_are_rejected():
    with pytest.raises(cal.CalibrationError, match="laser 0"):
        cal.calibrate_laser_plane(SEED, np.zeros((2, 8)) + 0.3, np.zeros((2, 1)), [((0, 0), (0, 0, -1))])
    with pytest.raises(cal.CalibrationError, match="distances"):
        cal.calibrate_laser_plane(SEED, np.zeros((2, 8)) + 0.3, np.zeros((3, 1)), cal.laser_rig("one", SEED))


def test_cli_calibrate_writes_a_loadable_robot(tmp_path):
    import json

    from cdpr_drake.cli import main

    assert main(["calibrate", "--simulate", "--poses", "40", "--anchor-error", "2e-3", "--out", str(tmp_path)]) == 0
    robot = CableRobot.from_yaml(str(tmp_path / "calibrated_robot.yaml"))
    report = json.loads((tmp_path / "calibration_report.json").read_text())
    assert robot.n_cables == 8 and report["fit_ok"] and report["anchor_error_rms_m"] < 0.5e-3

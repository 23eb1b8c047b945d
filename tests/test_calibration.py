"""Calibration: laser-to-plane (paper eq. 4) as one joint problem, identifiability and gauge, pose selection,
self-calibration, and a seeded random study that fails on any local minimum."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from cdpr_drake import CableRobot
from cdpr_drake import calibration as cal
from cdpr_drake.statics.workspace import sample_poses

SEED = CableRobot.preset("seed")


def _setup(anchor_error: float, count: int, seed: int = 0, max_angle: float = 10.0, robot: CableRobot = SEED):
    rng = np.random.default_rng(seed)
    true = robot.replace(frame_anchors=robot.frame_anchors + rng.normal(0, anchor_error, robot.frame_anchors.shape))
    return true, sample_poses(robot, count, rng, max_angle=np.deg2rad(max_angle))


def _anchor_rms(result, true, dims="planar"):
    aligned = cal.align_frame(result.robot.frame_anchors, true.frame_anchors, dims)
    return float(np.sqrt(np.mean(np.sum((aligned - true.frame_anchors) ** 2, axis=1))))


def test_three_lasers_recover_noise_free_anchors_modulo_the_gauge():
    true, poses = _setup(5e-3, 40)
    lasers = cal.laser_rig("three", SEED)
    L, d = cal.simulate_laser_measurements(true, poses, lasers)
    result = cal.calibrate_laser_plane(SEED, L, d, lasers)
    assert result.fit_ok and result.residual_rms_after < 1e-9
    assert _anchor_rms(result, true) < 1e-9
    assert result.report.identifiable and result.report.rank == 21 and result.report.gauge == 3


def test_three_lasers_meet_the_accuracy_target_with_noise():
    true, poses = _setup(5e-3, 60, seed=1)
    lasers = cal.laser_rig("three", SEED)
    L, d = cal.simulate_laser_measurements(true, poses, lasers, noise_std=5e-5, rng=np.random.default_rng(9))
    result = cal.calibrate_laser_plane(SEED, L, d, lasers)
    assert result.fit_ok and _anchor_rms(result, true) < 0.1e-3
    test = sample_poses(SEED, 100, np.random.default_rng(10), max_angle=np.deg2rad(1))
    aligned = result.robot.replace(frame_anchors=cal.align_frame(result.robot.frame_anchors, true.frame_anchors))
    assert cal.pose_errors(aligned, true, test).mean() < 0.1 * cal.pose_errors(SEED, true, test).mean()


def test_three_lasers_observe_the_anchors_better_than_one():
    _, poses = _setup(5e-3, 60)
    one = cal.observability(SEED, poses, cal.laser_rig("one", SEED))
    three = cal.observability(SEED, poses, cal.laser_rig("three", SEED))
    # Both identify the 21 non-gauge directions (the encoder lengths' redundancy helps the single laser);
    # three non-parallel lasers are better conditioned.
    assert one.identifiable and three.identifiable
    assert three.condition_number < 0.6 * one.condition_number
    assert three.observability_index > 1.3 * one.observability_index


def test_one_laser_works_on_the_3dof_cartesian_robot_as_the_paper_found():
    true, poses = _setup(2e-3, 40)
    poses[:, 3:] = 0.0
    one = cal.laser_rig("one", SEED)
    L, d = cal.simulate_laser_measurements(true, poses, one)
    result = cal.calibrate_laser_plane(SEED, L, d, one, fixed_orientation=True)
    # To a micrometre (the solver's tolerance on this problem; the fit itself is exact).
    assert result.fit_ok and result.residual_rms_after < 1e-12 and _anchor_rms(result, true) < 1e-6


def test_too_few_poses_is_a_clear_error_not_a_robot():
    true, poses = _setup(5e-3, 2)
    lasers = cal.laser_rig("three", SEED)
    L, d = cal.simulate_laser_measurements(true, poses, lasers)
    with pytest.raises(cal.CalibrationError, match="2 poses and 3 laser.*cannot identify.*add poses"):
        cal.calibrate_laser_plane(SEED, L, d, lasers)
    result = cal.calibrate_laser_plane(SEED, L, d, lasers, allow_unidentifiable=True)
    assert not result.fit_ok and not result.report.identifiable


def test_data_no_robot_fits_is_flagged():
    true, poses = _setup(5e-3, 40)
    lasers = cal.laser_rig("three", SEED)
    L, d = cal.simulate_laser_measurements(true, poses, lasers)
    d = d + np.random.default_rng(0).normal(0, 5e-3, d.shape)  # readings 5 mm off at random
    result = cal.calibrate_laser_plane(SEED, L, d, lasers)
    assert not result.fit_ok and result.residual_rms_after > 2e-4


def test_pose_selection_beats_random_choices():
    candidates = sample_poses(SEED, 150, np.random.default_rng(3), max_angle=np.deg2rad(10))
    lasers = cal.laser_rig("three", SEED)

    def index(idx):
        return cal.observability(SEED, candidates[idx], lasers).observability_index

    chosen = cal.select_poses(SEED, candidates, 15, lasers)
    rng = np.random.default_rng(4)
    random_best = max(index(rng.choice(150, 15, replace=False)) for _ in range(10))
    assert len(set(chosen.tolist())) == 15
    assert index(chosen) > random_best


def test_self_calibration_identifies_offsets_and_anchors():
    rng = np.random.default_rng(5)
    true = SEED.replace(frame_anchors=SEED.frame_anchors + rng.normal(0, 1e-3, (8, 3)))
    poses = sample_poses(SEED, 40, rng, max_angle=np.deg2rad(10))
    offsets = rng.normal(0, 2e-3, 8)
    readings, _ = cal.simulate_laser_measurements(true, poses, [], length_offsets=offsets)
    result = cal.calibrate_self(SEED, readings)
    assert result.fit_ok and result.residual_rms_after < 1e-12
    assert _anchor_rms(result, true, "spatial") < 1e-8
    assert result.report.gauge == 6 and result.report.rank == result.report.parameters - 6


def _random_case(rng: np.random.Generator, case: int):
    """Seed or crossed robot, 2 to 10 mm anchor errors, 0.01 to 0.1 mm noise, 30 to 60 poses, a random rig."""
    robot = CableRobot.preset(["seed", "seed_crossed"][case % 2])
    error = float(rng.choice([2e-3, 5e-3, 10e-3]))
    true, commanded = _setup(error, int(rng.integers(30, 61)), 100 + case, robot=robot)
    lasers = cal.random_laser_rig(robot, rng)
    noise = float(rng.uniform(1e-5, 1e-4))
    M = commanded.shape[0]
    # The robot holds poses near those it was sent to: off by the anchor error and 2 deg (sigma).
    held = commanded + np.c_[rng.normal(0, error, (M, 3)), rng.normal(0, np.deg2rad(2), (M, 3))]
    L, d = cal.simulate_laser_measurements(true, held, lasers, noise_std=noise, rng=rng)
    return robot, true, commanded, lasers, noise, L, d


@pytest.mark.slow
def test_a_seeded_random_study_has_no_local_minimum():
    # 10 cases the code was not tuned on, started from the commanded poses: every fit reaches the noise.
    rng = np.random.default_rng(2026)
    for case in range(10):
        robot, true, commanded, lasers, noise, L, d = _random_case(rng, case)
        result = cal.calibrate_laser_plane(
            robot, L, d, lasers, initial_poses=commanded, reading_noise=noise, length_noise=1e-6
        )
        assert result.fit_ok, case
        assert result.residual_rms_after < 2 * noise, case
        assert _anchor_rms(result, true) < 0.5e-3, case


@pytest.mark.slow
def test_without_commanded_poses_the_starts_reach_the_global_minimum_and_say_so():
    # The same kind of cases started from the nominal FK poses only (those starts alone ended in local minima
    # in 2 of 8 such cases): every fit reaches the truth, and fit_ok says it.
    rng = np.random.default_rng(2027)
    for case in range(8):
        robot, true, _, lasers, noise, L, d = _random_case(rng, case)
        result = cal.calibrate_laser_plane(robot, L, d, lasers, reading_noise=noise, length_noise=1e-6)
        assert _anchor_rms(result, true) < 0.2e-3, case
        assert result.fit_ok, case


def test_one_start_ends_in_a_local_minimum_the_starts_do_not():
    # seed_crossed, 6.9 mm anchor errors and encoder offsets, 59 poses, a random rig, started without the
    # commanded poses: from the nominal model's FK poses from home alone the fit ends 90 mm off; the starts
    # (and the moves between them) reach the truth.
    from cdpr_drake.calibration import problem

    robot = CableRobot.preset("seed_crossed")
    rng = np.random.default_rng(1001)
    error, offsets = rng.uniform(2e-3, 10e-3), rng.uniform(-5e-3, 5e-3, 8)
    noise, count = float(rng.uniform(1e-5, 1e-4)), int(rng.integers(30, 61))
    lasers = cal.random_laser_rig(robot, rng)
    true = robot.replace(frame_anchors=robot.frame_anchors + rng.normal(0, error, robot.frame_anchors.shape))
    poses = sample_poses(robot, count, rng, max_angle=np.deg2rad(10))
    held = poses + np.c_[rng.normal(0, error, (count, 3)), rng.normal(0, np.deg2rad(2), (count, 3))]
    L, d = cal.simulate_laser_measurements(true, held, lasers, noise_std=noise, rng=rng, length_offsets=offsets)
    blocks = ("frame_anchors", "length_offsets")
    result = cal.calibrate_laser_plane(robot, L, d, lasers, parameters=blocks, reading_noise=noise, length_noise=1e-6)
    assert result.fit_ok and _anchor_rms(result, true) < 0.1e-3
    np.testing.assert_allclose(result.length_offsets, offsets, atol=0.1e-3)
    layout = problem.parameter_layout(blocks, problem.PARAMETERS, robot, 3)
    gauge = 1e3 * problem.gauge_rows(layout, robot, "planar")
    plane = cal.BASE_PLANE
    one = problem.JointProblem(
        robot, L, d, [tuple(map(np.asarray, x)) for x in lasers], plane, layout, gauge, 6, noise / 1e-6
    )
    alone = one.solve(200).x[: 3 * robot.n_cables].reshape(-1, 3) + robot.frame_anchors
    aligned = cal.align_frame(alone, true.frame_anchors)
    assert np.sqrt(np.mean(np.sum((aligned - true.frame_anchors) ** 2, axis=1))) > 10e-3


def test_self_calibration_from_nominal_fk_reaches_the_truth_on_a_random_ten_cable_robot():
    # The case issue 29 reported: 5 mm anchor errors, 3 mm encoder offsets, started from the nominal model's FK
    # poses (up to 0.1 rad off): it ended 46 mm off with fit_ok False; now at the truth.
    from cdpr_drake.model.random_robots import random_robot

    rng = np.random.default_rng(29)
    robot = random_robot(rng, 10, 1.5, "spatial")
    true = robot.replace(frame_anchors=robot.frame_anchors + rng.normal(0, 5e-3, robot.frame_anchors.shape))
    poses = sample_poses(robot, 40, rng, max_angle=np.deg2rad(10))
    held = poses + np.c_[rng.normal(0, 5e-3, (40, 3)), rng.normal(0, np.deg2rad(2), (40, 3))]
    offsets = rng.uniform(-3e-3, 3e-3, 10)
    L, _ = cal.simulate_laser_measurements(true, held, [], length_offsets=offsets)
    result = cal.calibrate_self(robot, L, length_noise=1e-6)
    assert result.fit_ok and _anchor_rms(result, true, "spatial") < 1e-5
    np.testing.assert_allclose(result.length_offsets, offsets, atol=1e-5)
    # The commanded poses are taken too, as the first start.
    again = cal.calibrate_self(robot, L, length_noise=1e-6, initial_poses=poses)
    assert again.fit_ok and again.start == "the commanded poses"


def test_fit_ok_means_at_the_stated_noise():
    true, poses = _setup(5e-3, 40, seed=3)
    lasers = cal.laser_rig("three", SEED)
    L, d = cal.simulate_laser_measurements(true, poses, lasers, noise_std=1e-4, rng=np.random.default_rng(3))
    # Readings with 0.1 mm noise fit when the lasers are said to have it, not when they are said to be 10 x
    # better: the residual is then far above the noise the user stated.
    assert cal.calibrate_laser_plane(SEED, L, d, lasers, reading_noise=1e-4).fit_ok
    tight = cal.calibrate_laser_plane(SEED, L, d, lasers, reading_noise=1e-5, length_noise=1e-6)
    assert not tight.fit_ok and tight.readings_rms > 3e-5
    for bad in (0.0, -1e-4, float("nan"), 2.0):
        with pytest.raises(cal.CalibrationError, match="reading_noise"):
            cal.calibrate_laser_plane(SEED, L, d, lasers, reading_noise=bad)
    with pytest.raises(cal.CalibrationError, match="length_noise"):
        cal.calibrate_self(SEED, L, length_noise=0.0)


@pytest.mark.parametrize(
    "text, match",
    [
        ("l0,l1\n1,2\n1,2\n", "expected 11 columns"),
        ("h\n" + ",".join(["0.3"] * 10) + ",nan\n" + ",".join(["0.3"] * 11) + "\n", "'nan' is not a finite number"),
        ("h\n" + ",".join(["0.3"] * 10) + ",x\n", "'x' is not a finite number"),
        ("h\n" + ",".join(["0.3"] * 10) + ",０.３\n" + ",".join(["0.3"] * 11) + "\n", "not a finite number in ASCII"),
        ("", "empty"),
    ],
)
def test_bad_calibration_file_is_a_clear_error(tmp_path, text, match):
    path = tmp_path / "data.csv"
    path.write_text(text)
    with pytest.raises(cal.CalibrationError, match=match):
        cal.read_calibration_csv(str(path), SEED, 3)


def test_calibration_csv_reads_the_optional_commanded_poses(tmp_path):
    path = tmp_path / "data.csv"
    row = ",".join(["0.3"] * 11 + ["0.01", "0", "0.15", "1", "2", "90"])
    path.write_text("h\n" + row + "\n" + row + "\n")
    L, d, poses = cal.read_calibration_csv(str(path), SEED, 3)
    assert L.shape == (2, 8) and d.shape == (2, 3)
    np.testing.assert_allclose(poses[0], [0.01, 0, 0.15, np.deg2rad(1), np.deg2rad(2), np.pi / 2])


def test_bad_lasers_and_data_shapes_are_rejected():
    with pytest.raises(cal.CalibrationError, match="laser 0"):
        cal.calibrate_laser_plane(SEED, np.zeros((2, 8)) + 0.3, np.zeros((2, 1)), [((0, 0), (0, 0, -1))])
    with pytest.raises(cal.CalibrationError, match="distances"):
        cal.calibrate_laser_plane(SEED, np.zeros((2, 8)) + 0.3, np.zeros((3, 1)), cal.laser_rig("one", SEED))


def test_cli_calibrate_writes_a_loadable_robot(tmp_path, capsys):
    from cdpr_drake.cli import main

    assert main(["calibrate", "--simulate", "--poses", "40", "--anchor-error", "2e-3", "--out", str(tmp_path)]) == 0
    wrote = capsys.readouterr().out.strip().splitlines()[-1]
    assert wrote == f"wrote {tmp_path}/calibrated_robot.yaml, calibration_report.json, calibration_report.txt"
    assert sorted(os.listdir(tmp_path)) == [
        "calibrated_robot.yaml",
        "calibration_report.json",
        "calibration_report.txt",
    ]
    robot = CableRobot.from_yaml(str(tmp_path / "calibrated_robot.yaml"))
    report = json.loads((tmp_path / "calibration_report.json").read_text())
    assert robot.n_cables == 8 and report["fit_ok"] and report["anchor_error_rms_m"] < 0.5e-3


def test_cli_self_calibration_from_the_lengths_alone(tmp_path, capsys):
    from cdpr_drake.cli import main

    assert main(["calibrate", "--simulate", "--lasers", "none", "--poses", "40", "--out", str(tmp_path)]) == 0
    report = json.loads((tmp_path / "calibration_report.json").read_text())
    assert report["fit_ok"] and report["anchor_error_rms_m"] < 1e-5 and report["start"] == "the commanded poses"


def test_calibrate_reports_each_anchor_and_simulates_noisy_encoders(tmp_path, capsys):
    """Issue 40: the report was three lines, and --lasers none could not simulate encoder noise (0.000 mm)."""
    from cdpr_drake.cli import main

    out = tmp_path / "noisy"
    args = ["calibrate", "--simulate", "--lasers", "none", "--poses", "40", "--encoder-noise", "1e-5"]
    assert main([*args, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    report = json.loads((out / "calibration_report.json").read_text())
    names = CableRobot.load("seed").cable_names
    assert [row["anchor"] for row in report["anchors"]] == list(names)
    errors = np.array([row["error_m"] for row in report["anchors"]])
    assert np.sqrt(np.mean(errors**2)) == pytest.approx(report["anchor_error_rms_m"], rel=1e-9)
    assert 1e-5 < report["anchor_error_rms_m"] < 1e-3  # the encoders' 10 um noise shows, and is fitted through
    stds = np.array([row["std_m"] for row in report["anchors"]], dtype=float)
    assert np.all(stds > 0) and np.all(stds < 1e-3)
    assert "per anchor: the fitted shift from nominal and its standard deviation (mm)" in printed
    for name in names:
        assert f"  {name}" in printed
    text = (out / "calibration_report.txt").read_text()
    assert text.count("\n") >= 3 + 2 + len(names)
    assert main(["calibrate", "--simulate", "--encoder-noise", "-1", "--out", str(tmp_path / "bad")]) == 2
    assert "--encoder-noise: expected 0 .. 1 m, got -1" in capsys.readouterr().err


def test_cli_calibrate_refuses_to_write_a_robot_from_a_bad_fit(tmp_path):
    from cdpr_drake.cli import main

    true, poses = _setup(5e-3, 40)
    lasers = cal.laser_rig("three", SEED)
    L, d = cal.simulate_laser_measurements(true, poses, lasers)
    d = d + np.random.default_rng(0).normal(0, 5e-3, d.shape)
    data = tmp_path / "data.csv"
    np.savetxt(data, np.c_[L, d], delimiter=",", header=",".join(["l"] * 8 + ["s"] * 3), comments="")
    out = tmp_path / "out"
    assert main(["calibrate", "--data", str(data), "--out", str(out)]) == 1
    assert not (out / "calibrated_robot.yaml").exists()
    report = json.loads((out / "calibration_report.json").read_text())
    assert report["fit_ok"] is False and "do not use" in (out / "calibration_report.txt").read_text()


def test_cli_calibrate_too_few_poses_is_one_error_and_writes_nothing(tmp_path, capsys):
    from cdpr_drake.cli import main

    assert main(["calibrate", "--simulate", "--poses", "2", "--out", str(tmp_path / "out")]) == 2
    assert "cannot identify" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_the_joint_problems_jacobian_is_the_residuals_derivative():
    # The solver's steps stand on it: the analytic Jacobian against central differences, with lasers and
    # every parameter block, at a pose set away from the nominal.
    from cdpr_drake.calibration import problem

    true, poses = _setup(5e-3, 6, seed=8)
    lasers = cal.laser_rig("three", SEED)
    L, d = cal.simulate_laser_measurements(true, poses, lasers, length_offsets=np.full(8, 1e-3))
    layout = problem.parameter_layout(problem.PARAMETERS, problem.PARAMETERS, SEED, 3)
    gauge = problem.gauge_rows(layout, SEED, "planar")
    jp = problem.JointProblem(SEED, L, d, lasers, cal.BASE_PLANE, layout, gauge, 6, 10.0, poses)
    z = jp.z0 + np.random.default_rng(8).normal(0, 1e-3, jp.z0.size)
    J = jp.jacobian(z).toarray()
    h = 1e-7
    numeric = np.array([(jp.residual(z + h * e) - jp.residual(z - h * e)) / (2 * h) for e in np.eye(z.size)]).T
    np.testing.assert_allclose(J, numeric, atol=1e-6 * np.abs(numeric).max())


def test_random_data_is_no_fit_and_no_numpy_error():
    # Lengths and readings no robot has (uniform at random): both calibrations end with fit_ok False, not
    # numpy's LinAlgError (the level start's position-only FK met a singular normal matrix on such data).
    from cdpr_drake.model.random_robots import random_robot

    rng = np.random.default_rng(7)
    robot = random_robot(rng, 10, 3.0, "suspended")
    scale = float(np.linalg.norm(robot.frame_box[1] - robot.frame_box[0]))
    L, d = rng.uniform(0.1, 1.0, (12, 10)) * scale, rng.uniform(0.0, 1.0, (12, 3)) * scale
    assert not cal.calibrate_laser_plane(
        robot, L, d, cal.random_laser_rig(robot, rng), allow_unidentifiable=True
    ).fit_ok
    assert not cal.calibrate_self(robot, L, allow_unidentifiable=True).fit_ok


@pytest.mark.parametrize("lasers", ["three", "none"])
def test_random_rows_give_up_at_once_with_fit_ok_false(lasers):
    """Rows that are no poses of the robot: no start is run, fit_ok is False (20,000 rows ran past 240 s)."""
    rng = np.random.default_rng(11)
    rows = 400
    L = rng.uniform(0.1, 0.8, (rows, SEED.n_cables))
    if lasers == "none":
        result = cal.calibrate_self(SEED, L)
    else:
        rig = cal.laser_rig(lasers, SEED)
        result = cal.calibrate_laser_plane(SEED, L, rng.uniform(0.0, 0.3, (rows, len(rig))), rig)
    assert not result.fit_ok and result.starts_tried == 0 and result.iterations == 0
    assert "far from the model" in result.start
    assert result.lengths_rms > 0.05 * float(np.linalg.norm(SEED.frame_box[1] - SEED.frame_box[0]))

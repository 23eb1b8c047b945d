"""``control_period: auto``: the control rate designed with the gains (1 to 10 kHz, the slowest whose loop
meets the targets), an explicit period checked as given, and a robot no rate holds refused with the figure."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cdpr_drake.cli import main
from cdpr_drake.common.errors import CdprError, ConfigError
from cdpr_drake.control.design import GAIN_MARGIN
from cdpr_drake.diagrams import build_diagram, run
from cdpr_drake.jobs.tune import tune_job, tune_summary
from cdpr_drake.model.random_robots import irregular_robot
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.planning.trajectories import default_trajectory, holding_pose, workspace_move
from cdpr_drake.settings.resolution import check_poses, checked_loop
from cdpr_drake.settings.simulation import AUTO_CONTROL_PERIODS, SimulationConfig

SEED = CableRobot.load("seed")


def irregular(k: int) -> CableRobot:
    """Draw ``k`` of the every-robot benchmark's irregular generator (benchmarks/bench_every_robot.py)."""
    rng = np.random.default_rng(k)
    while True:
        robot = irregular_robot(rng)
        try:
            holding_pose(robot)
            return robot
        except CdprError:
            continue


@pytest.fixture(scope="module")
def refused_at_1khz():
    """Irregular draw 1 (9 cables, a 3.9 m frame, 2.4 kg): its PID loop is unstable at 1 kHz."""
    robot = irregular(1)
    return robot, workspace_move(robot, 0.02, 3.0, 0.5)


def test_a_robot_the_1_khz_loop_refuses_simulates_on_the_defaults_at_the_rate_the_design_takes(
    refused_at_1khz, tmp_path
):
    robot, move = refused_at_1khz
    with pytest.raises(ConfigError, match=r"is unstable .* at 1000 Hz: try control_period: auto"):
        build_diagram(robot, move, SimulationConfig(control_period=1e-3), space="task")
    loop = build_diagram(robot, move, space="task")  # the defaults: control_period auto
    rates = [(1 / t.period, t.met) for t in loop.loop.rates]
    assert rates[0] == (1000.0, False) and rates[-1][1] and not any(met for _, met in rates[:-1])
    chosen = loop.config.control_period
    assert chosen == pytest.approx(1 / rates[-1][0]) and loop.loop.met
    assert loop.loop.rate_choice == "the slowest rate whose loop meets the damping and margin targets"
    ratio = chosen / loop.config.time_step
    assert abs(ratio - round(ratio)) < 1e-9 and loop.config.time_step <= loop.loop.stable_step  # a whole fraction
    m = run(loop).metrics
    diag = float(np.linalg.norm(robot.frame_box[1] - robot.frame_box[0]))
    assert (
        m["slack_events"] == 0 and m["rms_position_error_m"] < 2e-4 * diag and m["max_position_error_m"] < 1e-3 * diag
    )
    assert m["loop"]["control_rate_hz"] == pytest.approx(1 / chosen) and m["loop"]["control_rate_chosen"]
    assert [t["rate_hz"] for t in m["loop"]["rates_tried"]] == [r for r, _ in rates]
    json.dumps(m["loop"])  # metrics.json can hold it


def test_tune_states_the_rate_it_chose_and_why(refused_at_1khz, tmp_path):
    robot, move = refused_at_1khz
    out = tmp_path / "settings.yaml"
    result = tune_job(robot, move, "task", SimulationConfig(), str(out))
    text = tune_summary(result, robot, str(out))
    rate = 1 / result.setup.config.control_period
    assert f"control rate {rate:g} Hz chosen by control_period: auto (the slowest rate whose loop meets" in text
    assert "slower: 1000 Hz margin 0.00" in text and "s of wall time per simulated second" in text
    assert f"control_period: {result.setup.config.control_period}" in out.read_text()


def test_a_period_the_targets_miss_is_kept_and_tune_names_the_rate_where_they_are_met(tmp_path):
    out = tmp_path / "settings.yaml"
    result = tune_job(SEED, default_trajectory(SEED), "task", SimulationConfig(control_period=1e-3), str(out))
    assert result.setup.config.control_period == 1e-3 and not result.setup.met and not result.setup.rates
    assert result.faster is not None and result.faster.config.control_period == 5e-4
    text = tune_summary(result, SEED, str(out))
    assert "at 2000 Hz they are met (gain margin" in text and "control_period: auto, or 0.0005" in text


def test_a_given_cable_step_limits_the_rates_to_its_multiples():
    setup = checked_loop(SEED, SimulationConfig(time_step=5e-4), SEED.home_pose[None])
    assert [1 / t.period for t in setup.rates] == [1000.0, 2000.0] and setup.config.control_period == 5e-4
    with pytest.raises(ConfigError, match="no rate from 1 to 10 kHz is a whole multiple of time_step 0.0003 s"):
        checked_loop(SEED, SimulationConfig(time_step=3e-4), SEED.home_pose[None])


def test_a_robot_no_rate_holds_is_refused_naming_10_khz_and_the_rates_tried():
    robot = irregular(5)  # 11 cables, 3.4 m: a platform mode unstable at every rate with the diagonal PID
    move = workspace_move(robot, 0.02, 3.0, 0.5)
    poses = check_poses(robot, move.vector_values(np.linspace(move.start_time(), move.end_time(), 20)).T)
    with pytest.raises(ConfigError, match=r"needs more than 10 kHz: at 10000 Hz, the fastest tried, the loop") as e:
        checked_loop(robot, SimulationConfig(), poses)
    assert "1000 Hz, 2000 Hz, 4000 Hz, 5000 Hz, 8000 Hz, 10000 Hz" in str(e.value)
    assert len(AUTO_CONTROL_PERIODS) == 6


def test_where_no_rate_meets_the_targets_the_slowest_stable_one_with_the_margin_is_taken():
    robot = irregular(4)  # 11 cables, 1.7 m: held from 8 kHz, the damping targets met nowhere
    move = workspace_move(robot, 0.02, 3.0, 0.5)
    poses = check_poses(robot, move.vector_values(np.linspace(move.start_time(), move.end_time(), 20)).T)
    setup = checked_loop(robot, SimulationConfig(), poses)
    assert not setup.met and setup.worst.stable and setup.worst.gain_margin >= GAIN_MARGIN
    assert setup.rate_choice.startswith("no rate up to 10 kHz meets the damping targets")
    slower = [t for t in setup.rates if t.period > setup.config.control_period]
    assert slower and all(not t.stable or t.gain_margin < GAIN_MARGIN for t in slower)


def test_the_seed_and_its_presets_keep_the_papers_1_khz_and_simulate_says_how_an_auto_rate_was_chosen(
    refused_at_1khz, tmp_path, capsys
):
    assert build_diagram(SEED, default_trajectory(SEED, duration=0.2)).config.control_period == 1e-3
    robot, _ = refused_at_1khz
    path = tmp_path / "robot.yaml"
    path.write_text(robot.to_yaml())
    assert main(["simulate", "--robot", str(path), "--out", str(tmp_path / "out")]) in (0, 1)
    printed = capsys.readouterr().out
    assert "control rate " in printed and " Hz chosen by control_period: auto (" in printed
    assert "s of wall time per simulated second, measured" in printed


def test_the_search_refuses_the_users_own_mistakes_instead_of_going_faster():
    with pytest.raises(ConfigError, match=r"logging.log_period.: 0.0003 s is not a whole multiple of the cable step"):
        checked_loop(SEED, SimulationConfig(logging={"log_period": 3e-4}), SEED.home_pose[None])
    with pytest.raises(ConfigError, match=r"field 'pid.kp': 2 gains for a robot of 8 cables") as e:
        checked_loop(SEED, SimulationConfig(pid={"kp": [1.0, 2.0]}), SEED.home_pose[None])
    assert "control_period auto" not in str(e.value)


def test_a_refusal_names_the_rate_a_given_cable_step_stopped_at():
    robot = irregular(5)
    move = workspace_move(robot, 0.02, 3.0, 0.5)
    poses = check_poses(robot, move.vector_values(np.linspace(move.start_time(), move.end_time(), 20)).T)
    with pytest.raises(ConfigError, match=r"needs more than 5000 Hz \(time_step limits the rates\)"):
        checked_loop(robot, SimulationConfig(time_step=2e-4), poses)


def test_calibrate_refuses_encoder_noise_on_measured_data():
    from cdpr_drake.jobs.calibrate import CalibrationJob

    with pytest.raises(ConfigError, match="--encoder-noise: simulates noise on simulated data"):
        CalibrationJob(data="measured.csv", encoder_noise=1e-5)


def test_the_least_damped_mode_says_what_moves_and_how_much_the_cables_see_of_it():
    """Issue 40, item 1: a loop's failure explains itself (the seed's yaw, which its straight cables barely
    change; a motion they see well would show near 100 %)."""
    setup = checked_loop(SEED, SimulationConfig(control_period=1e-3), SEED.home_pose[None])
    mode = setup.reports[0].least_damped
    assert mode.motion == "yaw" and 0 < mode.seen < 0.1
    assert "mostly yaw, which the cable lengths see at" in setup.reports[0].describe()
    from cdpr_drake.kinematics.loop_closure import jacobian

    J = jacobian(SEED, SEED.home_pose)
    lever = float(np.max(np.linalg.norm(SEED.platform_anchors, axis=1)))
    scaled = J / np.r_[np.ones(3), np.full(3, lever)]
    yaw = np.linalg.norm(scaled[:, 5]) / np.linalg.norm(scaled, 2)
    assert mode.seen == pytest.approx(yaw, rel=0.5)  # the mode is nearly a pure yaw: about that fraction
    robot = irregular(5)
    move = workspace_move(robot, 0.02, 3.0, 0.5)
    with pytest.raises(ConfigError, match=r"its least damped mode .* at damping -.*, mostly \w+, which the cable"):
        build_diagram(robot, move, SimulationConfig(control_period=1e-3), space="task")

"""Winches sized from the robot, the loop designed and checked from its model, and robots nobody tuned for."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.framework import DiagramBuilder

from cdpr_drake import CableRobot, inverse_kinematics
from cdpr_drake.cables.winch_law import WinchModel, evaluate
from cdpr_drake.common.errors import ConfigError, TrajectoryError
from cdpr_drake.control import design as cd
from cdpr_drake.control.computed_torque import TaskGains, error_map
from cdpr_drake.diagrams import build_diagram, run
from cdpr_drake.diagrams.plant import add_cdpr_plant
from cdpr_drake.diagrams.simulation import limit_violations
from cdpr_drake.jobs.info import robot_summary
from cdpr_drake.jobs.simulate import simulate_job
from cdpr_drake.jobs.tune import tune_job
from cdpr_drake.model.random_robots import random_robot
from cdpr_drake.model.robot_files import robot_to_dict
from cdpr_drake.model.winch_sizing import (
    CABLE_DAMPING_TIME,
    DRUM_TO_ROPE,
    REFLECTED_MASS_RATIO,
    ROPE_MODULUS,
    ROPE_WORKING_STRESS,
    TORQUE_MARGIN,
    WINCH_FIELDS,
    rope_diameter,
)
from cdpr_drake.planning.trajectories import Waypoint, default_trajectory, task_space_path, workspace_move
from cdpr_drake.settings.resolution import check_poses, checked_loop
from cdpr_drake.settings.simulation import SimulationConfig, load_config
from cdpr_drake.systems.computed_torque import ComputedTorqueController

SEED = CableRobot.preset("seed")


def _bare(robot: CableRobot) -> CableRobot:
    """The robot as a file with only geometry, mass and tension limits gives it."""
    data = robot_to_dict(robot)
    for name in WINCH_FIELDS:
        data.pop(name)
    return CableRobot.from_dict(data, robot.name)


def _suspended() -> CableRobot:
    return random_robot(np.random.default_rng(7), 8, 6.0, "suspended").replace(name="user_suspended")


# ------------------------------------------------------------------ winches
def test_winches_missing_from_a_robot_file_are_sized_from_its_tension_limits_and_mass():
    robot = _bare(CableRobot.preset("cogiro"))
    assert set(robot.derived_fields) == set(WINCH_FIELDS)
    f_max, n = robot.f_max, robot.n_cables
    d = rope_diameter(f_max)
    rho = np.maximum(DRUM_TO_ROPE * d, 0.01)
    assert_allclose(robot.cable_EA, f_max * ROPE_MODULUS / ROPE_WORKING_STRESS)
    assert_allclose(robot.cable_damping, CABLE_DAMPING_TIME * robot.cable_EA)
    assert_allclose(robot.spool_radius, rho)
    assert_allclose(robot.torque_max, TORQUE_MARGIN * rho * f_max)
    assert_allclose(robot.rotor_inertia, rho**2 * REFLECTED_MASS_RATIO * robot.mass / n)
    # the winch can deliver f_max, with the margin
    assert np.all(robot.torque_max / robot.spool_radius >= 1.5 * robot.f_max - 1e-9)


def test_a_given_winch_field_wins_and_the_rules_that_depend_on_it_use_it():
    data = robot_to_dict(SEED)
    for name in WINCH_FIELDS:
        data.pop(name)
    data["spool_radius"] = 0.05
    robot = CableRobot.from_dict(data)
    assert "spool_radius" not in robot.derived_fields
    assert_allclose(robot.spool_radius, 0.05)
    assert_allclose(robot.torque_max, TORQUE_MARGIN * 0.05 * robot.f_max)


def test_a_robot_file_written_back_holds_the_derived_winches(tmp_path):
    robot = _bare(CableRobot.preset("ipanema2"))
    path = tmp_path / "robot.yaml"
    robot.to_yaml(str(path))
    again = CableRobot.from_yaml(str(path))
    assert again.derived_fields == ()
    for name in WINCH_FIELDS:
        assert_allclose(getattr(again, name), getattr(robot, name))


def test_info_names_tension_limits_the_winches_cannot_deliver():
    text = robot_summary(SEED)  # 0.4 N m on 10 mm drums: 40 N, below f_max 60 N
    assert "can pull at most 40 N" in text and "below their f_max 60 N" in text
    assert "can pull at most" not in robot_summary(_bare(SEED))


# ------------------------------------------------------------ linearisation
def _drake_platform_accelerations(robot: CableRobot, pose: np.ndarray, plant: cd.LinearPlant) -> np.ndarray:
    """d(platform acceleration)/d(platform pose) by central differences of Drake's MultibodyPlant."""

    builder = DiagramBuilder()
    parts = add_cdpr_plant(builder, robot)
    builder.ExportInput(parts.plant.get_applied_generalized_force_input_port(), "force")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    mbp = parts.plant
    pc = mbp.GetMyMutableContextFromRoot(context)
    model = WinchModel.from_robot(robot, inverse_kinematics(robot, robot.home_pose), coulomb=False)
    n = robot.n_cables
    R0 = RotationMatrix(RollPitchYaw(pose[3:]))

    def acc(dx: np.ndarray) -> np.ndarray:
        angle = np.linalg.norm(dx[3:])
        R = (RotationMatrix(AngleAxis(angle, dx[3:] / angle)) if angle > 0 else RotationMatrix()) @ R0
        mbp.SetFreeBodyPose(pc, parts.platform, RigidTransform(R, pose[:3] + dx[:3]))
        mbp.SetVelocities(pc, np.zeros(6))
        _, force, _ = evaluate(model, mbp.GetPositionsAndVelocities(pc), np.r_[plant.theta, np.zeros(n)])
        diagram.get_input_port(0).FixValue(context, force)
        vdot = diagram.EvalTimeDerivatives(context).CopyToVector()[mbp.num_positions() :]
        return np.r_[vdot[3:], vdot[:3]]  # Drake's [alpha; a] -> [a; alpha]

    out = np.empty((6, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = 1e-7
        out[:, j] = (acc(e) - acc(-e)) / 2e-7
    return out


@pytest.mark.parametrize("name", ["seed", "cogiro"])
def test_the_numpy_linearisation_is_drakes_multibody_plant(name):
    robot = CableRobot.preset(name)
    pose = robot.home_pose + np.r_[0.01, -0.02, 0.01, 0.05, -0.03, 0.1] * np.r_[np.ones(3) * 0.1, np.ones(3)]
    plant = cd.linearize(robot, pose)
    n = robot.n_cables
    mine = plant.A[6 + n : 12 + n, :6]
    drake = _drake_platform_accelerations(robot, pose, plant)
    assert_allclose(mine, drake, rtol=1e-5, atol=1e-6 * np.abs(drake).max())


# ------------------------------------------------------------------ design
@pytest.mark.parametrize("name", ["cogiro", "ipanema2"])
def test_designed_gains_meet_the_damping_and_margin_targets(name):
    robot = CableRobot.preset(name)
    poses = check_poses(robot, np.array([robot.home_pose, robot.home_pose + np.r_[0.2, 0.1, 0.1, 0, 0, 0]]))
    setup = checked_loop(robot, SimulationConfig(), poses)
    assert setup.met
    for report in setup.reports:
        assert report.gain_margin >= cd.GAIN_MARGIN
        assert report.platform_damping >= cd.PLATFORM_DAMPING and report.other_damping >= cd.OTHER_DAMPING
    assert len(set(setup.config.pid.kp)) == 1 and len(setup.config.pid.kp) == robot.n_cables  # one gain per cable


def test_the_seed_robots_yaw_is_barely_damped_at_1_khz_and_auto_takes_the_rate_that_damps_it():
    # The straight seed's yaw barely changes a cable length: at the paper's 1 kHz (its shipped rate) the
    # design cannot reach 0.2 there, says so, and still keeps the gain margin.
    setup = checked_loop(SEED, SimulationConfig(control_period=1e-3), SEED.home_pose[None])
    report = setup.reports[0]
    assert not setup.met and report.gain_margin >= cd.GAIN_MARGIN
    least = report.least_damped
    assert 12 < least.hz < 16 and least.damping < 0.1
    # control_period: auto tries 1 kHz, misses, and takes 2 kHz, where a stiffer servo damps it
    auto = checked_loop(SEED, SimulationConfig(), SEED.home_pose[None])
    assert [(1 / t.period, t.met) for t in auto.rates] == [(1000.0, False), (2000.0, True)]
    assert auto.met and auto.config.control_period == 5e-4 and auto.reports[0].platform_damping >= cd.PLATFORM_DAMPING


def test_hand_written_unstable_gains_are_refused_with_one_line_and_tune_designs_ones_that_pass(tmp_path):
    naive = SimulationConfig(pid={"kp": 1.5, "ki": 30.0, "kd": 0.004})
    with pytest.raises(ConfigError, match=r"unstable at pose .* cdpr-drake tune --robot seed") as error:
        build_diagram(SEED, default_trajectory(SEED), naive)
    assert "\n" not in str(error.value)
    out = tmp_path / "tuned.yaml"
    tune_job(SEED, default_trajectory(SEED), "task", naive, str(out))
    tuned = load_config(str(out))
    assert len(tuned.pid.kp) == SEED.n_cables
    setup = checked_loop(SEED, tuned, SEED.home_pose[None])
    assert setup.worst.gain_margin >= cd.GAIN_MARGIN


def test_a_cable_step_the_modes_make_unstable_is_refused_naming_the_largest_stable_step():
    crossed = CableRobot.preset("seed_crossed")  # its 339 Hz mode: omega h = 2.1 at 1 ms
    with pytest.raises(ConfigError, match=r"time_step 0.001 s: .* largest stable step is 0.000"):
        checked_loop(crossed, SimulationConfig(time_step=1e-3), crossed.home_pose[None])
    auto = checked_loop(crossed, SimulationConfig(), crossed.home_pose[None])
    assert auto.config.time_step < auto.stable_step and 1e-3 / auto.config.time_step == round(
        1e-3 / auto.config.time_step
    )


def test_per_cable_gains_of_the_wrong_count_are_named():
    with pytest.raises(ConfigError, match="field 'pid.kp': 3 gains for a robot of 8 cables"):
        checked_loop(SEED, SimulationConfig(pid={"kp": [0.1, 0.2, 0.3]}), SEED.home_pose[None])


# ---------------------------------------------------- the computed-torque system
def test_the_computed_torque_controller_adds_the_wrench_of_its_pose_error():
    robot = CableRobot.preset("cogiro")
    n = robot.n_cables
    gains = TaskGains.from_frequency(2 * np.pi, 1.0, np.full(n, 10.0), np.full(n, 1.0), 0.02)
    system = ComputedTorqueController(robot, gains, 1e-3)
    context = system.CreateDefaultContext()
    pose = robot.home_pose
    theta_d = np.linspace(0.0, 0.1, n)
    dtheta = np.linspace(-1e-3, 2e-3, n)
    f_ff = np.full(n, 500.0)
    tau_ff = robot.spool_radius * f_ff
    system.GetInputPort("desired_spool_state").FixValue(context, np.r_[theta_d, np.zeros(n)])
    system.GetInputPort("measured_spool_state").FixValue(context, np.r_[theta_d + dtheta, np.zeros(n)])
    system.GetInputPort("feedforward_torque").FixValue(context, tau_ff)
    system.GetInputPort("feedforward_tensions").FixValue(context, f_ff)
    system.GetInputPort("planned_pose").FixValue(context, pose)
    torque = system.GetOutputPort("spool_torque").Eval(context)
    P, G = error_map(robot, pose, 0.02)
    expected = tau_ff + G @ (-gains.kp * (P @ dtheta)) - gains.inner_kp * dtheta
    assert_allclose(torque, expected, rtol=1e-9)
    # no error: exactly the feed-forward
    system.GetInputPort("measured_spool_state").FixValue(context, np.r_[theta_d, np.zeros(n)])
    assert_allclose(system.GetOutputPort("spool_torque").Eval(context), tau_ff)


def test_the_computed_torque_integral_compares_the_encoders_with_the_plan_of_their_tick():
    """The sample read at tick k was taken at tick k - 1: perfect tracking of a moving plan reads the last
    tick's plan, and the integral must stay at zero (it integrated a sample's travel, the PID's old bias)."""
    robot = CableRobot.preset("cogiro")
    n = robot.n_cables
    gains = TaskGains.from_frequency(2 * np.pi, 1.0, np.full(n, 10.0), np.full(n, 1.0), 0.02)
    theta0 = np.linspace(0.0, 0.1, n)
    system = ComputedTorqueController(robot, gains, 1e-3, theta0)
    context = system.CreateDefaultContext()
    state = context.get_mutable_discrete_state()
    for name, value in (("feedforward_torque", np.zeros(n)), ("feedforward_tensions", np.full(n, 500.0))):
        system.GetInputPort(name).FixValue(context, value)
    system.GetInputPort("planned_pose").FixValue(context, robot.home_pose)
    plan = theta0.copy()
    for _ in range(5):  # the plan moves 1e-3 rad a tick; the encoders read the plan of the tick before
        measured = plan.copy()
        plan = plan + 1e-3
        system.GetInputPort("desired_spool_state").FixValue(context, np.r_[plan, np.full(n, 1.0)])
        system.GetInputPort("measured_spool_state").FixValue(context, np.r_[measured, np.full(n, 1.0)])
        updated = system.EvalUniquePeriodicDiscreteUpdate(context)
        state.SetFrom(updated)
    assert_allclose(context.get_discrete_state(0).get_value(), np.zeros(6), atol=1e-15)
    assert_allclose(context.get_discrete_state(1).get_value(), plan)


# ------------------------------------------------ robots nobody tuned for
@pytest.fixture(scope="module")
def user_robots() -> list[CableRobot]:
    return [_bare(CableRobot.preset("ipanema2")), _bare(CableRobot.preset("cogiro")), _bare(_suspended())]


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["pid", "computed_torque"])
def test_bare_robot_files_track_a_move_on_the_defaults(user_robots, controller):
    for robot in user_robots:
        diag = float(np.linalg.norm(robot.frame_box[1] - robot.frame_box[0]))
        station = build_diagram(robot, workspace_move(robot, 0.02, 1.0, 0.2), SimulationConfig(controller=controller))
        m = run(station).metrics
        assert m["slack_events"] == 0, robot.name
        assert m["rms_position_error_m"] <= 2e-4 * diag, robot.name
        assert m["max_position_error_m"] <= 1e-3 * diag, robot.name


def test_the_default_move_of_another_robot_starts_at_its_own_home():
    cogiro = CableRobot.preset("cogiro")
    traj = default_trajectory(cogiro)
    start, end = traj.value(traj.start_time()).ravel(), traj.value(traj.end_time()).ravel()
    assert_allclose(start, cogiro.home_pose, atol=1e-12)
    diag = np.linalg.norm(cogiro.frame_box[1] - cogiro.frame_box[0])
    assert_allclose(np.linalg.norm(end[:3] - start[:3]), 0.05 * diag, rtol=1e-9)


def test_a_run_beyond_its_tracking_tolerance_is_a_violation():
    assert limit_violations(0, 1.0, SEED, 2e-3, 1e-3) == [
        "position error up to 2 mm, beyond the tracking tolerance 1 mm"
    ]
    assert limit_violations(0, 1.0, SEED, 0.5e-3, 1e-3) == []


def test_simulate_refuses_a_plan_the_trajectory_check_rejects(tmp_path):
    p0, p1 = np.array([-0.10, -0.06, 0.12, 0, 0, 0]), np.array([0.10, 0.06, 0.18, 0, 0, 0])
    fast = task_space_path(SEED, [Waypoint(p0, 0.0), Waypoint(p1, 0.05)])  # 0.25 m in 50 ms
    with pytest.raises(TrajectoryError, match="breaks the robot's limits, so it is not simulated"):
        simulate_job(SEED, fast, "task", SimulationConfig(), str(tmp_path / "out"))


@pytest.mark.parametrize("model", ["CAROCA", "IPAnema_1"])
def test_caspr_models_as_bare_robot_files_track_a_move_on_the_defaults(caspr_dir, model):
    import glob
    import os

    folder = os.path.join(caspr_dir, model)
    bodies, cables = (
        glob.glob(os.path.join(folder, "*bodies*.xml"))[0],
        glob.glob(os.path.join(folder, "*cables*.xml"))[0],
    )
    robot = _bare(CableRobot.from_caspr(bodies, cables))
    diag = float(np.linalg.norm(robot.frame_box[1] - robot.frame_box[0]))
    m = run(build_diagram(robot, workspace_move(robot, 0.02, 1.0, 0.2), SimulationConfig())).metrics
    assert m["slack_events"] == 0
    assert m["rms_position_error_m"] <= 2e-4 * diag and m["max_position_error_m"] <= 1e-3 * diag


def test_a_plan_knows_its_space_so_a_6_cable_robot_needs_no_space_argument():
    from pydrake.trajectories import PiecewisePolynomial

    from cdpr_drake.planning.checks import trajectory_space
    from cdpr_drake.planning.trajectories import space_of, task_to_cable

    # a 6-cable robot: the seed's top four cables and two of its bottom ones
    six = SEED.subset([0, 1, 2, 3, 4, 6])
    line = task_space_path(six, [Waypoint(six.home_pose, 0.0), Waypoint(six.home_pose, 1.0)])
    lengths = task_to_cable(six, line)
    assert (space_of(line), space_of(lengths)) == ("task", "cable")
    assert trajectory_space(six, line) == "task" and trajectory_space(six, lengths) == "cable"
    with pytest.raises(TrajectoryError, match="planned in task space, not cable"):
        trajectory_space(six, line, "cable")
    by_hand = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.zeros((6, 2)))
    with pytest.raises(TrajectoryError, match="give space="):
        trajectory_space(six, by_hand)


def test_designed_gains_beyond_the_settings_ranges_are_said_to_come_from_the_robots_winches():
    """A rotor inertia at the top of its range (1e6 kg m^2) designs a kp of 5.5e10 N m/rad; the error was
    "field 'kp': ... out of range", naming a field the user never set."""
    from cdpr_drake.common.errors import ConfigError
    from cdpr_drake.settings.resolution import checked_loop
    from cdpr_drake.settings.simulation import SimulationConfig

    robot = CableRobot.preset("seed").replace(rotor_inertia=1e6)
    with pytest.raises(
        ConfigError, match=r"the gains designed for robot 'seed' are beyond .*rotor_inertia up to 1e\+06"
    ):
        checked_loop(robot, SimulationConfig(), robot.home_pose[None])

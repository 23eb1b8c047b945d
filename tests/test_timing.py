"""Time-optimal timing (cdpr_drake.planning.timing): checked by an independent LP, the trajectory checker
and the timing's own tightness, on the presets and on random robots it was not designed around."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.trajectories import PiecewisePolynomial
from scipy.optimize import linprog

from cdpr_drake import CableRobot
from cdpr_drake.common.errors import TrajectoryError
from cdpr_drake.construction.sequence import FULL_SIZE_SETTINGS, hand_duration
from cdpr_drake.kinematics.loop_closure import structure_matrix
from cdpr_drake.kinematics.pose import angular_velocity_from_rpy_rate
from cdpr_drake.model.random_robots import random_robot
from cdpr_drake.planning.checks import check_trajectory
from cdpr_drake.planning.timing import TimingLimits, time_optimal, time_waypoints
from cdpr_drake.planning.waypoints import build_trajectory, load_waypoints, plan_from_dict
from cdpr_drake.statics.payload import PayloadSchedule, motion_wrench
from cdpr_drake.statics.workspace import capacity_margin, sample_poses

BRICK = 3.6  # kg, an NF brick
BRICK_AT = np.array([0.0, 0.0, -0.4])  # m in P, below the building robot's tool


def exact_motion(traj: PiecewisePolynomial, rate_hz: float):
    """(t, poses, twists, accelerations) of a task-space trajectory at ``rate_hz``, from its own derivatives
    (the angular acceleration by a 1 us central difference of the angular velocity)."""
    t = np.linspace(
        traj.start_time(), traj.end_time(), max(int(np.ceil((traj.end_time() - traj.start_time()) * rate_hz)), 2) + 1
    )
    d1, d2 = traj.derivative(1), traj.derivative(2)

    def omega(ti):
        q, dq = traj.value(ti).ravel(), d1.value(ti).ravel()
        return angular_velocity_from_rpy_rate(q[3:], dq[3:])

    poses = np.array([traj.value(ti).ravel() for ti in t])
    twists = np.array([np.r_[d1.value(ti).ravel()[:3], omega(ti)] for ti in t])
    h = 1e-6
    alpha = np.array(
        [(omega(min(ti + h, t[-1])) - omega(max(ti - h, t[0]))) / (min(ti + h, t[-1]) - max(ti - h, t[0])) for ti in t]
    )
    acc = np.c_[np.array([d2.value(ti).ravel()[:3] for ti in t]), alpha]
    return t, poses, twists, acc


def lp_feasible(robot, traj, margin, mass=0.0, offset=None, rate_hz=200.0) -> np.ndarray:
    """Per sample of ``traj``: do tensions within [f_min + margin, f_max - margin] balance gravity, the
    payload and the inertial wrench? Each an LP (HiGHS) on the trajectory's own derivatives."""
    t, poses, twists, acc = exact_motion(traj, rate_hz)
    payload = PayloadSchedule([-1.0], [1e9], [mass], [np.zeros(3) if offset is None else offset]) if mass else 0.0
    wrench = motion_wrench(robot, t, poses, twists, acc, payload)
    A = structure_matrix(robot, poses)
    bounds = list(zip(robot.f_min + margin, robot.f_max - margin, strict=True))
    ok = [
        linprog(np.zeros(robot.n_cables), A_eq=A[k], b_eq=-wrench[k], bounds=bounds, method="highs").status == 0
        for k in range(t.size)
    ]
    return np.array(ok)


def compressed(traj: PiecewisePolynomial, factor: float) -> PiecewisePolynomial:
    """The same path ``factor`` times faster."""
    t = np.array(traj.get_segment_times())
    values = np.hstack([traj.value(ti) for ti in t])
    rates = np.hstack([traj.derivative(1).value(ti) for ti in t])
    return PiecewisePolynomial.CubicHermite(t / factor, values, rates * factor)


@pytest.fixture(scope="module")
def building() -> CableRobot:
    return CableRobot.preset("building")


@pytest.fixture(scope="module")
def across_the_house(building):
    """The building robot carrying a brick from the feeder across the house and down."""
    a, b = np.array([0.5, 1.5, 2.0, 0, 0, 0]), np.array([4.5, -3.5, 0.8, 0, 0, 0])
    limits = TimingLimits(2.0, 3.0, 50.0)
    return a, b, limits, time_optimal(building, (a, b), limits, payload_mass=BRICK, p_PoPayload_P=BRICK_AT)


def test_a_building_move_is_faster_than_by_hand_and_holds_every_limit(building, across_the_house):
    a, b, limits, timing = across_the_house
    s = FULL_SIZE_SETTINGS
    hand = hand_duration(float(np.linalg.norm(b[:3] - a[:3])), s.speed, s.acceleration, s.min_move_time)
    assert timing.duration < 0.7 * hand  # 3.84 s against 6.23 s
    assert timing.tension_margin == 50.0
    traj = timing.trajectory()
    assert lp_feasible(building, traj, 0.99 * 50.0, BRICK, BRICK_AT).all()
    payload = PayloadSchedule([-1.0], [1e9], [BRICK], [BRICK_AT])
    report = check_trajectory(
        building, traj, "task", rate_hz=500.0, v_max=2.0, a_max=3.0, payload_mass=payload, loop_bandwidth_hz=None
    )
    assert report.ok, report.summary()
    # it starts and ends at rest on the line's ends, and runs at the winch speed somewhere
    assert np.allclose(traj.value(0.0).ravel(), a) and np.allclose(traj.value(traj.end_time()).ravel(), b)
    assert np.abs(report.rates).max() > 0.99 * 2.0
    assert {"winch speed", "winch acceleration"} <= {name.split(" (")[0] for name in timing.limiting}


def test_the_timing_cannot_be_beaten_by_three_percent(building, across_the_house):
    """Run 3 % faster, the same path breaks a winch limit: the timing is at the limits, not below them."""
    _, _, _, timing = across_the_house
    payload = PayloadSchedule([-1.0], [1e9], [BRICK], [BRICK_AT])
    fast = compressed(timing.trajectory(), 1.03)
    report = check_trajectory(
        building, fast, "task", rate_hz=500.0, v_max=2.0, a_max=3.0, payload_mass=payload, loop_bandwidth_hz=None
    )
    assert {v.kind for v in report.violations} & {"speed", "acceleration"}


def test_where_the_tensions_limit_the_acceleration_they_are_at_their_bound():
    """With winches far faster than the cables can pull, the tensions bound the move: every sample holds
    (LP), and 3 % faster some sample has no feasible tensions."""
    seed = CableRobot.preset("seed")
    a, b = np.array([-0.1, -0.05, 0.12, 0, 0, 0]), np.array([0.1, 0.06, 0.18, 0, 0, 0])
    heavy = seed.replace(mass=2.0, torque_max=np.full(8, 100.0))  # 8 times heavier, strong motors
    timing = time_optimal(heavy, (a, b), TimingLimits(50.0, 1e4, 0.5), grid=128)
    assert "tensions" in timing.limiting
    traj = timing.trajectory()
    assert lp_feasible(heavy, traj, 0.99 * 0.5, rate_hz=2000.0).all()
    assert not lp_feasible(heavy, compressed(traj, 1.03), 0.5, rate_hz=2000.0).all()


@pytest.mark.slow
@pytest.mark.parametrize(
    "kind, size, cables, seed", [("spatial", 0.5, 8, 1), ("suspended", 20.0, 8, 2), ("spatial", 5.0, 12, 3)]
)
def test_random_robots_are_timed_within_their_limits(kind, size, cables, seed):
    """Robots the timing was not built around: every sample of random moves holds by LP and the checker."""
    rng = np.random.default_rng(seed)
    robot = random_robot(rng, cables, size, kind)
    limits = TimingLimits(0.5 * size, 2.0 * size, 0.02 * float(robot.f_max.min()))
    poses = sample_poses(robot, 40, rng, max_angle=0.0)
    poses[:, 3:] = 0.0
    timed = 0
    for a, b in zip(poses[0::2], poses[1::2], strict=True):
        line = a + np.linspace(0, 1, 11)[:, None] * (b - a)
        if capacity_margin(robot, line)[0].min() <= 0:
            continue
        try:
            timing = time_optimal(robot, (a, b), limits)
        except TrajectoryError as e:
            assert "at rest" in str(e)  # only a line the tensions cannot hold at rest (the winch torque)
            continue
        traj = timing.trajectory()
        assert timing.verified  # every interval's middle keeps 90 % of the margin: so does every 5 ms sample
        assert lp_feasible(robot, traj, 0.9 * timing.tension_margin, rate_hz=200.0).all()
        report = check_trajectory(robot, traj, "task", rate_hz=500.0, v_max=limits.winch_speed,
                                  a_max=limits.winch_acceleration, loop_bandwidth_hz=None)  # fmt: skip
        assert report.ok, report.summary()
        timed += 1
        if timed == 3:
            break
    assert timed == 3


def test_smoothing_adds_its_length_and_makes_the_acceleration_continuous(building):
    a, b = np.array([0.5, 1.5, 2.0, 0, 0, 0]), np.array([0.5, 1.5, 1.0, 0, 0, 0])
    limits = TimingLimits(2.0, 3.0, 50.0)
    sharp = time_optimal(building, (a, b), limits)
    smooth = time_optimal(building, (a, b), limits, smoothing=0.1)
    assert smooth.duration == pytest.approx(sharp.duration + 0.1, abs=1e-12)
    t = np.linspace(0, smooth.duration, 4001)
    accel = lambda traj: np.array([traj.derivative(2).value(ti).ravel()[2] for ti in t])  # noqa: E731
    jump = lambda x: np.abs(np.diff(x)).max()  # noqa: E731
    assert jump(accel(sharp.trajectory())) > 2.0  # bang-bang: the full acceleration in one step
    assert jump(accel(smooth.trajectory())) < 0.1  # ramps over 0.1 s
    assert lp_feasible(building, smooth.trajectory(), 0.99 * 50.0).all()


def test_bad_paths_get_one_clear_error(building):
    home = building.home_pose
    with pytest.raises(TrajectoryError, match="zero-length"):
        time_optimal(building, (home, home), TimingLimits(2.0, 3.0))
    with pytest.raises(
        TrajectoryError, match=r"cannot hold the platform at rest at s = 0.172, pose \[0\.     0\.     6\.1562"
    ):
        time_optimal(building, (home, home + [0, 0, 30.0, 0, 0, 0]), TimingLimits(2.0, 3.0))
    with pytest.raises(TrajectoryError, match="winch_speed"):
        TimingLimits(0.0, 3.0)
    # 0.15 kg m^2 drums of 6 cm spun at 1000 m/s^2 of cable take more than the 220 N m the winches have
    with pytest.raises(TrajectoryError, match=r"the winch of \w+: its torque, spinning the drum at 1000 m/s\^2"):
        time_optimal(building, (home, home + [1.0, 0, 0, 0, 0, 0]), TimingLimits(2.0, 1000.0))
    with pytest.raises(TrajectoryError, match="path"):
        time_optimal(building, "home", TimingLimits(2.0, 3.0))


def test_waypoints_timed_optimally_through_curves_and_turns():
    """A tour through waypoints (curves, a turn of the platform) by the file's timing: optimal."""
    seed = CableRobot.preset("seed")
    data = {
        "space": "task",
        "mode": "through",
        "timing": "optimal",
        "limits": {"winch_speed": 0.5, "winch_acceleration": 5.0, "tension_margin": 1.0},
        "waypoints": [
            {"xyz": [0.0, 0.0, 0.15]},
            {"xyz": [0.12, 0.08, 0.13]},
            {"xyz": [-0.12, 0.08, 0.17], "mode": "stop"},
            {"xyz": [0.12, -0.08, 0.17], "rpy_deg": [1.5, -1.5, 0]},
            {"xyz": [0.0, 0.0, 0.15]},
        ],
    }
    plan = plan_from_dict(data)
    traj, space = build_trajectory(seed, plan)
    assert space == "task"
    report = check_trajectory(seed, traj, "task", rate_hz=1000.0, v_max=0.5, a_max=5.0, loop_bandwidth_hz=None)
    assert report.ok, report.summary()
    assert np.allclose(traj.value(traj.end_time()).ravel(), [0, 0, 0.15, 0, 0, 0], atol=1e-9)
    stop = [w.pose for w in plan.waypoints][2]
    _, timings = time_waypoints(seed, plan.waypoints, TimingLimits(0.5, 5.0, 1.0))
    assert len(timings) == 2 and np.allclose(traj.value(timings[0].duration).ravel(), stop, atol=1e-9)
    with pytest.raises(TrajectoryError, match="timing optimal sets the times"):
        plan_from_dict({**data, "waypoints": [{"xyz": [0, 0, 0.15]}, {"xyz": [0, 0, 0.16], "duration": 1.0}]})
    with pytest.raises(TrajectoryError, match="set space: task"):
        plan_from_dict({**data, "space": "cable"})
    bare = {k: v for k, v in data.items() if k != "limits"}
    with pytest.raises(TrajectoryError, match="no winch_speed or winch_acceleration"):
        build_trajectory(seed, plan_from_dict(bare))


def test_cli_trajectory_time_optimal(tmp_path, capsys):
    from cdpr_drake.cli import main

    out = tmp_path / "tour"
    code = main(["trajectory", "--waypoints", "examples/waypoints_tour.yaml", "--time-optimal", "--v-max", "0.5",
                 "--a-max", "5", "--tension-margin", "1", "--out", str(out)])  # fmt: skip
    printed = capsys.readouterr().out
    assert code == 0, printed
    assert "timed optimally within 0.5 m/s, 5 m/s^2 and a 1 N tension margin" in printed
    duration = float(printed.split("tension margin: ")[1].split(" s")[0])
    assert duration < 0.5 * 8.5  # the file's own times: 8.5 s
    assert (out / "cable_trajectory.csv").exists()
    code = main(["trajectory", "--waypoints", "examples/waypoints_tour.yaml", "--time-optimal", "--out", str(out)])
    assert code != 0 and "no winch_speed or winch_acceleration" in capsys.readouterr().err


def test_cli_tension_margin_needs_an_optimal_timing(capsys):
    from cdpr_drake.cli import main

    code = main(["trajectory", "--waypoints", "examples/waypoints_tour.yaml", "--tension-margin", "1"])
    assert code != 0 and "--tension-margin: only an optimal timing keeps a margin" in capsys.readouterr().err


def test_the_optimal_tour_example_is_timed_from_its_own_limits():
    plan = load_waypoints("examples/waypoints_tour_optimal.yaml")
    assert plan.timing == "optimal" and plan.limits == {"winch_speed": 0.5, "winch_acceleration": 5.0,
                                                        "tension_margin": 1.0}  # fmt: skip
    seed = CableRobot.preset("seed")
    traj, _ = build_trajectory(seed, plan)
    report = check_trajectory(seed, traj, "task", rate_hz=1000.0, v_max=0.5, a_max=5.0, loop_bandwidth_hz=None)
    assert report.ok and traj.end_time() < 0.3 * 8.5  # waypoints_tour.yaml takes 8.5 s by its times

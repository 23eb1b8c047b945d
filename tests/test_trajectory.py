"""Trajectories: the paper's cubic (eqs. 5-7), splines, task-space lines, checks and timing."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cdpr_drake import CableRobot, inverse_kinematics
from cdpr_drake.common.errors import TrajectoryError
from cdpr_drake.kinematics.pose import rotation_error
from cdpr_drake.planning.checks import cable_space_deviation, check_trajectory, minimum_duration
from cdpr_drake.planning.trajectories import (
    Waypoint,
    cable_space_cubic,
    cable_space_spline,
    cubic_coefficients,
    task_space_path,
    task_to_cable,
)
from cdpr_drake.planning.waypoints import build_trajectory, load_waypoints, plan_from_dict

SEED = CableRobot.preset("seed")
P0 = np.array([-0.10, -0.06, 0.12, 0, 0, 0])
P1 = np.array([0.10, 0.06, 0.18, 0, 0, 0])


def test_eq7_coefficients_match_the_closed_form():
    L0, L1 = inverse_kinematics(SEED, P0), inverse_kinematics(SEED, P1)
    T = 3.0
    a = cubic_coefficients(L0, L1, 0.0, T)
    dL = L1 - L0
    assert_allclose(a, np.c_[L0, np.zeros(8), 3 * dL / T**2, -2 * dL / T**3], atol=1e-14)


def test_cable_space_cubic_is_the_eq6_polynomial():
    t0, tf = 1.0, 4.0
    traj = cable_space_cubic(SEED, P0, P1, t0, tf)
    a = cubic_coefficients(inverse_kinematics(SEED, P0), inverse_kinematics(SEED, P1), t0, tf)
    for t in np.linspace(t0, tf, 13):
        assert_allclose(traj.value(t).ravel(), a @ [1, t, t**2, t**3], atol=1e-12)


def test_cable_space_cubic_ends_at_rest_on_the_poses():
    traj = cable_space_cubic(SEED, P0, P1, 0.0, 3.0)
    assert_allclose(traj.value(0.0).ravel(), inverse_kinematics(SEED, P0), atol=1e-15)
    assert_allclose(traj.value(3.0).ravel(), inverse_kinematics(SEED, P1), atol=1e-15)
    velocity = traj.derivative(1)
    assert_allclose(velocity.value(0.0).ravel(), 0, atol=1e-15)
    assert_allclose(velocity.value(3.0).ravel(), 0, atol=1e-15)


TOUR = [
    Waypoint(SEED.home_pose, 0.0, "stop", "home"),
    Waypoint([0.12, 0.08, 0.13, 0, 0, 0], 1.5, "through", "A"),
    Waypoint([-0.12, 0.08, 0.17, 0, 0, 0], 3.5, "through", "B"),
    Waypoint([-0.12, -0.08, 0.13, 0, 0, 0], 5.0, "stop", "C"),
    Waypoint(SEED.home_pose, 6.5, "stop", "end"),
]


def _jump(pp, t, eps=1e-9):
    return np.abs(pp.value(t + eps) - pp.value(t - eps)).max()


def test_through_mode_carries_velocity_continuously():
    traj = cable_space_spline(SEED, TOUR)
    v, a = traj.derivative(1), traj.derivative(2)
    for w in TOUR[1:3]:  # the through waypoints
        assert_allclose(traj.value(w.time).ravel(), inverse_kinematics(SEED, w.pose), atol=1e-12)
        assert np.abs(v.value(w.time)).max() > 1e-3
        assert _jump(v, w.time) < 1e-6 and _jump(a, w.time) < 1e-5
    for w in TOUR[3:]:  # stops
        assert_allclose(v.value(w.time).ravel(), 0, atol=1e-12)


def test_stop_mode_stops_at_every_waypoint():
    stops = [Waypoint(w.pose, w.time, "stop", w.name) for w in TOUR]
    v = cable_space_spline(SEED, stops).derivative(1)
    for w in stops:
        assert_allclose(v.value(w.time).ravel(), 0, atol=1e-12)


@pytest.mark.parametrize("kind", ["cubic", "quintic"])
def test_task_space_line_stays_on_the_line(kind):
    # The crossed robot holds large rotations, so the SO(3) interpolation is put to work.
    p1 = np.r_[P1[:3], np.deg2rad([10.0, -5.0, 15.0])]
    traj = task_space_path(CableRobot.preset("seed_crossed"), [Waypoint(P0, 0.0), Waypoint(p1, 2.0)], kind)
    t = np.linspace(0, 2, 401)
    poses = np.array([traj.value(ti).ravel() for ti in t])
    d = (P1[:3] - P0[:3]) / np.linalg.norm(P1[:3] - P0[:3])
    rel = poses[:, :3] - P0[:3]
    off_line = np.linalg.norm(rel - np.outer(rel @ d, d), axis=1)
    assert off_line.max() < 1e-9
    assert_allclose(poses[-1], p1, atol=1e-12)
    # The orientation follows the geodesic R0 exp(s theta k): its angle from R0 grows monotonically.
    angle = rotation_error(poses[:, 3:], np.zeros((t.size, 3)))
    assert np.all(np.diff(angle) >= -1e-9)
    assert_allclose(angle[-1], rotation_error(p1[3:], np.zeros(3)), atol=1e-12)


def test_task_to_cable_rates_match_the_lengths():
    traj = task_space_path(SEED, [Waypoint(P0, 0.0), Waypoint(P1, 2.0)])
    cable = task_to_cable(SEED, traj, rate_hz=200)
    t = 0.731
    assert_allclose(cable.value(t).ravel(), inverse_kinematics(SEED, traj.value(t).ravel()), atol=2e-8)


def test_cable_space_cubic_strays_from_the_line_and_lengths_become_inconsistent():
    deviation = cable_space_deviation(SEED, cable_space_cubic(SEED, P0, P1, 0.0, 3.0), P0, P1)
    # The 8 cubics are lengths no rigid pose has by millimetres (length is convex in position).
    assert deviation.max_length_mismatch > 1e-3
    short = np.r_[P0[:3] + 0.002 * (P1[:3] - P0[:3]) / np.linalg.norm(P1[:3] - P0[:3]), 0, 0, 0]
    small = cable_space_deviation(SEED, cable_space_cubic(SEED, P0, short, 0.0, 3.0), P0, short)
    assert small.max_length_mismatch < 1e-5 < deviation.max_length_mismatch


def test_checker_passes_a_slow_move_and_flags_a_fast_one():
    make = lambda T: task_space_path(SEED, [Waypoint(P0, 0.0), Waypoint(P1, T)])  # noqa: E731
    slow = check_trajectory(SEED, make(4.0), v_max=0.2, a_max=2.0)
    assert slow.ok, slow.summary()
    fast = check_trajectory(SEED, make(0.02), v_max=0.2, a_max=2.0, rate_hz=2000)
    kinds = {v.kind for v in fast.violations}
    assert {"speed", "acceleration"} <= kinds
    assert kinds & {"slack", "over_tension"}  # ~290 g of peak acceleration needs more than f_max


def test_checker_flags_the_inconsistent_cable_space_cubic():
    report = check_trajectory(SEED, cable_space_cubic(SEED, P0, P1, 0.0, 3.0))
    assert "inconsistent_lengths" in {v.kind for v in report.violations}


def test_minimum_duration_is_the_feasibility_boundary():
    make = lambda T: task_space_path(SEED, [Waypoint(P0, 0.0), Waypoint(P1, T)])  # noqa: E731
    v_max, a_max = 0.3, 3.0
    T = minimum_duration(SEED, make, v_max, a_max)
    ok = check_trajectory(SEED, make(T * 1.001), v_max=v_max, a_max=a_max)
    assert ok.ok, ok.summary()
    assert not check_trajectory(SEED, make(T * 0.95), v_max=v_max, a_max=a_max).ok


def test_minimum_duration_of_the_paper_cubic_is_closed_form():
    # l_dot peaks at 1.5 dL / T and l_ddot at 6 dL / T^2 for the cubic.
    make = lambda T: cable_space_cubic(SEED, P0, P1, 0.0, T)  # noqa: E731
    dL = np.abs(inverse_kinematics(SEED, P1) - inverse_kinematics(SEED, P0)).max()
    T = minimum_duration(SEED, make, v_max=0.05, a_max=100.0, check_tensions=False)
    assert_allclose(T, 1.5 * dL / 0.05, rtol=1e-6)


def test_unreachable_waypoint_is_named():
    above = Waypoint([0, 0, 0.35, 0, 0, 0], 2.0, "stop", "roof")
    with pytest.raises(TrajectoryError, match="waypoint roof"):
        task_space_path(SEED, [Waypoint(SEED.home_pose, 0.0), above])


def test_waypoint_files(tmp_path):
    plan = load_waypoints("examples/waypoints_tour.yaml")
    assert len(plan.waypoints) == 6 and plan.waypoints[1].mode == "through" and plan.waypoints[3].mode == "stop"
    traj, space = build_trajectory(SEED, plan, space="task")
    assert space == "task" and traj.rows() == 6 and traj.end_time() == pytest.approx(8.5)


@pytest.mark.parametrize(
    "data, match",
    [
        ({"waypoints": [{"xyz": [0, 0, 0.15]}]}, "at least two"),
        ({"waypoints": [{"xyz": [0, 0, 0.15]}, {"xyz": [0, 0]}]}, "xyz"),
        ({"waypoints": [{"xyz": [0, 0, 0.15]}, {"xyz": [0, 0, 0.1]}]}, "needs a time or a duration"),
        ({"waypoints": [{"xyz": [0, 0, 0.15], "time": 1}, {"xyz": [0, 0, 0.1], "time": 0.5}]}, "not at least"),
        ({"waypoints": [{"xyz": [0, 0, 0.15]}, {"xyz": [0, 0, 0.1], "duration": 1, "speed": 2}]}, "unknown"),
        ({"space": "joint", "waypoints": []}, "space"),
        ({"waypoints": [{"xyz": [0, 0, float("nan")]}, {"xyz": [0, 0, 0.1], "duration": 1}]}, "finite"),
    ],
)
def test_bad_waypoint_data_names_the_item(data, match):
    with pytest.raises(TrajectoryError, match=match):
        plan_from_dict(data, "plan.yaml")


def test_cli_trajectory_writes_the_winch_csv(tmp_path):
    from cdpr_drake.cli import main

    out = tmp_path / "out"
    assert (
        main(
            [
                "trajectory",
                "--waypoints",
                "examples/waypoints_paper.yaml",
                "--space",
                "task",
                "--rate",
                "50",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    data = np.loadtxt(out / "cable_trajectory.csv", delimiter=",", skiprows=1)
    assert data.shape == (151, 17)
    assert_allclose(data[0, 1:9], inverse_kinematics(SEED, P0), atol=1e-8)
    assert_allclose(data[-1, 1:9], inverse_kinematics(SEED, P1), atol=1e-8)
    assert (out / "cable_lengths.png").stat().st_size > 1000


# ------------------------------------------- lines built at once (issue 43, item 4)
def _geodesic_pose(pose0, pose1, s):
    """The exact pose a fraction s along the line and SO(3)'s geodesic, by Drake, one sample at a time."""
    from pydrake.common.eigen_geometry import AngleAxis
    from pydrake.math import RollPitchYaw, RotationMatrix

    R0, R1 = RotationMatrix(RollPitchYaw(pose0[3:])), RotationMatrix(RollPitchYaw(pose1[3:]))
    aa = (R0.inverse() @ R1).ToAngleAxis()
    R = R0 @ RotationMatrix(AngleAxis(s * aa.angle(), aa.axis()))
    return np.r_[pose0[:3] + s * (pose1[:3] - pose0[:3]), RollPitchYaw(R).vector()]


@pytest.mark.parametrize("kind", ["cubic", "quintic"])
def test_a_turning_line_stays_within_its_tolerance_of_the_geodesic_between_samples(kind, monkeypatch):
    from cdpr_drake.planning import trajectories

    monkeypatch.setattr(trajectories, "check_waypoints_reachable", lambda robot, waypoints: None)
    rng = np.random.default_rng(7)
    for _ in range(5):
        pose0 = np.r_[rng.uniform(-0.05, 0.05, 3), rng.uniform(-0.6, 0.6, 3)]
        pose1 = np.r_[rng.uniform(-0.05, 0.05, 3), rng.uniform(-0.6, 0.6, 3)]
        path = task_space_path(SEED, [Waypoint(pose0, 0.0), Waypoint(pose1, 2.0)], kind)
        assert path.get_number_of_segments() < 400  # as few samples as the tolerance needs, not a fixed 200
        t = np.linspace(0.0, 2.0, 1001)
        tau = t / 2.0
        s = 3 * tau**2 - 2 * tau**3 if kind == "cubic" else 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        exact = np.array([_geodesic_pose(pose0, pose1, si) for si in s]).T
        assert np.abs(path.vector_values(t) - exact).max() < 2e-9


def test_a_line_that_does_not_turn_is_one_exact_polynomial_and_a_yaw_past_pi_keeps_its_branch(monkeypatch):
    from cdpr_drake.planning import trajectories

    monkeypatch.setattr(trajectories, "check_waypoints_reachable", lambda robot, waypoints: None)
    a, b, c = np.r_[0, 0, 0.15, 0, 0, 3.3], np.r_[0.05, 0, 0.15, 0, 0, 3.3], np.r_[0.05, 0.02, 0.16, 0, 0, 3.0]
    path = task_space_path(SEED, [Waypoint(a, 0.0), Waypoint(b, 1.0), Waypoint(c, 2.0)])
    assert path.getSegmentPolynomialDegree(0) == 5 and path.get_segment_index(0.99) == 0
    assert_allclose(path.value(0.5).ravel(), a + 0.5 * (b - a), atol=1e-15)  # s(1/2) = 1/2 exactly
    t = np.linspace(0.0, 2.0, 4001)
    yaw = path.vector_values(t)[5]
    assert_allclose(yaw[[0, 2000, -1]], [3.3, 3.3, 3.0], atol=1e-9)  # the waypoints' yaw, not 3.3 - 2 pi
    assert np.abs(np.diff(yaw)).max() < 1e-3  # continuous: no 2 pi jump where the turning line starts


def test_an_unreachable_waypoint_says_its_rpy_the_shortfall_and_whether_the_orientation_is_the_cause():
    from cdpr_drake.planning.trajectories import check_waypoints_reachable
    from cdpr_drake.statics.workspace import capacity_margin

    robot = CableRobot.preset("seed")
    pose = np.array([0.0, 0.0, 0.15, 0.0, 0.0, np.radians(20.0)])  # the straight seed holds no 20 deg of yaw
    margin = float(capacity_margin(robot, pose[None])[0][0])
    with pytest.raises(TrajectoryError) as e:
        check_waypoints_reachable(robot, [Waypoint(pose, 0.0, "stop", "A")])
    text = str(e.value)
    assert "rpy [0.0, 0.0, 20.0] deg" in text and f"short by {-margin:.3g} N" in text
    assert "the rpy is the cause" in text

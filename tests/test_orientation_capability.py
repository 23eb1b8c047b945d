"""``info`` reports how far the platform can turn at home (issue 40, item 5): the largest roll, pitch and
yaw the cables hold with the tensions within limits, checked against the capacity margin itself."""

from __future__ import annotations

import numpy as np
import pytest

from cdpr_drake.cli import main
from cdpr_drake.model.random_robots import random_robot
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.statics.orientation import MAX_ANGLE, orientation_capability
from cdpr_drake.statics.workspace import capacity_margin


def held(robot, rpy) -> bool:
    pose = robot.home_pose.copy()
    pose[3:] += rpy
    margin, _ = capacity_margin(robot, pose[None])
    return bool(np.isfinite(margin[0]) and margin[0] >= 0)


@pytest.mark.parametrize("name", ["seed", "ipanema2", "seed_crossed"])
def test_each_limit_is_the_edge_of_the_held_rotations(name):
    robot = CableRobot.preset(name)
    cap = orientation_capability(robot)
    assert cap.held and cap.limits.shape == (3, 2)
    for axis in range(3):
        for k, sign in enumerate((-1.0, 1.0)):
            a = cap.limits[axis, k]
            e = np.eye(3)[axis] * sign
            assert all(held(robot, e * t) for t in np.linspace(0, a, 12)[1:] - 1e-9)
            if a < MAX_ANGLE:
                assert not held(robot, e * (a + np.deg2rad(0.01)))
    diagonal = np.array([1.0, 1.0, 0.0])
    assert held(robot, diagonal * (cap.tilt - 1e-9))


def test_the_seed_holds_less_yaw_than_roll_and_info_prints_it(capsys):
    cap = orientation_capability(CableRobot.preset("seed"))
    assert np.rad2deg(cap.limits[2]).max() < 3 < np.rad2deg(cap.limits[0]).min()  # yaw is the weak axis
    assert main(["info", "--robot", "seed"]) == 0
    line = [s for s in capsys.readouterr().out.splitlines() if s.startswith("orientation held")][0]
    assert f"yaw +-{np.rad2deg(cap.limits[2, 1]):.1f}" in line and "roll and pitch together" in line


def test_a_pose_the_cables_do_not_hold_says_so():
    robot = CableRobot.preset("seed")
    off = robot.home_pose.copy()
    off[3] = np.deg2rad(40)
    cap = orientation_capability(robot, off)
    assert not cap.held and "not held" in cap.describe()


def test_random_robots_limits_agree_with_the_margin():
    rng = np.random.default_rng(3)
    checked = 0
    while checked < 3:
        robot = random_robot(rng)
        if not held(robot, np.zeros(3)):
            continue
        cap = orientation_capability(robot)
        for axis in range(3):
            a = cap.limits[axis, 1]
            assert held(robot, np.eye(3)[axis] * (a - 1e-9))
            if a < MAX_ANGLE:
                assert not held(robot, np.eye(3)[axis] * (a + np.deg2rad(0.01)))
        checked += 1


def test_the_interference_check_uses_the_sized_rope_and_workspace_explains_its_margin(tmp_path, capsys):
    from cdpr_drake.model.winch_sizing import rope_diameter
    from cdpr_drake.statics.workspace import compute_workspace

    building = CableRobot.preset("building")
    result = compute_workspace(building, 6)
    assert result.settings["cable_diameter_m"] == pytest.approx(float(np.max(rope_diameter(building.f_max))))
    assert 3e-3 < result.settings["cable_diameter_m"] < 4e-3  # not the 1 mm of a fixed default
    assert main(["workspace", "--robot", "seed", "--resolution", "8", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "median capacity margin" in text and "in their weakest direction" in text
    assert "interference: cables closer than 0.5 mm touch" in text

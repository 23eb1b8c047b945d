"""Statics and kinematics with sagging cables, on the building robot and with zero weight."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from cdpr_drake.cables.catenary import elastic_catenary
from cdpr_drake.cables.sag import sag_forward_kinematics, sag_inverse_kinematics, sag_tension_distribution
from cdpr_drake.cables.winch_law import unstretched_length
from cdpr_drake.kinematics import inverse_kinematics
from cdpr_drake.model.random_robots import random_robot
from cdpr_drake.model.robot import CableRobot
from cdpr_drake.statics import gravity_wrench, tension_distribution

BUILDING = CableRobot.preset("building")
POSES = np.array([[x, y, z, 0, 0, 0] for x in (-5.0, 0.0, 5.0) for y in (-4.0, 0.0, 4.0) for z in (0.45, 2.0)])


def test_sag_tensions_balance_the_platform_along_the_end_tangents():
    res = sag_tension_distribution(BUILDING, POSES)
    assert res.feasible.all() and res.converged.all()
    w = gravity_wrench(BUILDING, POSES)
    for j, pose in enumerate(POSES):  # each cable's own catenary, rebuilt from its L0, balances gravity
        total = np.zeros(6)
        R = np.eye(3)
        for i in range(BUILDING.n_cables):
            B = pose[:3] + R @ BUILDING.platform_anchors[i]
            cat = elastic_catenary(
                BUILDING.frame_anchors[i],
                B,
                res.unstretched_lengths[j, i],
                BUILDING.cable_EA[i],
                BUILDING.cable_weight[i],
            )
            assert_allclose(cat.tension_B, res.tensions[j, i], rtol=1e-7)
            total += np.r_[cat.f_B_W, np.cross(B - pose[:3], cat.f_B_W)]
        assert_allclose(total + w[j], 0, atol=1e-5 * np.abs(w[j]).max())
    assert np.all(res.tensions >= BUILDING.f_min - 1e-9) and np.all(res.tensions_A <= BUILDING.f_max)
    assert res.sag.max() > 0.1  # 6 mm steel rope at 100 N over 15 m sags decimetres


def test_zero_weight_reduces_to_the_straight_cable():
    light = BUILDING.replace(cable_weight=0.0)
    res = sag_tension_distribution(light, POSES)
    straight = tension_distribution(light, POSES, None, "qp", compute_violation=False)
    assert_allclose(res.tensions, straight.tensions, atol=1e-8)
    L0 = unstretched_length(inverse_kinematics(light, POSES), straight.tensions, light.cable_EA)
    assert_allclose(res.unstretched_lengths, L0, rtol=1e-12)
    assert_allclose(res.sag, 0.0)


def test_sag_ik_then_sag_fk_returns_the_pose():
    res = sag_tension_distribution(BUILDING, POSES[[0, 8, 13]])
    for j, pose in enumerate(POSES[[0, 8, 13]]):
        L0 = sag_inverse_kinematics(BUILDING, pose, res.tensions[j])
        assert_allclose(L0, res.unstretched_lengths[j], rtol=1e-10)  # both solve T_B to 1e-13 EA
        fk = sag_forward_kinematics(BUILDING, L0)
        assert fk.converged
        assert_allclose(fk.pose[:3], pose[:3], atol=1e-6)
        assert_allclose(fk.pose[3:], pose[3:], atol=1e-6)


def test_straight_lengths_on_sagging_cables_miss_the_pose_by_millimetres():
    """What sag does to a robot that ignores it: the platform settles mm away from the planned corner pose."""
    pose = np.array([-5.0, -4.0, 0.45, 0, 0, 0])
    f = tension_distribution(BUILDING, pose, None, "qp", compute_violation=False).tensions
    L0 = unstretched_length(inverse_kinematics(BUILDING, pose), f, BUILDING.cable_EA)
    fk = sag_forward_kinematics(BUILDING, L0)
    assert fk.converged
    assert 2e-3 < np.linalg.norm(fk.pose[:3] - pose[:3]) < 5e-2


def test_random_heavy_cable_robots_balance_with_both_ends_in_limits():
    """Random spatial and suspended robots (0.5-20 m, cables weighing up to a quarter of the platform):
    where straight cables hold a pose, sagging ones nearly always do too, and every pose said feasible
    is held by the catenaries of its unstretched lengths with both ends within the limits."""
    rng = np.random.default_rng(11)
    straight_ok = sag_ok = 0
    for k in range(24):
        size = float(np.exp(rng.uniform(np.log(0.5), np.log(20))))
        robot = random_robot(rng, int(rng.choice([6, 7, 8, 10])), size, "suspended" if k % 2 else "spatial")
        weight = robot.mass * 9.81
        robot = robot.replace(cable_weight=weight * rng.uniform(0.002, 0.03) / size, cable_EA=weight * 1e4)
        poses = np.array([robot.home_pose + np.r_[rng.uniform(-0.1, 0.1, 3) * size, 0, 0, 0] for _ in range(20)])
        straight = tension_distribution(robot, poses, None, "qp", compute_violation=False)
        res = sag_tension_distribution(robot, poses)
        straight_ok += int(straight.feasible.sum())
        sag_ok += int(res.feasible.sum())
        w = gravity_wrench(robot, poses)
        for j in np.flatnonzero(res.feasible)[:4]:
            total = np.zeros(6)
            for i in range(robot.n_cables):
                B = poses[j, :3] + robot.platform_anchors[i]
                cat = elastic_catenary(
                    robot.frame_anchors[i], B, res.unstretched_lengths[j, i], robot.cable_EA[i], robot.cable_weight[i]
                )
                assert robot.f_min[i] - 1e-3 <= cat.tension_A <= robot.f_max[i] + 1e-3
                assert robot.f_min[i] - 1e-3 <= cat.tension_B <= robot.f_max[i] + 1e-3
                total += np.r_[cat.f_B_W, np.cross(B - poses[j, :3], cat.f_B_W)]
            assert_allclose(total + w[j], 0, atol=1e-4 * np.abs(w[j]).max())
    assert straight_ok > 60 and sag_ok >= 0.9 * straight_ok, (straight_ok, sag_ok)

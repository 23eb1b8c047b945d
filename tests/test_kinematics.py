"""Inverse, velocity and forward kinematics (paper eqs. 1-3)."""

from __future__ import annotations

import glob
import os

import numpy as np
import pytest
from conftest import random_poses, random_robot
from numpy.testing import assert_allclose
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from cdpr_drake import (
    CableRobot,
    KinematicsError,
    forward_kinematics,
    inverse_kinematics,
    jacobian,
    pose_velocity,
    structure_matrix,
)
from cdpr_drake.kinematics import FK_MAX_STARTS, fk_tolerance
from cdpr_drake.kinematics.pose import rotation_error, rotation_matrices
from cdpr_drake.statics.workspace import sample_poses

SEED = CableRobot.preset("seed")


def test_ik_seed_home_matches_hand_computation():
    # Top cable +x+y: U = (0.320, 0.230, 0.290), B = (0.030, 0.023, 0.150 + 0.0205).
    # l^2 = 0.290^2 + 0.207^2 + 0.1195^2; the bottom cables mirror it in z.
    expected = np.sqrt(0.290**2 + 0.207**2 + 0.1195**2)
    assert_allclose(inverse_kinematics(SEED, SEED.home_pose), np.full(8, expected), rtol=0, atol=1e-15)


def test_ik_batch_equals_one_by_one():
    poses = random_poses(SEED, np.random.default_rng(1), 50, 0.05, 0.2)
    batch = inverse_kinematics(SEED, poses)
    assert batch.shape == (50, 8)
    assert_allclose(batch, [inverse_kinematics(SEED, x) for x in poses], atol=1e-15)


def test_ik_parallel_batch_equals_serial():
    poses = random_poses(SEED, np.random.default_rng(2), 30_000, 0.05, 0.2)
    assert_allclose(
        inverse_kinematics(SEED, poses),
        inverse_kinematics(SEED, poses[:1000]).tolist() + inverse_kinematics(SEED, poses[1000:]).tolist(),
        atol=0,
    )


def test_ik_takes_rigid_transforms():
    x = np.array([0.01, -0.02, 0.16, 0.1, -0.05, 0.2])
    X_WP = RigidTransform(RollPitchYaw(x[3:]), x[:3])
    assert_allclose(inverse_kinematics(SEED, X_WP), inverse_kinematics(SEED, x), atol=1e-15)
    assert inverse_kinematics(SEED, [X_WP, X_WP]).shape == (2, 8)


def test_ik_units_point_from_frame_to_platform():
    x = SEED.home_pose
    l, n = inverse_kinematics(SEED, x, return_units=True)
    B = x[:3] + SEED.platform_anchors
    assert_allclose(SEED.frame_anchors + l[:, None] * n, B, atol=1e-15)


def _twist_perturbed(pose: np.ndarray, twist: np.ndarray) -> np.ndarray:
    """The pose moved by the twist [dp; dw] (dw in W): p + dp, exp([dw]x) R."""
    dw = twist[3:]
    angle = np.linalg.norm(dw)
    R_delta = RotationMatrix() if angle == 0 else RotationMatrix(AngleAxis(angle, dw / angle))
    R = R_delta @ RotationMatrix(RollPitchYaw(pose[3:]))
    return np.r_[pose[:3] + twist[:3], RollPitchYaw(R).vector()]


def _numeric_jacobian(robot: CableRobot, pose: np.ndarray, h: float = 1e-6) -> np.ndarray:
    cols = []
    for k in range(6):
        e = np.zeros(6)
        e[k] = h
        plus = inverse_kinematics(robot, _twist_perturbed(pose, e))
        minus = inverse_kinematics(robot, _twist_perturbed(pose, -e))
        cols.append((plus - minus) / (2 * h))
    return np.array(cols).T


@pytest.mark.parametrize("name", ["seed", "seed_crossed"])
def test_jacobian_matches_central_differences(name):
    robot = CableRobot.preset(name)
    for x in random_poses(robot, np.random.default_rng(3), 5, 0.05, 0.25):
        # Central differences with h = 1e-6 are accurate to about 1e-9 here.
        assert_allclose(jacobian(robot, x), _numeric_jacobian(robot, x), atol=1e-8)


def test_jacobian_with_pulleys_matches_central_differences():
    robot = random_robot(8, np.random.default_rng(4), pulleys=True)
    for x in random_poses(robot, np.random.default_rng(5), 5, 0.1, 0.3):
        assert_allclose(jacobian(robot, x), _numeric_jacobian(robot, x), atol=1e-8)


def test_jacobian_rows_follow_paper_eq2():
    x = np.array([0.02, 0.01, 0.14, 0.1, 0.05, -0.1])
    _, n = inverse_kinematics(SEED, x, return_units=True)
    b = (rotation_matrices(x[3:]) @ SEED.platform_anchors.T).T
    assert_allclose(jacobian(SEED, x), np.c_[n, np.cross(b, n)], atol=1e-15)


def test_jacobian_batch_shape():
    poses = random_poses(SEED, np.random.default_rng(6), 4, 0.05, 0.2)
    J = jacobian(SEED, poses)
    assert J.shape == (4, 8, 6)
    assert_allclose(J[2], jacobian(SEED, poses[2]), atol=0)


def test_structure_matrix_is_minus_jacobian_transpose():
    x = SEED.home_pose
    assert_allclose(structure_matrix(SEED, x), -jacobian(SEED, x).T, atol=0)


def test_structure_matrix_pulls_platform_toward_anchor():
    # One unit tension in the top +x+y cable pulls the platform towards U_0.
    f = np.zeros(8)
    f[0] = 1.0
    wrench = structure_matrix(SEED, SEED.home_pose) @ f
    direction = SEED.frame_anchors[0] - (SEED.home_pose[:3] + SEED.platform_anchors[0])
    assert_allclose(wrench[:3], direction / np.linalg.norm(direction), atol=1e-15)


def test_pose_velocity_inverts_jacobian():
    x = np.array([0.01, 0.0, 0.15, 0.05, -0.05, 0.1])
    twist = np.array([0.01, -0.02, 0.005, 0.1, 0.2, -0.3])
    assert_allclose(pose_velocity(SEED, x, jacobian(SEED, x) @ twist), twist, atol=1e-12)


@pytest.mark.parametrize("name", ["seed", "seed_crossed"])
def test_fk_of_ik_round_trip_presets(name):
    robot = CableRobot.preset(name)
    poses = random_poses(robot, np.random.default_rng(7), 200, 0.08, np.deg2rad(15))
    result = forward_kinematics(robot, inverse_kinematics(robot, poses))
    assert result.converged.all()
    assert_allclose(result.pose[:, :3], poses[:, :3], atol=1e-9)
    assert np.max(rotation_error(result.pose[:, 3:], poses[:, 3:])) < 1e-9


def test_fk_of_ik_round_trip_ipanema2(caspr_dir):
    robot = CableRobot.preset("ipanema2")
    poses = random_poses(robot, np.random.default_rng(8), 100, 1.0, np.deg2rad(15))
    result = forward_kinematics(robot, inverse_kinematics(robot, poses))
    assert_allclose(result.pose[:, :3], poses[:, :3], atol=1e-9)
    assert np.max(rotation_error(result.pose[:, 3:], poses[:, 3:])) < 1e-9


@pytest.mark.parametrize("n", [7, 8, 10, 12])
@pytest.mark.parametrize("pulleys", [False, True])
def test_fk_of_ik_round_trip_random_robots(n, pulleys):
    rng = np.random.default_rng(100 + n)
    robot = random_robot(n, rng, pulleys=pulleys)
    poses = random_poses(robot, rng, 30, 0.1, np.deg2rad(10))
    result = forward_kinematics(robot, inverse_kinematics(robot, poses))
    assert_allclose(result.pose[:, :3], poses[:, :3], atol=1e-9)
    assert np.max(rotation_error(result.pose[:, 3:], poses[:, 3:])) < 1e-9


@pytest.mark.parametrize("pulleys", [False, True])
def test_fk_six_cables_finds_an_assembly_mode(pulleys):
    # Six lengths can have several poses (assembly modes), so a cold solve may
    # return another valid pose: it must reproduce the lengths, and a warm
    # start near the true pose must return the true pose.
    rng = np.random.default_rng(106)
    robot = random_robot(6, rng, pulleys=pulleys)
    poses = random_poses(robot, rng, 30, 0.1, np.deg2rad(10))
    lengths = inverse_kinematics(robot, poses)
    cold = forward_kinematics(robot, lengths)
    assert_allclose(inverse_kinematics(robot, cold.pose), lengths, atol=1e-12)
    warm = forward_kinematics(robot, lengths, initial_guess=poses + 1e-4)
    assert_allclose(warm.pose, poses, atol=1e-9)


def test_fk_warm_start_takes_fewer_iterations():
    x = np.array([0.03, -0.02, 0.13, 0.1, -0.1, 0.15])
    lengths = inverse_kinematics(SEED, x)
    cold = forward_kinematics(SEED, lengths)
    warm = forward_kinematics(SEED, lengths, initial_guess=x + 1e-3)
    assert warm.converged and cold.converged
    assert warm.iterations < cold.iterations
    assert_allclose(warm.pose, x, atol=1e-10)


def test_fk_tracks_a_path():
    t = np.linspace(0, 1, 100)[:, None]
    path = SEED.home_pose + t * np.array([0.05, 0.03, -0.02, 0.1, 0.0, 0.2])
    result = forward_kinematics(SEED, inverse_kinematics(SEED, path), initial_guess=path[0], track=True)
    assert_allclose(result.pose, path, atol=1e-10)
    assert result.iterations.max() <= 5


def test_fk_inconsistent_lengths_give_least_squares_pose():
    lengths = inverse_kinematics(SEED, SEED.home_pose)
    lengths[0] += 1e-3  # one cable 1 mm too long: no pose fits exactly
    result = forward_kinematics(SEED, lengths)
    assert not result.converged  # no pose has these lengths: the flag says so
    assert 1e-5 < result.residual < 1e-3
    assert "inconsistent" in result.message
    assert result.starts == FK_MAX_STARTS  # every start was tried before giving up
    # The least-squares pose is a stationary point: J^T r = 0.
    r = inverse_kinematics(SEED, result.pose) - lengths
    assert np.linalg.norm(jacobian(SEED, result.pose).T @ r) < 1e-12


def test_fk_impossible_lengths_not_converged():
    result = forward_kinematics(SEED, np.full(8, 0.01))  # far too short to reach any pose
    assert not result.converged
    assert "no pose" in result.message


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.full(7, 0.3), "shape"),
        (np.r_[np.full(7, 0.3), np.nan], "non-finite"),
        (np.r_[np.full(7, 0.3), -1], "negative"),
    ],
)
def test_fk_rejects_bad_lengths(bad, match):
    with pytest.raises(KinematicsError, match=match):
        forward_kinematics(SEED, bad)


@pytest.mark.parametrize(
    "bad, match", [([0, 0, 0.1], "shape"), ([0, 0, np.inf, 0, 0, 0], "non-finite"), ("x", "numbers")]
)
def test_ik_rejects_bad_poses(bad, match):
    with pytest.raises(KinematicsError, match=match):
        inverse_kinematics(SEED, bad)


def test_fk_flags_one_cable_a_centimetre_long_as_inconsistent():
    x = np.array([0.03, -0.02, 0.13, 0.1, -0.1, 0.15])
    lengths = inverse_kinematics(SEED, x)
    lengths[3] += 0.01
    cold = forward_kinematics(SEED, lengths)
    warm = forward_kinematics(SEED, lengths, initial_guess=x)
    batch = forward_kinematics(SEED, np.vstack([lengths, inverse_kinematics(SEED, x)]))
    assert not cold.converged and not warm.converged
    assert cold.residual > 1e-3 and "inconsistent" in cold.message
    np.testing.assert_array_equal(batch.converged, [False, True])


def test_fk_tolerance_scales_with_the_frame():
    # 1e-9 of the frame's diagonal: 0.87 m on the seed robot.
    assert_allclose(fk_tolerance(SEED), 1e-9 * np.linalg.norm([0.660, 0.480, 0.300]), rtol=0.05)


def test_fk_of_a_suspended_robot_stays_below_the_anchors(caspr_dir):
    # CoGiRo (anchors near z = 5.4 m): the cold solve used to return the pose mirrored above the frame.
    robot = CableRobot.from_caspr(
        os.path.join(caspr_dir, "CoGiRo", "CoGiRo_bodies.xml"), os.path.join(caspr_dir, "CoGiRo", "CoGiRo_cables.xml")
    )
    rng = np.random.default_rng(0)
    poses = np.c_[
        rng.uniform(-2, 2, (200, 2)), 5.4 - rng.uniform(1, 4, 200), rng.uniform(-1, 1, (200, 3)) * np.deg2rad(10)
    ]
    result = forward_kinematics(robot, inverse_kinematics(robot, poses))
    assert result.converged.all()
    assert_allclose(result.pose[:, :3], poses[:, :3], atol=1e-9)
    assert np.max(rotation_error(result.pose[:, 3:], poses[:, 3:])) < 1e-9


def _caspr_models(folder: str):
    for name in sorted(os.listdir(folder)):
        bodies = glob.glob(os.path.join(folder, name, "*_bodies.xml"))
        if bodies:
            yield name, CableRobot.from_caspr(bodies[0], bodies[0].replace("_bodies.xml", "_cables.xml"))


@pytest.mark.slow
def test_fk_round_trip_and_flag_on_every_caspr_model(caspr_dir):
    count = 0
    for name, robot in _caspr_models(caspr_dir):
        poses = sample_poses(robot, 300, np.random.default_rng(1), max_angle=np.deg2rad(20))
        lengths = inverse_kinematics(robot, poses)
        result = forward_kinematics(robot, lengths)
        assert result.converged.all(), name
        residual = np.sqrt(np.mean((inverse_kinematics(robot, result.pose) - lengths) ** 2, axis=1))
        assert residual.max() <= fk_tolerance(robot), name
        if robot.n_cables > 6:  # six cables can have several poses (assembly modes)
            assert_allclose(result.pose[:, :3], poses[:, :3], atol=1e-9, err_msg=name)
            assert np.max(rotation_error(result.pose[:, 3:], poses[:, 3:])) < 1e-9, name
        count += 1
    assert count == 10  # the ten models of ../shared/reference/caspr


def test_the_single_call_path_checks_in_the_kernel_and_agrees_with_the_batch():
    """One call's lengths and guess are checked in the compiled call (issue 29's lean path): the same errors as
    the batch's, and the same poses, flags and residuals on random robots."""
    from cdpr_drake.model.random_robots import random_robot

    rng = np.random.default_rng(29)
    for kind in ("spatial", "suspended"):
        robot = random_robot(rng, 8, float(np.exp(rng.uniform(np.log(0.5), np.log(20)))), kind)
        lo, hi = robot.frame_box
        poses = np.c_[rng.uniform(lo, hi, (20, 3)) * 0.5 + (lo + hi) / 4, rng.normal(0, 0.05, (20, 3))]
        L = inverse_kinematics(robot, poses)
        batch = forward_kinematics(robot, L)
        for j in range(20):
            one = forward_kinematics(robot, L[j])
            np.testing.assert_allclose(one.pose, batch.pose[j], atol=1e-9)
            assert one.converged == batch.converged[j] and one.starts == batch.starts[j]
            warm = forward_kinematics(robot, L[j], initial_guess=poses[j] + 1e-3)
            assert warm.converged and "converged" == warm.message
    seed = CableRobot.preset("seed")
    l = inverse_kinematics(seed, seed.home_pose)
    cases = [(np.r_[l[:7], np.nan], "non-finite"), (np.r_[l[:7], -1.0], "negative"), (np.r_[l[:7], 1e6], "beyond")]
    for bad, match in [*cases, (l[:7], "shape"), (l.astype(np.float32), None)]:
        if match is None:  # float32 and lists take the checked path and work (float32 to its precision)
            np.testing.assert_allclose(forward_kinematics(seed, bad).pose, seed.home_pose, atol=1e-6)
            assert forward_kinematics(seed, list(l)).converged
            continue
        with pytest.raises(KinematicsError, match=match):
            forward_kinematics(seed, bad)
    for guess in (np.full(6, np.nan), np.full(6, 1e300), np.zeros(5)):
        with pytest.raises(KinematicsError, match="initial_guess"):
            forward_kinematics(seed, l, initial_guess=guess)


def test_the_angular_velocity_of_rpy_rates_row_by_row_is_drakes():
    """The batch form of angular_velocity_from_rpy_rate (the plan's samples at once) is Drake's per sample,
    pitch near +-90 degrees included."""
    from pydrake.math import RollPitchYaw

    from cdpr_drake.kinematics.pose import angular_velocity_from_rpy_rate

    rng = np.random.default_rng(7)
    rpy = rng.uniform(-np.pi, np.pi, (200, 3))
    rpy[:10, 1] = np.pi / 2 - rng.uniform(0, 1e-6, 10)
    rpy_dot = rng.normal(0.0, 2.0, (200, 3))
    batch = angular_velocity_from_rpy_rate(rpy, rpy_dot)
    pairs = zip(rpy, rpy_dot, strict=True)
    drake = np.array([RollPitchYaw(a).CalcAngularVelocityInParentFromRpyDt(b) for a, b in pairs])
    assert batch.shape == (200, 3)
    np.testing.assert_allclose(batch, drake, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(angular_velocity_from_rpy_rate(rpy[0], rpy_dot[0]), drake[0])

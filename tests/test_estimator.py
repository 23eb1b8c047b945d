"""ForwardKinematicsEstimator alone: a warm solve, and the global fallback when the warm one is on another branch."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from cdpr_drake import CableRobot, inverse_kinematics
from cdpr_drake.model.random_robots import random_robot
from cdpr_drake.statics.workspace import sample_poses
from cdpr_drake.systems import ForwardKinematicsEstimator


def _step(estimator, lengths, guess):
    context = estimator.CreateDefaultContext()
    assert_allclose(context.get_discrete_state(0).get_value(), estimator_pose0(estimator))
    context.SetDiscreteState(0, guess)
    estimator.GetInputPort("cable_lengths").FixValue(context, lengths)
    estimator.GetInputPort("feedforward_tensions").FixValue(context, np.zeros(lengths.size))
    state = estimator.EvalUniquePeriodicDiscreteUpdate(context)
    return state.get_vector(0).CopyToVector(), state.get_vector(1).CopyToVector()[0]


def estimator_pose0(estimator):
    return estimator.GetOutputPort("estimated_pose").Eval(estimator.CreateDefaultContext())


def test_estimator_warm_solve_tracks_without_a_restart():
    robot = CableRobot.preset("seed")
    pose = np.array([0.02, -0.01, 0.14, 0.05, 0.0, -0.05])
    estimator = ForwardKinematicsEstimator(robot, 1e-2, robot.home_pose)
    estimate, restarts = _step(estimator, inverse_kinematics(robot, pose), pose + 1e-3)
    assert_allclose(estimate, pose, atol=1e-10)
    assert restarts == 0


def test_estimator_falls_back_to_the_global_solve_from_a_mirrored_guess():
    # A suspended robot warm-started from the pose mirrored above its anchors (the other branch).
    rng = np.random.default_rng(3)
    robot = random_robot(rng, 8, 4.0, "suspended")
    pose = sample_poses(robot, 1, rng, max_angle=np.deg2rad(10))[0]
    mirrored = pose.copy()
    mirrored[2] = 2 * robot.frame_anchors[:, 2].max() - pose[2]
    estimator = ForwardKinematicsEstimator(robot, 1e-2, robot.home_pose)
    estimate, restarts = _step(estimator, inverse_kinematics(robot, pose), mirrored)
    assert_allclose(estimate[:3], pose[:3], atol=1e-9)
    assert restarts == 1

"""Tension distribution: equilibrium, bounds, and agreement of the methods."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_poses
from numpy.testing import assert_allclose

from cdpr_drake import CableRobot, structure_matrix
from cdpr_drake.common.errors import StaticsError
from cdpr_drake.statics import METHODS, gravity_wrench, inertial_wrench, tension_distribution

SEED = CableRobot.preset("seed")
CROSSED = CableRobot.preset("seed_crossed")


def _assert_valid(robot, pose, result, wrench):
    A = structure_matrix(robot, pose)
    f = result.tensions
    assert np.max(np.abs(A @ f + wrench)) <= 1e-9 * max(np.abs(wrench).max(), f.max())
    assert np.all(f >= robot.f_min) and np.all(f <= robot.f_max)


@pytest.mark.parametrize("method", METHODS)
def test_every_method_balances_gravity_at_home(method):
    result = tension_distribution(SEED, SEED.home_pose, method=method)
    assert result.feasible
    _assert_valid(SEED, SEED.home_pose, result, gravity_wrench(SEED, SEED.home_pose))


def test_qp_gives_the_minimum_norm_at_home():
    # By symmetry the four top cables share the weight; the bottom ones sit at f_min.
    result = tension_distribution(SEED, SEED.home_pose, method="qp")
    assert_allclose(result.tensions[4:], SEED.f_min[4:], atol=1e-9)
    A = structure_matrix(SEED, SEED.home_pose)
    top = (SEED.mass * 9.81 - 4 * SEED.f_min[0] * A[2, 4]) / (4 * A[2, 0])  # A[2, 4] < 0: bottom cables pull down
    assert_allclose(result.tensions[:4], top, rtol=1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_returned_tensions_always_satisfy_equilibrium_and_bounds(method):
    poses = random_poses(CROSSED, np.random.default_rng(11), 40, 0.1, 0.1)
    wrenches = gravity_wrench(CROSSED, poses) + np.random.default_rng(12).normal(0, 1, (40, 6)) * [1, 1, 1, 0, 0, 0]
    result = tension_distribution(CROSSED, poses, wrenches, method=method)
    assert result.feasible.any()
    for j in np.flatnonzero(result.feasible):
        _assert_valid(CROSSED, poses[j], _row(result, j), wrenches[j])


def _row(result, j):
    return type(result)(result.tensions[j], result.feasible[j], result.residual[j], result.violation[j], result.method)


def test_qp_verdict_equals_linprog_verdict_on_random_poses():
    poses = random_poses(CROSSED, np.random.default_rng(13), 200, 0.2, 0.25)
    qp = tension_distribution(CROSSED, poses, method="qp", compute_violation=False)
    lp = tension_distribution(CROSSED, poses, method="linprog", compute_violation=False)
    assert 0.1 < qp.feasible.mean() < 0.9  # both verdicts occur
    np.testing.assert_array_equal(qp.feasible, lp.feasible)


def test_osqp_agrees_with_clarabel():
    poses = random_poses(CROSSED, np.random.default_rng(14), 30, 0.1, 0.1)
    a = tension_distribution(CROSSED, poses, method="qp", solver="clarabel", compute_violation=False)
    b = tension_distribution(CROSSED, poses, method="qp", solver="osqp", compute_violation=False)
    np.testing.assert_array_equal(a.feasible, b.feasible)
    assert_allclose(a.tensions[a.feasible], b.tensions[a.feasible], atol=1e-3)


def test_closed_forms_are_conservative():
    # Where a closed form says feasible, the exact QP agrees; the improved one finds at least as many.
    poses = random_poses(CROSSED, np.random.default_rng(15), 300, 0.15, 0.15)
    qp = tension_distribution(CROSSED, poses, method="qp", compute_violation=False).feasible
    cf = tension_distribution(CROSSED, poses, method="closed_form", compute_violation=False).feasible
    icf = tension_distribution(CROSSED, poses, method="improved_closed_form", compute_violation=False).feasible
    assert np.all(qp[cf]) and np.all(qp[icf])
    assert icf.sum() >= cf.sum()
    assert qp.sum() >= icf.sum()


def test_platform_above_the_top_anchors_is_infeasible():
    pose = np.r_[0.0, 0.0, 0.35, 0.0, 0.0, 0.0]  # the top pulleys are at z = 0.29 m
    for method in METHODS:
        result = tension_distribution(SEED, pose, method=method)
        assert not result.feasible, method
        assert result.violation == np.inf  # every cable pulls down: no tensions at all hold it


def test_violation_is_the_limit_widening_that_restores_feasibility():
    pose = np.r_[0.0, 0.0, 0.15, 0.0, 0.0, 0.0]
    heavy = gravity_wrench(SEED, pose) * 40  # 40 times the platform's weight
    result = tension_distribution(SEED, pose, heavy, method="qp")
    assert not result.feasible
    t = result.violation
    widened = tension_distribution(
        SEED, pose, heavy, method="qp", f_min=np.maximum(SEED.f_min - t - 1e-6, 0), f_max=SEED.f_max + t + 1e-6
    )
    narrower = tension_distribution(
        SEED, pose, heavy, method="qp", f_min=np.maximum(SEED.f_min - 0.9 * t, 0), f_max=SEED.f_max + 0.9 * t
    )
    assert widened.feasible and not narrower.feasible


def test_gravity_wrench_torque_from_offset_centre_of_mass():
    robot = SEED.replace(p_PoPcm_P=[0.01, 0.0, 0.0])
    w = gravity_wrench(robot, robot.home_pose)
    assert_allclose(w, [0, 0, -9.81 * robot.mass, 0, 9.81 * robot.mass * 0.01, 0], atol=1e-15)


def test_payload_adds_to_the_weight():
    w = gravity_wrench(SEED, SEED.home_pose, payload_mass=0.1)
    assert_allclose(w[2], -9.81 * (SEED.mass + 0.1))


def test_inertial_wrench_of_pure_translation():
    a = np.array([1.0, 0.0, 2.0, 0, 0, 0])
    assert_allclose(inertial_wrench(SEED, SEED.home_pose, a), -SEED.mass * np.r_[a[:3], 0, 0, 0], atol=1e-15)


def test_acceleration_changes_the_tensions():
    up = tension_distribution(SEED, SEED.home_pose, acceleration=[0, 0, 2.0, 0, 0, 0])
    still = tension_distribution(SEED, SEED.home_pose)
    assert up.tensions[:4].sum() > still.tensions[:4].sum()
    _assert_valid(
        SEED,
        SEED.home_pose,
        up,
        gravity_wrench(SEED, SEED.home_pose) + inertial_wrench(SEED, SEED.home_pose, [0, 0, 2.0, 0, 0, 0]),
    )


def test_unknown_method_is_rejected():
    with pytest.raises(StaticsError, match="method"):
        tension_distribution(SEED, SEED.home_pose, method="magic")


def test_qp_keeps_a_solution_already_in_equilibrium_near_a_bound():
    seed = SEED
    # Found building the default house: Clarabel's solution had one cable 5e-5 N above f_min and
    # three on it; the polish took all four as active, too few free cables were left to restore
    # equilibrium, and this feasible pose was reported infeasible (slack).
    pose = np.array([-0.1365, 0.083, 0.1152, 0.0, 0.0, 0.0])
    wrench = np.array([0.0, 0.0, -2.458, 0.0, 0.0, 0.0])
    for method in ("qp", "linprog"):
        result = tension_distribution(seed, pose, wrench, method=method)
        assert result.feasible, method
        A = structure_matrix(seed, pose)
        assert_allclose(A @ result.tensions + wrench, 0.0, atol=1e-9)
        assert np.all(result.tensions >= seed.f_min) and np.all(result.tensions <= seed.f_max)


def test_exact_null_space_tensions_match_the_qp_solvers_on_random_robots():
    from cdpr_drake.kinematics import structure_matrix
    from cdpr_drake.model.random_robots import random_robot
    from cdpr_drake.statics import _tension_kernels

    rng = np.random.default_rng(5)
    compared = 0
    for k in range(6):
        robot = random_robot(
            rng, 6 + k % 3, float(np.exp(rng.uniform(np.log(0.5), np.log(20)))), ["spatial", "suspended"][k % 2]
        )
        lo, hi = robot.frame_box
        poses = np.c_[rng.uniform(lo, hi, (40, 3)), rng.normal(0.0, 0.1, (40, 3))]
        A = structure_matrix(robot, poses)
        w = rng.normal(0.0, 2.0 * robot.mass * 9.81, (40, 6))
        f, codes = np.empty((40, robot.n_cables)), np.empty(40, np.int64)
        _tension_kernels.min_norm_tensions_batch(np.ascontiguousarray(A), w, robot.f_min, robot.f_max, f, codes)
        for j in range(40):
            if codes[j] < 0:
                continue
            clarabel = tension_distribution_reference(A[j], w[j], robot)
            osqp = tension_distribution_reference(A[j], w[j], robot, "osqp")
            if codes[j] == 1:  # the tensions balance the wrench within the limits, and no solver finds better
                assert np.abs(A[j] @ f[j] + w[j]).max() <= 1e-9 * max(1.0, np.abs(w[j]).max())
                assert np.all(f[j] >= robot.f_min) and np.all(f[j] <= robot.f_max)
                assert clarabel[1] or osqp[1]
                best = clarabel[0] if clarabel[1] else osqp[0]
                assert np.linalg.norm(f[j]) <= np.linalg.norm(best) + 1e-6 * max(1.0, robot.f_max.max())
            else:
                assert not clarabel[1] and not osqp[1]
            compared += 1
    assert compared > 100


def tension_distribution_reference(A, w, robot, solver="clarabel"):
    """A Drake QP solver's minimum-norm tensions for one structure matrix and wrench: (f, ok)."""
    from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver

    prog = MathematicalProgram()
    f = prog.NewContinuousVariables(robot.n_cables, "f")
    prog.AddQuadraticCost(2.0 * np.eye(robot.n_cables), np.zeros(robot.n_cables), f, is_convex=True)
    prog.AddLinearEqualityConstraint(A, -w, f)
    prog.AddBoundingBoxConstraint(robot.f_min, robot.f_max, f)
    result = (ClarabelSolver() if solver == "clarabel" else OsqpSolver()).Solve(prog, None, None)
    return (result.GetSolution(f), result.is_success())

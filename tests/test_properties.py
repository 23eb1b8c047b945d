"""Property-based tests (hypothesis) over random robots, poses and wrenches, and fuzzed input files."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_robot
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from cdpr_drake import CableRobot, CdprError, forward_kinematics, inverse_kinematics, jacobian, structure_matrix
from cdpr_drake.kinematics import fk_tolerance, frame_diagonal
from cdpr_drake.kinematics.pose import rotation_error
from cdpr_drake.model.random_robots import random_robot as random_robot_of
from cdpr_drake.statics import tension_distribution
from cdpr_drake.statics.workspace import WorkspaceError, sample_poses

# derandomize: CI runs exactly the examples a developer ran (a fresh clone has no example database).
SETTINGS = settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
SEED = CableRobot.preset("seed_crossed")


@st.composite
def robot_and_pose(draw):
    n = draw(st.integers(7, 12))
    robot = random_robot(n, np.random.default_rng(draw(st.integers(0, 10_000))), pulleys=draw(st.booleans()))
    offset = np.array(draw(st.lists(st.floats(-1, 1), min_size=6, max_size=6)))
    return robot, robot.home_pose + offset * np.r_[np.full(3, 0.1), np.full(3, 0.15)]


@SETTINGS
@given(robot_and_pose())
def test_fk_of_ik_returns_the_pose(case):
    robot, pose = case
    result = forward_kinematics(robot, inverse_kinematics(robot, pose), initial_guess=pose + 1e-3)
    assert np.abs(result.pose[:3] - pose[:3]).max() < 1e-9
    assert rotation_error(result.pose[3:], pose[3:]) < 1e-9


@st.composite
def any_robot_and_poses(draw):
    """A random robot of either kind, 6 to 12 cables, 0.5 to 20 m, and poses where it holds its platform."""
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    kind = draw(st.sampled_from(["spatial", "suspended"]))
    size = float(np.exp(draw(st.floats(np.log(0.5), np.log(20.0)))))
    robot = random_robot_of(rng, draw(st.integers(6, 12)), size, kind, pulleys=draw(st.booleans()))
    try:
        poses = sample_poses(robot, 25, rng, max_angle=np.deg2rad(20))
    except WorkspaceError:
        assume(False)  # a draw that can hold its platform nowhere is no test case
    return robot, poses


@pytest.mark.slow
@settings(max_examples=30, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(any_robot_and_poses())
def test_cold_fk_returns_the_pose_and_an_honest_flag_on_any_robot(case):
    robot, poses = case
    lengths = inverse_kinematics(robot, poses)
    result = forward_kinematics(robot, lengths)
    assert result.converged.all()
    residual = np.sqrt(np.mean((inverse_kinematics(robot, result.pose) - lengths) ** 2, axis=1))
    assert residual.max() <= fk_tolerance(robot)
    if robot.n_cables > 6:  # the pose itself; six cables may have another assembly mode
        assert np.abs(result.pose[:, :3] - poses[:, :3]).max() < 1e-9
        assert rotation_error(result.pose[:, 3:], poses[:, 3:]).max() < 1e-9
    # Inconsistent lengths (one cable 1 % of the frame longer) are flagged, never called converged.
    bad = lengths[0].copy()
    bad[0] += 0.01 * frame_diagonal(robot)
    if robot.n_cables > 6:
        assert not forward_kinematics(robot, bad).converged


@SETTINGS
@given(robot_and_pose(), st.integers(0, 5))
def test_jacobian_matches_finite_differences(case, k):
    robot, pose = case
    h = 1e-6
    e = np.zeros(6)
    e[k] = h
    # Along translation the twist and the pose coordinates agree; along rotation use the rpy rate map.
    if k < 3:
        numeric = (inverse_kinematics(robot, pose + e) - inverse_kinematics(robot, pose - e)) / (2 * h)
        np.testing.assert_allclose(jacobian(robot, pose)[:, k], numeric, atol=1e-7)
    else:
        from cdpr_drake.kinematics.pose import angular_velocity_from_rpy_rate

        numeric = (inverse_kinematics(robot, pose + e) - inverse_kinematics(robot, pose - e)) / (2 * h)
        twist = np.r_[np.zeros(3), angular_velocity_from_rpy_rate(pose[3:], e[3:] / h)]
        np.testing.assert_allclose(jacobian(robot, pose) @ twist, numeric, atol=1e-7)


@SETTINGS
@given(
    st.lists(st.floats(-1, 1), min_size=6, max_size=6),
    st.lists(st.floats(-2, 2), min_size=6, max_size=6),
    st.sampled_from(["qp", "linprog", "closed_form", "improved_closed_form"]),
)
def test_tensions_balance_within_limits_or_are_declared_infeasible(offset, extra, method):
    pose = SEED.home_pose + np.array(offset) * [0.15, 0.1, 0.08, 0.2, 0.2, 0.2]
    wrench = np.r_[0, 0, -9.81 * SEED.mass, 0, 0, 0] + np.array(extra) * [1, 1, 1, 0.02, 0.02, 0.02]
    result = tension_distribution(SEED, pose, wrench, method=method)
    if result.feasible:
        f = result.tensions
        assert np.all(f >= SEED.f_min) and np.all(f <= SEED.f_max)
        assert np.abs(structure_matrix(SEED, pose) @ f + wrench).max() <= 1e-9 * max(np.abs(wrench).max(), f.max())
    else:
        assert result.violation > 0 or method in ("closed_form", "improved_closed_form")


# ------------------------------------------------------------------- fuzzing
def _mutations(text: str, rng: np.random.Generator, count: int):
    """Byte-level mutations of a valid file: deletions, duplications, random characters, truncations."""
    for _ in range(count):
        chars = list(text)
        for _ in range(rng.integers(1, 6)):
            i = int(rng.integers(0, max(len(chars), 1)))
            op = rng.integers(0, 4)
            if op == 0 and chars:
                del chars[i : i + int(rng.integers(1, 20))]
            elif op == 1:
                chars.insert(i, str(rng.choice(list("[]{}:,-.#!&*|>'\"\n\t0123456789eEnaNINF"))))
            elif op == 2:
                chars[i:i] = chars[i : i + int(rng.integers(1, 30))]
            else:
                chars = chars[:i]
        yield "".join(chars)


@pytest.mark.parametrize("kind", ["robot", "waypoints", "calibration", "plan"])
def test_malformed_files_give_a_clean_error(tmp_path, kind):
    from cdpr_drake.calibration import read_calibration_csv
    from cdpr_drake.construction import lay_bricks, load_plan
    from cdpr_drake.construction.sequence import BuildSettings, check_reachable, default_supply
    from cdpr_drake.planning.waypoints import load_waypoints

    robot = CableRobot.preset("seed")
    if kind == "plan":
        text = open("examples/plan_house.yaml").read()

        def load(path):
            plan = load_plan(path)
            courses = lay_bricks(plan)
            supply = default_supply(plan, courses) if plan.supply is None else plan.supply
            check_reachable(robot, plan, BuildSettings(), supply)

    elif kind == "robot":
        text, load = robot.to_yaml(), CableRobot.from_yaml
    elif kind == "waypoints":
        text, load = open("examples/waypoints_tour.yaml").read(), load_waypoints
    else:
        rows = np.c_[inverse_kinematics(robot, np.tile(robot.home_pose, (3, 1))), np.full((3, 3), 0.1)]
        text = "header\n" + "\n".join(",".join(map(str, r)) for r in rows) + "\n"

        def load(path):
            return read_calibration_csv(path, robot, 3)

    path = tmp_path / "file"
    rng = np.random.default_rng(7)
    for mutated in _mutations(text, rng, 150):
        path.write_text(mutated)
        try:
            load(str(path))
        except CdprError as e:
            assert "\n" not in str(e)  # one line
        # any other exception type fails the test: a traceback a user would see


@pytest.mark.parametrize("which", ["cables", "bodies"])
def test_malformed_caspr_files_give_a_clean_error(tmp_path, caspr_dir, which):
    import os

    folder = os.path.join(caspr_dir, "IPAnema_2")
    files = {k: os.path.join(folder, f"IPAnema_2_{k}.xml") for k in ("bodies", "cables")}
    text = open(files[which]).read()
    path = tmp_path / f"{which}.xml"
    files[which] = str(path)
    for mutated in _mutations(text, np.random.default_rng(8), 150):
        path.write_text(mutated)
        try:
            CableRobot.from_caspr(files["bodies"], files["cables"])
        except CdprError as e:
            assert "\n" not in str(e)


def test_malformed_simulation_configs_give_a_clean_error(tmp_path):
    from cdpr_drake.jobs.simulate import load_settings

    text = "pid: {kp: 0.5, ki: 5.0, kd: 0.002}\nintegrator: semi_explicit_euler\nencoders:\n  counts: 4096\n"
    path = tmp_path / "config.yaml"
    for mutated in _mutations(text, np.random.default_rng(9), 150):
        path.write_text(mutated)
        try:
            load_settings(str(path))
        except CdprError as e:
            assert "\n" not in str(e)


@settings(max_examples=12, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.floats(-1, 1), min_size=3, max_size=3), st.floats(0.04, 0.8))
@example([0.0, 0.0, 1.0], 0.0625)  # a 62 ms lift once passed the checker and went slack
@example([0.0, 0.0, -1.0], 0.05)
def test_the_checker_never_passes_a_move_that_the_simulator_slackens(direction, duration):
    from cdpr_drake.diagrams import build_diagram, run
    from cdpr_drake.planning.checks import check_trajectory
    from cdpr_drake.planning.trajectories import Waypoint, task_space_path

    robot = CableRobot.preset("seed")
    p0 = robot.home_pose
    p1 = p0 + np.r_[np.array(direction) * [0.12, 0.08, 0.06], 0, 0, 0]
    traj = task_space_path(robot, [Waypoint(p0, 0.0), Waypoint(p1, duration)])
    # Moves of 40 ms used to pass and then slacken: the winch torque check now refuses them.
    report = check_trajectory(robot, traj, rate_hz=1000.0)
    if report.ok:
        assert run(build_diagram(robot, traj)).metrics["slack_events"] == 0


# ---------------------------------------------------------------- the bond
@st.composite
def house_plan(draw):
    """A rectangle of any size, maybe an inner wall (two T junctions), maybe a door, maybe turned a quarter."""
    from cdpr_drake.construction import plan_from_dict

    A, B = draw(st.floats(0.09, 0.4)), draw(st.floats(0.09, 0.3))
    walls = [{"points": [[0, 0], [A, 0], [A, B], [0, B]], "closed": True}]
    if A > 0.14 and draw(st.booleans()):
        walls[0]["openings"] = [{"start": draw(st.floats(0.04, A - 0.09)), "width": draw(st.floats(0.01, 0.05))}]
    if A > 0.11 and draw(st.booleans()):
        x = draw(st.floats(0.05, A - 0.05))
        walls.append({"points": [[x, 0], [x, B]]})
    if draw(st.booleans()):  # walls along y first: the other corner rule
        for w in walls:
            w["points"] = [[y, x] for x, y in w["points"]]
    return plan_from_dict({"brick": {"length": 0.04, "width": 0.019, "height": 0.012}, "mortar_joint": 0.002,
                           "walls": walls})  # fmt: skip


@SETTINGS
@given(house_plan())
def test_any_house_is_laid_in_a_sound_bond_or_refused_clearly(make_plan):
    from cdpr_drake.common.errors import PlanError
    from cdpr_drake.construction import lay_bricks
    from cdpr_drake.construction.layout import head_joints, overlapping_pairs, unsupported

    try:
        plan = make_plan
        courses = lay_bricks(plan, layers=3)
    except PlanError as e:  # a door too near a junction, say: one line naming the wall
        assert "\n" not in str(e) and ("wall" in str(e) or "segment" in str(e))
        return
    L = plan.brick.length
    for c in courses:
        assert overlapping_pairs(c.bricks) == []
        lengths = np.array([b.length for b in c.bricks])
        assert np.all(lengths <= L + 1e-9) and np.all(lengths >= L / 4 - 1e-9)
    for lower, upper in zip(courses[:-1], courses[1:], strict=True):
        assert unsupported(upper.bricks, lower.bricks, plan.mortar_joint) == []
        for seg in plan.segments:
            j1, j2 = head_joints(lower, seg, plan.mortar_joint), head_joints(upper, seg, plan.mortar_joint)
            if j1.size and j2.size:
                assert np.abs(j2[:, None] - j1[None, :]).min() >= L / 4 - 1e-9

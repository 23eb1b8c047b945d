"""A singular design is named (issue 28): which motions the cables cannot resist, in info and workspace."""

from __future__ import annotations

import numpy as np
import pytest

from cdpr_drake import CableRobot, jacobian
from cdpr_drake.cli import main
from cdpr_drake.kinematics.conditioning import conditioning, describe_twist
from cdpr_drake.model.presets import PRESETS

SEED = CableRobot.preset("seed")


def _point_platform() -> CableRobot:
    """Every cable tied to (almost) one point: the platform's rotations are free."""
    S = np.zeros_like(SEED.platform_anchors) + 1e-9 * np.arange(8)[:, None]
    return CableRobot(SEED.frame_anchors, S, mass=SEED.mass, f_min=SEED.f_min, f_max=SEED.f_max,
                      home_pose=SEED.home_pose, name="point")  # fmt: skip


def _planar() -> CableRobot:
    """Every anchor at the platform's height: nothing holds it up, nor against roll and pitch."""
    U = SEED.frame_anchors.copy()
    U[:, 2] = 0.15
    U[4:, :2] *= 0.7
    S = SEED.platform_anchors.copy()
    S[:, 2] = 0.0
    S[4:, :2] *= 0.5
    return CableRobot(U, S, mass=SEED.mass, f_min=SEED.f_min, f_max=SEED.f_max, home_pose=[0, 0, 0.15, 0, 0, 0])


@pytest.mark.parametrize("name", list(PRESETS))
def test_every_preset_is_well_conditioned_at_home(name):
    robot = CableRobot.preset(name)
    report = conditioning(robot, robot.home_pose)
    assert report.rank == 6 and not report.nearly_singular
    assert report.verdict().startswith("well conditioned")


@pytest.mark.parametrize(
    "robot, rank, motions",
    [
        (_point_platform(), 3, "rotations about x, y and z"),
        (_planar(), 3, "rotations about x and y and a translation along z"),
    ],
)
def test_a_singular_design_names_the_motions_no_cable_resists(robot, rank, motions):
    report = conditioning(robot, robot.home_pose)
    assert report.singular and report.rank == rank
    assert f"no cable resists {motions}" in report.verdict()
    J = jacobian(robot, robot.home_pose) * np.r_[1, 1, 1, [1 / report.rho] * 3]
    assert np.abs(J @ report.weakest.T).max() < 1e-6 * np.abs(J).max()  # they change no cable length


def test_a_twist_in_words():
    assert describe_twist(np.r_[0, 0, 0, 0, 0, 1.0]) == "a rotation about z (yaw)"
    assert describe_twist(np.r_[0, -1.0, 0, 0, 0, 0]) == "a translation along y"
    assert describe_twist(np.r_[0, 1.0, 0, 0.9, 0, 0]) == "a rotation about x (roll) with a translation along y"


def test_info_and_workspace_say_a_design_is_singular(tmp_path, capsys):
    path = tmp_path / "point.yaml"
    _point_platform().to_yaml(str(path))
    assert main(["info", "--robot", str(path)]) == 0
    assert (
        "SINGULAR: the Jacobian has rank 3 of 6; no cable resists rotations about x, y and z" in capsys.readouterr().out
    )
    assert main(["workspace", "--robot", str(path), "--resolution", "5", "--out", str(tmp_path / "ws")]) == 0
    captured = capsys.readouterr()
    assert "median capacity margin none (no grid point passed)" in captured.out
    assert "the workspace is empty" in captured.err and "no cable resists rotations" in captured.err
    assert "try a smaller angle" not in captured.err


def test_an_empty_workspace_names_the_criterion_no_point_passes_and_only_the_options_given():
    from cdpr_drake.jobs.workspace import empty_workspace_reason

    fractions = {"wrench_feasible": 0.54, "wrench_closure": 0.02, "interference": 0.0}
    reason = empty_workspace_reason(SEED, np.zeros((1, 3)), 0.0, 0.0, fractions)
    assert "passes interference (" in reason and "interference 0%" in reason
    some = {"wrench_feasible": 0.2}
    assert "try" not in empty_workspace_reason(SEED, np.zeros((1, 3)), 0.0, 0.0, some)
    assert "try a smaller angle or a smaller --force" in empty_workspace_reason(SEED, np.ones((1, 3)), 5.0, 0.0, some)

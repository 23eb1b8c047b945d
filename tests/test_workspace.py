"""Workspaces: exact wrench feasibility, convergence, interference."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_poses

from cdpr_drake import CableRobot
from cdpr_drake.statics import tension_distribution
from cdpr_drake.statics.workspace import WorkspaceError, capacity_margin, compute_workspace, sample_poses

SEED = CableRobot.preset("seed")
CROSSED = CableRobot.preset("seed_crossed")


def test_capacity_margin_sign_agrees_with_linear_programming():
    poses = random_poses(CROSSED, np.random.default_rng(21), 300, 0.2, 0.25)
    margin, _ = capacity_margin(CROSSED, poses)
    lp = tension_distribution(CROSSED, poses, method="linprog", compute_violation=False).feasible
    assert 0.1 < lp.mean() < 0.9
    np.testing.assert_array_equal(margin >= 0, lp)


def _box_held_by_lp(robot, pose, half_widths) -> bool:
    """Every vertex of the wrench box on top of gravity is feasible (LP), the exact test."""
    import itertools

    from cdpr_drake.statics import gravity_wrench

    vertices = np.array(list(itertools.product([-1, 1], repeat=6))) * half_widths + gravity_wrench(robot, pose)
    poses = np.tile(pose, (len(vertices), 1))
    return bool(tension_distribution(robot, poses, vertices, method="linprog", compute_violation=False).feasible.all())


def test_capacity_margin_of_a_wrench_box_matches_the_vertex_test():
    pose = CROSSED.home_pose
    # Bisect the largest uniform box the margin says is held ...
    lo, hi = 0.0, 50.0
    for _ in range(40):
        h = (lo + hi) / 2
        lo, hi = (h, hi) if capacity_margin(CROSSED, pose[None], np.full(6, h))[0][0] >= 0 else (lo, h)
    # ... then the exact LP vertex test agrees on either side of it.
    assert lo > 0.1
    assert _box_held_by_lp(CROSSED, pose, np.full(6, 0.99 * lo))
    assert not _box_held_by_lp(CROSSED, pose, np.full(6, 1.01 * lo))


@pytest.mark.slow
def test_workspace_volume_converges_as_the_grid_refines():
    volumes = [compute_workspace(SEED, n).volume for n in (12, 24, 48)]
    assert (
        abs(volumes[2] - volumes[1]) < abs(volumes[1] - volumes[0]) or abs(volumes[2] - volumes[1]) < 0.02 * volumes[2]
    )
    assert abs(volumes[2] - volumes[1]) / volumes[2] < 0.05


def test_points_above_the_top_pulleys_are_outside():
    ws = compute_workspace(SEED, 10, bounds=[[-0.1, -0.1, 0.30], [0.1, 0.1, 0.40]], criteria=("wrench_feasible",))
    assert not ws.mask.any()


def test_interference_detected_on_a_constructed_crossing():
    # Two cables whose segments cross at the origin-side: U0 -> B0 and U1 -> B1 intersect.
    U = SEED.frame_anchors.copy()
    S = SEED.platform_anchors.copy()
    U[0], U[1] = [0.32, 0.23, 0.29], [-0.32, 0.23, 0.29]
    S[0], S[1] = [-0.03, 0.023, 0.0205], [0.03, 0.023, 0.0205]  # coplanar and crossed
    robot = SEED.replace(frame_anchors=U, platform_anchors=S)
    ws = compute_workspace(robot, 6, criteria=("interference",))
    assert ws.min_cable_distance.min() < 1e-9
    assert not ws.mask.any()
    straight = compute_workspace(SEED, 6, bounds=[[-0.1, -0.1, 0.1], [0.1, 0.1, 0.2]], criteria=("interference",))
    assert straight.mask.all() and straight.min_cable_distance.min() > 1e-3


def test_orientation_set_shrinks_the_workspace():
    one = compute_workspace(CROSSED, 16, criteria=("wrench_feasible",))
    many = compute_workspace(
        CROSSED, 16, orientations=np.deg2rad([[0, 0, 0], [0, 0, 10], [10, 0, 0]]), criteria=("wrench_feasible",)
    )
    assert many.volume < one.volume
    assert np.all(one.mask[many.mask])


def test_sampled_poses_are_feasible():
    poses = sample_poses(CROSSED, 50, np.random.default_rng(22))
    assert tension_distribution(CROSSED, poses, method="qp", compute_violation=False).feasible.all()


def test_bad_resolution_is_rejected():
    with pytest.raises(WorkspaceError, match="resolution"):
        compute_workspace(SEED, 0)


def test_cable_failure_margin_is_the_margin_of_the_remaining_cables():
    from cdpr_drake.statics.workspace import cable_failure_margins

    pose = np.array([[0.15, 0.10, 0.15, 0, 0, 0]])
    margins = cable_failure_margins(SEED, pose)
    assert margins.shape == (8, 1)
    keep = np.arange(8) != 2
    seven = CableRobot(
        SEED.frame_anchors[keep],
        SEED.platform_anchors[keep],
        f_min=SEED.f_min[keep],
        f_max=SEED.f_max[keep],
        mass=SEED.mass,
        I_PPcm_P=SEED.I_PPcm_P,
    )
    np.testing.assert_allclose(margins[2], capacity_margin(seven, pose)[0], rtol=1e-12)
    assert capacity_margin(SEED, pose)[0][0] > 0 and margins[2, 0] > 0 and margins[0, 0] < 0


def test_cli_workspace_writes_plots_json_and_a_meshcat_point_cloud(tmp_path):
    import base64
    import json
    import re

    from cdpr_drake.cli import main

    assert main(["workspace", "--robot", "seed", "--resolution", "12", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "workspace.json").read_text())
    assert summary["volume_m3"] > 0 and summary["grid"] == [12, 12, 12]
    html = (tmp_path / "workspace.html").read_text()
    blobs = [base64.b64decode(b) for b in re.findall(r"base64,([A-Za-z0-9+/=]+)", html)]
    assert any(b"/workspace" in b and b"Points" in b for b in blobs)
    assert (tmp_path / "workspace_slices.png").stat().st_size > 1000

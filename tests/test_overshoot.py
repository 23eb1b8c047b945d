"""A spline through waypoints that bulges past them is measured, warned of and drawn with the waypoints
marked (issue 40, item 7: y reached 0.82 between waypoints at 0.6, with no markers and no warning)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cdpr_drake.cli import main
from cdpr_drake.planning.overshoot import waypoint_overshoot


def test_the_overshoot_is_the_excursion_beyond_the_waypoints_interval():
    t = np.linspace(0, 1, 201)
    path = np.c_[t, 0.6 + 0.2 * np.sin(np.pi * t), np.zeros_like(t)]  # y: 0.6 at both ends, 0.8 between
    found = waypoint_overshoot(path, np.array([[0, 0.6, 0], [1, 0.6, 0]]))
    assert found.distance == pytest.approx(0.2, abs=1e-4) and found.axis == "y" and found.segment == 0
    assert found.warned and "by 200.0 mm in y" in found.describe()
    straight = waypoint_overshoot(np.c_[t, t, t], np.array([[0, 0, 0], [0.5, 0.5, 0.5], [1, 1, 1]]))
    assert straight.distance == 0 and not straight.warned and list(straight.sample_index) == [0, 100, 200]


def test_trajectory_warns_of_the_tours_bulge_and_a_stop_to_stop_plan_has_none(tmp_path, capsys):
    assert main(["trajectory", "--waypoints", "examples/waypoints_tour.yaml", "--out", str(tmp_path / "t")]) == 0
    printed = capsys.readouterr().out
    report = json.loads((tmp_path / "t" / "trajectory_check.json").read_text())
    assert report["overshoot_m"] > 0.02 and report["overshoot_warning"].startswith("the path overshoots")
    assert "warning: the path overshoots its waypoints by" in printed
    out = tmp_path / "s"
    assert main(["trajectory", "--waypoints", "examples/waypoints_tour.yaml", "--mode", "stop", "--out", str(out)]) == 0
    stopped = json.loads((out / "trajectory_check.json").read_text())
    assert stopped["overshoot_m"] < 1e-6 and stopped["overshoot_warning"] is None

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


def test_every_violation_states_its_unit_and_what_to_change():
    from cdpr_drake.planning.checks import VIOLATION_WORDS, Violation

    tracking = Violation("tracking", "platform", 7.46, 0.00263, 0.0015, 12)
    text = str(tracking)
    assert "predicted following error of platform: 0.00263 m against limit 0.0015 m (12 samples)" in text
    assert text.endswith("slow the move (a longer duration): the loop lags its accelerations")
    speed = str(Violation("speed", "top_pp", 0.4, 4.1, 2.0, 3))
    assert "cable speed of top_pp: 4.1 m/s against limit 2 m/s" in speed and "slow the move" in speed
    slack = str(Violation("slack", "platform", 2.125, 0.0, 120000.0, 260))
    assert "no tensions of at least f_min 120000 N balance" in slack and "against limit" not in slack
    for kind, (_, words, change) in VIOLATION_WORDS.items():
        assert words and change, kind

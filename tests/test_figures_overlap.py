"""Figure 10 shows one legend entry per visible curve: cables whose lengths coincide (a symmetric robot on
a symmetric move) share a line and say so (issue 40, item 7: 4 curves for 8 legend entries)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from pydrake.trajectories import PiecewisePolynomial  # noqa: E402

from cdpr_drake.diagrams import build_diagram, run  # noqa: E402
from cdpr_drake.model.robot import CableRobot  # noqa: E402
from cdpr_drake.views import plots  # noqa: E402


def test_coinciding_curves_are_grouped():
    t = np.linspace(0, 1, 50)[:, None]
    values = np.hstack([t, t + 1e-9, 2 * t, t])
    assert plots.overlapping_curves(values, 1e-6) == [[0, 1, 3], [2]]


def test_a_symmetric_move_draws_one_entry_per_curve(tmp_path, monkeypatch):
    robot = CableRobot.preset("seed")
    home = robot.home_pose
    move = PiecewisePolynomial.CubicShapePreserving([0.0, 0.6], np.c_[home, home + [0.0, 0.0, 0.02, 0, 0, 0]], True)
    log = run(build_diagram(robot, move, space="task"))
    groups = plots.overlapping_curves(log.planned_lengths, 1e-6)
    assert len(groups) < robot.n_cables  # the seed's cables pair up on a vertical move
    seen = []
    real = plots.save_figure
    monkeypatch.setattr(plots, "save_figure", lambda fig, path: seen.append(fig) or real(fig, path))
    plots.simulation_figures(log, robot, str(tmp_path))
    labels = [text.get_text() for text in seen[0].axes[0].get_legend().get_texts()]
    assert len(labels) == len(groups)
    assert sorted(name for label in labels for name in label.split(" = ")) == sorted(robot.cable_names)
    plt.close("all")

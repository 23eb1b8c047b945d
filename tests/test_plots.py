"""The pictures the commands write, where a test can see what a person reads (issue 28)."""

from __future__ import annotations

import numpy as np
import pyarrow as pa

from cdpr_drake import CableRobot
from cdpr_drake.experiments.plots import split_parameter
from cdpr_drake.experiments.spec import spec_from_dict
from cdpr_drake.statics.workspace import compute_workspace
from cdpr_drake.views.plots import workspace_slice_cell


def test_the_workspace_slices_cut_through_the_workspace_even_when_it_lies_off_centre():
    robot = CableRobot.preset("seed")
    shifted = robot.replace(home_pose=robot.home_pose + np.r_[0.3, 0.2, 0.1, 0, 0, 0])  # home outside it
    result = compute_workspace(shifted, 12)
    near_home = tuple(int(np.argmin(np.abs(a - c))) for a, c in zip(result.axes, shifted.home_pose[:3], strict=True))
    assert result.mask.any() and not result.mask[near_home]  # slices through home would miss the workspace
    i, j, k = workspace_slice_cell(result, shifted.home_pose)
    assert result.mask[i, j, k]


def test_an_effect_plot_is_split_by_the_robot_when_a_study_varies_it(tmp_path):
    spec = spec_from_dict(
        {"name": "s", "job": "workspace", "runs": 2, "vary": {"robot": ["seed", "seed_crossed"],
         "anchor_perturbation": [0.0, 0.005]}, "metrics": ["volume_m3"]},
        str(tmp_path), "s",
    )  # fmt: skip
    table = pa.table({"robot": ["seed", "seed_crossed"] * 4, "anchor_perturbation": [0.0] * 4 + [0.005] * 4})
    assert split_parameter(spec, table, "anchor_perturbation")[0] == "robot"
    assert split_parameter(spec, table, "robot")[0] == "anchor_perturbation"  # 2 levels: drawn apart too


def test_a_drawn_number_is_drawn_on_a_continuous_axis_however_few_runs_drew_it(tmp_path, monkeypatch):
    """Issue 40: a continuous drawn parameter was drawn as categories, with truncated 9-digit labels."""
    import matplotlib

    matplotlib.use("Agg")
    from cdpr_drake.experiments import plots

    spec = spec_from_dict(
        {"name": "s", "job": "simulate", "runs": 5, "vary": {"plant.ea_error": {"uniform": [-0.2, 0.2]}},
         "metrics": ["rms_position_error_m"]},
        str(tmp_path), "s",
    )  # fmt: skip
    drawn = [spec.run(k).params["plant.ea_error"] for k in range(5)]
    table = pa.table(
        {"plant.ea_error": drawn, "rms_position_error_m": [1e-5 * (1 + abs(x)) for x in drawn], "error": [""] * 5}
    )
    figures = []
    real = plots.save_figure
    monkeypatch.setattr(plots, "save_figure", lambda fig, path: figures.append(fig) or real(fig, path))
    plots.sweep_figures(spec, table, str(tmp_path))
    ax = figures[1].axes[0]  # effect_plant.ea_error.png, its first panel
    assert len(ax.lines) == 1 and len(ax.lines[0].get_xdata()) == 5  # one scatter of the five draws
    assert not ax.patches  # no boxes
    assert all(len(t.get_text()) <= 8 for t in ax.get_xticklabels())  # numbers on an axis, not 9-digit levels

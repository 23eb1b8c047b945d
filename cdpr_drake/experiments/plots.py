"""A sweep's plots: a histogram of each metric, and each metric against each varied parameter.

Written into ``DIR/plots/``: ``histograms.png`` and ``effect_<parameter>.png`` (one panel per metric:
a scatter for a drawn number or a grid axis of many values, on a continuous axis; a box per level for a
grid axis of few values, a choice, a flag or a name;
when another parameter of a few levels is varied too, the robot first, each of its levels in its own
colour, so that one parameter's effect is not confounded with another's). Failed runs are left out.
"""

from __future__ import annotations

import os
import re

import matplotlib.pyplot as plt
import numpy as np
import pyarrow as pa

from cdpr_drake.experiments.spec import SweepSpec
from cdpr_drake.experiments.summary import MAX_LEVELS, metric_values
from cdpr_drake.views.plots import save_figure

MAX_PANELS = 16
"""At most this many metrics are drawn per figure (the first ones of the spec)."""


def _panels(count: int) -> tuple:
    cols = min(4, count)
    rows = -(-count // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 2.8 * rows), squeeze=False)
    for ax in axes.ravel()[count:]:
        ax.set_visible(False)
    return fig, axes.ravel()


def sweep_figures(spec: SweepSpec, table: pa.Table, out: str) -> list[str]:
    """Writes the plots of ``table`` into ``out/plots``; returns their paths (none for an empty table)."""
    errors = table.column("error").to_pylist()
    good = table.filter(pa.array([not e for e in errors], type=pa.bool_()))
    numeric = [(m, v) for m in spec.metrics if (v := metric_values(good, m)) is not None][:MAX_PANELS]
    numeric = [(m, v) for m, v in numeric if np.isfinite(v).any()]
    if not good.num_rows or not numeric:
        return []
    folder = os.path.join(out, "plots")
    paths = []
    fig, axes = _panels(len(numeric))
    for ax, (metric, values) in zip(axes, numeric, strict=False):
        x = values[np.isfinite(values)]
        ax.hist(x, bins=min(30, max(5, int(np.sqrt(x.size)) + 1)), color="#4c72b0")
        ax.set_title(metric, fontsize=9)
        ax.set_ylabel("runs", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.suptitle(f"{spec.name}: {good.num_rows} runs", fontsize=10)
    fig.tight_layout()
    paths.append(save_figure(fig, os.path.join(folder, "histograms.png")))
    plt.close(fig)
    for name in spec.varied:
        param = good.column(name).to_pylist()
        levels = _levels(param)
        numbers = all(isinstance(p, int | float) and not isinstance(p, bool) for p in param)
        drawn = name in {d[0] for d in spec.draws if d[1].kind != "choice"}  # continuous, however few runs drew it
        as_levels = not numbers or (not drawn and len(levels) <= MAX_LEVELS)
        split = split_parameter(spec, good, name)
        fig, axes = _panels(len(numeric))
        for ax, (metric, values) in zip(axes, numeric, strict=False):
            _effect(ax, param, levels, as_levels, values, split)
            ax.set_title(metric, fontsize=9)
            ax.set_xlabel(name, fontsize=7)
            ax.tick_params(labelsize=7)
        by = f", one colour per {split[0]}" if split else ""
        if split:
            handles = [plt.Rectangle((0, 0), 1, 1, color=_COLOURS[j % len(_COLOURS)]) for j in range(len(split[2]))]
            fig.legend(handles, [_label(v) for v in split[2]], loc="upper right", fontsize=7, title=split[0])
        fig.suptitle(f"{spec.name}: the metrics against {name}{by}", fontsize=10)
        fig.tight_layout(rect=(0, 0, 0.9 if split else 1, 1))
        safe = re.sub(r"[^A-Za-z0-9_.-]", "_", name)
        paths.append(save_figure(fig, os.path.join(folder, f"effect_{safe}.png")))
        plt.close(fig)
    return paths


_COLOURS = ("#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860")
MAX_SPLIT = len(_COLOURS)
"""The most levels of a second parameter an effect plot splits by (one colour each)."""


def _levels(values: list) -> list:
    return sorted(set(values), key=lambda v: (str(type(v)), v))


def split_parameter(spec: SweepSpec, good: pa.Table, name: str) -> tuple[str, list, list] | None:
    """The other varied parameter (the robot first) of 2 to :data:`MAX_SPLIT` levels whose levels the
    effect of ``name`` is drawn apart for, so that its effect is not confounded with, say, the robot's."""
    others = sorted((o for o in spec.varied if o != name), key=lambda o: o != "robot")
    for other in others:
        values = good.column(other).to_pylist()
        levels = _levels(values)
        categorical = not all(isinstance(v, int | float) for v in values) or len(levels) <= 3
        if categorical and 2 <= len(levels) <= MAX_SPLIT:
            return other, values, levels
    return None


def _effect(ax, param: list, levels: list, as_levels: bool, values: np.ndarray, split) -> None:
    """One metric against one parameter: boxes per level, or points; side by side per ``split`` level."""
    groups = [(None, np.ones(len(param), bool))] if split is None else [
        (lv, np.array([v == lv for v in split[1]])) for lv in split[2]
    ]  # fmt: skip
    width = 0.8 / len(groups)
    for j, (_, rows) in enumerate(groups):
        colour = _COLOURS[j % len(_COLOURS)]
        if as_levels:
            data = [values[np.array([p == lv for p in param]) & rows & np.isfinite(values)] for lv in levels]
            positions = np.arange(1, len(levels) + 1) + (j - (len(groups) - 1) / 2) * width
            box = ax.boxplot(data, positions=positions, widths=0.9 * width, showfliers=True, patch_artist=True,
                             manage_ticks=False)  # fmt: skip
            for patch in box["boxes"]:
                patch.set_facecolor(colour)
                patch.set_alpha(0.6 if split else 0.3)
        else:
            x = np.array(param, dtype=float)
            ax.plot(x[rows], values[rows], ".", ms=3, alpha=0.6, color=colour)
    if as_levels:
        ax.set_xticks(range(1, len(levels) + 1), [_label(lv) for lv in levels], fontsize=7, rotation=30)


def _label(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    text = os.path.basename(value) if isinstance(value, str) and os.sep in value else str(value)
    return text if len(text) <= 14 else text[:12] + ".."

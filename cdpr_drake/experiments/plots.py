"""A sweep's plots: a histogram of each metric, and each metric against each varied parameter.

Written into ``DIR/plots/``: ``histograms.png`` and ``effect_<parameter>.png`` (one panel per metric:
a scatter for a parameter of many values, a box per level for a grid axis, a choice, a flag or a name).
Failed runs are left out.
"""

from __future__ import annotations

import os
import re

import matplotlib.pyplot as plt
import numpy as np
import pyarrow as pa

from cdpr_drake.experiments.spec import SweepSpec
from cdpr_drake.experiments.summary import MAX_LEVELS, metric_values
from cdpr_drake.plotting import save_figure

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
        levels = sorted(set(param), key=lambda v: (str(type(v)), v))
        as_levels = len(levels) <= MAX_LEVELS or not all(isinstance(p, int | float) for p in param)
        fig, axes = _panels(len(numeric))
        for ax, (metric, values) in zip(axes, numeric, strict=False):
            if as_levels:
                groups = [values[np.array([p == lv for p in param]) & np.isfinite(values)] for lv in levels]
                ax.boxplot(groups, showfliers=True)
                ax.set_xticks(range(1, len(levels) + 1), [_label(lv) for lv in levels], fontsize=7, rotation=30)
            else:
                ax.plot(np.array(param, dtype=float), values, ".", ms=3, alpha=0.6)
            ax.set_title(metric, fontsize=9)
            ax.set_xlabel(name, fontsize=7)
            ax.tick_params(labelsize=7)
        fig.suptitle(f"{spec.name}: the metrics against {name}", fontsize=10)
        fig.tight_layout()
        safe = re.sub(r"[^A-Za-z0-9_.-]", "_", name)
        paths.append(save_figure(fig, os.path.join(folder, f"effect_{safe}.png")))
        plt.close(fig)
    return paths


def _label(value) -> str:
    text = os.path.basename(value) if isinstance(value, str) and os.sep in value else str(value)
    return text if len(text) <= 14 else text[:12] + ".."

"""A sweep's summary: the statistics of each metric and the effect of each varied parameter on it.

``summary.json``::

    {"name", "job", "robot", "total_runs", "finished_runs", "failed_runs", "errors": {message: count},
     "metrics": {metric: {"count", "mean", "std", "min", "q05", "q25", "median", "q75", "q95", "max"}
                 (a flag's mean is the fraction true; a name's: {"values": {value: count}})},
     "effects": {parameter: {metric: {"spearman", "p_value", "slope"}        (a number with > 1 value)
                                     | {"levels": {value: {"mean", "count"}}, "range"}}}}
                                       (a grid axis, a choice, a flag or a name; a numeric grid has both)

Failed runs (a non-empty ``error``) are counted, not averaged. ``slope``: the least-squares change of the
metric per unit of the parameter; ``spearman``: the rank correlation (1: the metric rises with the
parameter, whatever the shape); ``range``: the largest minus the smallest of the levels' means.
"""

from __future__ import annotations

import collections
import math
from typing import Any

import numpy as np
import pyarrow as pa
from scipy import stats

from cdpr_drake.experiments.spec import SweepSpec

QUANTILES = {"q05": 0.05, "q25": 0.25, "median": 0.5, "q75": 0.75, "q95": 0.95}
MAX_LEVELS = 12
"""A parameter with at most this many values (or a grid axis, a choice, a flag, a name) is summarised per level."""


def _finite(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def metric_values(table: pa.Table, metric: str) -> np.ndarray | None:
    """A numeric or flag column of the succeeded runs as floats (NaN where missing); None for a name."""
    column = table.column(metric)
    if pa.types.is_string(column.type):
        return None
    if pa.types.is_null(column.type):
        return np.full(table.num_rows, np.nan)
    return np.array([np.nan if v is None else float(v) for v in column.to_pylist()], dtype=float)


def describe(values: np.ndarray) -> dict:
    """count, mean, std, min, quantiles, max of the finite values (None when there are none)."""
    x = values[np.isfinite(values)]
    out: dict[str, Any] = {"count": int(x.size)}
    if not x.size:
        return out | {k: None for k in ("mean", "std", "min", *QUANTILES, "max")}
    out.update(mean=float(x.mean()), std=float(x.std(ddof=1)) if x.size > 1 else 0.0, min=float(x.min()))
    out.update({k: float(np.quantile(x, q)) for k, q in QUANTILES.items()})
    out["max"] = float(x.max())
    return out


def effect(param: list, values: np.ndarray, per_level: bool) -> dict:
    """The effect on a metric (``values``, NaN where missing) of a parameter's ``param`` values."""
    out: dict[str, Any] = {}
    ok = np.isfinite(values)
    numeric = all(isinstance(p, int | float) and not isinstance(p, bool) for p in param)
    if numeric:
        x = np.array(param, dtype=float)[ok]
        y = values[ok]
        if x.size > 2 and np.ptp(x) > 0 and np.ptp(y) > 0:
            rho, p_value = stats.spearmanr(x, y)
            slope = np.polyfit(x, y, 1)[0]
            out.update(spearman=_finite(rho), p_value=_finite(p_value), slope=_finite(slope))
        else:
            out.update(spearman=None, p_value=None, slope=0.0 if x.size > 1 and np.ptp(x) > 0 else None)
    if per_level or not numeric:
        levels: dict[str, dict] = {}
        for level in sorted(set(param), key=lambda v: (str(type(v)), v)):
            mask = np.array([p == level for p in param]) & ok
            levels[str(level)] = {"mean": float(values[mask].mean()) if mask.any() else None, "count": int(mask.sum())}
        means = [v["mean"] for v in levels.values() if v["mean"] is not None]
        out.update(levels=levels, range=float(max(means) - min(means)) if means else None)
    return out


def summarize(spec: SweepSpec, table: pa.Table) -> dict:
    """The summary of ``table`` (a sweep's results; see the module docstring)."""
    errors = table.column("error").to_pylist()
    good = table.filter(pa.array([not e for e in errors]))
    messages = collections.Counter(e.split(" (")[0][:200] for e in errors if e)
    metrics: dict[str, Any] = {}
    effects: dict[str, dict] = {name: {} for name in spec.varied}
    grid_axes = {name for name, _ in spec.grid} | {n for n, d in spec.draws if d.kind in ("choice", "integers")}
    for metric in spec.metrics:
        values = metric_values(good, metric)
        if values is None:
            metrics[metric] = {"values": dict(collections.Counter(str(v) for v in good.column(metric).to_pylist()))}
            continue
        metrics[metric] = describe(values)
        for name in spec.varied:
            param = good.column(name).to_pylist()
            per_level = name in grid_axes or len(set(param)) <= MAX_LEVELS
            effects[name][metric] = effect(param, values, per_level)
    return {
        "name": spec.name,
        "job": spec.job,
        "robot": spec.robot,
        "total_runs": spec.total_runs,
        "finished_runs": table.num_rows,
        "failed_runs": int(sum(bool(e) for e in errors)),
        "errors": dict(messages.most_common(20)),
        "metrics": metrics,
        "effects": effects,
    }


def summary_lines(summary: dict, limit: int = 12) -> list[str]:
    """A few lines a person reads: each metric's median and spread, and the strongest effect on it."""
    lines = []
    for metric, s in list(summary["metrics"].items())[:limit]:
        if "values" in s:
            lines.append(f"  {metric}: " + ", ".join(f"{k} x{v}" for k, v in s["values"].items()))
            continue
        if not s["count"]:
            lines.append(f"  {metric}: no value")
            continue
        text = (
            f"  {metric}: median {s['median']:.4g}, mean {s['mean']:.4g} +- {s['std']:.3g}, "
            f"{s['min']:.4g} .. {s['max']:.4g}"
        )
        strongest = None
        for param, per_metric in summary["effects"].items():
            e = per_metric.get(metric, {})
            rho = e.get("spearman")
            if rho is not None and (strongest is None or abs(rho) > abs(strongest[1])):
                strongest = (param, rho)
        if strongest is not None and abs(strongest[1]) >= 0.3:
            text += f"; rises with {strongest[0]}" if strongest[1] > 0 else f"; falls with {strongest[0]}"
            text += f" (Spearman {strongest[1]:+.2f})"
        lines.append(text)
    return lines

"""The sweep job (``cdpr-drake sweep``): run a spec's runs, then write its summary and plots.

Writes into the output folder ``sweep.json`` (the spec), ``results.parquet``
(one row per run, written as the runs arrive), ``summary.json`` and
``plots/`` (:mod:`cdpr_drake.experiments`). The summary describes the runs
finished so far, and says so when the sweep is not complete.
"""

from __future__ import annotations

import contextlib
import logging
import os
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from cdpr_drake.common import interrupts
from cdpr_drake.common.files import write_json_atomic
from cdpr_drake.experiments.plots import sweep_figures
from cdpr_drake.experiments.runner import SweepOutcome, execute, run_sweep
from cdpr_drake.experiments.spec import SweepSpec, load_spec
from cdpr_drake.experiments.summary import summarize, summary_lines


@dataclass(frozen=True)
class SweepJobResult:
    """The runner's outcome, the summary written to summary.json and the plots' paths."""

    spec: SweepSpec
    outcome: SweepOutcome
    summary: dict
    plots: list[str]


@contextlib.contextmanager
def quiet_dask() -> Iterator[None]:
    """Dask's loggers at CRITICAL while the sweep runs (put back on exit), and ResourceWarnings ignored from
    then on (Dask's sockets close late, in its own clean-up after the sweep; the command line's
    ``catch_warnings`` scope ends the filter with the command).

    Those warnings and its tracebacks when it loses the scheduler are not the user's business: the
    sweep's report says what happened and what to do.
    """
    names = ["distributed", *logging.root.manager.loggerDict]
    dask_logs = [logging.getLogger(name) for name in names if name.split(".")[0] == "distributed"]
    levels = [log.level for log in dask_logs]
    warnings.filterwarnings("ignore", category=ResourceWarning)
    for log in dask_logs:
        log.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for log, level in zip(dask_logs, levels, strict=True):
            log.setLevel(level)


def sweep_job(
    spec: SweepSpec,
    out: str,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    client=None,
    progress: Callable[[float, str], None] | None = None,
    announce: Callable[[str], None] = print,
    host: str = "127.0.0.1",
    dashboard_port: int = 0,
    quiet: bool = False,
) -> SweepJobResult:
    """Runs the sweep into ``out`` (resuming what is there), then writes summary.json and the plots.
    ``host``, ``dashboard_port``: where a local cluster listens (:func:`cdpr_drake.experiments.runner.run_sweep`).
    ``quiet``: Dask's own logs and its late ResourceWarnings are silenced while it runs (:func:`quiet_dask`)."""
    with quiet_dask() if quiet else contextlib.nullcontext():
        outcome = run_sweep(
            spec, out, workers=workers, scheduler=scheduler, client=client, progress=progress, announce=announce,
            host=host, dashboard_port=dashboard_port,
        )  # fmt: skip
    with interrupts.deferred():
        summary = summarize(spec, outcome.table)
        summary.update(
            complete=outcome.complete,
            interrupted=outcome.interrupted or interrupts.received() is not None,
            cluster_lost=outcome.lost,
        )
        write_json_atomic(os.path.join(out, "summary.json"), summary)
        plots = sweep_figures(spec, outcome.table, out)
    return SweepJobResult(spec, outcome, summary, plots)


def sweep_report(result: SweepJobResult) -> str:
    """The lines ``cdpr-drake sweep`` prints at the end."""
    o, s = result.outcome, result.summary
    state = "complete" if o.complete else f"INCOMPLETE ({o.table.num_rows} of {o.total} runs)"
    why = " - interrupted" if o.interrupted else f" - {o.lost}" if o.lost else ""
    robots = dict(result.spec.grid).get("robot")
    on = f"{len(robots)} robots" if robots else os.path.basename(s["robot"])
    lines = [
        f"sweep '{s['name']}' ({s['job']} on {on}): {state}{why}; this call ran {o.ran} "
        f"run(s) in {o.wall_seconds:.1f} s, {o.skipped} were already done; {o.errors} failed"
    ]
    for message, count in list(s["errors"].items())[:3]:
        lines.append(f"  error x{count}: {message}")
    lines += summary_lines(s)
    lines.append(
        f"  wrote {o.out}/results.parquet, summary.json"
        + (f", {len(result.plots)} plots in plots/" if result.plots else "")
    )
    if not o.complete:
        lines.append("  the same command with the same --out runs the rest")
    return "\n".join(lines)


def run_alone(spec: SweepSpec, run_id: int) -> dict:
    """Run ``run_id`` of the spec by itself, here (its row: the same as in the sweep's table)."""
    return execute(spec, run_id)


__all__ = ["SweepJobResult", "load_spec", "run_alone", "sweep_job", "sweep_report"]

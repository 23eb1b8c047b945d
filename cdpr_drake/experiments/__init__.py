"""Experiments: sweeps and Monte Carlo studies of any job, serial or on a Dask cluster.

| module   | concern                                                                 |
|----------|-------------------------------------------------------------------------|
| spec     | the spec file: a job kind, a robot, a grid and draws, per-run seeds     |
| kinds    | the job kinds (simulate, calibrate, workspace, build, a user's function) |
| store    | the output folder: results.parquet written as runs arrive, resume       |
| runner   | serial, local Dask cluster or a user's scheduler; one task per run      |
| summary  | summary.json: statistics per metric, effect of each varied parameter    |
| plots    | histograms and metric-against-parameter figures                         |

``cdpr-drake sweep SPEC --out DIR`` (:mod:`cdpr_drake.jobs.sweep`) runs one; in Python::

    from cdpr_drake.experiments import load_spec, run_sweep
    outcome = run_sweep(load_spec("examples/sweep_tracking.yaml").replace(runs=20), "results/tracking")
"""

from cdpr_drake.experiments.kinds import BUILT_IN, JobKind
from cdpr_drake.experiments.runner import SweepOutcome, execute, local_cluster, run_sweep
from cdpr_drake.experiments.spec import Distribution, Run, SweepSpec, load_spec, run_seed, spec_from_dict
from cdpr_drake.experiments.store import ResultStore, read_results
from cdpr_drake.experiments.summary import summarize

__all__ = [
    "BUILT_IN",
    "Distribution",
    "JobKind",
    "ResultStore",
    "Run",
    "SweepOutcome",
    "SweepSpec",
    "execute",
    "load_spec",
    "local_cluster",
    "read_results",
    "run_seed",
    "run_sweep",
    "spec_from_dict",
    "summarize",
]

"""The sweep runner's speed: a 40-run simulate sweep serially and on a local Dask cluster, and its overhead.

Run: .venv/bin/python benchmarks/bench_sweep.py [--runs 40] [--workers 2] [--repeats 3]

Rows (medians over the repeats):
  * the bare loop: the simulate job's function called in a Python loop (no runner, nothing written);
  * the serial runner (``--workers 1``): the same runs through run_sweep, rows written as they arrive;
  * the local cluster, started and stopped by the sweep (as ``cdpr-drake sweep`` does: the sweep's own
    process runs runs while the workers start);
  * the local cluster already running (a ``client=`` the caller keeps: what a notebook or a long study sees).
Targets (issue #17): the local cluster >= 1.7x faster than the serial runner on this 2-core machine; the
runner's overhead per run (submitting, moving the row back, writing it) <= 50 ms, measured with a run that
does nothing (a user's function returning at once) on the running cluster, and serially as the serial
runner's time over the bare loop's.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

from distributed import Client

from cdpr_drake.experiments import execute, local_cluster, run_sweep, spec_from_dict

HERE = os.path.dirname(os.path.abspath(__file__))


def noop(robot, params, seed):  # noqa: ARG001 - a user's function's signature
    """A run that does nothing: the runner's own cost."""
    return {"value": float(params["x"])}


def simulate_spec(runs: int):
    return spec_from_dict(
        {
            "name": "bench",
            "job": "simulate",
            "robot": "seed",
            "seed": 0,
            "runs": runs,
            "vary": {"plant.ea_error": {"uniform": [-0.2, 0.2]}, "encoders.noise": {"uniform": [0.0, 2e-4]}},
            "metrics": ["rms_position_error_m", "max_position_error_m", "slack_events", "min_tension_n"],
        }
    )


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    spec = simulate_spec(args.runs)
    execute(spec, 0)  # this process's compiled kernels and Drake warmed, as a worker's are after its first run
    rows: dict[str, list[float]] = {
        "bare": [],
        "serial": [],
        "cluster (started by the sweep)": [],
        "cluster (running)": [],
    }
    overhead_cluster, overhead_serial = [], []
    noop_spec = spec_from_dict(
        {
            "name": "noop",
            "job": f"{os.path.join(HERE, 'bench_sweep.py')}:noop",
            "runs": 1,
            "vary": {"x": list(range(200))},
            "metrics": ["value"],
        },
    )
    kind = spec.kind
    here: list[int] = []
    for _ in range(args.repeats):
        with tempfile.TemporaryDirectory() as tmp:
            rows["bare"].append(
                timed(lambda: [kind.run("seed", spec.run(k).params, spec.run(k).seed) for k in range(args.runs)])
            )
            rows["serial"].append(timed(lambda: run_sweep(spec, os.path.join(tmp, "serial"), workers=1)))
            t0 = time.perf_counter()
            local = run_sweep(spec, os.path.join(tmp, "local"), workers=args.workers, announce=lambda s: None)
            rows["cluster (started by the sweep)"].append(time.perf_counter() - t0)
            here.append(sum(w.startswith("serial") for w in local.table.column("worker").to_pylist()))
            with local_cluster(args.workers, dashboard_port=0) as cluster, Client(cluster) as client:
                run_sweep(noop_spec.replace(seed=1), os.path.join(tmp, "warm"), client=client, announce=lambda s: None)
                client.run(execute, spec, 0)  # every worker warmed
                rows["cluster (running)"].append(
                    timed(lambda: run_sweep(spec, os.path.join(tmp, "running"), client=client, announce=lambda s: None))
                )
                wall = timed(
                    lambda: run_sweep(noop_spec, os.path.join(tmp, "noop"), client=client, announce=lambda s: None)
                )
                overhead_cluster.append(wall / noop_spec.total_runs)
            wall_noop_serial = timed(lambda: run_sweep(noop_spec, os.path.join(tmp, "noop_serial"), workers=1))
            overhead_serial.append(wall_noop_serial / noop_spec.total_runs)
    serial = statistics.median(rows["serial"])
    print(
        f"\n{args.runs}-run simulate sweep of the seed robot's default move, {args.workers} workers, "
        f"medians of {args.repeats} (all in one run of this script)"
    )
    print(f"{'how':<34}{'wall s':>9}{'per run s':>11}{'vs serial':>11}")
    for name, values in rows.items():
        m = statistics.median(values)
        print(f"{name:<34}{m:9.2f}{m / args.runs:11.3f}{serial / m:10.2f}x")
    print(f"\nrunner overhead per run, a run that does nothing ({noop_spec.total_runs} runs):")
    print(f"  on the running local cluster: {1e3 * statistics.median(overhead_cluster):.1f} ms  [target <= 50 ms]")
    print(f"  serial (rows written as they arrive): {1e3 * statistics.median(overhead_serial):.2f} ms")
    bare = statistics.median(rows["bare"])
    print(f"  serial runner over the bare loop, simulate: {1e3 * (serial - bare) / args.runs:.1f} ms per run")
    print(f"  runs done in the sweep's own process while the cluster started: {here}")
    started = statistics.median(rows["cluster (started by the sweep)"])
    print(
        f"\nspeed-up of the local cluster over the serial runner: {serial / started:.2f}x with its start-up, "
        f"{serial / statistics.median(rows['cluster (running)']):.2f}x running  [target >= 1.7x]"
    )


if __name__ == "__main__":
    main()

"""Running a sweep: serially in this process, on a local Dask cluster, or on a user's Dask scheduler.

Every run is one Dask task, :func:`execute` (spec, run_id) -> row, a pure
function of the spec and the index: the same spec gives the same table however
it is run, up to ``wall_seconds`` and ``worker``. A run that raises is a row
with its ``error``; a worker that dies mid-run is Dask's to handle (it
reschedules the run on another worker; a run that kills
``distributed.scheduler.allowed-failures`` + 1 workers is recorded as failed).
Rows are written as they arrive (:class:`~cdpr_drake.experiments.store.ResultStore`),
so Ctrl-C, a dead worker or a lost scheduler keep what finished, and the same
call with the same folder runs only what is missing.
"""

from __future__ import annotations

import asyncio
import logging
import os
import re
import socket
import threading
import time
import uuid
from collections.abc import Callable
from concurrent.futures import CancelledError
from dataclasses import dataclass

import dask
import pyarrow as pa
from distributed import Client, KilledWorker, LocalCluster, as_completed, get_worker

from cdpr_drake.common import interrupts
from cdpr_drake.common.errors import CdprError, ExperimentError
from cdpr_drake.common.input_checks import short
from cdpr_drake.experiments.kinds import coerce
from cdpr_drake.experiments.spec import SweepSpec
from cdpr_drake.experiments.store import ResultStore

WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
"""The local cluster's workers each run one run at a time on one core: numba's and BLAS's thread pools
are kept to one thread (else two workers on two cores fight over four threads)."""

WORKER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.tick.limit": "30s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
}
"""Dask's watchers, made lazy for one-run-per-core work: the statistical profiler samples every worker
thread's stack each 10 ms, the event-loop tick wakes each worker every 20 ms, the system monitor every
0.5 s. With them the station's Python systems ran 15 to 30% slower on two busy workers (1.2 to 2.0 s a
run instead of 1.1 to 1.2 s; benchmarks/bench_sweep.py). A user's cluster is told the same by the
environment variables of docs/experiments.md."""

CONNECT_SECONDS = 20.0
"""How long a user's scheduler has to answer before the sweep gives up (it writes no run)."""

FLUSH_SECONDS = 0.5
"""Rows that arrived are written at least this often (a batch per write)."""
CONSOLIDATE_SECONDS = 10.0
"""results.parquet is rewritten with the parts folded in at least this often, and at the end."""


@dataclass(frozen=True)
class SweepOutcome:
    """What a sweep did: ``table`` every finished run (this call's and earlier ones'); ``ran`` the runs
    this call finished; ``skipped`` those already in the folder; ``errors`` the failed rows in the table;
    ``interrupted`` stopped by Ctrl-C (or a signal); ``lost`` why the cluster went away, if it did;
    ``dashboard`` the Dask dashboard's address (None when serial)."""

    out: str
    total: int
    table: pa.Table
    ran: int
    skipped: int
    errors: int
    interrupted: bool
    lost: str | None
    wall_seconds: float
    dashboard: str | None

    @property
    def complete(self) -> bool:
        return self.table.num_rows == self.total


def _worker_name() -> str:
    try:
        return str(get_worker().address)
    except ValueError:  # not on a Dask worker
        return f"serial:{socket.gethostname()}:{os.getpid()}"


def _error_text(e: BaseException, limit: int = 400) -> str:
    """``Type: message`` on one line, at most ``limit`` characters of the message."""
    message = " ".join(str(e).split())
    return f"{type(e).__name__}: {message[:limit]}{'...' if len(message) > limit else ''}"


def execute(spec: SweepSpec, run_id: int) -> dict:
    """Run ``run_id`` of ``spec`` (a Dask task): its row, the run's error in ``error`` if it raised."""
    run = spec.run(run_id)
    kind = spec.kind
    robot = run.params.get("robot", spec.robot)
    params = {k: v for k, v in run.params.items() if k != "robot"}
    t0 = time.perf_counter()
    try:
        metrics = kind.run(robot, params, run.seed)
        error = ""
    except Exception as e:  # noqa: BLE001 - a run's failure is its result; the sweep goes on
        metrics, error = {}, _error_text(e)
    declared = kind.metrics
    row = {"run_id": run_id, "seed": run.seed, **run.params}
    for m in spec.metrics:
        try:
            row[m] = coerce(metrics.get(m), None if declared is None else declared[m])
        except (TypeError, ValueError):
            row[m] = None
            error = error or f"metric {m}: {short(metrics.get(m))} is not a number, flag or name"
    if not error and declared is None:
        missing = [m for m in spec.metrics if m not in metrics]
        if missing:
            error = f"the function returned no {', '.join(missing)}"
    row.update(wall_seconds=time.perf_counter() - t0, worker=_worker_name(), error=error)
    return row


def local_cluster(workers: int | None = None, host: str = "127.0.0.1", dashboard_port: int = 0) -> LocalCluster:
    """A Dask cluster on this machine: ``workers`` processes (default: one per core), one thread each.

    Its scheduler, workers, nannies and dashboard listen on ``host``, the loopback interface unless asked
    (Dask's default ":8787" would answer on every interface). The dashboard's port is ``dashboard_port``, by
    default 0: a free one the system picks, so that two sweeps (or two tests) at once never meet on Dask's
    8787; the sweep announces the address it got.
    """
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    count = workers or cores
    with dask.config.set(WORKER_CONFIG):  # the nannies hand the config to their workers (and restarted ones)
        return LocalCluster(
            n_workers=count,
            threads_per_worker=1,
            processes=True,
            host=host,
            dashboard_address=f"[{host}]:{dashboard_port}" if ":" in host else f"{host}:{dashboard_port}",
            silence_logs=logging.ERROR,
            env=WORKER_ENV,
        )


class _Writer:
    """Buffers arriving rows; writes a batch every FLUSH_SECONDS, folds the parts in every CONSOLIDATE_SECONDS."""

    def __init__(self, store: ResultStore) -> None:
        self.store = store
        self.rows: list[dict] = []
        self.flushed = self.consolidated = time.monotonic()
        self.count = 0

    def add(self, row: dict) -> None:
        self.rows.append(row)
        self.count += 1
        now = time.monotonic()
        if now - self.flushed >= FLUSH_SECONDS:
            self.flush()
        if now - self.consolidated >= CONSOLIDATE_SECONDS:
            self.store.consolidate()
            self.consolidated = now

    def flush(self) -> None:
        self.store.append(self.rows)
        self.rows = []
        self.flushed = time.monotonic()


def run_sweep(
    spec: SweepSpec,
    out: str,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    client: Client | None = None,
    progress: Callable[[float, str], None] | None = None,
    announce: Callable[[str], None] = print,
    host: str = "127.0.0.1",
    dashboard_port: int = 0,
) -> SweepOutcome:
    """Runs the runs of ``spec`` not yet in ``out``; returns the outcome (the table: every finished run).

    ``workers=1`` (and no scheduler or client): serially, in this process, no Dask. Otherwise on
    ``client`` if given, else on the Dask scheduler at ``scheduler`` (``tcp://host:8786``), else on a
    local cluster of ``workers`` processes (default one per core), started and stopped here, listening on
    ``host`` (this machine only by default), its dashboard on ``dashboard_port`` (0: a free one).
    ``announce`` is told the dashboard's address; ``progress(fraction, note)`` follows the runs.
    """
    t0 = time.perf_counter()
    own_client = None
    if client is None and scheduler is not None:
        client = own_client = connect(scheduler)  # before the folder is made: a wrong address writes nothing
    try:
        store = ResultStore.open(out, spec)
    except BaseException:
        _close_quietly(own_client)
        raise
    done = store.finished()
    pending = [k for k in range(spec.total_runs) if k not in done]
    writer = _Writer(store)
    total = spec.total_runs

    def arrived(row: dict) -> None:
        writer.add(row)
        if progress:
            progress((len(done) + writer.count) / total, f"{len(done) + writer.count}/{total} runs")
        interrupts.raise_if_received()  # between runs: a signal compiled code swallowed is acted on here

    interrupted, lost, dashboard = False, None, None
    try:
        if not pending:
            pass
        elif workers == 1 and scheduler is None and client is None:
            for k in pending:
                arrived(execute(spec, k))
        else:
            own_cluster = None
            if client is None:
                # Runs go on here while the local cluster starts (its workers import Drake for seconds).
                own_cluster, pending = _start_cluster_running(spec, pending, workers, arrived, host, dashboard_port)
                client = own_client = Client(own_cluster, set_as_default=False)
            try:
                dashboard = _dashboard(client)
                announce(f"Dask dashboard: {dashboard or 'none (the scheduler serves no dashboard)'}")
                lost = _run_on(client, spec, pending, arrived, own_cluster is not None) if pending else None
            finally:
                _close_quietly(own_client)
                _close_quietly(own_cluster)
    except (KeyboardInterrupt, Exception) as e:
        if not interrupts.caused(e):
            raise
        interrupted = True
    finally:
        _close_quietly(own_client)  # a user's scheduler when there was nothing left to run
        with interrupts.deferred():  # a signal now waits until the rows that came are written
            writer.flush()
            table = store.consolidate()
    errors = sum(1 for e in table.column("error").to_pylist() if e)
    return SweepOutcome(
        out=out,
        total=total,
        table=table,
        ran=writer.count,
        skipped=len(done),
        errors=errors,
        interrupted=interrupted,
        lost=lost,
        wall_seconds=time.perf_counter() - t0,
        dashboard=dashboard,
    )


def connect(scheduler: str, timeout: float = CONNECT_SECONDS) -> Client:
    """A client of the Dask scheduler at ``scheduler`` (``tcp://host:8786``); ExperimentError if none answers."""
    if not re.fullmatch(r"(tcp|tls|ws|wss|ucx)://[^\s/]+:\d{1,5}/?|[^\s/:]+:\d{1,5}", scheduler):
        raise ExperimentError(f"--scheduler {short(scheduler)}: expected a Dask scheduler's address, tcp://host:8786")
    try:
        return Client(scheduler, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as e:
        raise ExperimentError(
            f"--scheduler {scheduler}: no Dask scheduler answered within {timeout:g} s ({_error_text(e, 120)})"
        ) from None


CLUSTER_STARTS = 2
"""How many times the local cluster is started before its failure is reported."""


def _start_cluster_running(
    spec: SweepSpec,
    pending: list[int],
    workers: int | None,
    arrived: Callable[[dict], None],
    host: str,
    dashboard_port: int,
) -> tuple[LocalCluster, list[int]]:
    """Starts the local cluster in a thread while this process runs pending runs; (cluster, runs left).

    On two cores the cluster takes 4 to 5 s to start (two processes importing Drake); a run is about 1 s.
    """
    box: dict = {}

    def start() -> None:
        # A worker that dies while the cluster starts ("Nanny failed to start") gets one more try; a
        # second failure is the user's error line, with the runs done meanwhile kept.
        for attempt in range(CLUSTER_STARTS):
            try:
                box["cluster"] = local_cluster(workers, host, dashboard_port)
                return
            except CdprError as e:
                box["error"] = e
                return
            except Exception as e:  # noqa: BLE001 - handed to the caller's thread
                if attempt + 1 == CLUSTER_STARTS:
                    box["error"] = ExperimentError(
                        f"the local Dask cluster did not start ({CLUSTER_STARTS} tries; last: {_error_text(e, 160)}); "
                        "the runs that finished are kept: run the same command again, or --workers 1 runs them "
                        "in this process"
                    )
            except BaseException as e:  # noqa: BLE001 - a signal: handed to the caller's thread
                box["error"] = e
                return

    thread = threading.Thread(target=start, name="cdpr-start-cluster", daemon=True)
    thread.start()
    left = list(pending)
    try:
        while left and thread.is_alive():
            arrived(execute(spec, left.pop(0)))
    except BaseException:  # Ctrl-C while the cluster starts: stop it too
        thread.join()
        if "cluster" in box:
            box["cluster"].close()
        raise
    thread.join()
    if "error" in box:
        raise box["error"]
    return box["cluster"], left


def _dashboard(client: Client) -> str | None:
    """The dashboard's address, or None when the scheduler runs none (``dask scheduler --no-dashboard``)."""
    try:
        services = client.scheduler_info().get("services", {})
    except _GONE:
        return None
    return client.dashboard_link if "dashboard" in services else None


WORKERLESS_SECONDS = 60.0
"""How long the sweep's own local cluster may have no worker at all, with runs left, before the sweep stops
and says so (its nannies restart a dead worker within seconds; a cluster whose worker processes were all
killed, by the kernel's out-of-memory killer say, never gets one back, and the runs would wait for ever)."""


def _watch_workers(client: Client, futures: list, stop: threading.Event, box: dict, patience: float) -> None:
    """Cancels ``futures`` once the scheduler has had no worker for ``patience`` s; ``box["lost"]`` says why."""
    since = None
    while not stop.wait(min(1.0, patience / 4)):
        try:
            workers = len(client.scheduler_info().get("workers", {}))
        except _GONE:
            return  # the scheduler itself is gone: as_completed says so
        if workers:
            since = None
            continue
        since = time.monotonic() if since is None else since
        if time.monotonic() - since >= patience:
            box["lost"] = (
                f"the local cluster lost all its workers ({patience:g} s without one; killed, or out of memory)"
            )
            try:
                client.cancel(futures)
            except _GONE:
                pass
            return


def _run_on(
    client: Client, spec: SweepSpec, pending: list[int], arrived: Callable[[dict], None], watch: bool = False
) -> str | None:
    """Submits the pending runs and hands each row to ``arrived`` as it comes; why the cluster was lost, or None.

    ``watch``: the cluster is the sweep's own, so a scheduler left with no worker for
    :data:`WORKERLESS_SECONDS` ends the sweep as lost (a user's cluster may get its workers back later).
    """
    token = uuid.uuid4().hex[:8]
    # The spec goes in every task (a few kB), not scattered: data scattered to a worker dies with it, and
    # Dask cannot recompute it, while a task's own arguments are rescheduled with it.
    futures = [client.submit(execute, spec, k, key=f"cdpr-run-{k}-{token}", pure=False) for k in pending]
    run_of = {f.key: k for f, k in zip(futures, pending, strict=True)}
    lost = None
    stop, box = threading.Event(), dict[str, str]()
    if watch:
        watcher = threading.Thread(
            target=_watch_workers, args=(client, futures, stop, box, WORKERLESS_SECONDS), name="cdpr-watch", daemon=True
        )
        watcher.start()
    try:
        for future, result in as_completed(futures, loop=client.loop, with_results=True, raise_errors=False):
            if isinstance(result, dict):
                arrived(result)
            elif isinstance(result, KilledWorker):
                k = run_of[future.key]
                arrived(_failed_row(spec, k, f"KilledWorker: the run killed every worker it was given ({result})"))
            elif isinstance(result, CancelledError) or future.cancelled():
                lost = lost or box.get("lost") or "the scheduler cancelled the runs (it was lost or shut down)"
            else:
                k = run_of[future.key]
                arrived(_failed_row(spec, k, _error_text(result)))
    except (OSError, TimeoutError, asyncio.CancelledError) as e:  # distributed's CommClosedError is an OSError
        lost = f"lost the scheduler ({_error_text(e, 200)})"
    finally:
        stop.set()
        try:
            client.cancel(futures)
        except _GONE:
            pass  # a lost scheduler has no runs left to cancel
    return lost


_GONE = (OSError, TimeoutError, RuntimeError, asyncio.CancelledError)
"""What closing or cancelling raises when the scheduler is gone (asyncio's CancelledError is a BaseException)."""


def _close_quietly(closable: Client | LocalCluster | None) -> None:
    """Closes a client or cluster of this sweep's; one whose scheduler is gone closes as far as it can."""
    if closable is None or getattr(closable, "status", None) == "closed":
        return
    try:
        closable.close()
    except _GONE:
        pass


def _failed_row(spec: SweepSpec, run_id: int, error: str) -> dict:
    run = spec.run(run_id)
    return {"run_id": run_id, "seed": run.seed, **run.params, "wall_seconds": None, "worker": "", "error": error}

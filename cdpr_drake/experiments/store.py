"""A sweep's output folder: its results table, written as the runs arrive, and what resumes it.

The folder holds:
  * ``sweep.json``: the spec it was made by (a different spec is refused: its table would mix two sweeps);
  * ``results.parquet``: one row per finished run, sorted by ``run_id``: ``run_id``, ``seed``, the
    parameters, the metrics, ``wall_seconds``, ``worker`` and ``error`` (empty when the run succeeded);
  * ``parts/``: the rows that arrived since ``results.parquet`` was last rewritten, one small Parquet
    file per batch, each written whole (a temporary file and a rename), so a killed sweep keeps every
    batch written before it died.

:meth:`ResultStore.table` reads both (a run twice, kept once) and :meth:`ResultStore.consolidate`
folds the parts into ``results.parquet``.
"""

from __future__ import annotations

import glob
import json
import os
import tempfile
import time

import pyarrow as pa
import pyarrow.parquet as pq

from cdpr_drake.common.errors import ExperimentError
from cdpr_drake.common.files import file_mode, write_json_atomic
from cdpr_drake.experiments.spec import SweepSpec

RESULTS = "results.parquet"
PARTS = "parts"
META = "sweep.json"

_ARROW = {bool: pa.bool_(), int: pa.int64(), float: pa.float64(), str: pa.string()}


def column_types(spec: SweepSpec) -> dict[str, pa.DataType | None]:
    """Every column of the spec's table in order, with its Arrow type (None: inferred, a user's metric)."""
    types: dict[str, pa.DataType | None] = {"run_id": pa.int64(), "seed": pa.int64()}
    for name, values in spec.grid:
        types[name] = _ARROW[type(values[0])]
    for name, dist in spec.draws:
        types[name] = (
            _ARROW[type(dist.args[0])]
            if dist.kind == "choice"
            else pa.int64()
            if dist.kind == "integers"
            else pa.float64()
        )
    for name, value in spec.fixed:
        types[name] = _ARROW[type(value)]
    declared = spec.kind.metrics
    for m in spec.metrics:
        types[m] = None if declared is None else _ARROW[declared[m]]
    types.update(wall_seconds=pa.float64(), worker=pa.string(), error=pa.string())
    return types


class ResultStore:
    """The output folder of one sweep (see the module docstring)."""

    def __init__(self, out: str, spec: SweepSpec) -> None:
        self.out = out
        self.spec = spec
        self.types = column_types(spec)
        self._batch = 0

    @classmethod
    def open(cls, out: str, spec: SweepSpec) -> ResultStore:
        """The folder ``out`` for ``spec``: made if new; refused if it holds another spec's sweep."""
        store = cls(out, spec)
        meta_path = os.path.join(out, META)
        if os.path.exists(meta_path):
            try:
                with open(meta_path, encoding="utf-8") as f:
                    meta = json.load(f)
                held = meta["fingerprint"]
            except (OSError, ValueError, KeyError, TypeError):
                raise ExperimentError(f"{meta_path}: unreadable; not a sweep's folder (choose another --out)") from None
            if held != spec.fingerprint():
                raise ExperimentError(
                    f"{out} holds the results of another sweep ('{meta.get('name')}', a different spec); "
                    "choose another --out, or delete the folder to start over"
                )
        elif os.path.exists(os.path.join(out, RESULTS)) or os.path.isdir(os.path.join(out, PARTS)):
            raise ExperimentError(f"{out} holds results without {META}; choose another --out")
        else:
            write_json_atomic(
                meta_path,
                {
                    "name": spec.name,
                    "total_runs": spec.total_runs,
                    "fingerprint": spec.fingerprint(),
                    "spec": spec.to_dict(),
                    "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                },
            )
        os.makedirs(os.path.join(out, PARTS), exist_ok=True)
        return store

    def _parts(self) -> list[str]:
        return sorted(glob.glob(os.path.join(self.out, PARTS, "*.parquet")))

    def arrow_table(self, rows: list[dict]) -> pa.Table:
        """The rows as a table with the spec's columns and types."""
        columns = {}
        for name, kind in self.types.items():
            values = [row.get(name) for row in rows]
            columns[name] = pa.array(values, type=kind)
        return pa.table(columns)

    def append(self, rows: list[dict]) -> None:
        """Writes a batch of finished runs as one part file (whole or not at all)."""
        if not rows:
            return
        self._batch += 1
        name = f"{time.time_ns():020d}-{os.getpid()}-{self._batch:06d}.parquet"
        _write_atomic(self.arrow_table(rows), os.path.join(self.out, PARTS, name))

    def table(self) -> pa.Table:
        """Every finished run (results.parquet and the parts), each run once, sorted by run_id."""
        return self._read()[0]

    def _read(self) -> tuple[pa.Table, list[str]]:
        paths = self._parts()
        table = _merged(self.out, paths)
        return (self.arrow_table([]) if table is None else table), paths

    def finished(self) -> set[int]:
        """The run_ids already in the folder (succeeded or failed: a failed run's error is its result)."""
        return set(self.table().column("run_id").to_pylist())

    def consolidate(self) -> pa.Table:
        """Rewrites results.parquet with every finished run and removes the parts folded into it."""
        table, paths = self._read()
        _write_atomic(table, os.path.join(self.out, RESULTS))
        for path in paths:
            os.remove(path)
        return table


def _write_atomic(table: pa.Table, path: str) -> None:
    """Writes ``table`` to ``path`` through a temporary file in the same folder and a rename."""
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), prefix=".tmp-", suffix=".partial")  # no reader takes it
    os.close(fd)
    try:
        pq.write_table(table, tmp)
        os.chmod(tmp, file_mode())  # mkstemp's 0600 is not what the user's umask asks for
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def _merged(out: str, parts: list[str]) -> pa.Table | None:
    """results.parquet of ``out`` and the ``parts`` as one table, each run once (its first row), sorted."""
    results = os.path.join(out, RESULTS)
    tables = []
    for path in ([results] if os.path.exists(results) else []) + parts:
        try:
            tables.append(pq.read_table(path))
        except (OSError, pa.ArrowException) as e:
            raise ExperimentError(f"{path}: not a readable Parquet file ({e}); move it away to resume") from None
    if not tables:
        return None
    try:
        table = pa.concat_tables(tables, promote_options="permissive")
    except pa.ArrowException as e:
        raise ExperimentError(f"{out}: the batches' columns do not agree ({e})") from None
    ids = table.column("run_id").to_pylist()
    first: dict[int, int] = {}
    for row, run_id in enumerate(ids):
        first.setdefault(run_id, row)
    return table.take(pa.array(sorted(first.values(), key=lambda r: ids[r]), type=pa.int64()))


def read_results(out: str) -> pa.Table:
    """A sweep folder's table as written (results.parquet and any parts not folded in yet)."""
    if not os.path.exists(os.path.join(out, META)):
        raise ExperimentError(f"{out}: no {META}; not a sweep's output folder")
    table = _merged(out, sorted(glob.glob(os.path.join(out, PARTS, "*.parquet"))))
    if table is None:
        raise ExperimentError(f"{out}: no results yet")
    return table

"""Sweeps: the spec, per-run seeds, the results folder (resume, errors), the summary, the job kinds and
the same table serially, on a local Dask cluster and on a real scheduler with a worker killed mid-sweep."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import textwrap
import time

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import listening_sockets, only_loopback

from cdpr_drake.cli import main
from cdpr_drake.common.errors import ExperimentError
from cdpr_drake.experiments import (
    ResultStore,
    execute,
    load_spec,
    read_results,
    run_seed,
    run_sweep,
    spec_from_dict,
    summarize,
)
from cdpr_drake.experiments.kinds import run_build, run_calibrate, run_workspace
from cdpr_drake.jobs.sweep import sweep_job

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TIMING = ("wall_seconds", "worker")

USER_FUNCTION = textwrap.dedent(
    """
    import os
    import numpy as np

    def study(robot, params, seed):
        log = params.get("log")
        if log:
            with open(log, "a") as f:
                f.write(f"{params['x']}\\n")
        if params.get("interrupt_at") == params["x"] and os.path.exists(params["marker"]):
            os.remove(params["marker"])
            raise KeyboardInterrupt
        if params["x"] == 3:
            raise ValueError("x = 3 is refused")
        rng = np.random.default_rng(seed)
        return {"y": 2.0 * params["x"] + 0.01 * rng.normal(), "n_cables": robot.n_cables, "big": params["x"] > 4}
    """
)


@pytest.fixture
def user_spec(tmp_path):
    (tmp_path / "study.py").write_text(USER_FUNCTION)

    def make(**fixed):
        return spec_from_dict(
            {
                "name": "user",
                "job": "study.py:study",
                "seed": 7,
                "vary": {"x": list(range(10))},
                "fixed": fixed,
                "metrics": ["y", "n_cables", "big"],
            },
            folder=str(tmp_path),
        )

    return make


# ------------------------------------------------------------------ the spec
def test_a_grid_times_draws_numbers_the_runs_and_seeds_each_from_the_base_seed_and_its_index():
    spec = spec_from_dict(
        {
            "job": "simulate",
            "seed": 3,
            "runs": 4,
            "vary": {
                "pid.kp": [0.3, 0.5, 0.8],
                "plant.ea_error": {"uniform": [-0.2, 0.2]},
                "encoders.counts": [0, 4096],
            },
        }
    )
    assert spec.total_runs == 3 * 2 * 4
    runs = [spec.run(k) for k in range(spec.total_runs)]
    # Grid point k // runs in the file's order (the last axis fastest), draw k % runs.
    assert [r.params["pid.kp"] for r in runs[::8]] == [0.3, 0.5, 0.8]
    assert [r.params["encoders.counts"] for r in runs[:16:4]] == [0, 4096, 0, 4096]
    assert len({r.seed for r in runs}) == len(runs)
    assert runs[5].seed == run_seed(3, 5) != run_seed(4, 5)
    draws = [r.params["plant.ea_error"] for r in runs]
    assert all(-0.2 <= d <= 0.2 for d in draws) and len(set(draws)) == len(draws)
    assert spec.run(13) == runs[13]  # a run repeated alone
    # Each drawn parameter has its own stream: adding one does not move the others.
    more = spec.replace(vary={**spec.to_dict()["vary"], "encoders.noise": {"uniform": [0.0, 1e-4]}})
    assert [more.run(k).params["plant.ea_error"] for k in range(spec.total_runs)] == draws


def test_distributions_draw_what_they_say():
    spec = spec_from_dict(
        {
            "job": "x.py:f",
            "runs": 2000,
            "vary": {
                "a": {"normal": [1.0, 0.5]},
                "b": {"loguniform": [1e-3, 1e1]},
                "c": {"integers": [2, 5]},
                "d": {"choice": ["p", "q"]},
                "e": {"linspace": [0.0, 1.0, 3]},
            },
            "metrics": ["m"],
        },
        folder=_dir_with("x.py", "def f(robot, params, seed):\n    return {}\n"),
    )
    rows = [spec.run(k).params for k in range(spec.total_runs)]
    a = np.array([r["a"] for r in rows])
    assert abs(a.mean() - 1.0) < 0.03 and abs(a.std() - 0.5) < 0.03
    b = np.log10([r["b"] for r in rows])
    assert b.min() >= -3 and b.max() <= 1 and abs(b.mean() + 1) < 0.1
    assert {r["c"] for r in rows} == {2, 3, 4, 5}
    assert {r["d"] for r in rows} == {"p", "q"}
    assert spec.total_runs == 3 * 2000 and {r["e"] for r in rows} == {0.0, 0.5, 1.0}


def _dir_with(name: str, text: str) -> str:
    folder = tempfile.mkdtemp()
    with open(os.path.join(folder, name), "w") as f:
        f.write(text)
    return folder


@pytest.mark.parametrize(
    "data, message",
    [
        ({"job": "simulate", "vary": {"pid.kpp": [1.0]}}, "did you mean 'pid.kp'"),
        ({"job": "simulate", "vary": {"pid.kp": {"gauss": [0, 1]}}}, "unknown distribution"),
        (
            {"job": "simulate", "runs": 3, "vary": {"pid.kp": {"normal": [0.5, -1]}}},
            "standard deviation -1 is negative",
        ),
        ({"job": "simulate", "runs": 3, "vary": {"pid.kp": {"uniform": [2, 1]}}}, "low 2 is above high 1"),
        ({"job": "simulate", "vary": {"pid.kp": 0.5}}, "goes under 'fixed'"),
        ({"job": "simulate", "vary": {"pid.kp": []}}, "an empty grid axis"),
        ({"job": "simulate", "vary": {"pid.kp": [0.5, "high"]}}, "expected a number"),
        ({"job": "simulate", "vary": {"feedforward": [True, True]}}, "a value is repeated"),
        ({"job": "simulate", "vary": {"pid.kp": [1.0]}, "fixed": {"pid.kp": 2.0}}, "both varied and fixed"),
        ({"job": "simulate", "vary": {"plant.ea_error": {"uniform": [0, 0.1]}}}, "need 'runs'"),
        ({"job": "simulate", "metrics": ["rms_error"]}, "not a metric of the simulate job"),
        ({"job": "simulate", "robot": "no_such_robot"}, "neither a preset"),
        ({"job": "simulate", "vary": {"robot": {"choice": ["seed"]}}, "runs": 2}, "the robots are a grid axis"),
        ({"job": "simulate", "runs": 10**7}, "out of range"),
        ({"job": "calibrate", "vary": {"poses": {"uniform": [30, 60]}}, "runs": 2}, "not a real number"),
        ({"job": "teleport"}, "is not a kind"),
        ({"job": "no_such_module_xyz:f", "metrics": ["m"]}, "cannot import"),
        ({"job": "os:path_that_is_not"}, "has no function"),
        ({"job": "os.path:join"}, "metrics must be listed"),
        ({"job": "os.path:join", "metrics": ["error"]}, "a column of every table"),
        ({"job": "simulate", "bogus": 1}, "unknown field"),
        ([1, 2], "expected a mapping"),
    ],
)
def test_a_bad_spec_is_one_error_naming_what_is_wrong(data, message):
    with pytest.raises(ExperimentError, match=message.replace("(", r"\(").replace(")", r"\)")):
        spec_from_dict(data)


@pytest.mark.parametrize(
    "content",
    [
        b"\xff\xfe\x00job: simulate",
        b"job: [unclosed",
        b"job: simulate\nrobot: seed\nrobot: seed_crossed\n",
        b"\x00" * 20,
    ],
)
def test_a_spec_file_of_bad_bytes_is_refused_with_its_name(tmp_path, content):
    path = tmp_path / "bad.yaml"
    path.write_bytes(content)
    with pytest.raises(ExperimentError, match="bad.yaml"):
        load_spec(str(path))


def test_the_shipped_studies_load():
    sizes = {}
    for name in ("tracking", "calibration", "cable_failure", "anchor_layouts"):
        spec = load_spec(os.path.join(REPO, "examples", f"sweep_{name}.yaml"))
        sizes[name] = spec.total_runs
        execute_params = spec.run(spec.total_runs - 1).params
        assert execute_params
    assert sizes == {"tracking": 200, "calibration": 72, "cable_failure": 64, "anchor_layouts": 48}


# -------------------------------------------------------------- the folder
def test_a_failed_run_is_a_row_with_its_error_and_the_sweep_goes_on(tmp_path, user_spec):
    spec = user_spec()
    outcome = run_sweep(spec, str(tmp_path / "out"), workers=1)
    table = outcome.table.to_pylist()
    assert outcome.complete and outcome.errors == 1 and [r["run_id"] for r in table] == list(range(10))
    failed = table[3]
    assert failed["error"] == "ValueError: x = 3 is refused" and failed["y"] is None
    assert all(r["error"] == "" and abs(r["y"] - 2 * r["x"]) < 0.05 for r in table if r["run_id"] != 3)
    assert {r["n_cables"] for r in table if not r["error"]} == {8.0}
    assert [r["big"] for r in table if not r["error"]] == [x > 4 for x in range(10) if x != 3]
    assert pq.read_table(tmp_path / "out" / "results.parquet").to_pylist() == table
    summary = summarize(spec, outcome.table)
    assert summary["failed_runs"] == 1 and summary["errors"] == {"ValueError: x = 3 is refused": 1}
    ys = [r["y"] for r in table if not r["error"]]
    assert summary["metrics"]["y"]["mean"] == pytest.approx(np.mean(ys))
    assert summary["metrics"]["y"]["median"] == pytest.approx(np.median(ys))
    assert summary["metrics"]["big"]["mean"] == pytest.approx(5 / 9)  # a flag's mean: the fraction true
    effect = summary["effects"]["x"]["y"]
    assert effect["slope"] == pytest.approx(2.0, abs=0.01) and effect["spearman"] == pytest.approx(1.0)
    assert effect["levels"]["5"]["count"] == 1 and "3" not in effect["levels"]  # failed runs are not averaged


def test_an_interrupted_sweep_keeps_what_finished_and_resumes_without_running_it_again(tmp_path, user_spec):
    log, marker = tmp_path / "calls.txt", tmp_path / "interrupt-once"
    marker.write_text("")
    spec = user_spec(log=str(log), interrupt_at=6, marker=str(marker))
    out = str(tmp_path / "out")
    first = run_sweep(spec, out, workers=1)
    assert first.interrupted and not first.complete
    assert [r["run_id"] for r in first.table.to_pylist()] == list(range(6))
    second = run_sweep(spec, out, workers=1)
    assert second.complete and not second.interrupted and second.skipped == 6 and second.ran == 4
    calls = [int(x) for x in log.read_text().split()]
    assert calls == list(range(7)) + list(range(6, 10))  # run 6 was cut short, so it ran again; 0..5 did not
    third = run_sweep(spec, out, workers=1)
    assert third.ran == 0 and third.table.equals(second.table)
    with pytest.raises(ExperimentError, match="another sweep"):
        run_sweep(spec.replace(seed=8), out, workers=1)


def test_the_folder_reads_batches_a_killed_sweep_left_behind(tmp_path, user_spec):
    spec = user_spec()
    store = ResultStore.open(str(tmp_path), spec)
    rows = [execute(spec, k) for k in (4, 1, 2)]
    store.append(rows[:2])
    store.append(rows[1:])  # run 1 twice: kept once
    assert store.finished() == {1, 2, 4}
    assert [r["run_id"] for r in store.table().to_pylist()] == [1, 2, 4]
    store.consolidate()
    assert not os.listdir(tmp_path / "parts")
    assert [r["run_id"] for r in pq.read_table(tmp_path / "results.parquet").to_pylist()] == [1, 2, 4]


# ------------------------------------------------------------- the job kinds
def test_the_calibrate_kind_is_the_calibration_study_case():
    m = run_calibrate("seed", {"anchor_error": 5e-3, "noise": 5e-5, "poses": 40}, seed=11)
    assert m["fit_ok"] and not m["local_minimum"] and not m["fit_ok_wrong"]
    assert m["anchor_error_rms_m"] < 0.2e-3 < 5e-3 and m["residual_rms_after_m"] < 1e-4 < m["residual_rms_before_m"]
    again = run_calibrate("seed", {"anchor_error": 5e-3, "noise": 5e-5, "poses": 40}, seed=11)
    other = run_calibrate("seed", {"anchor_error": 5e-3, "noise": 5e-5, "poses": 40}, seed=12)
    assert again == m and other["anchor_error_rms_m"] != m["anchor_error_rms_m"]


def test_the_workspace_kind_sees_the_crossed_layout_hold_more_yaw_and_a_perturbed_layout_differ():
    straight = run_workspace("seed", {"resolution": 12}, seed=1)
    crossed = run_workspace("seed_crossed", {"resolution": 12}, seed=1)
    assert straight["volume_m3"] > 0 and straight["condition_number_home"] > crossed["condition_number_home"]
    assert crossed["max_yaw_held_deg"] > 5 * straight["max_yaw_held_deg"]
    moved = run_workspace("seed", {"resolution": 12, "anchor_perturbation": 0.01}, seed=1)
    assert moved["condition_number_home"] != straight["condition_number_home"]
    assert run_workspace("seed", {"resolution": 12, "anchor_perturbation": 0.01}, seed=1) == moved


def test_the_build_kind_lays_a_short_wall(tmp_path):
    plan = {
        "name": "short_wall",
        "brick": {"length": 0.040, "width": 0.019, "height": 0.012},
        "mortar_joint": 0.002,
        "supply": [0.19, 0.0],
        "walls": [{"points": [[-0.04, 0.0], [0.04, 0.0]]}],
    }
    (tmp_path / "plan.yaml").write_text(json.dumps(plan))
    m = run_build("seed", {"plan": str(tmp_path / "plan.yaml"), "layers": 1}, seed=0)
    assert m["bricks_placed"] == m["bricks_planned"] >= 2
    assert m["placement_error_max_m"] < 1e-3 and m["slack_events"] == 0


# ----------------------------------------------- same table, however it runs
SIM_SPEC = {
    "name": "sim",
    "job": "simulate",
    "robot": "seed",
    "seed": 5,
    "runs": 3,
    "vary": {
        "pid.kp": [0.4, 0.6],
        "plant.ea_uncertainty": {"uniform": [0.0, 0.1]},
        "encoders.noise": {"uniform": [0, 2e-4]},
    },
    "fixed": {"estimator_period": 0.05},
    "metrics": ["rms_position_error_m", "max_position_error_m", "min_tension_n", "max_tension_n", "slack_events"],
}


@pytest.fixture(scope="module")
def serial_table(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    outcome = run_sweep(spec_from_dict(SIM_SPEC), str(out), workers=1)
    assert outcome.complete and outcome.errors == 0
    return outcome.table


@pytest.mark.slow
def test_each_simulate_run_draws_its_own_robot_and_noise(serial_table):
    rows = serial_table.to_pylist()
    errors = [r["rms_position_error_m"] for r in rows]
    assert len(set(errors)) == len(errors)  # six different runs
    again = execute(spec_from_dict(SIM_SPEC), 4)  # run 4 alone, here
    assert {k: again[k] for k in again if k not in TIMING} == {k: rows[4][k] for k in rows[4] if k not in TIMING}


@pytest.mark.subprocess
def test_the_local_cluster_gives_the_serial_table(tmp_path, serial_table):
    outcome = run_sweep(spec_from_dict(SIM_SPEC), str(tmp_path), workers=2, announce=lambda s: None)
    assert outcome.dashboard and outcome.complete
    assert outcome.table.drop_columns(list(TIMING)).equals(serial_table.drop_columns(list(TIMING)))
    workers = outcome.table.column("worker").to_pylist()
    # The sweep's own process runs runs while the workers start; the workers do the rest.
    assert any(w.startswith("tcp://") for w in workers)
    assert all(w.startswith(("tcp://", "serial:")) for w in workers)


def _dask(*args: str, log) -> subprocess.Popen:
    command = [os.path.join(os.path.dirname(sys.executable), "dask"), *args]
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED": "False", "NUMBA_NUM_THREADS": "1"}
    return subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True)


class DaskProcesses:
    """A real ``dask scheduler`` and ``dask worker`` processes on 127.0.0.1, stopped by process id."""

    def __init__(self, folder) -> None:
        self.folder = folder
        self.log = open(folder / "dask.log", "a")  # noqa: SIM115 - closed in stop()
        self.started: list[subprocess.Popen] = []

    def scheduler(self) -> tuple[subprocess.Popen, str]:
        path = self.folder / f"scheduler-{len(self.started)}.json"
        process = _dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--dashboard-address", ":0",
                        "--scheduler-file", str(path), log=self.log)  # fmt: skip
        self.started.append(process)
        deadline = time.monotonic() + 60
        while not path.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        return process, json.loads(path.read_text())["address"]

    def worker(self, address: str, name: str) -> subprocess.Popen:
        process = _dask("worker", address, "--nthreads", "1", "--no-nanny", "--name", name, "--host", "127.0.0.1",
                        "--no-dashboard", log=self.log)  # fmt: skip
        self.started.append(process)
        return process

    def sweep(self, spec_path, out, address: str) -> subprocess.Popen:
        command = [sys.executable, "-m", "cdpr_drake", "sweep", str(spec_path), "--out", str(out)]
        process = subprocess.Popen(
            [*command, "--scheduler", address], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        self.started.append(process)
        return process

    def stop(self) -> None:
        for process in reversed(self.started):
            if process.poll() is None:
                process.kill()
                process.wait(timeout=30)
        self.log.close()


@pytest.fixture
def dask_processes(tmp_path):
    processes = DaskProcesses(tmp_path)
    yield processes
    processes.stop()


def _first_rows(sweep: subprocess.Popen, out, timeout: float = 180) -> int:
    """Waits until the sweep has written its first batch; the rows written so far."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and sweep.poll() is None:
        if (out / "parts").exists() and list((out / "parts").glob("[!.]*.parquet")):
            break
        time.sleep(0.05)
    assert sweep.poll() is None, "the sweep ended before the fault could be injected"
    for _ in range(100):  # the sweep may be folding the parts into results.parquet just now
        try:
            return read_results(str(out)).num_rows
        except ExperimentError:
            time.sleep(0.02)
    raise AssertionError(f"{out} could not be read")


@pytest.mark.subprocess
def test_a_real_scheduler_with_a_worker_killed_mid_sweep_gives_the_serial_table(tmp_path, serial_table, dask_processes):
    _, address = dask_processes.scheduler()
    workers = [dask_processes.worker(address, f"w{k}") for k in range(2)]
    spec_path = tmp_path / "sim.yaml"
    spec_path.write_text(json.dumps(SIM_SPEC))
    out = tmp_path / "out"
    sweep = dask_processes.sweep(spec_path, out, address)
    finished_before = _first_rows(sweep, out)
    os.kill(workers[0].pid, signal.SIGKILL)  # mid-run: the other worker is busy, this one had a run too
    output, _ = sweep.communicate(timeout=240)
    assert sweep.returncode == 0, output
    assert "Dask dashboard" in output and "complete" in output
    table = pq.read_table(out / "results.parquet")
    assert finished_before < table.num_rows == 6
    assert table.drop_columns(list(TIMING)).equals(serial_table.drop_columns(list(TIMING)))


@pytest.mark.subprocess
def test_a_lost_scheduler_keeps_what_finished_and_the_same_command_resumes(tmp_path, serial_table, dask_processes):
    scheduler, address = dask_processes.scheduler()
    dask_processes.worker(address, "w0")
    spec_path = tmp_path / "sim.yaml"
    spec_path.write_text(json.dumps(SIM_SPEC))
    out = tmp_path / "out"
    sweep = dask_processes.sweep(spec_path, out, address)
    _first_rows(sweep, out)
    os.kill(scheduler.pid, signal.SIGKILL)
    output, _ = sweep.communicate(timeout=120)
    assert sweep.returncode == 1 and "INCOMPLETE" in output and "the same command" in output, output
    assert "Traceback" not in output
    kept = pq.read_table(out / "results.parquet")
    assert 1 <= kept.num_rows < 6
    _, address = dask_processes.scheduler()  # a new cluster: the same command, another address
    dask_processes.worker(address, "w1")
    again = dask_processes.sweep(spec_path, out, address)
    output, _ = again.communicate(timeout=240)
    assert again.returncode == 0 and f"{kept.num_rows} were already done" in output, output
    table = pq.read_table(out / "results.parquet")
    assert table.drop_columns(list(TIMING)).equals(serial_table.drop_columns(list(TIMING)))


@pytest.mark.subprocess
def test_ctrl_c_on_a_local_cluster_sweep_keeps_only_whole_runs(tmp_path, serial_table):
    """Also: while it runs, the scheduler, the workers, their nannies and the dashboard listen on loopback only."""
    spec_path = tmp_path / "sim.yaml"
    spec_path.write_text(json.dumps(SIM_SPEC))
    out = tmp_path / "out"
    command = [sys.executable, "-m", "cdpr_drake", "sweep", str(spec_path), "--out", str(out), "--workers", "2"]
    sweep = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        _first_rows(sweep, out)
        sockets = listening_sockets(sweep.pid)
        sweep.send_signal(signal.SIGINT)  # a run is mid-simulation here: it must not become a row
        output, _ = sweep.communicate(timeout=120)
    finally:
        if sweep.poll() is None:
            sweep.kill()
    assert sweep.returncode == 130 and "interrupted" in output, output
    dashboard = re.search(r"Dask dashboard: http://([0-9.]+):(\d+)/status", output)
    assert dashboard and dashboard.group(1) == "127.0.0.1", output
    assert len(sockets) >= 6 and only_loopback(sockets), sockets  # scheduler, dashboard, 2 workers, 2 nannies
    assert ("127.0.0.1", int(dashboard.group(2))) in sockets
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] and not summary["complete"]
    table = pq.read_table(out / "results.parquet").drop_columns(list(TIMING))
    serial = serial_table.drop_columns(list(TIMING)).to_pylist()
    assert 1 <= table.num_rows < 6 and all(row == serial[row["run_id"]] for row in table.to_pylist())


# ------------------------------------------------------------------- the CLI
def test_the_sweep_command_writes_the_table_summary_and_plots_and_repeats_a_run_alone(tmp_path, user_spec, capsys):
    spec = user_spec()
    spec_path = tmp_path / "user.yaml"
    spec_path.write_text(json.dumps({**spec.to_dict(), "job": "study.py:study"}))
    out = tmp_path / "out"
    assert main(["sweep", str(spec_path), "--out", str(out), "--workers", "1"]) == 0
    text = capsys.readouterr().out
    assert "complete" in text and "1 failed" in text and "ValueError: x = 3 is refused" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] and summary["finished_runs"] == 10 and not summary["interrupted"]
    assert (out / "plots" / "histograms.png").exists() and (out / "plots" / "effect_x.png").exists()
    row = pq.read_table(out / "results.parquet").to_pylist()[7]
    assert main(["sweep", str(spec_path), "--run", "7"]) == 0
    alone = json.loads(capsys.readouterr().out)
    assert {k: alone[k] for k in alone if k not in TIMING} == {k: row[k] for k in row if k not in TIMING}


@pytest.mark.parametrize(
    "args, message",
    [
        (["--workers", "0"], "--workers: expected 1 .. 1024"),
        (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "--workers sizes the local cluster"),
        (["--run", "99"], "run 99: the sweep 'user' has runs 0 .. 9"),
        (["--scheduler", "my laptop"], "expected a Dask scheduler's address, tcp://host:8786"),
    ],
)
def test_the_sweep_command_refuses_bad_arguments_in_one_line(tmp_path, user_spec, capsys, args, message):
    spec_path = tmp_path / "user.yaml"
    spec_path.write_text(json.dumps({**user_spec().to_dict(), "job": "study.py:study"}))
    assert main(["sweep", str(spec_path), "--out", str(tmp_path / "o"), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "o").exists()  # nothing written


def test_sweep_job_writes_a_summary_of_what_finished(tmp_path, user_spec):
    result = sweep_job(user_spec(), str(tmp_path), workers=1)
    assert result.summary["finished_runs"] == 10 and result.summary["complete"]
    assert json.loads((tmp_path / "summary.json").read_text())["metrics"]["y"]["count"] == 9


@pytest.mark.parametrize(
    ("source", "job", "message"),
    [
        ("def f(:\n", "user_syntax.py:f", "user_syntax.py failed at import: SyntaxError: invalid syntax"),
        ("raise ValueError('boom')\n", "user_raises.py:f", "user_raises.py failed at import: ValueError: boom"),
        (None, "a_folder.py:f", "no such file"),
        (None, ".relative:f", "a relative module name"),
    ],
)
def test_a_users_job_file_that_fails_is_the_users_error_in_one_line(tmp_path, source, job, message):
    if source is not None:
        (tmp_path / job.split(":")[0]).write_text(source)
    (tmp_path / "a_folder.py").mkdir()
    spec = tmp_path / "sweep.yaml"
    spec.write_text(f"name: t\njob: '{job}'\nrobot: seed\nruns: 1\nmetrics: [a]\n")
    with pytest.raises(ExperimentError, match=message):
        load_spec(str(spec))


def test_a_cluster_that_fails_to_start_is_retried_once_then_one_clear_error(tmp_path, user_spec, monkeypatch):
    """A worker killed while the cluster started was an internal error ("Nanny failed to start", issue 43)."""
    from cdpr_drake.experiments import runner

    class _Cluster:
        def close(self):
            pass

    starts = []

    def flaky(workers, host, dashboard_port):
        starts.append(1)
        time.sleep(0.2)
        raise RuntimeError("Nanny failed to start")

    monkeypatch.setattr(runner, "local_cluster", flaky)
    with pytest.raises(ExperimentError, match=r"the local Dask cluster did not start \(2 tries; last: .*Nanny"):
        run_sweep(user_spec(), str(tmp_path / "out"), workers=2)
    assert len(starts) == 2
    kept = ResultStore.open(str(tmp_path / "out"), user_spec()).finished()
    assert kept  # the runs this process did while the cluster tried to start are kept

    def once(workers, host, dashboard_port):
        starts.append(1)
        if len(starts) == 3:
            raise RuntimeError("Nanny failed to start")
        return _Cluster()

    monkeypatch.setattr(runner, "local_cluster", once)
    cluster, left = runner._start_cluster_running(user_spec(), [], 2, lambda row: None, "127.0.0.1", 0)
    assert isinstance(cluster, _Cluster) and len(starts) == 4 and left == []  # the second try started it


@pytest.mark.subprocess
def test_a_local_cluster_left_without_workers_ends_the_sweep_as_lost_not_hung(tmp_path, monkeypatch):
    """Its workers all gone (a half-installed package at their start, the kernel's out-of-memory killer), a
    local cluster never gets one back: the sweep waited for ever (found when a suite run hung)."""
    from cdpr_drake.experiments import runner

    (tmp_path / "slow.py").write_text(
        "import time\n\ndef study(robot, params, seed):\n    time.sleep(0.3)\n    return {'y': 1.0}\n"
    )
    spec = spec_from_dict(
        {"name": "slow", "job": "slow.py:study", "vary": {"x": list(range(400))}, "metrics": ["y"]},
        folder=str(tmp_path),
    )
    clusters = []
    start = runner.local_cluster

    def kept(*args, **kwargs):
        clusters.append(start(*args, **kwargs))
        return clusters[-1]

    def progress(fraction, note):  # the first row from the cluster's workers: take them all away
        if clusters and clusters[0].workers:
            clusters[0].scale(0)

    monkeypatch.setattr(runner, "local_cluster", kept)
    monkeypatch.setattr(runner, "WORKERLESS_SECONDS", 2.0)
    t0 = time.monotonic()
    outcome = run_sweep(spec, str(tmp_path / "out"), workers=2, progress=progress, announce=lambda s: None)
    assert "lost all its workers" in (outcome.lost or "") and not outcome.complete
    assert 0 < outcome.table.num_rows < 400 and time.monotonic() - t0 < 100  # 400 runs alone take 120 s
    again = run_sweep(spec, str(tmp_path / "out"), workers=1)  # the same command resumes, serially here
    assert again.complete and again.skipped == outcome.table.num_rows

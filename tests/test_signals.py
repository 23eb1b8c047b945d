"""Ctrl-C, SIGTERM and Meshcat serving, on a real ``cdpr-drake`` process."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import urllib.request
from urllib.parse import urlparse

import pytest
from conftest import listening_sockets, only_loopback

pytestmark = [pytest.mark.subprocess, pytest.mark.slow]  # each test runs the command line and signals it

ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


def _start(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "cdpr_drake", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )


def _wait_for(proc: subprocess.Popen, prefix: str, timeout: float = 120.0) -> str:
    t0 = time.time()
    assert proc.stdout is not None
    while time.time() - t0 < timeout:
        line = proc.stdout.readline()
        if line.startswith(prefix):
            return line
        if not line and proc.poll() is not None:
            break
    proc.kill()
    pytest.fail(f"no line starting {prefix!r}: {proc.stderr.read() if proc.stderr else ''}")


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_an_interrupted_simulation_keeps_its_logs_and_says_so(tmp_path, sig, code):
    moves = tmp_path / "long.yaml"
    moves.write_text("space: task\nwaypoints:\n  - {xyz: [0, 0, 0.15]}\n  - {xyz: [0.05, 0, 0.15], duration: 120}\n")
    out = tmp_path / "out"
    (tmp_path / "out").mkdir()
    (out / "metrics.json").write_text('{"interrupted": false, "stale": true}')
    proc = _start(["simulate", "--waypoints", str(moves), "--meshcat", "--out", str(out)])
    _wait_for(proc, "Meshcat: open")
    time.sleep(3.0)  # into the run
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == code, stderr
    assert "INTERRUPTED" in stdout and "Meshcat is serving" not in stdout
    assert f"the earlier complete set in {out} is kept" in stdout
    assert json.loads((out / "metrics.json").read_text()) == {"interrupted": False, "stale": True}  # kept
    partial = out / "interrupted"
    metrics = json.loads((partial / "metrics.json").read_text())
    assert metrics["interrupted"] is True and "stale" not in metrics
    assert 0 < metrics["sim_seconds"] < 120
    for name in ("recording.html", "tensions.png", "diagram.dot"):
        assert (partial / name).exists() and not (out / name).exists()


def test_an_interrupted_build_reports_what_was_laid(tmp_path):
    plan = tmp_path / "wall.yaml"
    plan.write_text(
        "name: wall\nbrick: {length: 0.040, width: 0.019, height: 0.012}\nmortar_joint: 0.002\n"
        "supply: [0.19, 0.0]\nlayers: 2\nwalls:\n  - {points: [[-0.1, 0.0], [0.1, 0.0]]}\n"
    )
    out = tmp_path / "build"
    proc = _start(["build", "--plan", str(plan), "--out", str(out)])
    _wait_for(proc, "simulating the build")
    time.sleep(2.0)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=180)
    assert proc.returncode == 143, stderr
    report = json.loads((out / "build_report.json").read_text())
    assert report["interrupted"] is True and report["bricks_placed"] < report["bricks_planned"]
    assert f"laid {report['bricks_placed']} of the {report['bricks_planned']} planned bricks" in stdout
    assert report["mortar_laid_m"] <= report["mortar_length_m"]


@pytest.mark.parametrize("host, bound", [(None, "127.0.0.1"), ("127.0.0.2", "127.0.0.2")])
def test_meshcat_keeps_serving_until_ctrl_c_and_only_then_prints_its_url(tmp_path, host, bound):
    """Meshcat listens on this machine only unless --host says where, and the URL printed is the bound one."""
    moves = tmp_path / "short.yaml"
    moves.write_text("space: task\nwaypoints:\n  - {xyz: [0, 0, 0.15]}\n  - {xyz: [0.01, 0, 0.15], duration: 0.2}\n")
    where = ["--host", host] if host else []
    proc = _start(["simulate", "--waypoints", str(moves), "--meshcat", *where, "--out", str(tmp_path / "o")])
    line = _wait_for(proc, "Meshcat is serving the scene at")
    url = line.split(" at ")[1].split(";")[0]
    time.sleep(0.5)
    with urllib.request.urlopen(url, timeout=10) as page:
        assert page.status == 200
    sockets = listening_sockets(proc.pid)
    assert sockets and only_loopback(sockets) and {address for address, _ in sockets} == {bound}, sockets
    assert urlparse(url).port in {port for _, port in sockets} and urlparse(url).hostname in (bound, "localhost")
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130  # stopped by Ctrl-C, as every command a signal stops
    assert "listening for connections" not in stderr


# The command's start with one import held for 3 s once it begins: the signal then comes inside that import
# whatever this machine's speed (a fixed delay after the process starts found `info` already done here once
# numba's cache was warm).
_HELD_START = """
import sys, time
from importlib.abc import MetaPathFinder
HELD = sys.argv[1]
class _Hold(MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == HELD:
            sys.meta_path.remove(self)
            print("importing " + name, flush=True)
            time.sleep(3.0)
        return None
sys.meta_path.insert(0, _Hold())
sys.argv = ["cdpr-drake", "info"]
from cdpr_drake.__main__ import main
sys.exit(main())
"""


@pytest.mark.parametrize(
    "sig, code, module",
    [(signal.SIGINT, 130, "pydrake.common"), (signal.SIGHUP, 129, "cdpr_drake.cli"), (signal.SIGTERM, 143, "numba")],
)
def test_a_signal_while_the_command_starts_is_one_line_and_128_plus_n(sig, code, module):
    """The handlers are in before numba and Drake are imported (~3 s): no traceback, no silent death."""
    proc = subprocess.Popen(
        [sys.executable, "-c", _HELD_START, module],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    _wait_for(proc, f"importing {module}")
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == code, stderr
    assert stderr.strip() == f"error: interrupted ({signal.Signals(sig).name}) while starting; nothing was done"
    assert stdout == ""


def test_an_error_a_signal_caused_in_a_binding_is_the_signal(monkeypatch):
    """A signal during pybind11's argument conversion surfaces as TypeError ("incompatible function
    arguments", seen in teleop); after a signal, the command reports the signal, not an internal error."""
    from cdpr_drake import cli
    from cdpr_drake.common import interrupts

    def command(args):
        interrupts._received.append(int(signal.SIGINT))  # what the handler records when the signal comes
        raise TypeError("set_value(): incompatible function arguments")

    monkeypatch.setattr(interrupts, "_received", [])  # this process's record, put back after the test
    monkeypatch.setitem(cli._COMMANDS, "info", command)
    assert cli.main(["info"]) == 130
    assert interrupts.received() is None  # forgotten: a later error in this session is not the signal's
    assert not interrupts.caused(TypeError("no signal came")) and interrupts.caused(KeyboardInterrupt())


def test_no_meshcat_url_without_a_server_that_outlives_the_command(tmp_path):
    moves = tmp_path / "short.yaml"
    moves.write_text("space: task\nwaypoints:\n  - {xyz: [0, 0, 0.15]}\n  - {xyz: [0.01, 0, 0.15], duration: 0.2}\n")
    result = subprocess.run(
        [sys.executable, "-m", "cdpr_drake", "simulate", "--waypoints", str(moves), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert "http://" not in result.stdout + result.stderr and "Meshcat listening" not in result.stderr


def test_a_system_exit_inside_a_command_is_one_error_line_not_a_silent_exit(monkeypatch, capsys):
    """A library's sys.exit inside a command (the outside test saw exit 1 with only Drake's stderr) is
    reported as the internal error it is."""
    from cdpr_drake import cli

    def command(args):
        raise SystemExit(1)

    monkeypatch.setitem(cli._COMMANDS, "info", command)
    assert cli.main(["info"]) == 3
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: internal error (SystemExit: 1)") and len(err.splitlines()) == 1


LONG_COMMANDS = [["workspace", "--resolution", "150"], ["calibrate", "--simulate", "--poses", "20000"]]
"""Each runs far past the signal at 6 s (measured on a quiet 2-core machine: the workspace 82 s, the
calibration 41 s). With 2000 poses the calibration took 6.3 s, so the signal could land in the
interpreter's exit, after Python had put the default handlers back, and the process died by it (-2):
a flake seen in a clean clone's make test."""


@pytest.mark.parametrize("args", LONG_COMMANDS)
def test_a_long_command_ends_within_seconds_of_ctrl_c(tmp_path, args):
    proc = _start([*args, "--out", str(tmp_path / "out")])
    time.sleep(6.0)  # past the imports, inside the compiled work
    assert proc.poll() is None, "the command ended before it could be interrupted"
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert time.monotonic() - t0 < 5.0
    assert stderr.strip().splitlines()[-1].startswith("error: interrupted (SIGINT)")

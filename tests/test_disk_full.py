"""Nothing lost on a full disk: a run's result set replaces an earlier one only whole (issue 26)."""

from __future__ import annotations

import errno
import os

import pytest

from cdpr_drake.common.errors import OutputError
from cdpr_drake.common.files import staged_results, write_text_atomic

WAYPOINTS = os.path.join(
    os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples", "waypoints_paper.yaml"
)


def _files(folder):
    return {name: open(os.path.join(folder, name), "rb").read() for name in sorted(os.listdir(folder))}


def test_a_complete_set_replaces_the_old_one_marker_last_and_a_failed_one_leaves_it_whole(tmp_path):
    out = str(tmp_path / "out")
    with staged_results(out, "metrics.json") as staging:
        write_text_atomic(os.path.join(staging, "plot.png"), "old plot")
        write_text_atomic(os.path.join(staging, "metrics.json"), "old metrics")
    assert _files(out) == {"metrics.json": b"old metrics", "plot.png": b"old plot"}
    with pytest.raises(OutputError, match=r"could not write .*plot\.png: no space left on device"):
        with staged_results(out, "metrics.json") as staging:
            write_text_atomic(os.path.join(staging, "metrics.json"), "new metrics")
            raise OSError(errno.ENOSPC, "No space left on device", os.path.join(staging, "plot.png"))
    assert _files(out) == {"metrics.json": b"old metrics", "plot.png": b"old plot"}  # whole, no staging left
    with pytest.raises(KeyboardInterrupt):
        with staged_results(out, "metrics.json") as staging:
            write_text_atomic(os.path.join(staging, "metrics.json"), "interrupted")
            raise KeyboardInterrupt
    assert _files(out) == {"metrics.json": b"old metrics", "plot.png": b"old plot"}
    with staged_results(out, "metrics.json") as staging:
        write_text_atomic(os.path.join(staging, "plot.png"), "new plot")
        write_text_atomic(os.path.join(staging, "metrics.json"), "new metrics")
    assert _files(out) == {"metrics.json": b"new metrics", "plot.png": b"new plot"}


@pytest.mark.slow
def test_a_full_disk_during_simulate_keeps_the_earlier_result_and_says_so_in_one_line(tmp_path, monkeypatch, capsys):
    from cdpr_drake import cli
    from cdpr_drake.jobs import simulate as job

    out = str(tmp_path / "sim")
    assert cli.main(["simulate", "--out", out]) == 0
    before = _files(out)
    assert "metrics.json" in before and "recording.html" in before

    def full_disk(log, robot, folder, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", os.path.join(folder, "tensions.png"))

    monkeypatch.setattr(job.plots, "simulation_figures", full_disk)
    capsys.readouterr()
    assert cli.main(["simulate", "--out", out]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: could not write ") and err.rstrip().endswith("tensions.png: no space left on device")
    assert len(err.strip().splitlines()) == 1
    assert _files(out) == before  # the earlier, complete result, untouched


def test_a_disk_full_write_anywhere_is_one_error_line_not_an_internal_error(tmp_path, monkeypatch, capsys):
    from cdpr_drake import cli

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "ws" / "summary.json"))

    monkeypatch.setitem(cli._COMMANDS, "workspace", lambda args: full())
    assert cli.main(["workspace", "--out", str(tmp_path / "ws")]) == 2
    assert "could not write" in capsys.readouterr().err


@pytest.mark.parametrize(
    "command, args, module, function",
    [
        ("trajectory", ["--waypoints", WAYPOINTS], "cdpr_drake.jobs.trajectory", "plots.time_series"),
        ("workspace", ["--resolution", "6"], "cdpr_drake.jobs.workspace", "plots.workspace_3d"),
        ("calibrate", ["--simulate", "--poses", "24"], "cdpr_drake.jobs.calibrate", "write_text_atomic"),
    ],
)
def test_a_full_disk_in_a_rerun_of_each_writing_command_keeps_the_earlier_set(
    tmp_path, monkeypatch, capsys, command, args, module, function
):
    import importlib

    from cdpr_drake import cli

    out = str(tmp_path / command)
    assert cli.main([command, *args, "--out", out]) == 0
    before = _files(out)
    assert len(before) >= 2

    def full_disk(*a, **kw):
        raise OSError(errno.ENOSPC, "No space left on device", os.path.join(out, "half-written"))

    target = importlib.import_module(module)
    owner, _, name = function.rpartition(".")
    monkeypatch.setattr(getattr(target, owner) if owner else target, name, full_disk)
    capsys.readouterr()
    assert cli.main([command, *args, "--out", out]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: could not write ") and err.endswith("no space left on device"), err
    assert _files(out) == before  # the earlier, complete set, untouched, and no staging folder left

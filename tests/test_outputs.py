"""Outputs never replace what is not ours, a result folder is locked while written, an interrupted re-run
keeps the earlier complete set (issue 43, item 1)."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import textwrap

import pytest

from cdpr_drake import cli
from cdpr_drake.common.errors import OutputError
from cdpr_drake.common.files import (
    LOCK_NAME,
    PARTIAL_FOLDER,
    check_output_file,
    lock_folder,
    release_folders,
    staged_results,
    write_json_atomic,
    write_text_atomic,
)


def _special_files(tmp_path):
    """A FIFO, a symbolic link to a file, a dangling link and a socket, each where an output goes."""
    fifo = tmp_path / "p.sdf"
    os.mkfifo(fifo)
    target = tmp_path / "target.sdf"
    target.write_text("the target")
    link = tmp_path / "link.sdf"
    link.symlink_to(target)
    dangling = tmp_path / "dangling.sdf"
    dangling.symlink_to(tmp_path / "nowhere.sdf")
    sock_path = tmp_path / "s.sdf"
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(sock_path))
    return sock, {"a FIFO": fifo, "a symbolic link": link, "a dangling link": dangling, "a socket": sock_path}


def test_a_special_file_at_an_output_path_is_refused_and_left_as_it_was(tmp_path, capsys):
    sock, paths = _special_files(tmp_path)
    try:
        for what, path in paths.items():
            kind = "a symbolic link" if "link" in what else what
            before = os.lstat(path)
            with pytest.raises(OutputError, match=f"is {kind}, not a regular file; not replaced"):
                write_text_atomic(str(path), "new")
            assert cli.main(["export", "--out", str(path)]) == 2
            err = capsys.readouterr().err
            assert err.startswith("error: ") and f"is {kind}" in err and err.count("\n") == 1
            after = os.lstat(path)
            assert (after.st_mode, after.st_ino) == (before.st_mode, before.st_ino)
        assert (tmp_path / "target.sdf").read_text() == "the target"
    finally:
        sock.close()


@pytest.mark.parametrize("path", ["/dev/null", "/dev/full", "/proc/x", "/sys/x.sdf", "/dev/shm/robot.sdf"])
def test_nothing_under_the_system_trees_is_written(path):
    with pytest.raises(OutputError, match="outputs are never written there|not a regular file"):
        check_output_file(path)
    with pytest.raises(OutputError):
        write_text_atomic(path, "x")


def test_a_name_too_long_for_the_file_system_is_one_error(tmp_path, capsys):
    name = str(tmp_path / ("é" * 130 + ".sdf"))  # 264 bytes, 134 characters
    assert cli.main(["export", "--out", name]) == 2
    assert "a file name of over 255 bytes" in capsys.readouterr().err


def test_a_folder_holding_a_link_where_a_result_goes_keeps_the_earlier_set(tmp_path):
    out = tmp_path / "out"
    with staged_results(str(out), "metrics.json") as staging:
        write_text_atomic(os.path.join(staging, "plot.png"), "old plot")
        write_json_atomic(os.path.join(staging, "metrics.json"), {"interrupted": False})
    (tmp_path / "elsewhere").write_text("not ours")
    os.remove(out / "plot.png")
    (out / "plot.png").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(OutputError, match="plot.png: is a symbolic link"):
        with staged_results(str(out), "metrics.json") as staging:
            write_text_atomic(os.path.join(staging, "plot.png"), "new plot")
            write_json_atomic(os.path.join(staging, "metrics.json"), {"interrupted": False})
    assert os.path.islink(out / "plot.png") and (tmp_path / "elsewhere").read_text() == "not ours"
    assert json.loads((out / "metrics.json").read_text()) == {"interrupted": False}


def _write_set(out, plot, interrupted):
    with staged_results(str(out), "metrics.json") as staging:
        write_text_atomic(os.path.join(staging, "plot.png"), plot)
        staging.partial = interrupted
        write_json_atomic(os.path.join(staging, "metrics.json"), {"interrupted": interrupted, "plot": plot})
    return staging.folder


def test_an_interrupted_set_goes_beside_a_complete_one_and_over_a_partial_one(tmp_path):
    out = tmp_path / "out"
    assert _write_set(out, "first, partial", True) == str(out)  # nothing to keep: it goes in place
    assert _write_set(out, "complete", False) == str(out)
    assert _write_set(out, "interrupted re-run", True) == str(out / PARTIAL_FOLDER)
    assert json.loads((out / "metrics.json").read_text())["plot"] == "complete"
    assert (out / "plot.png").read_text() == "complete"
    assert json.loads((out / PARTIAL_FOLDER / "metrics.json").read_text()) == {
        "interrupted": True,
        "plot": "interrupted re-run",
    }
    assert _write_set(out, "another interrupted one", True) == str(out / PARTIAL_FOLDER)
    assert (out / PARTIAL_FOLDER / "plot.png").read_text() == "another interrupted one"
    assert _write_set(out, "complete again", False) == str(out)
    assert (out / "plot.png").read_text() == "complete again"


HOLD = textwrap.dedent(
    """
    import sys, time
    from cdpr_drake.common.files import lock_folder
    lock_folder(sys.argv[1])
    print("locked", flush=True)
    time.sleep(60)
    """
)


@pytest.mark.subprocess
def test_a_second_run_into_a_locked_folder_is_refused_naming_the_first_runs_pid(tmp_path, capsys):
    out = tmp_path / "out"
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(OutputError, match=f"another run \\(PID {holder.pid}\\) is writing into this folder"):
            lock_folder(str(out))
        assert cli.main(["workspace", "--out", str(out)]) == 2
        assert f"PID {holder.pid}" in capsys.readouterr().err
    finally:
        holder.kill()
        holder.wait()
    assert lock_folder(str(out))  # the kernel dropped the killed run's lock: no stale lock
    release_folders(str(out))
    assert not (out / LOCK_NAME).exists()


def test_a_lock_is_taken_once_per_process_and_a_folder_it_made_is_removed_when_left_empty(tmp_path):
    out = tmp_path / "made"
    assert lock_folder(str(out)) and not lock_folder(str(out))
    assert (out / LOCK_NAME).read_text().strip() == str(os.getpid())
    release_folders(str(out))
    assert not out.exists()


def test_a_dangling_link_as_the_output_folder_is_one_error(tmp_path, capsys):
    link = tmp_path / "results"
    link.symlink_to(tmp_path / "nowhere")
    assert cli.main(["workspace", "--resolution", "4", "--out", str(link)]) == 2
    assert "is a symbolic link to nothing" in capsys.readouterr().err
    assert os.path.islink(link) and not (tmp_path / "nowhere").exists()


def test_the_folders_a_lock_made_are_removed_when_nothing_was_written(tmp_path):
    out = tmp_path / "results" / "run"
    assert lock_folder(str(out))
    release_folders(str(out))
    assert not (tmp_path / "results").exists() and tmp_path.exists()


def test_a_file_where_a_result_folder_goes_is_one_error_in_the_library_too(tmp_path):
    path = tmp_path / "results"
    path.write_text("a file")
    with pytest.raises(OutputError, match="is a file, not a folder"):
        with staged_results(str(path), "metrics.json"):
            pass
    assert path.read_text() == "a file"

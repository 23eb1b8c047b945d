"""File output: atomic (a reader never sees a half-written file), never over what is not ours.

Every output path is checked before anything is written: a regular file or a folder, or nothing there.
A symbolic link, a FIFO, a device or a socket is refused, and nothing under /dev, /proc or /sys is
written or renamed over. A result folder is locked while a run writes into it (a second run into it is
refused, naming the first run's PID), and an interrupted run's set goes beside an earlier complete set,
into its ``interrupted/`` folder, rather than in its place.
"""

from __future__ import annotations

import atexit
import errno
import fcntl
import json
import math
import os
import shutil
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from cdpr_drake.common.errors import OutputError


def write_text_atomic(path: str, text: str) -> None:
    """Writes ``text`` to ``path`` through a temporary file and a rename."""
    write_bytes_atomic(path, text.encode("utf-8"))


SYSTEM_TREES = ("/dev", "/proc", "/sys")
"""Folders holding the machine's devices and kernel state: no output is ever written or renamed there."""

MAX_NAME_BYTES = 255
"""The longest file name (bytes) Linux file systems hold."""


def check_replaceable(path: str) -> None:
    """Refuses (OutputError) to write ``path`` unless nothing is there or it is a regular file.

    A symbolic link (its target would be left alone and the link replaced), a FIFO, a device or a socket
    is refused, as is any path under /dev, /proc or /sys or a name longer than the file system holds.
    """
    _check_name(path)
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    except OSError as e:
        raise OutputError(f"{path}: cannot be checked ({e.strerror or type(e).__name__})") from None
    if not stat.S_ISREG(mode):
        raise OutputError(f"{path}: is {_kind(mode)}, not a regular file; not replaced (give another name)")


def _check_name(path: str) -> None:
    """Refuses a path under the system trees, or with a name the file system cannot hold."""
    for part in path.split(os.sep):
        if len(os.fsencode(part)) > MAX_NAME_BYTES:
            raise OutputError(f"{part[:40]}...: a file name of over {MAX_NAME_BYTES} bytes; give a shorter one")
    real = os.path.realpath(path)
    for tree in SYSTEM_TREES:
        if real == tree or real.startswith(tree + os.sep):
            raise OutputError(f"{path}: lies under {tree}, the system's; outputs are never written there")


def _kind(mode: int) -> str:
    if stat.S_ISLNK(mode):
        return "a symbolic link"
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISREG(mode):
        return "a file"
    return "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "a special file"


def write_bytes_atomic(path: str, data: bytes) -> None:
    """Writes ``data`` to ``path`` through a temporary file in the same folder and a rename.

    ``path`` is checked first and again just before the rename (:func:`check_replaceable`).
    """
    check_replaceable(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=os.path.basename(path))
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, file_mode())  # mkstemp makes 0600; give the usual permissions
        check_replaceable(path)  # a FIFO or a link made meanwhile is not renamed over either
        os.replace(tmp, path)
    except BaseException as e:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(e, OSError) and not isinstance(e, OutputError):
            raise write_error(path, e) from None
        raise


def write_error(path: str, e: OSError) -> OutputError:
    """The project's error for a file that could not be written: "could not write PATH: REASON"."""
    reason = "no space left on device" if e.errno == errno.ENOSPC else (e.strerror or type(e).__name__)
    return OutputError(f"could not write {path}: {reason}")


class StagedSet(str):
    """The staging folder's path (a str, as os.path.join takes it) and what became of the set.

    ``partial``: the writer sets it True when the set is an interrupted run's. ``folder``: where the set
    went once the block ended (``out``, or ``out/interrupted`` beside an earlier complete set).
    """

    partial: bool = False
    folder: str = ""


PARTIAL_FOLDER = "interrupted"
"""The folder inside a result folder that takes an interrupted run's set when a complete one is there."""


@contextmanager
def staged_results(out: str, marker: str) -> Iterator[StagedSet]:
    """A folder to write a run's result set into; the set replaces ``out``'s only once it is complete.

    Yields a staging folder inside ``out`` (made if need be), while ``out`` is locked
    (:func:`lock_folder`). When the block ends without an exception, the old ``marker`` (the file whose
    presence says a set is complete, e.g. metrics.json) is removed, the new files are renamed into
    ``out`` (renames need no space), and the new marker comes last. A set the writer marks ``partial``
    (an interrupted run) goes into ``out/interrupted`` instead when ``out`` holds a complete set, so a
    re-run stopped by Ctrl-C never costs the earlier result. When the block raises (a full disk, an
    error), the staging folder is removed and ``out`` keeps the earlier result whole. Every file the set
    would replace is checked first (:func:`check_replaceable`): a link or a FIFO there refuses the set
    before anything is renamed. A write error becomes "could not write FILE: REASON" (:func:`write_error`).
    """
    _check_name(out)
    if os.path.islink(out) and not os.path.exists(out):
        raise OutputError(f"{out}: is a symbolic link to nothing; not a folder to write into")
    if os.path.exists(out) and not os.path.isdir(out):
        raise OutputError(f"{out}: is {_kind(os.stat(out).st_mode)}, not a folder; give a folder for the results")
    os.makedirs(out, exist_ok=True)
    locked_here = lock_folder(out)
    staging = StagedSet(tempfile.mkdtemp(dir=out, prefix=".staging-"))
    try:
        try:
            yield staging
        except OSError as e:
            if isinstance(e, OutputError):
                raise
            raise write_error(e.filename or staging, e) from None
        target = out
        if staging.partial and _holds_complete_set(out, marker):
            target = os.path.join(out, PARTIAL_FOLDER)
            check_replaceable_folder(target)
            os.makedirs(target, exist_ok=True)
        names = sorted(os.listdir(staging), key=lambda name: name == marker)  # the marker last
        for name in names:
            if not os.path.isdir(os.path.join(staging, name)):
                check_replaceable(os.path.join(target, name))
        old_marker = os.path.join(target, marker)
        if marker in names and os.path.exists(old_marker):
            os.remove(old_marker)
        for name in names:
            os.replace(os.path.join(staging, name), os.path.join(target, name))
        staging.folder = target
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        if locked_here:
            release_folders(out)


def _holds_complete_set(out: str, marker: str) -> bool:
    """True when ``out``'s marker is there and does not say its set was interrupted (an unreadable one
    counts as complete: it is kept)."""
    path = os.path.join(out, marker)
    if not os.path.isfile(path):
        return False
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f).get("interrupted") is not True
    except (OSError, ValueError, AttributeError):
        return True


def check_replaceable_folder(path: str) -> None:
    """Refuses a folder path that is a link, a file or a special file (nothing there is fine)."""
    _check_name(path)
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    if not stat.S_ISDIR(mode):
        raise OutputError(f"{path}: is {_kind(mode)}, not a folder; not written into")


# ------------------------------------------------------------------- locks
LOCK_NAME = ".cdpr-drake.lock"
"""The file inside a result folder that a writing run holds locked (flock) and that names its PID."""

_held: dict[str, tuple[int, str | None]] = {}  # folder (real path) -> (lock fd, the topmost folder the lock made)


def lock_folder(path: str) -> bool:
    """Locks the result folder ``path`` for this process until it exits; a second run is refused.

    The lock is an ``flock`` on ``path/.cdpr-drake.lock``, which holds the PID: the kernel drops it when
    the process ends, however it ends, so a killed run leaves no stale lock. Taking it again in the same
    process does nothing. Raises OutputError naming the other run's PID when another process holds it.
    A folder this call had to make is removed at release if nothing was written into it. Returns True
    when this call took the lock (False: the process held it already).
    """
    real = os.path.realpath(path)
    if real in _held:
        return False
    made = None  # the topmost of the folders made here (results/ of results/simulate), or None
    top = os.path.abspath(path)
    while not os.path.exists(top):
        made, top = top, os.path.dirname(top)
    os.makedirs(path, exist_ok=True)
    lock = os.path.join(path, LOCK_NAME)
    check_replaceable(lock)
    for _ in range(10):  # the holder may unlink the file between our open and our flock: open it again
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, file_mode())
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = os.read(fd, 32).decode("ascii", "replace").strip() or "unknown"
            os.close(fd)
            raise OutputError(
                f"{path}: another run (PID {pid}) is writing into this folder; wait for it or give another --out"
            ) from None
        try:
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    else:
        raise OutputError(f"{path}: its lock file keeps changing; is another run starting?")
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    _held[real] = (fd, made)
    return True


def claim_output_folder(path: str) -> str:
    """:func:`check_output_folder`, then :func:`lock_folder` for the rest of the process: the command
    line's check before any work, so a second run into the same ``--out`` is refused at once."""
    check_output_folder(path)
    lock_folder(path)
    return path


def release_folders(*paths: str) -> None:
    """Unlocks the folders ``paths`` (default: every folder this process locked; at exit) and removes
    those the lock made that stayed empty."""
    wanted = {os.path.realpath(p) for p in paths} if paths else set(_held)
    for real, (fd, made) in list(_held.items()):
        if real not in wanted:
            continue
        try:
            os.unlink(os.path.join(real, LOCK_NAME))
        except OSError:
            pass
        os.close(fd)
        folder = real
        while made is not None:  # the folders the lock made, innermost first, while they are empty
            try:
                os.rmdir(folder)
            except OSError:
                break  # not empty: results were written
            if os.path.realpath(folder) == os.path.realpath(made):
                break
            folder = os.path.dirname(folder)
        del _held[real]


atexit.register(release_folders)


def write_json_atomic(path: str, data: Any) -> None:
    """Writes ``data`` as indented, strict JSON, atomically.

    NaN and infinities are not JSON: they are written as ``null`` (each
    writer's documentation says what null means for its fields).
    """
    write_text_atomic(path, json.dumps(finite_or_none(data), indent=2, allow_nan=False) + "\n")


def finite_or_none(data: Any) -> Any:
    """``data`` with every NaN or infinite float (numpy's included) replaced by None, recursively."""
    if isinstance(data, dict):
        return {k: finite_or_none(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [finite_or_none(v) for v in data]
    if isinstance(data, np.ndarray):
        return finite_or_none(data.tolist())
    if isinstance(data, np.bool_):
        return bool(data)
    if isinstance(data, np.integer):
        return int(data)
    if isinstance(data, float | np.floating):
        return float(data) if math.isfinite(data) else None
    return data


def check_output_folder(path: str) -> str:
    """Makes sure ``path`` is a writable folder, or can be made one, before any work; returns it.

    Nothing is created: a folder that does not exist yet is made by the first
    file written into it. Raises OutputError naming the path and what is wrong:
    a file is in the way, or the folder (or the nearest existing parent) cannot
    be written.
    """
    if not path:
        raise OutputError("--out: an empty folder name")
    _check_name(path)
    if os.path.islink(path) and not os.path.exists(path):
        raise OutputError(f"{path}: is a symbolic link to nothing; not a folder to write into")
    existing = os.path.abspath(path)
    while not os.path.exists(existing):
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        kind = _kind(os.stat(existing).st_mode)
        where = f"is {kind}" if existing == os.path.abspath(path) else f"lies under {existing}, {kind}"
        raise OutputError(f"{path}: {where}, not a folder; give --out a folder")
    if existing == os.path.abspath(path):
        try:
            fd, probe = tempfile.mkstemp(dir=path, prefix=".tmp-probe-")
            os.close(fd)
            os.unlink(probe)
        except OSError as e:
            raise OutputError(f"{path}: cannot write there ({e.strerror or type(e).__name__})") from None
    elif not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f"{path}: cannot be made: {existing} is not writable")
    return path


def check_output_file(path: str) -> str:
    """Makes sure the file ``path`` can be written (its folder exists or can be made, and is writable)."""
    if not path:
        raise OutputError("--out: an empty file name; give a file name such as robot.sdf")
    if path.endswith(os.sep) or os.path.isdir(path):
        raise OutputError(f"{path or '--out'}: is a folder; give --out a file name such as robot.sdf")
    check_replaceable(path)
    check_output_folder(os.path.dirname(os.path.abspath(path)))
    if os.path.exists(path) and not os.access(path, os.W_OK):
        raise OutputError(f"{path}: exists and is read-only")
    return path


def file_mode() -> int:
    """The permissions a plain new file gets under the process's umask (mkstemp's are 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask

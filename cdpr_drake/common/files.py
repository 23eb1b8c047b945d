"""Atomic file output: a reader never sees a half-written file."""

from __future__ import annotations

import errno
import json
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from cdpr_drake.common.errors import OutputError


def write_text_atomic(path: str, text: str) -> None:
    """Writes ``text`` to ``path`` through a temporary file and a rename."""
    write_bytes_atomic(path, text.encode("utf-8"))


def write_bytes_atomic(path: str, data: bytes) -> None:
    """Writes ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=os.path.basename(path))
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, file_mode())  # mkstemp makes 0600; give the usual permissions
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


@contextmanager
def staged_results(out: str, marker: str) -> Iterator[str]:
    """A folder to write a run's result set into; the set replaces ``out``'s only once it is complete.

    Yields a staging folder inside ``out`` (made if need be). When the block ends without an exception,
    the old ``marker`` (the file whose presence says a set is complete, e.g. metrics.json) is removed, the
    new files are renamed into ``out`` (renames need no space), and the new marker comes last. When the
    block raises (a full disk, an error, Ctrl-C), the staging folder is removed and ``out`` keeps the
    earlier result whole. A write error becomes "could not write FILE: REASON" (:func:`write_error`).
    """
    os.makedirs(out, exist_ok=True)
    staging = tempfile.mkdtemp(dir=out, prefix=".staging-")
    try:
        try:
            yield staging
        except OSError as e:
            if isinstance(e, OutputError):
                raise
            raise write_error(e.filename or staging, e) from None
        names = sorted(os.listdir(staging), key=lambda name: name == marker)  # the marker last
        old_marker = os.path.join(out, marker)
        if marker in names and os.path.exists(old_marker):
            os.remove(old_marker)
        for name in names:
            os.replace(os.path.join(staging, name), os.path.join(out, name))
    finally:
        shutil.rmtree(staging, ignore_errors=True)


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
    existing = os.path.abspath(path)
    while not os.path.exists(existing):
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        where = "is a file" if existing == os.path.abspath(path) else f"lies under {existing}, a file"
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
    check_output_folder(os.path.dirname(os.path.abspath(path)))
    if os.path.exists(path) and not os.access(path, os.W_OK):
        raise OutputError(f"{path}: exists and is read-only")
    return path


def file_mode() -> int:
    """The permissions a plain new file gets under the process's umask (mkstemp's are 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask

"""A dependency-free text progress bar for the long commands (to stderr)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """``bar(fraction)`` redraws ``label [#####.....]  42%  3.1 s`` on one line.

    Quiet when the stream is not a terminal unless ``force`` is set, so logs
    and tests stay clean; ``close()`` ends the line.
    """

    def __init__(self, label: str, stream: TextIO | None = None, width: int = 30, force: bool = False) -> None:
        self._label = label
        self._stream = stream or sys.stderr
        self._width = width
        self._start = time.perf_counter()
        self._enabled = force or getattr(self._stream, "isatty", lambda: False)()
        self._last = -1.0

    def __call__(self, fraction: float, note: str = "") -> None:
        fraction = min(max(fraction, 0.0), 1.0)
        if not self._enabled or (fraction - self._last < 0.005 and fraction < 1.0):
            return
        self._last = fraction
        filled = int(round(fraction * self._width))
        elapsed = time.perf_counter() - self._start
        bar = "#" * filled + "." * (self._width - filled)
        self._stream.write(f"\r{self._label} [{bar}] {100 * fraction:3.0f}%  {elapsed:6.1f} s {note}")
        self._stream.flush()

    def close(self) -> None:
        if self._enabled:
            self(1.0)
            self._stream.write("\n")
            self._stream.flush()

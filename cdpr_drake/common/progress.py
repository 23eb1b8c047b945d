"""Progress bars for the long commands: tqdm, on stderr, only on a terminal."""

from __future__ import annotations

import sys
from typing import TextIO

from tqdm import tqdm

_STEPS = 1000


class ProgressBar:
    """``bar(fraction)`` moves a tqdm bar labelled ``label`` to ``fraction`` (0..1) of the work.

    Quiet when the stream is not a terminal unless ``force`` is set, so logs
    and tests stay clean. ``close()`` leaves the bar where the work stopped: an
    interrupted run does not show 100%.
    """

    def __init__(self, label: str, stream: TextIO | None = None, force: bool = False) -> None:
        stream = stream or sys.stderr
        enabled = force or getattr(stream, "isatty", lambda: False)()
        self._bar = tqdm(
            total=_STEPS,
            desc=label,
            file=stream,
            disable=not enabled,
            bar_format="{desc} |{bar:30}| {percentage:3.0f}% {elapsed} {postfix}",
            leave=True,
        )
        self._done = 0

    def __call__(self, fraction: float, note: str = "") -> None:
        step = int(round(min(max(fraction, 0.0), 1.0) * _STEPS))
        if step > self._done:
            self._bar.update(step - self._done)
            self._done = step
        if note:
            self._bar.set_postfix_str(note, refresh=False)

    def close(self) -> None:
        self._bar.close()

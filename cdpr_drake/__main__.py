"""``python -m cdpr_drake`` and the ``cdpr-drake`` console script.

The signal handlers go in before anything heavy is imported: numba, Drake and
the jobs take ~3 s to import, and a Ctrl-C, SIGTERM or SIGHUP in that time is
then the same one-line ``error: interrupted`` and 128 + N exit as later, not a
KeyboardInterrupt traceback or a silent death.
"""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Sequence

from cdpr_drake.common import interrupts


def main(argv: Sequence[str] | None = None) -> int:
    """Installs the signal handlers, imports the command line, runs it (see :func:`cdpr_drake.cli.main`)."""
    interrupts.install()
    try:
        # pydrake's initialisation reports a KeyboardInterrupt raised inside it on a "critical" log line of
        # its own before re-raising it: a first signal in that second is held back until it is done.
        with interrupts.deferred():
            import pydrake.common  # noqa: F401
        if interrupts.received():
            raise KeyboardInterrupt
        from cdpr_drake import cli

        status = cli.main(argv, restore_signals=False)
        interrupts.exit_on_signal()
        return status
    except (KeyboardInterrupt, Exception) as e:  # a signal inside a compiled module's import is an ImportError
        if not interrupts.caused(e):
            raise
        interrupts.note_keyboard_interrupt()
        name = signal.Signals(interrupts.received() or signal.SIGINT).name
        print(f"error: interrupted ({name}) while starting; nothing was done", file=sys.stderr, flush=True)
        # Nothing was done, so nothing is to be cleaned up: end here, so that no KeyboardInterrupt still in
        # flight in an import can reach the interpreter's exit and turn 128 + N into a death by the signal.
        os._exit(interrupts.exit_code())


if __name__ == "__main__":
    sys.exit(main())

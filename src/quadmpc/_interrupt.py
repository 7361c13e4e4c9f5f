"""Interruptions of the command line: SIGTERM handled like Ctrl-C, and the status to exit with.

:func:`install` makes SIGINT (Ctrl-C) and SIGTERM raise :class:`KeyboardInterrupt` in the
main thread, so that either one stops a run the same orderly way — the partial result is
saved, temporary files are removed — and :func:`status` gives the conventional exit status
(130 after SIGINT, 143 after SIGTERM). Once one has arrived, further ones are ignored while
the command saves and exits (SIGKILL still ends it).

This module imports nothing of quadmpc, so that the ``quadmpc`` command can install the
handlers before it loads the numerical libraries (an interruption while they load then
ends it quietly too).
"""

from __future__ import annotations

import signal
from types import FrameType

_received: list[int] = []


def _stop(signum: int, frame: FrameType | None) -> None:
    _received.append(signum)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
    raise KeyboardInterrupt


def install() -> None:
    """Make SIGINT and SIGTERM raise :class:`KeyboardInterrupt` (call in the main thread)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _stop)


def finished() -> None:
    """Ignore SIGINT and SIGTERM from now on: the command's work is done and saved.

    Called once the command returns, so that a signal arriving while the interpreter tears
    down (joining finished workers, after Python has restored the default handlers) cannot
    turn a complete run into a death by signal; the exit status stays the command's.
    """
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)


def status() -> int:
    """The exit status after an interruption: 128 + the signal's number (130 by default)."""
    return 128 + (_received[0] if _received else signal.SIGINT)

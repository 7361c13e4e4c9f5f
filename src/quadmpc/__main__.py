"""The ``quadmpc`` command and ``python -m quadmpc``.

The interruption handlers (:mod:`quadmpc._interrupt`) are installed before the command line
and its numerical libraries load, so that Ctrl-C or SIGTERM at any moment ends the command
with status 130 or 143 and no traceback; once the command has returned they are ignored,
so that one arriving while the interpreter tears down leaves the command's exit status,
and every object then alive is frozen out of the garbage collector (:func:`gc.freeze`):
the interpreter's last collections would otherwise walk the numerical libraries' objects
for 0.3–0.5 s before the process ends.
The fork server (:mod:`quadmpc._forkserver`) of a command that will start worker processes
— a local campaign's simulations, the figures of ``run``, ``compare`` and ``show`` — starts
first of all, so that it imports quadmpc at the same time as the command line.
"""

from __future__ import annotations

import gc
import sys
from collections.abc import Sequence

from quadmpc import _interrupt

_DRAWING = ("run", "compare", "show")


def early_fork_server(args: list[str]) -> Sequence[str] | None:
    """What the fork server of the command ``args`` preloads, if the command will start
    worker processes from it: a campaign on the default (local) executor, or a command that
    draws figures (without ``--no-plot``) on more than one core; else None."""
    from quadmpc import _forkserver

    if any(a in ("--help", "-h") for a in args):
        return None
    if args[:1] == ["campaign"] and not any(a.startswith("--executor") for a in args):
        return _forkserver.PRELOAD
    drawing = args[:1] and args[0] in _DRAWING and "--no-plot" not in args
    if drawing and _forkserver.worker_count() > 1:
        return _forkserver.FIGURES
    return None


def main() -> None:
    """Run the command line."""
    _interrupt.install()
    try:
        preload = early_fork_server(sys.argv[1:])
        if preload is not None:
            from quadmpc import _forkserver

            _forkserver.start(preload)  # it loads quadmpc on the other core while this one does
        from quadmpc.cli import app
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        sys.exit(_interrupt.status())
    try:
        app(prog_name="quadmpc")
    except KeyboardInterrupt:  # before a command's own handling: typer building the commands
        sys.stderr.write("interrupted\n")
        sys.exit(_interrupt.status())
    finally:
        _interrupt.finished()
        gc.freeze()


if __name__ == "__main__":
    main()

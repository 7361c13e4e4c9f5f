"""The ``quadmpc`` command and ``python -m quadmpc``.

The interruption handlers (:mod:`quadmpc._interrupt`) are installed before the command line
and its numerical libraries load, so that Ctrl-C or SIGTERM at any moment ends the command
with status 130 or 143 and no traceback; once the command has returned they are ignored,
so that one arriving while the interpreter tears down leaves the command's exit status.
A local campaign's fork server (:mod:`quadmpc._forkserver`) starts first of all, so that it
imports quadmpc at the same time as the command line.
"""

from __future__ import annotations

import sys

from quadmpc import _interrupt


def _local_campaign(args: list[str]) -> bool:
    """Whether ``args`` run a campaign on the default (local) executor."""
    return args[:1] == ["campaign"] and not any(
        a.startswith("--executor") or a in ("--help", "-h") for a in args
    )


def main() -> None:
    """Run the command line."""
    _interrupt.install()
    try:
        if _local_campaign(sys.argv[1:]):
            from quadmpc import _forkserver

            _forkserver.start()  # it loads quadmpc on the other core while this one does
        from quadmpc.cli import app
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        sys.exit(_interrupt.status())
    try:
        app(prog_name="quadmpc")
    finally:
        _interrupt.finished()


if __name__ == "__main__":
    main()

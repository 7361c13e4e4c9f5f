"""The ``quadmpc`` command and ``python -m quadmpc``.

The interruption handlers (:mod:`quadmpc._interrupt`) are installed before the command line
and its numerical libraries load, so that Ctrl-C or SIGTERM at any moment ends the command
with status 130 or 143 and no traceback; once the command has returned they are ignored,
so that one arriving while the interpreter tears down leaves the command's exit status.
"""

from __future__ import annotations

import sys

from quadmpc import _interrupt


def main() -> None:
    """Run the command line."""
    _interrupt.install()
    try:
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

"""Helper processes that end when the process they serve does, even if it is SIGKILLed.

A campaign's worker processes and its fork server (:mod:`quadmpc.io.campaign`) must not
outlive the campaign process, which may end without cleaning up (SIGKILL, a crash). The
kernel's parent-death signal does not tell them (a worker's parent is the fork server), so
:func:`follow` starts a thread that waits for the campaign process to end — on a pidfd
where the system has one (Linux), which becomes readable at once when it ends — and then
ends this process.

The fork server imports this module first of all (before the numerical libraries, which
take seconds to load): if the environment variable :data:`FOLLOW` names a process, the
import follows it and removes the variable, so that nothing forked later inherits it,
and makes the fork server's ``sys.excepthook`` quiet: a worker that cannot start because
its campaign is stopping exits without a traceback on the terminal. This module imports
nothing of quadmpc.
"""

from __future__ import annotations

import os
import select
import sys
import threading
import time

FOLLOW = "QUADMPC_FOLLOW_PID"
"""The environment variable naming the process that an importing process must follow."""


def _wait_then_exit(pid: int) -> None:
    try:
        if hasattr(os, "pidfd_open"):
            select.select([os.pidfd_open(pid)], [], [])
        else:
            while True:
                os.kill(pid, 0)
                time.sleep(1.0)
    except OSError:  # ProcessLookupError: it has ended already
        pass
    os._exit(1)


def follow(pid: int) -> None:
    """End this process as soon as the process ``pid`` ends (a daemon thread waits)."""
    threading.Thread(target=_wait_then_exit, args=(pid,), daemon=True).start()


def _quiet_start_failure(*exc_info: object) -> None:
    """The fork server's ``sys.excepthook``, inherited by the processes it forks, where it
    sees only a failure to start (the process's own run reports its errors itself)."""


if (_pid := os.environ.pop(FOLLOW, None)) is not None:
    follow(int(_pid))
    # A worker forked while its campaign stops cannot rebuild the pool's semaphores, which
    # the stopping campaign removes: its start fails and it exits. That is no news for the
    # terminal (a failed start the campaign process would see as a broken pool and report).
    sys.excepthook = _quiet_start_failure

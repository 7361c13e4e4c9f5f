"""The fork server that a local campaign's worker processes start from.

A fork server starts once, imports quadmpc (about 2.5 s), and forks each worker from
itself: workers start fast, from a clean single-threaded process, whatever threads the
campaign process runs (a progress bar, a Dask client). The fork server and its workers end
when the campaign process does, however it ends (:mod:`quadmpc._lifeline`).

This module imports nothing of quadmpc but :mod:`quadmpc._lifeline`, so that the
``quadmpc campaign`` command can :func:`start` the fork server before it loads the
numerical libraries itself: the two imports then run at the same time, on two cores.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.context
import multiprocessing.forkserver
import os
import signal
from collections.abc import Iterator
from contextlib import contextmanager

from quadmpc import _lifeline

#: What the fork server imports before it forks a worker: the lifeline first (it must
#: follow the campaign process while the rest loads), then what a worker runs, and the
#: compiled kernels it calls (:mod:`quadmpc._warmup`).
PRELOAD = ("quadmpc._lifeline", "quadmpc.io.campaign", "quadmpc._warmup")

#: Environment variables that limit numerical libraries to one thread. A worker is one
#: process per core; BLAS threads of its own only compete with the other workers (measured
#: on 2 cores: 100 runs of the example campaign, 2 workers, 15.8 s with them, 11.4 s without).
ONE_THREAD = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
_QUIET_TRACKER = "ignore::UserWarning:multiprocessing.resource_tracker"


@contextmanager
def one_thread_children() -> Iterator[None]:
    """Start processes in this block with :data:`ONE_THREAD` set (unless set already)."""
    saved = {key: os.environ.get(key) for key in ONE_THREAD}
    os.environ.update({key: value or "1" for key, value in saved.items()})
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                del os.environ[key]
            else:
                os.environ[key] = value


@contextmanager
def starting_children() -> Iterator[None]:
    """Start processes in this block single-threaded (:func:`one_thread_children`) and
    ignoring Ctrl-C from their first instruction on (Python keeps an ignored SIGINT
    ignored), so that the terminal's Ctrl-C, sent to every process of the foreground group,
    reaches only this one, which stops the others. A Ctrl-C during the block is lost: keep
    it short."""
    handler = signal.signal(signal.SIGINT, signal.SIG_IGN)
    saved = os.environ.get("PYTHONWARNINGS")
    # the resource tracker started here cleans up after a killed campaign; its warning
    # about what it cleaned is not for the terminal
    os.environ["PYTHONWARNINGS"] = ",".join(filter(None, (saved, _QUIET_TRACKER)))
    try:
        with one_thread_children():
            yield
    finally:
        signal.signal(signal.SIGINT, handler)
        if saved is None:
            del os.environ["PYTHONWARNINGS"]
        else:
            os.environ["PYTHONWARNINGS"] = saved


def start() -> multiprocessing.context.BaseContext:
    """The context workers start from: ``forkserver`` with :data:`PRELOAD`, started now
    if it is not running (idempotent), or ``spawn`` where there is no fork server."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(list(PRELOAD))
    with starting_children():
        os.environ[_lifeline.FOLLOW] = str(os.getpid())
        try:
            multiprocessing.forkserver.ensure_running()
        finally:
            del os.environ[_lifeline.FOLLOW]
    return context

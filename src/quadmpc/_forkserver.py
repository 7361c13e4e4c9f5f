"""The fork server that worker processes start from: a local campaign's simulations and
the figures that ``quadmpc run``, ``compare`` and ``show`` draw (one worker per core).

A fork server starts once, imports quadmpc (about 2.5 s), and forks each worker from
itself: workers start fast, from a clean single-threaded process, whatever threads the
parent process runs (a progress bar, a Dask client, BLAS). The fork server and its workers
end when the parent does, however it ends (:mod:`quadmpc._lifeline`). :func:`worker_pool`
is a pool of such workers.

This module imports nothing of quadmpc but :mod:`quadmpc._lifeline`, so that the command
line can :func:`start` the fork server before it loads the numerical libraries itself: the
two imports then run at the same time, on two cores.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.context
import multiprocessing.forkserver
import os
import signal
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from contextlib import contextmanager
from typing import Any

from quadmpc import _lifeline

#: What the fork server imports before it forks a worker: the lifeline first (it must
#: follow the campaign process while the rest loads), then what a worker runs, and the
#: compiled kernels it calls (:mod:`quadmpc._warmup`).
PRELOAD = ("quadmpc._lifeline", "quadmpc.io.campaign", "quadmpc._warmup")

#: What the fork server imports for workers that draw figures: the figure modules and the
#: matplotlib backends that write PNG and PDF (half a second at a first save).
FIGURES = (
    "quadmpc._lifeline",
    "quadmpc.io.files",
    "quadmpc.simulation.figures",
    "quadmpc.adrc.figures",
    "matplotlib.backends.backend_agg",
    "matplotlib.backends.backend_pdf",
)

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


def worker_count() -> int:
    """How many worker processes are worth starting: one per core this process may run
    on, or 1 where there is no fork server (a spawned worker would import quadmpc itself,
    for seconds)."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return 1
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def start(preload: Sequence[str] = PRELOAD) -> multiprocessing.context.BaseContext:
    """The context workers start from: ``forkserver`` importing ``preload``, started now
    if it is not running (idempotent: a running fork server keeps what it imported), or
    ``spawn`` where there is no fork server."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(list(preload))
    with starting_children():
        os.environ[_lifeline.FOLLOW] = str(os.getpid())
        try:
            multiprocessing.forkserver.ensure_running()
        finally:
            del os.environ[_lifeline.FOLLOW]
    return context


def _worker_start(parent: int) -> None:
    """Worker initializer: Ctrl-C and SIGTERM are the parent's to handle (it stops the
    pool), and the worker ends when the parent does, even killed by SIGKILL."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _lifeline.follow(parent)


#: Seconds to wait for the workers of a stopped pool to end.
STOP_TIMEOUT = 5.0


@contextmanager
def worker_pool(
    workers: int, preload: Sequence[str] = PRELOAD
) -> Iterator[Callable[..., Future[Any]]]:
    """A pool of ``workers`` processes forked from the fork server (:func:`start`); yields
    ``submit(fn, *args) -> Future``.

    A worker starts single-threaded (:func:`one_thread_children`) on a submission. Leaving
    the block normally waits for the submitted work; leaving it by an exception or an
    interruption terminates the workers at once (their work would be thrown away) and
    waits until they have ended, so that nothing they write outlives the block.
    """
    context = start(preload)
    pool = ProcessPoolExecutor(
        workers, mp_context=context, initializer=_worker_start, initargs=(os.getpid(),)
    )

    def submit(fn: Callable[..., Any], /, *args: Any) -> Future[Any]:
        with one_thread_children():
            return pool.submit(fn, *args)

    try:
        yield submit
    except BaseException:
        procs = list(getattr(pool, "_processes", {}).values())
        for proc in procs:
            proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            proc.join(STOP_TIMEOUT)
        raise
    else:
        pool.shutdown(wait=True)

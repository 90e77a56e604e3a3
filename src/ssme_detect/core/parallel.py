"""Many independent tasks over joblib's worker processes, with progress and a clean Ctrl-C.

A terminal's Ctrl-C goes to every process of the foreground group: to joblib's workers as
well as to the main process. A worker that gets it while it starts or works prints a
``KeyboardInterrupt`` traceback of its own, and one killed mid-task can leave its
temporary files to joblib's resource tracker, which then warns about them after the
command's last line. :func:`parallel_map` therefore starts the workers with SIGINT
blocked (a blocked signal stays blocked across ``fork`` and ``exec``): only the main
process hears Ctrl-C, and it stops the workers itself, in order. A command line that
promises one last line (:func:`quiet_resource_trackers`) also starts the resource
trackers with their standard error on the null device: what they say of a killed
worker's leftovers at their own exit, after the caller's, is joblib's housekeeping
(joblib/joblib#1091), not the user's business.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any

from ssme_detect.core.progress import track

__all__ = ["parallel_map", "quiet_resource_trackers", "start_workers_deaf_to_ctrl_c"]

_QUIET_TRACKERS = False


def quiet_resource_trackers(quiet: bool = True) -> None:
    """Start joblib's resource trackers (when :func:`parallel_map` first needs them) with
    their standard error on the null device (module notes); the command line does."""
    global _QUIET_TRACKERS
    _QUIET_TRACKERS = quiet


@contextlib.contextmanager
def _stderr_to_null(on: bool) -> Iterator[None]:
    """File descriptor 2 on the null device for the block (children started in it keep
    it); restored after."""
    if not on:
        yield
        return
    sys.stderr.flush()
    saved = os.dup(2)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(null)


def _uses_process_workers(n_jobs: int) -> int:
    """How many loky worker processes ``Parallel(n_jobs)`` would use here (0: none)."""
    from joblib._parallel_backends import LokyBackend
    from joblib.parallel import get_active_backend

    backend, _ = get_active_backend()
    if not isinstance(backend, LokyBackend):  # threads, sequential or a Dask cluster
        return 0
    n = int(backend.effective_n_jobs(n_jobs))
    return n if n > 1 else 0


def start_workers_deaf_to_ctrl_c(n_jobs: int) -> None:
    """Start joblib's ``n_jobs`` loky workers with SIGINT blocked, so that they ignore Ctrl-C.

    The workers, and the executor's threads (which start any replacement worker), are
    created while the calling thread blocks SIGINT; they keep that mask. A Ctrl-C that
    arrives meanwhile is held and raised as ``KeyboardInterrupt`` as soon as the mask is
    restored. Later ``Parallel(n_jobs)`` calls reuse these workers. Nothing is done off
    the main thread, without ``pthread_sigmask`` (Windows), or when joblib would not start
    processes (``n_jobs`` of 1, a threading or Dask backend).
    """
    if not hasattr(signal, "pthread_sigmask"):
        return
    if threading.current_thread() is not threading.main_thread():
        return
    n = _uses_process_workers(n_jobs)
    if n == 0:
        return
    from multiprocessing import resource_tracker as stdlib_tracker

    from joblib import Parallel, delayed
    from joblib.externals.loky.backend import resource_tracker as loky_tracker

    # launching either resource tracker unblocks SIGINT in the caller: launch them first
    with _stderr_to_null(_QUIET_TRACKERS):
        loky_tracker.ensure_running()
        stdlib_tracker.ensure_running()
    before = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        Parallel(n_jobs=n_jobs)(delayed(os.getpid)() for _ in range(n))
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, before)


def parallel_map(
    fn: Callable[..., Any],
    args: Iterable[tuple[Any, ...]],
    *,
    n_jobs: int,
    label: str,
) -> list[Any]:
    """``[fn(*a) for a in args]`` over ``n_jobs`` joblib workers, in the order of ``args``.

    Parameters
    ----------
    fn
        A picklable function of one task.
    args
        Each task's positional arguments.
    n_jobs
        joblib workers (-1: every core); the active ``joblib.parallel_config`` backend
        (e.g. Dask) is used when one is set.
    label
        The progress bar's description (:func:`~ssme_detect.core.progress.track`).

    Returns
    -------
    list
        The results, one per task, in submission order.
    """
    from joblib import Parallel, delayed

    tasks: Sequence[tuple[Any, ...]] = list(args)
    start_workers_deaf_to_ctrl_c(n_jobs)
    gen = Parallel(n_jobs=n_jobs, return_as="generator")(delayed(fn)(*a) for a in tasks)
    return list(track(gen, label, total=len(tasks)))

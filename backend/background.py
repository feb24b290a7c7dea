"""Worker threads for the service's heavy computations, at a lower priority than its event loop.

A lookup-table build (up to ~1 s of CPU at ``lut_size`` 601), a trajectory's check and
preview and a track's plan run off the event loop so that it keeps answering, an operator's
estop first. In the default executor (``asyncio.to_thread``) such a thread has the service's
own nice level (-10 where ``pedestal serve`` got it): on two cores it then competes on equal
terms with the event loop thread for the core that the motion process and the attackers leave
free. Here the threads run at :data:`WORKER_NICE` (the level of the pass predictor's process,
:mod:`backend.sky.predictor`, too), or the service's own level where that is higher, so the
scheduler gives the event loop the core first. Linux keeps a nice level per
thread: the worker lowers its own, which needs no privilege.
"""

from __future__ import annotations

import asyncio
import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import ParamSpec, TypeVar

WORKER_NICE = 0
"""Nice level of the service's heavy work, in these threads and in the pass predictor's
process: the default one. No lower a priority: at nice +10 beside a busy machine's other work
the predictor starved (a 24 h prediction took over 10 s under a loaded test suite)."""

MAX_WORKERS = 2
"""Threads at most: one per core of the console PC the defaults are chosen for."""

P = ParamSpec("P")
R = TypeVar("R")


def worker_nice(own: int) -> int:
    """The nice level for heavy work started by a thread at nice ``own``: :data:`WORKER_NICE`,
    or ``own`` where that is higher (a worker never gets more priority than the service)."""
    return max(WORKER_NICE, own)


def thread_nice() -> int:
    """The calling thread's own nice level (Linux: per thread)."""
    return os.getpriority(os.PRIO_PROCESS, threading.get_native_id())


def _lower_own_priority() -> None:
    """Executor initializer: this worker thread to :func:`worker_nice` of the level it
    inherited (raising a thread's nice level needs no privilege)."""
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), worker_nice(thread_nice()))
    except OSError:
        pass  # not Linux, or not allowed: the thread keeps the service's level


class BackgroundThreads:
    """The service's pool of low-priority worker threads (started on first use)."""

    def __init__(self, max_workers: int = MAX_WORKERS) -> None:
        self._max_workers = max_workers
        self._pool: ThreadPoolExecutor | None = None

    async def run(self, fn: Callable[P, R], *args: P.args, **kwargs: P.kwargs) -> R:
        """``fn(*args, **kwargs)`` in a worker thread; its exception is raised here."""
        if self._pool is None:
            self._pool = ThreadPoolExecutor(self._max_workers, "background",
                                            initializer=_lower_own_priority)  # fmt: skip
        loop = asyncio.get_running_loop()
        return await loop.run_in_executor(self._pool, lambda: fn(*args, **kwargs))

    def close(self) -> None:
        """Wait for running work, then stop the threads."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None


BACKGROUND = BackgroundThreads()
"""The one pool of the service process (its threads idle until the first heavy request)."""

"""Pass prediction, its envelope cost and its JSON (:mod:`pedestal_core.pass_prediction`) in
a process of their own, at the default priority.

Up to 240 h of SGP4 propagation, pass search and per-pass planning cost some 0.3 s and
0.7 s of CPU per request, the passes' sky paths and their JSON 30 ms more. In worker
*threads* that CPU was the service's own: the GIL and the core were shared with the event
loop that answers an operator's estop, which then took up to 2.6 control periods to reach
the motion process (``benchmarks/bench_doors.py``, "240 h predictions, back to back"). Here
it runs in one spawned worker process at nice :data:`backend.background.WORKER_NICE` (or the
service's own level where that is higher): the event loop keeps its GIL, and where
``pedestal serve`` got its nice -10 the scheduler gives the service's threads the core first.

The worker imports only ``pedestal_core`` (numpy, scipy, sgp4: about 0.8 s, plus what
``multiprocessing`` re-imports of the parent's main script: ``pedestal serve``'s is the
command line, about 2 s more). It is started on the first prediction (a console that never
predicts never starts it) and kept. A worker that died (killed, out of memory) is
replaced on the next request, which is retried once on the new one.
"""

from __future__ import annotations

import asyncio
import logging
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from backend import background
from pedestal_core.pass_prediction import Prediction, PredictionRequest, predict

log = logging.getLogger(__name__)

def worker_nice() -> int:
    """The nice level the worker is given: :data:`backend.background.WORKER_NICE`, or this
    process's own level where that is higher (a worker never gets more priority than the
    service)."""
    return background.worker_nice(os.getpriority(os.PRIO_PROCESS, 0))


class PassPredictor:
    """The worker process and the one way to it (see the module docstring)."""

    def __init__(self) -> None:
        self._pool: ProcessPoolExecutor | None = None

    def _executor(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                # functions of the standard library: the worker imports nothing of backend
                initializer=os.setpriority, initargs=(os.PRIO_PROCESS, 0, worker_nice()))
        return self._pool

    async def _run(self, fn: Any, *args: Any) -> Any:
        loop = asyncio.get_running_loop()
        try:
            return await loop.run_in_executor(self._executor(), fn, *args)
        except BrokenProcessPool:
            log.warning("the pass predictor's worker process died; starting a new one")
            self._discard()
            return await loop.run_in_executor(self._executor(), fn, *args)

    async def predict(self, request: PredictionRequest) -> Prediction:
        """:func:`predict` in the worker process; its exceptions (an ``OrbitError``) are
        raised here."""
        result: Prediction = await self._run(predict, request)
        return result

    async def worker_pid(self) -> int:
        """The worker's process id (started if need be): for supervision and its tests."""
        pid: int = await self._run(os.getpid)
        return pid

    def _discard(self, *, wait: bool = False) -> None:
        if self._pool is not None:
            pool, self._pool = self._pool, None
            pool.shutdown(wait=wait, cancel_futures=True)

    def close(self) -> None:
        """Stop the worker and wait for it to exit (blocking: call it off the event loop;
        a prediction under way, under a second, is finished first)."""
        self._discard(wait=True)

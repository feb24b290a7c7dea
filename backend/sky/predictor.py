"""Pass prediction, its envelope cost and its JSON in a process of their own, at a lowered
priority.

Up to 240 h of SGP4 propagation, pass search and per-pass planning cost some 0.3 s and
0.7 s of CPU per request, the passes' sky paths and their JSON 30 ms more. In worker
*threads* that CPU was the service's own: the GIL and the core were shared with the event
loop that answers an operator's estop, which then took up to 2.6 control periods to reach
the motion process (``benchmarks/bench_doors.py``, "240 h predictions, back to back"). Here
it runs in one spawned worker process at nice :data:`PREDICTOR_NICE`: the event loop keeps
its GIL, and the scheduler gives the service's threads the core first.

The worker is started on the first prediction (about 1 s of imports, paid once; a console
that never predicts never starts it) and kept. A worker that died (killed, out of memory) is
replaced on the next request, which is retried once on the new one.
"""

from __future__ import annotations

import asyncio
import json
import logging
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from pedestal_core.geometry import Geometry
from pedestal_core.orbits import Pass, Satellite, predict_passes
from pedestal_core.trackplan import TrackLimits, envelope_cost

log = logging.getLogger(__name__)

PREDICTOR_NICE = 10
"""Nice increment of the worker process (the service's threads stay at their own level)."""


@dataclass(frozen=True)
class PredictionRequest:
    """What one prediction needs; picklable, sent to the worker as is."""

    satellite: Satellite
    start_unix_s: float
    duration_s: float
    min_elevation_deg: float
    limits: TrackLimits
    geometry: Geometry
    compare_azimuth_deg: tuple[float, float] | None = None
    """(min, max) of a second azimuth envelope to cost the passes under, or None."""


@dataclass(frozen=True)
class Prediction:
    passes: list[Pass]
    passes_json: list[str]
    """Each pass as the API gives it (:func:`pass_public` with its sky path and the element
    set's age at its AOS), encoded as compact JSON: in the worker too, since the paths are
    ~240 kB of JSON for 240 h and json's C encoder holds the GIL for a whole call."""
    envelope_cost: dict[str, Any]
    """``configured`` and ``compared`` (None without ``compare_azimuth_deg``): the summaries
    of :func:`pedestal_core.trackplan.envelope_cost`."""


PATH_STEP_S = 10.0
"""Spacing of the sky path returned with each pass (for the dashboard's polar plot)."""


def pass_public(p: Pass, satellite: Satellite | None = None) -> dict[str, Any]:
    """A pass as JSON; with ``satellite``, its sky path every PATH_STEP_S (compass azimuth)."""
    out = asdict(p) | {"duration_s": p.duration_s}
    if satellite is not None:
        t = np.append(np.arange(p.aos_unix_s, p.los_unix_s, PATH_STEP_S), p.los_unix_s)
        look = satellite.look_angles(t)
        out["path"] = {"t_unix_s": t.tolist(), "azimuth_deg": look.azimuth_deg.tolist(),
                       "elevation_deg": look.elevation_deg.tolist()}
    return out


def compact_json(value: Any) -> str:
    """JSON as Starlette's JSONResponse writes it (NaN refused, compact)."""
    return json.dumps(value, ensure_ascii=False, allow_nan=False, separators=(",", ":"))


def predict(request: PredictionRequest) -> Prediction:
    """The passes in the request's window and what they cost under the envelope(s); runs in
    the worker (or anywhere: a pure function of the request)."""
    satellite = request.satellite
    passes = predict_passes(satellite, request.start_unix_s, request.duration_s,
                            min_elevation_deg=request.min_elevation_deg)
    encoded = [compact_json(pass_public(p, satellite) | {
        "element_set_age_days": (p.aos_unix_s - satellite.epoch_unix_s) / 86400.0})
        for p in passes]  # fmt: skip
    cost: dict[str, Any] = {
        "configured": envelope_cost(request.satellite, passes, request.limits,
                                    geometry=request.geometry).summary(),
        "compared": None,
    }
    if request.compare_azimuth_deg is not None:
        cost["compared"] = envelope_cost(
            request.satellite, passes, request.limits, geometry=request.geometry,
            azimuth_range_deg=request.compare_azimuth_deg).summary()
    return Prediction(passes, encoded, cost)


def _worker_pid() -> int:
    return os.getpid()


def _lower_priority() -> None:
    os.nice(PREDICTOR_NICE)


class PassPredictor:
    """The worker process and the one way to it (see the module docstring)."""

    def __init__(self) -> None:
        self._pool: ProcessPoolExecutor | None = None

    def _executor(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                initializer=_lower_priority)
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
        pid: int = await self._run(_worker_pid)
        return pid

    def _discard(self, *, wait: bool = False) -> None:
        if self._pool is not None:
            pool, self._pool = self._pool, None
            pool.shutdown(wait=wait, cancel_futures=True)

    def close(self) -> None:
        """Stop the worker and wait for it to exit (blocking: call it off the event loop;
        a prediction under way, under a second, is finished first)."""
        self._discard(wait=True)

"""The pass predictor's own process (backend/sky/predictor.py): the same passes and costs as
computed here, from another process at a lowered priority, a worker killed with SIGKILL
replaced on the next request, and an OrbitError raised in the worker raised to the caller."""

from __future__ import annotations

import asyncio
import os
import signal
from pathlib import Path

import pytest

from backend.sky.predictor import PassPredictor, worker_nice
from pedestal_core.geometry import TABLE_IV
from pedestal_core.orbits import Observer, OrbitError, Satellite, parse_tle
from pedestal_core.pass_prediction import PredictionRequest, predict
from pedestal_core.plant import slider_speed_capacity_deg_s
from pedestal_core.trackplan import TrackLimits

DATA = Path(__file__).resolve().parent.parent / "data"
BACKEND_IMPORTED = ("any(n == 'backend' or n.startswith('backend.') "
                    "for n in __import__('sys').modules)")
LONDON = Observer(51.5074, -0.1278, 35.0)
LIMITS = TrackLimits(max_slider_rate_deg_s=slider_speed_capacity_deg_s())


@pytest.fixture(scope="module")
def request_24h() -> PredictionRequest:
    iss = Satellite(parse_tle((DATA / "iss.tle").read_text()), LONDON)
    return PredictionRequest(iss, iss.epoch_unix_s + 3600.0, 86400.0, 10.0, LIMITS,
                             TABLE_IV, compare_azimuth_deg=(-270.0, 270.0))


def _run(coro_fn):  # type: ignore[no-untyped-def]
    predictor = PassPredictor()
    try:
        return asyncio.run(coro_fn(predictor))
    finally:
        predictor.close()


def test_the_worker_process_predicts_what_is_predicted_here(request_24h):
    async def main(predictor: PassPredictor):  # type: ignore[no-untyped-def]
        return await predictor.worker_pid(), await predictor.predict(request_24h)

    pid, remote = _run(main)
    assert pid != os.getpid()
    here = predict(request_24h)
    assert remote.passes == here.passes
    assert remote.passes_json == here.passes_json
    assert len(remote.passes) >= 2 and len(remote.passes_json) == len(remote.passes)
    assert remote.envelope_cost == here.envelope_cost
    assert remote.envelope_cost["compared"] is not None


def test_the_worker_runs_at_the_default_level_or_the_services_own_if_higher(request_24h):
    async def main(predictor: PassPredictor) -> int:
        return os.getpriority(os.PRIO_PROCESS, await predictor.worker_pid())

    assert _run(main) == worker_nice() == max(0, os.getpriority(os.PRIO_PROCESS, 0))


def test_the_worker_imports_nothing_of_the_backend():
    """Its start costs pedestal_core's imports only (a worker importing backend.sky pulled
    in the whole service: 1.7 s more)."""
    async def main(predictor: PassPredictor) -> bool:
        await predictor.worker_pid()
        # a builtin with a string: running it imports nothing in the worker
        return await predictor._run(eval, BACKEND_IMPORTED)

    assert _run(main) is False


def test_a_killed_worker_is_replaced_on_the_next_request(request_24h):
    async def main(predictor: PassPredictor):  # type: ignore[no-untyped-def]
        first = await predictor.worker_pid()
        os.kill(first, signal.SIGKILL)
        prediction = await predictor.predict(request_24h)
        return first, await predictor.worker_pid(), prediction

    first, second, prediction = _run(main)
    assert second != first
    assert prediction.passes == predict(request_24h).passes


def test_an_orbit_error_in_the_worker_reaches_the_caller(request_24h):
    too_long = PredictionRequest(request_24h.satellite, request_24h.start_unix_s,
                                 31 * 86400.0, 10.0, LIMITS, TABLE_IV)

    async def main(predictor: PassPredictor) -> None:
        await predictor.predict(too_long)

    with pytest.raises(OrbitError, match="duration_s"):
        _run(main)

"""Satellite tracking and the pointing sync (thin: backend/sky/tracking.py does it).

* ``POST /track {tle, observer?, pass_index, hours, min_elevation_deg, start, from_unix_s?,
  accept_stale}``: the next passes (AOS, LOS, max elevation) and, with ``start`` (default),
  tracks pass ``pass_index``: 202 with the plan (pre-position pose, departures from the
  target: keyhole, wrap) and ``element_set`` (epoch, age at the selected pass, limits,
  status fresh/stale; a set past its limit is refused with a 422 on ``tle``) and
  ``envelope_cost``: how many of the passes need a 360 deg unwind and for how long under the
  configured azimuth envelope, and under ``compare_envelope`` when given.
* ``GET /track``: the job in force (phase, countdown to AOS/LOS, plan), or null.
* ``DELETE /track``: ends the job; a motion it started decelerates and holds.
* ``GET /rotctld``: whether the rotctld server runs, its address and client count.
* ``GET /pointing/offset``, ``PUT /pointing/offset {pitch_deg, azimuth_deg}``,
  ``POST /pointing/sync {pitch_deg, azimuth_deg}`` (the beam is on this known target now):
  the sky offset rotctld and tracking apply.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, status
from fastapi.responses import Response

from backend.api.deps import CommandsDep, SkyDep
from backend.api.responses import responses
from backend.api.schemas import OffsetIn, SyncIn, TrackRequest
from backend.services.commands import CommandInvalid
from pedestal_core.orbits import Observer, OrbitError
from pedestal_core.pass_prediction import compact_json

router = APIRouter(tags=["tracking"])


def _observer(body: TrackRequest) -> Observer | None:
    if body.observer is None:
        return None
    o = body.observer
    try:
        return Observer(o.latitude_deg, o.longitude_deg, o.height_m)
    except OrbitError as exc:  # the Field bounds catch this first; kept as a safeguard
        raise CommandInvalid("observer", None, "", message=str(exc)) from exc


@router.post("/track", status_code=status.HTTP_202_ACCEPTED, responses=responses(409))
async def track(body: TrackRequest, sky: SkyDep) -> dict[str, Any]:
    """Predict the next passes and (``start``) track the selected one."""
    tracking = sky.tracking
    satellite = tracking.satellite(body.tle, _observer(body))
    start_unix_s = tracking.now_unix_s() if body.from_unix_s is None else body.from_unix_s
    # judged before predicting: a set far past its limit predicts nothing worth listing
    tracking.element_age(satellite, start_unix_s, accept_stale=body.accept_stale)
    # up to 240 h of prediction and its envelope cost (~0.4 s of CPU): in the predictor's
    # own process, off the event loop and its GIL
    compare = None if (c := body.compare_envelope) is None else (
        c.azimuth_min_deg, c.azimuth_max_deg)
    prediction = await tracking.predict(
        satellite, hours=body.hours, min_elevation_deg=body.min_elevation_deg,
        from_unix_s=start_unix_s, compare_azimuth_deg=compare)
    passes = prediction.passes
    if body.pass_index >= len(passes):
        raise CommandInvalid(
            "pass_index", body.pass_index,
            f"is beyond the {len(passes)} pass(es) in the next {body.hours:g} h")
    chosen = passes[body.pass_index]
    age = tracking.element_age(satellite, chosen.aos_unix_s, accept_stale=body.accept_stale)
    out: dict[str, Any] = {
        "satellite": satellite.tle.name,
        "element_set": age.public(),
        "pass_index": body.pass_index,
        "now_unix_s": tracking.now_unix_s(),
        "envelope_cost": prediction.envelope_cost,
    }
    if body.start:
        job = await tracking.track(satellite, passes[body.pass_index])
        out["job"] = job.public(tracking.now_unix_s())
    # the passes come encoded from the predictor's process (~240 kB of JSON for 240 h): only
    # joined here, not walked by FastAPI's per-number encoder (~0.25 s on the event loop)
    head = compact_json(out)
    content = head[:-1] + ',"passes":[' + ",".join(prediction.passes_json) + "]}"
    return Response(content.encode(), status_code=status.HTTP_202_ACCEPTED,  # type: ignore[return-value]
                    media_type="application/json")


@router.get("/track")
async def track_status(sky: SkyDep) -> dict[str, Any] | None:
    return sky.tracking.status()


@router.delete("/track", status_code=status.HTTP_202_ACCEPTED)
async def track_cancel(sky: SkyDep) -> dict[str, Any] | None:
    await sky.tracking.cancel()
    return sky.tracking.status()


def _offset(sky: Any) -> dict[str, float]:
    off = sky.calibration.offset
    return {"pitch_deg": off.pitch_deg, "azimuth_deg": off.azimuth_deg}


@router.get("/pointing/offset")
async def get_offset(sky: SkyDep) -> dict[str, float]:
    return _offset(sky)


@router.put("/pointing/offset")
async def put_offset(body: OffsetIn, sky: SkyDep) -> dict[str, float]:
    sky.calibration.set_offset(body.pitch_deg, body.azimuth_deg)
    return _offset(sky)


@router.post("/pointing/sync")
async def sync(body: SyncIn, sky: SkyDep, commands: CommandsDep) -> dict[str, float]:
    """The beam is on a known target at (pitch_deg, azimuth_deg) now: offset = known - read."""
    state = commands.state()
    sky.calibration.sync(body.pitch_deg, body.azimuth_deg, state.pitch_deg, state.azimuth_deg)
    return _offset(sky)


@router.get("/rotctld")
async def rotctld_status(sky: SkyDep) -> dict[str, Any]:
    server = sky.rotctld
    if server is None:
        return {"enabled": False, "host": None, "port": None, "clients": 0}
    return {"enabled": True, "host": server.config.host, "port": server.port,
            "clients": server.client_count}

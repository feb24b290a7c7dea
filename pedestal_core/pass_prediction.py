"""One pass prediction as the console serves it: the passes in a window, what they cost under
the azimuth envelope (:func:`pedestal_core.trackplan.envelope_cost`) and each pass's public
JSON with its sky path. A pure function of a picklable request, so that the service can run
it in a process of its own (``backend/sky/predictor.py``), whose imports are only these."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from pedestal_core.element_age import age_days
from pedestal_core.geometry import Geometry
from pedestal_core.orbits import Pass, Satellite, predict_passes
from pedestal_core.trackplan import TrackLimits, envelope_cost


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
        "element_set_age_days": age_days(satellite.epoch_unix_s, p.aos_unix_s)})
        for p in passes]  # fmt: skip

    def cost(azimuth_range_deg: tuple[float, float] | None) -> dict[str, Any]:
        return envelope_cost(satellite, passes, request.limits, geometry=request.geometry,
                             azimuth_range_deg=azimuth_range_deg).summary()  # fmt: skip

    compare = request.compare_azimuth_deg
    costs = {"configured": cost(None), "compared": None if compare is None else cost(compare)}
    return Prediction(passes, encoded, costs)

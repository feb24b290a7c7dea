"""The bodies of ``POST /track`` (a TLE, the observer, which pass, an azimuth range to compare)
and of ``PUT /pointing/offset`` and ``POST /pointing/sync`` (``backend/sky/``)."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, model_validator

from backend.services.fields import (
    WHOLE_NUMBER,
    StrictBody,
    StrictInteger,
    StrictNumber,
    integer_field,
    number_field,
)
from backend.sky.pointing import MAX_OFFSET_DEG


class ObserverIn(StrictBody):
    latitude_deg: Annotated[StrictNumber, number_field("geodetic latitude", ge=-90, le=90)]
    longitude_deg: Annotated[StrictNumber, number_field("east positive", ge=-180, le=360)]
    height_m: Annotated[
        StrictNumber, number_field("above the WGS-84 ellipsoid", ge=-500, le=10000)
    ] = 0.0


class AzimuthRangeIn(StrictBody):
    azimuth_min_deg: Annotated[
        StrictNumber, number_field("low end of the azimuth range", ge=-720, le=0)
    ]
    azimuth_max_deg: Annotated[
        StrictNumber, number_field("high end of the azimuth range", ge=0, le=720)
    ]

    @model_validator(mode="after")
    def _ordered(self) -> AzimuthRangeIn:
        if not self.azimuth_max_deg > self.azimuth_min_deg:
            raise ValueError("azimuth_max_deg must be above azimuth_min_deg")
        return self


class TrackRequest(StrictBody):
    tle: str = Field(max_length=1000, description="two or three TLE lines (name first)")
    observer: ObserverIn | None = Field(None, description="default: the configured observer")
    pass_index: Annotated[
        StrictInteger,
        integer_field("0 = the next pass (or the one in progress)", ge=0, le=1000),
        WHOLE_NUMBER,
    ] = 0
    hours: Annotated[
        StrictNumber, number_field("how far ahead to predict passes", ge=0.01, le=240)
    ] = 24.0
    min_elevation_deg: Annotated[
        StrictNumber, number_field("passes below this are left out", ge=-10, le=89.9)
    ] = 0.0
    start: bool = Field(True, description="false: predict and plan only")
    from_unix_s: float | None = Field(
        None, ge=0, le=4102444800,
        description="predict from this time (POSIX s, UTC; default: now); with start, the "
                    "selected pass is still tracked at its real time")
    accept_stale: bool = Field(
        False, description="use an element set older than its limit (element_set.max_age_days)")
    compare_envelope: AzimuthRangeIn | None = Field(
        None, description="also cost the passes under this azimuth range (e.g. -270..270 for "
                          "more cable wrap): envelope_cost.compared")


class OffsetIn(StrictBody):
    pitch_deg: Annotated[
        StrictNumber,
        number_field("pitch offset (sky - mechanical)", ge=-MAX_OFFSET_DEG, le=MAX_OFFSET_DEG),
    ]
    azimuth_deg: Annotated[
        StrictNumber, number_field("azimuth offset", ge=-MAX_OFFSET_DEG, le=MAX_OFFSET_DEG)
    ]


class SyncIn(StrictBody):
    pitch_deg: Annotated[
        StrictNumber, number_field("the known target's pitch (sky)", ge=-90, le=90)
    ]
    azimuth_deg: Annotated[
        StrictNumber, number_field("the known target's azimuth (sky)", ge=-360, le=360)
    ]

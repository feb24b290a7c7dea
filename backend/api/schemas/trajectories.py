"""The JSON bodies of POST /trajectories as pydantic models: strict types and the limits of
:mod:`pedestal_core.trajectory` in the OpenAPI schema, checked before the core builds the
trajectory (which checks them again, for the CLI). One model per ``kind``, chosen by it.
The answer, ``TrajectoryInfo``, is the store's (:mod:`backend.services.trajectories`)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, TypeAdapter, ValidationError

from backend.services.fields import StrictBody, StrictNumber, number_field
from pedestal_core.trajectory import (
    MAX_ACCEL_DEG_S2,
    MAX_DURATION_S,
    MAX_OMEGA_RAD_S,
    MAX_RATE_DEG_S,
    MAX_WAYPOINTS,
    MIN_DURATION_S,
    MIN_RATE_DEG_S,
)

MAX_CSV_CHARS = 8 * 1024 * 1024

Angle = Annotated[StrictNumber, number_field("degrees", ge=-360.0, le=360.0)]
Duration = Annotated[StrictNumber, number_field("seconds", ge=MIN_DURATION_S, le=MAX_DURATION_S)]


class PaperSpec(StrictBody):
    """Eq. 22 (paper-sim, 210 s by default) or Eq. 25 (paper-exp, 60 s)."""

    kind: Literal["paper-sim", "paper-exp"]
    duration_s: Duration | None = None


class AxisSineSpec(StrictBody):
    """``offset + amplitude * sin|cos(omega t + phase)``."""

    offset_deg: Angle = 0.0
    amplitude_deg: Angle = 0.0
    omega_rad_s: Annotated[
        StrictNumber, number_field("rad/s", ge=-MAX_OMEGA_RAD_S, le=MAX_OMEGA_RAD_S)
    ] = 0.0
    phase_deg: Angle = 0.0
    function: Literal["sin", "cos"] = "sin"


class SineSpec(StrictBody):
    kind: Literal["sine"]
    duration_s: Duration
    pitch: AxisSineSpec = Field(default_factory=AxisSineSpec)
    azimuth: AxisSineSpec = Field(default_factory=AxisSineSpec)


class PoseSpec(StrictBody):
    pitch_deg: Angle
    azimuth_deg: Angle


class PointToPointSpec(StrictBody):
    kind: Literal["point-to-point"]
    start: PoseSpec
    end: PoseSpec
    max_rate_deg_s: Annotated[
        StrictNumber, number_field("deg/s", ge=MIN_RATE_DEG_S, le=MAX_RATE_DEG_S)
    ] = 10.0
    max_accel_deg_s2: Annotated[
        StrictNumber, number_field("deg/s^2", ge=MIN_RATE_DEG_S, le=MAX_ACCEL_DEG_S2)
    ] = 20.0
    dwell_s: Annotated[
        StrictNumber, number_field("rest at the end, s", ge=0.0, le=MAX_DURATION_S)
    ] = 0.0


Waypoint = Annotated[
    list[
        Annotated[
            StrictNumber,
            number_field(
                "t_s (from 0, rising), pitch_deg, azimuth_deg", ge=-360.0, le=MAX_DURATION_S
            ),
        ]
    ],
    Field(min_length=3, max_length=3, description="[t_s, pitch_deg, azimuth_deg]"),
]
"""One row; the core refuses t_s < 0 and angles beyond +-360 deg by name."""


class WaypointsSpec(StrictBody):
    """Rows (t_s, pitch_deg, azimuth_deg) joined by a clamped cubic spline."""

    kind: Literal["waypoints"]
    points: list[Waypoint] = Field(min_length=2, max_length=MAX_WAYPOINTS)


class CsvSpec(StrictBody):
    kind: Literal["csv"]
    text: str = Field(max_length=MAX_CSV_CHARS, description="t_s,pitch_deg,azimuth_deg rows")


TrajectorySpec = Annotated[
    PaperSpec | SineSpec | PointToPointSpec | WaypointsSpec | CsvSpec,
    Field(discriminator="kind"),
]
SPEC_ADAPTER: TypeAdapter[Any] = TypeAdapter(TrajectorySpec)


def validate_spec(spec: Any) -> dict[str, Any]:
    """The spec checked (``ValidationError`` names the field and the limit), as a mapping for
    :func:`pedestal_core.trajectory.trajectory_from_spec`."""
    model = SPEC_ADAPTER.validate_python(spec)
    return model.model_dump(exclude_unset=True) | {"kind": model.kind}


def spec_errors(exc: ValidationError) -> list[dict[str, Any]]:
    """pydantic's errors with ``body`` first and without the union's tag in ``loc``."""
    out = []
    for e in exc.errors(include_url=False, include_context=False):
        loc = list(e["loc"])
        if loc and loc[0] in KINDS:
            loc = loc[1:]
        if e["type"] in ("union_tag_invalid", "union_tag_not_found"):
            loc = ["kind"]
        out.append({**e, "loc": ["body", *loc]})
    return out


KINDS = frozenset({"paper-sim", "paper-exp", "sine", "point-to-point", "waypoints", "csv"})

"""``GET /config``: the geometry, limits, rates and versions the console runs with.

Every figure has its own field (and so its own entry in the OpenAPI document), so a client
reads one place for each: the attitude rate limit is ``limits.max_rate_deg_s``.
"""

from __future__ import annotations

from pydantic import BaseModel, Field


class GeometryPublic(BaseModel):
    """The mechanism's dimensions (paper Table IV unless a geometry file replaced them), mm."""

    R_mm: float = Field(description="rail radius")
    Rp_mm: float = Field(description="equivalent rotation radius of the antenna platform")
    d_mm: float = Field(description="height difference of the two Hooke hinges")
    H0_mm: float = Field(description="equivalent column height")
    L_mm: float = Field(description="rod length")
    d1_mm: float = Field(description="half the distance between the upper hinges")


class LimitsPublic(BaseModel):
    """The envelope and the motion limits every command is checked against."""

    pitch_min_deg: float
    pitch_max_deg: float
    azimuth_min_deg: float
    azimuth_max_deg: float
    max_rate_deg_s: float = Field(description="attitude rate limit of a goto, jog or trajectory")
    max_slider_speed_deg_s: float = Field(description="slider speed the motors can give")
    accel_deg_s2: float = Field(description="attitude acceleration of goto, jog and stop")


class RatesPublic(BaseModel):
    loop_rate_hz: float = Field(description="control loop rate")
    goto_rate_deg_s: float = Field(description="default attitude rate of a goto")
    jog_deadman_s: float = Field(description="a jog stops unless refreshed within this")
    ws_default_rate_hz: float = Field(description="telemetry rate of a WebSocket by default")


class ViserPublic(BaseModel):
    enabled: bool = Field(description="false when the service runs with --no-viser")
    port: int | None = Field(description="the port the 3D view is bound to (null when off)")
    instance: str | None = Field(
        default=None,
        description="names this run of the 3D view's server (null when off): a page that "
        "showed another one loads the view again",
    )
    pixel_ratio: float | None = Field(
        default=None,
        description="pixels the view draws per CSS pixel (setting viser_pixel_ratio; null: "
        "the screen's own)",
    )


class ConfigPublic(BaseModel):
    geometry: GeometryPublic
    limits: LimitsPublic
    alpha_deg: float = Field(description="arcsin(d / Rp), derived (not Table IV's rounding)")
    rates: RatesPublic
    board: str = Field(description="the board backend: sim or serial")
    versions: dict[str, str] = Field(description="package versions the console runs with")
    viser: ViserPublic

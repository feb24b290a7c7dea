"""The state snapshot: what ``GET /api/v1/state`` returns and every WebSocket ``state`` frame
carries (docs/architecture.md, "State"). Built from the control loop's latest tick, outside the
tick, at most once per tick however many clients read it.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from pedestal_core.modes import Mode


class AttitudePublic(BaseModel):
    pitch_deg: float
    azimuth_deg: float


class MotorsPublic(BaseModel):
    speed1_deg_s: float = Field(description="slider 1 (D) measured rail speed")
    speed2_deg_s: float = Field(description="slider 2 (A) measured rail speed")
    speed1_ref_deg_s: float
    speed2_ref_deg_s: float
    voltage1_v: float
    voltage2_v: float
    current1_a: float
    current2_a: float


class ControllerSummary(BaseModel):
    mode: Literal["none", "pi", "fpi"]


class LoopStats(BaseModel):
    rate_hz: float
    ticks: int
    overruns: int = Field(description="deadlines missed (a tick ended after the next deadline)")
    period_p50_ms: float
    period_p99_ms: float
    period_max_ms: float
    period_error_p99_ms: float = Field(description="p99 of |period - nominal period|")


class LinkPublic(BaseModel):
    board: str
    connected: bool
    frames: int
    errors: int
    rtt_ms: float
    last_error: str | None = None
    details: dict[str, float | int | str] = Field(
        default_factory=dict,
        description="backend-specific link figures (serial: crc_errors, lost_replies, "
        "rtt_p50_ms, rtt_p99_ms, reconnects, ...; docs/serial-protocol.md)",
    )


class TrajectoryProgress(BaseModel):
    id: str
    name: str
    phase: Literal["approach", "running", "done"] = Field(
        description="approach: moving to the first pose; running: on the trajectory's clock"
    )
    elapsed_s: float
    duration_s: float
    progress: float = Field(ge=0, le=1)


class UnwindPublic(BaseModel):
    """A turn the long way round that a client's command forced (the short way leaves the
    azimuth envelope): the pedestal is off target until it ends."""

    source: str = Field(description="who commanded it (rotctld)")
    from_azimuth_deg: float
    to_azimuth_deg: float
    turn_deg: float = Field(description="signed azimuth travel, the long way")
    short_way_deg: float = Field(description="the signed turn the sky direction asked for")
    rate_deg_s: float = Field(description="azimuth rate of the unwind (the console's limit)")
    expected_duration_s: float
    elapsed_s: float
    remaining_s: float


class RecordingPublic(BaseModel):
    session_id: int


class StatePublic(BaseModel):
    """The whole console state, degrees at the boundary."""

    t_s: float = Field(description="seconds since the control loop started")
    mode: Mode
    pitch_deg: float
    azimuth_deg: float
    theta1_deg: float
    theta2_deg: float
    target: AttitudePublic | None = Field(
        description="the reference the outer loop tracks now (moves along a goto or trajectory)"
    )
    goal: AttitudePublic | None = Field(description="where the current goto ends")
    error: AttitudePublic | None = Field(description="target minus actual, when there is one")
    motors: MotorsPublic
    faults: list[str]
    controller: ControllerSummary
    loop: LoopStats
    link: LinkPublic
    trajectory: TrajectoryProgress | None
    recording: RecordingPublic | None = None
    unwind: UnwindPublic | None = Field(
        None, description="a forced unwind in progress (rotctld), else null")

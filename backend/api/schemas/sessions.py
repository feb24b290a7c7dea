"""``/api/v1/sessions``: the body of a hand-started recording and a recorded session as the
routes answer it (one, or a page of them newest first)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, Field

from backend.recording.export import iso_utc
from backend.recording.recorder import MAX_DECIMATION, MAX_NAME_LENGTH
from backend.recording.store import SessionRecord
from backend.services.fields import WHOLE_NUMBER, StrictBody, StrictInteger, integer_field


class SessionCreate(StrictBody):
    """A hand-started recording."""

    name: str = Field(
        min_length=1,
        max_length=MAX_NAME_LENGTH,
        pattern=r"\S",
        description="shown and in files; at least one character that is not a space",
    )
    decimation: Annotated[
        StrictInteger,
        integer_field("record every Nth tick (default: settings)", ge=1, le=MAX_DECIMATION),
        WHOLE_NUMBER,
    ] | None = None


class SessionPublic(BaseModel):
    id: int
    name: str
    kind: Literal["trajectory", "manual"]
    state: Literal["recording", "completed", "interrupted"]
    start_utc: str
    end_utc: str | None
    start_unix_s: float
    end_unix_s: float | None
    end_reason: str | None
    decimation: int
    loop_rate_hz: float | None
    sample_count: int = Field(description="samples committed to disk so far")
    dropped_samples: int
    controller: Any
    trajectory: Any
    geometry: Any
    software_version: str | None
    summary: dict[str, Any] | None = Field(
        description="duration_s, samples, per axis itae / error_band_deg [min, max] / "
        "rms_error_deg, modes, faults; null while recording"
    )

    @classmethod
    def of(cls, r: SessionRecord) -> SessionPublic:
        return cls(
            id=r.id,
            name=r.name,
            kind=r.kind,
            state=r.state,
            start_utc=iso_utc(r.start_unix_s),
            end_utc=iso_utc(r.end_unix_s),
            start_unix_s=r.start_unix_s,
            end_unix_s=r.end_unix_s,
            end_reason=r.end_reason,
            decimation=r.decimation,
            loop_rate_hz=r.loop_rate_hz,
            sample_count=r.sample_count,
            dropped_samples=r.dropped_samples,
            controller=r.controller,
            trajectory=r.trajectory,
            geometry=r.geometry,
            software_version=r.software_version,
            summary=r.summary,
        )


class SessionPage(BaseModel):
    total: int
    offset: int
    limit: int
    items: list[SessionPublic] = Field(description="newest first")

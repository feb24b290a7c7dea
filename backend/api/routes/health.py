"""GET /health: is the service up and is the control loop running (for probes and Docker)."""

from __future__ import annotations

import dataclasses
from typing import Any

from fastapi import APIRouter, Request
from pydantic import BaseModel, Field

from backend.api.deps import CommandsDep

router = APIRouter(tags=["health"])


class HealthPublic(BaseModel):
    status: str
    control_loop_running: bool
    board_connected: bool
    mode: str
    problems: list[str]
    motion: dict[str, Any] = Field(
        description="the motion process: running, pid, scheduling (SCHED_FIFO or the nice "
        "level it got), restarts, dropped_ticks (tick samples the service was too slow to "
        "read), last_exit (how the last one ended), last_estop (written_tick, applied_tick: "
        "the tick that sent it to the board, applied_at_s: that tick's start on "
        "CLOCK_MONOTONIC), null before the first estop",
    )
    recording: dict[str, Any] | None = Field(
        None,
        description="the session recorder: ok, error (read-only or full data directory), "
        "data_dir, active_session_id, queue_depth, dropped_samples, committed_samples",
    )


@router.get("/health")
async def health(commands: CommandsDep, request: Request) -> HealthPublic:
    """``status`` is "ok" when the loop runs and the board answers, else "degraded"."""
    health = commands.health()
    problems = list(health.problems)
    recorder = getattr(request.app.state, "recorder", None)
    recording = recorder.health() if recorder is not None else None
    if recording is not None and recording["error"]:
        problems.append(recording["error"])
    return HealthPublic(
        status="ok" if not problems else "degraded",
        control_loop_running=health.running,
        board_connected=health.board_connected,
        mode=health.mode,
        problems=problems,
        motion=dataclasses.asdict(health.motion),
        recording=recording,
    )

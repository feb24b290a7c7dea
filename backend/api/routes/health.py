"""GET /health: is the service up and is the control loop running (for probes and Docker)."""

from __future__ import annotations

import dataclasses

from fastapi import APIRouter, Request

from backend.api.deps import CommandsDep
from backend.api.schemas import HealthPublic

router = APIRouter(tags=["health"])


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

"""GET /health: is the service up and is the control loop running (for probes and Docker)."""

from __future__ import annotations

from fastapi import APIRouter
from pydantic import BaseModel

from backend.api.deps import CommandsDep

router = APIRouter(tags=["health"])


class HealthPublic(BaseModel):
    status: str
    control_loop_running: bool
    board_connected: bool
    mode: str
    problems: list[str]


@router.get("/health")
async def health(commands: CommandsDep) -> HealthPublic:
    """``status`` is "ok" when the loop runs and the board answers, else "degraded"."""
    loop = commands.control_loop
    problems = []
    if not loop.running:
        problems.append("control loop not running")
    if not loop.board.link.connected:
        problems.append(f"board link down: {loop.board.link.last_error}")
    problems += loop.faults
    return HealthPublic(
        status="ok" if not problems else "degraded",
        control_loop_running=loop.running,
        board_connected=loop.board.link.connected,
        mode=loop.mode,
        problems=problems,
    )

"""GET /state: the latest snapshot of the console (docs/architecture.md, "State")."""

from __future__ import annotations

from fastapi import APIRouter

from backend.api.deps import CommandsDep
from backend.api.schemas import StatePublic

router = APIRouter(tags=["state"])


@router.get("/state", response_model=StatePublic)
async def read_state(commands: CommandsDep) -> StatePublic:
    """Pitch, azimuth, slider angles, motors, reference, errors, mode, faults, controller,
    loop statistics and link status; never waits for the loop."""
    return commands.state()


@router.post("/loop/stats/reset", status_code=204)
async def reset_loop_stats(commands: CommandsDep) -> None:
    """Start the loop's period statistics and overrun count afresh (to measure a window)."""
    await commands.reset_loop_stats(source="rest")

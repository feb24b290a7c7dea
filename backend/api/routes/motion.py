"""POST /goto, /jog, /stop, /estop, /reset: the motion commands (thin: CommandService does it).

Each answers 202 with the mode the loop is in afterwards; 409 when the mode forbids the command
(e.g. goto while estop is latched), 422 when a value is outside its limit.
"""

from __future__ import annotations

from fastapi import APIRouter, status
from pydantic import BaseModel, ConfigDict, Field

from backend.api.deps import CommandsDep
from backend.services.commands import CommandsAccepted as CommandAccepted

router = APIRouter(tags=["motion"])


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class GotoRequest(_Body):
    pitch_deg: float = Field(description="target pitch (elevation), within the envelope")
    azimuth_deg: float = Field(description="target azimuth (compass), within the envelope")
    max_rate_deg_s: float | None = Field(
        None, description="attitude rate limit of this move; default: the configured goto rate"
    )


class ZeroRequest(_Body):
    pitch_deg: float = Field(description="the pitch the pedestal stands at now (a known pose)")
    azimuth_deg: float = Field(description="the azimuth the pedestal stands at now")


class JogRequest(_Body):
    pitch_rate_deg_s: float
    azimuth_rate_deg_s: float


@router.post("/goto", status_code=status.HTTP_202_ACCEPTED)
async def goto(body: GotoRequest, commands: CommandsDep) -> CommandAccepted:
    """Move to a pose; preempts a jog, a goto or a trajectory in progress."""
    await commands.goto(body.pitch_deg, body.azimuth_deg, body.max_rate_deg_s, source="rest")
    return CommandAccepted(command="goto", mode=commands.control_loop.mode)


@router.post("/jog", status_code=status.HTTP_202_ACCEPTED)
async def jog(body: JogRequest, commands: CommandsDep) -> CommandAccepted:
    """Move at these rates; stops by itself unless repeated within the dead-man time (0.5 s)."""
    await commands.jog(body.pitch_rate_deg_s, body.azimuth_rate_deg_s, source="rest")
    return CommandAccepted(command="jog", mode=commands.control_loop.mode)


@router.post("/stop", status_code=status.HTTP_202_ACCEPTED)
async def stop(commands: CommandsDep) -> CommandAccepted:
    """Decelerate within the limits, then hold the pose."""
    await commands.stop(source="rest")
    return CommandAccepted(command="stop", mode=commands.control_loop.mode)


@router.post("/estop", status_code=status.HTTP_202_ACCEPTED)
async def estop(commands: CommandsDep) -> CommandAccepted:
    """Cut the motors on the next tick; latched until POST /reset."""
    await commands.estop(source="rest")
    return CommandAccepted(command="estop", mode=commands.control_loop.mode)


@router.post("/reset", status_code=status.HTTP_202_ACCEPTED)
async def reset(commands: CommandsDep) -> CommandAccepted:
    """Clear a latched estop or fault; the motors stay off (idle)."""
    await commands.reset(source="rest")
    return CommandAccepted(command="reset", mode=commands.control_loop.mode)


@router.post("/board/zero", status_code=status.HTTP_202_ACCEPTED)
async def zero(body: ZeroRequest, commands: CommandsDep) -> CommandAccepted:
    """Commissioning: the pedestal stands at this known pose; the board's encoder counters are
    set to its slider angles on the next tick. 409 unless the motors are off (mode idle)."""
    await commands.zero(body.pitch_deg, body.azimuth_deg, source="rest")
    return CommandAccepted(command="zero", mode=commands.control_loop.mode)

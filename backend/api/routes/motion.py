"""POST /goto, /jog, /stop, /estop, /reset: the motion commands (thin: CommandService does it).

Each answers 202 with the mode the loop is in afterwards; 409 when the mode forbids the command
(e.g. goto while estop is latched), 422 when a value is outside its limit.
"""

from __future__ import annotations

from fastapi import APIRouter, status

from backend.api.deps import CommandsDep
from backend.api.responses import responses
from backend.api.schemas import CommandsAccepted, GotoRequest, JogRequest, ZeroRequest

router = APIRouter(tags=["motion"])


@router.post("/goto", status_code=status.HTTP_202_ACCEPTED, responses=responses(409))
async def goto(body: GotoRequest, commands: CommandsDep) -> CommandsAccepted:
    """Move to a pose; preempts a jog, a goto or a trajectory in progress."""
    mode = await commands.goto(body.pitch_deg, body.azimuth_deg, body.max_rate_deg_s, source="rest")
    return CommandsAccepted(command="goto", mode=mode)


@router.post("/jog", status_code=status.HTTP_202_ACCEPTED, responses=responses(409))
async def jog(body: JogRequest, commands: CommandsDep) -> CommandsAccepted:
    """Move at these rates; stops by itself unless repeated within the dead-man time (0.5 s)."""
    mode = await commands.jog(body.pitch_rate_deg_s, body.azimuth_rate_deg_s, source="rest")
    return CommandsAccepted(command="jog", mode=mode)


@router.post("/stop", status_code=status.HTTP_202_ACCEPTED)
async def stop(commands: CommandsDep) -> CommandsAccepted:
    """Decelerate within the limits, then hold the pose."""
    mode = await commands.stop(source="rest")
    return CommandsAccepted(command="stop", mode=mode)


@router.post("/estop", status_code=status.HTTP_202_ACCEPTED)
async def estop(commands: CommandsDep) -> CommandsAccepted:
    """Cut the motors on the next tick; latched until POST /reset."""
    mode = await commands.estop(source="rest")
    return CommandsAccepted(command="estop", mode=mode)


@router.post("/reset", status_code=status.HTTP_202_ACCEPTED, responses=responses(409))
async def reset(commands: CommandsDep) -> CommandsAccepted:
    """Clear a latched estop or fault; the motors stay off (idle)."""
    mode = await commands.reset(source="rest")
    return CommandsAccepted(command="reset", mode=mode)


@router.post("/recover", status_code=status.HTTP_202_ACCEPTED, responses=responses(409))
async def recover(commands: CommandsDep) -> CommandsAccepted:
    """After an envelope fault only: clear it and move slowly (2 deg/s) back to the nearest
    pose 0.5 deg inside the envelope, then hold; until then only stop and estop are taken.
    409 in any other mode or fault (docs/hardware.md)."""
    mode = await commands.recover(source="rest")
    return CommandsAccepted(command="recover", mode=mode)


@router.post("/board/zero", status_code=status.HTTP_202_ACCEPTED, responses=responses(409))
async def zero(body: ZeroRequest, commands: CommandsDep) -> CommandsAccepted:
    """Commissioning: the pedestal stands at this known pose; the board's encoder counters are
    set to its slider angles on the next tick. 409 unless the motors are off (mode idle)."""
    mode = await commands.zero(body.pitch_deg, body.azimuth_deg, source="rest")
    return CommandsAccepted(command="zero", mode=mode)

"""POST /goto, /jog, /stop, /estop, /reset: the motion commands (thin: CommandService does it).

Each answers 202 with the mode the loop is in afterwards; 409 when the mode forbids the command
(e.g. goto while estop is latched), 422 when a value is outside its limit.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, status

from backend.api.deps import CommandsDep
from backend.api.responses import responses
from backend.services.commands import MIN_GOTO_RATE_DEG_S
from backend.services.commands import CommandsAccepted as CommandAccepted
from backend.services.fields import StrictBody, StrictNumber, number_field

router = APIRouter(tags=["motion"])


ANGLE_DEG = 360.0
"""Outer bound of any pose in the schema; the envelope (GET /config) is checked on top."""
RATE_DEG_S = 100.0
"""Outer bound of any rate in the schema; the console's max_rate_deg_s is checked on top."""


class GotoRequest(StrictBody):
    pitch_deg: Annotated[
        StrictNumber,
        number_field("target pitch (elevation), within the envelope", ge=-ANGLE_DEG, le=ANGLE_DEG),
    ]
    azimuth_deg: Annotated[
        StrictNumber,
        number_field("target azimuth (compass), within the envelope", ge=-ANGLE_DEG, le=ANGLE_DEG),
    ]
    max_rate_deg_s: Annotated[
        StrictNumber,
        number_field(
            "attitude rate limit of this move, at most the console's max_rate_deg_s (GET /config);"
            " default: the configured goto rate",
            ge=MIN_GOTO_RATE_DEG_S,
            le=RATE_DEG_S,
        ),
    ] | None = None


class ZeroRequest(StrictBody):
    pitch_deg: Annotated[
        StrictNumber,
        number_field(
            "the pitch the pedestal stands at now (a known pose)", ge=-ANGLE_DEG, le=ANGLE_DEG,
        ),
    ]
    azimuth_deg: Annotated[
        StrictNumber,
        number_field("the azimuth the pedestal stands at now", ge=-ANGLE_DEG, le=ANGLE_DEG),
    ]


class JogRequest(StrictBody):
    pitch_rate_deg_s: Annotated[
        StrictNumber,
        number_field(
            "pitch rate, at most max_rate_deg_s (GET /config) either way",
            ge=-RATE_DEG_S,
            le=RATE_DEG_S,
        ),
    ]
    azimuth_rate_deg_s: Annotated[
        StrictNumber,
        number_field(
            "azimuth rate, at most max_rate_deg_s either way", ge=-RATE_DEG_S, le=RATE_DEG_S,
        ),
    ]


@router.post("/goto", status_code=status.HTTP_202_ACCEPTED, responses=responses(409))
async def goto(body: GotoRequest, commands: CommandsDep) -> CommandAccepted:
    """Move to a pose; preempts a jog, a goto or a trajectory in progress."""
    mode = await commands.goto(body.pitch_deg, body.azimuth_deg, body.max_rate_deg_s, source="rest")
    return CommandAccepted(command="goto", mode=mode)


@router.post("/jog", status_code=status.HTTP_202_ACCEPTED, responses=responses(409))
async def jog(body: JogRequest, commands: CommandsDep) -> CommandAccepted:
    """Move at these rates; stops by itself unless repeated within the dead-man time (0.5 s)."""
    mode = await commands.jog(body.pitch_rate_deg_s, body.azimuth_rate_deg_s, source="rest")
    return CommandAccepted(command="jog", mode=mode)


@router.post("/stop", status_code=status.HTTP_202_ACCEPTED)
async def stop(commands: CommandsDep) -> CommandAccepted:
    """Decelerate within the limits, then hold the pose."""
    mode = await commands.stop(source="rest")
    return CommandAccepted(command="stop", mode=mode)


@router.post("/estop", status_code=status.HTTP_202_ACCEPTED)
async def estop(commands: CommandsDep) -> CommandAccepted:
    """Cut the motors on the next tick; latched until POST /reset."""
    mode = await commands.estop(source="rest")
    return CommandAccepted(command="estop", mode=mode)


@router.post("/reset", status_code=status.HTTP_202_ACCEPTED, responses=responses(409))
async def reset(commands: CommandsDep) -> CommandAccepted:
    """Clear a latched estop or fault; the motors stay off (idle)."""
    mode = await commands.reset(source="rest")
    return CommandAccepted(command="reset", mode=mode)


@router.post("/recover", status_code=status.HTTP_202_ACCEPTED, responses=responses(409))
async def recover(commands: CommandsDep) -> CommandAccepted:
    """After an envelope fault only: clear it and move slowly (2 deg/s) back to the nearest
    pose 0.5 deg inside the envelope, then hold; until then only stop and estop are taken.
    409 in any other mode or fault (docs/hardware.md)."""
    mode = await commands.recover(source="rest")
    return CommandAccepted(command="recover", mode=mode)


@router.post("/board/zero", status_code=status.HTTP_202_ACCEPTED, responses=responses(409))
async def zero(body: ZeroRequest, commands: CommandsDep) -> CommandAccepted:
    """Commissioning: the pedestal stands at this known pose; the board's encoder counters are
    set to its slider angles on the next tick. 409 unless the motors are off (mode idle)."""
    mode = await commands.zero(body.pitch_deg, body.azimuth_deg, source="rest")
    return CommandAccepted(command="zero", mode=mode)

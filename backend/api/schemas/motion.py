"""The bodies of ``POST /goto``, ``/jog`` and ``/board/zero``, and the answer of every motion
command (``CommandsAccepted``, owned by :mod:`backend.services.commands`).

The limits here are the outer bounds of any console; the served schema narrows them to this
console's envelope and rate limit (:mod:`backend.api.openapi`), and the service checks those.
"""

from __future__ import annotations

from typing import Annotated

from backend.services.commands import MIN_GOTO_RATE_DEG_S, CommandsAccepted
from backend.services.fields import StrictBody, StrictNumber, number_field

__all__ = [
    "ANGLE_DEG",
    "RATE_DEG_S",
    "CommandsAccepted",
    "GotoRequest",
    "JogRequest",
    "ZeroRequest",
]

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

"""WebSocket ``/api/v1/ws``: the messages a client sends and the ones the server sends.

Client -> server, one of :data:`WsClientMessage` chosen by ``type``: ``jog`` (two rates),
``stop``, ``estop``, ``set_rate`` (the telemetry rate); fields beside these are ignored.
Server -> client, one of :data:`WsServerMessage`: ``state`` frames (the snapshot of
``GET /state``), and for each command an ``ack`` or an ``error`` with the HTTP status it would
have had (409, 422, or 429 over the message rate).

:func:`parse_client_message` checks a parsed frame and refuses it as a
:class:`~backend.services.commands.CommandInvalid` in the words the command service uses for
the same fault (``pitch_rate_deg_s = '5' must be a number (not a string or a boolean)``). The
jog rates' limit is the console's ``max_rate_deg_s``, which the command service checks for
every door; the ``rate_hz`` limit is the loop rate, given as the validation context.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, get_args

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    Strict,
    TypeAdapter,
    ValidationError,
    ValidationInfo,
)
from pydantic_core import PydanticCustomError

from backend.services.commands import CommandInvalid
from backend.services.state import StatePublic

DEFAULT_RATE_HZ = 50.0
"""Telemetry rate of a socket that asks for none (at most the loop rate)."""
MIN_RATE_HZ = 1.0
"""Slower telemetry than this would look like a dead link to the dashboard's watchdog."""
LOOP_RATE_CONTEXT = "loop_rate_hz"
"""The validation context's key for the loop rate, the upper limit of ``rate_hz``."""


def _overflow_as_infinite(value: Any) -> Any:
    """A JSON integer too large for a float is a number that is not finite (refused as such,
    not as a non-number)."""
    if isinstance(value, int) and not isinstance(value, bool):
        try:
            return float(value)
        except OverflowError:
            return math.inf if value > 0 else -math.inf
    return value


WsNumber = Annotated[float, Strict(), BeforeValidator(_overflow_as_infinite)]
"""A JSON number: not a string, not a boolean."""


def _within_loop_rate(rate_hz: float, info: ValidationInfo) -> float:
    loop_rate_hz = info.context[LOOP_RATE_CONTEXT] if info.context else math.inf
    if not (math.isfinite(rate_hz) and MIN_RATE_HZ <= rate_hz <= loop_rate_hz):
        raise PydanticCustomError(
            "rate_hz_range", f"must be in [{MIN_RATE_HZ:g}, {loop_rate_hz:g}] Hz (the loop rate)"
        )
    return rate_hz


def _jog_rate(description: str) -> Any:
    return Field(allow_inf_nan=False, description=description)


class _ClientMessage(BaseModel):
    model_config = ConfigDict(extra="ignore", strict=True)


class WsJog(_ClientMessage):
    """Move at these attitude rates; stops by itself unless repeated within the dead-man time
    (rates.jog_deadman_s in GET /config)."""

    type: Literal["jog"]
    pitch_rate_deg_s: Annotated[
        WsNumber, _jog_rate("pitch rate, at most max_rate_deg_s (GET /config) either way")
    ]
    azimuth_rate_deg_s: Annotated[
        WsNumber, _jog_rate("azimuth rate, at most max_rate_deg_s either way")
    ]


class WsStop(_ClientMessage):
    """Decelerate within the limits, then hold the pose."""

    type: Literal["stop"]


class WsEstop(_ClientMessage):
    """Cut the motors on the next tick; latched until POST /reset. Never dropped by the
    message rate."""

    type: Literal["estop"]


class WsSetRate(_ClientMessage):
    """Change this socket's telemetry rate."""

    type: Literal["set_rate"]
    rate_hz: Annotated[
        WsNumber,
        AfterValidator(_within_loop_rate),
        Field(description=f"state frames per second, in [{MIN_RATE_HZ:g}, the loop rate]"),
    ]


ClientMessage = WsJog | WsStop | WsEstop | WsSetRate
WsClientMessage = Annotated[
    ClientMessage,
    Field(
        discriminator="type",
        description="a message a client sends on WebSocket /api/v1/ws; each gets a WsAck or a "
        "WsError",
    ),
]
CLIENT_MESSAGES: TypeAdapter[ClientMessage] = TypeAdapter(WsClientMessage)
CLIENT_TYPES: tuple[str, ...] = tuple(
    get_args(m.model_fields["type"].annotation)[0] for m in get_args(ClientMessage)
)
"""The ``type`` of each client message: jog, stop, estop, set_rate."""
ClientType = Literal["jog", "stop", "estop", "set_rate"]

_SERVER_MESSAGE = ConfigDict(json_schema_serialization_defaults_required=True)
"""``type`` has a default (the server sets it) and is still required in the schema."""


class _ServerMessage(BaseModel):
    model_config = _SERVER_MESSAGE


class WsState(StatePublic):
    """A telemetry frame: the snapshot of GET /state, sent at the socket's rate."""

    model_config = _SERVER_MESSAGE

    type: Literal["state"] = "state"


class WsAck(_ServerMessage):
    """The command was accepted."""

    type: Literal["ack"] = "ack"
    command: ClientType


class WsError(_ServerMessage):
    """The command or frame was refused; the socket stays open."""

    type: Literal["error"] = "error"
    status: Literal[409, 422, 429] = Field(
        description="409: the mode forbids it now; 422: a bad frame or value (the detail names "
        "the field and its limit); 429: over the message rate (the excess is dropped)"
    )
    detail: str


ServerMessage = WsState | WsAck | WsError
WsServerMessage = Annotated[
    ServerMessage,
    Field(discriminator="type", description="a message the server sends on WebSocket /api/v1/ws"),
]
SERVER_MESSAGES: TypeAdapter[ServerMessage] = TypeAdapter(WsServerMessage)


def parse_client_message(message: Any, *, loop_rate_hz: float) -> ClientMessage:
    """The client's parsed JSON frame as its message; ``CommandInvalid`` names the field (or
    ``type``) and the limit."""
    try:
        return CLIENT_MESSAGES.validate_python(message, context={LOOP_RATE_CONTEXT: loop_rate_hz})
    except ValidationError as exc:
        raise _refusal(message, exc) from None


_LIMITS = {
    "float_type": "must be a number (not a string or a boolean)",
    "finite_number": "must be a finite number",
}
"""The service's words for pydantic's error types (``backend/services/commands.py``)."""


def _refusal(message: Any, exc: ValidationError) -> CommandInvalid:
    """The first missing field, else the first error, as the command service words it."""
    errors = exc.errors(include_url=False, include_context=False)
    error = next((e for e in errors if e["type"] == "missing"), errors[0])
    kind = error["type"]
    if kind == "union_tag_invalid" and isinstance(message["type"], str):
        return CommandInvalid("type", message["type"], f"must be one of {', '.join(CLIENT_TYPES)}")
    if kind in ("union_tag_invalid", "union_tag_not_found", "model_attributes_type"):
        return CommandInvalid("type", message, 'must be an object with a "type"')
    field = str(error["loc"][-1])
    if kind == "missing":
        return CommandInvalid(field, None, "is required")
    return CommandInvalid(field, error["input"], _LIMITS.get(kind, error["msg"]))

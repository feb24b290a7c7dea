"""WebSocket /ws: telemetry at the client's rate, and jog/stop/estop for low latency.

Server -> client: ``{"type": "state", ...}`` frames at ``rate_hz`` (query parameter, default
50, at most the loop rate; ``set_rate`` changes it). Client -> server: ``jog``, ``stop``,
``estop``, ``set_rate``; each gets ``{"type": "ack", "command": ...}`` or
``{"type": "error", "status": 409|422, "detail": ...}`` (docs/architecture.md). The messages
are the models of :mod:`backend.api.schemas.websocket`, in /openapi.json as the components
``WsClientMessage`` and ``WsServerMessage``.

A slow client never slows the loop: frames are paced by the loop's ticks through
:class:`backend.services.telemetry.TelemetryHub`, each the newest snapshot (its JSON encoded
once per tick for all clients); a client that cannot keep up skips frames, one stuck for
``STALL_LIMIT_S`` is dropped. A client may send the setting ``ws_messages_per_s`` of
commands a second, with a burst of as many (an estop is always handled); beyond it they are
dropped with a 429 error at most once a second. A client that closes changes nothing in the
motion (a jog it started still stops by its dead-man).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import Mapping
from typing import Any, Literal

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from backend.api.deps import CommandsDep, SettingsDep
from backend.api.schemas import WsAck, WsError, WsEstop, WsJog, WsSetRate, WsStop
from backend.api.schemas.websocket import DEFAULT_RATE_HZ, parse_client_message
from backend.api.security import WS_SUBPROTOCOL
from backend.doors import WS_MESSAGES_PER_TURN, MessageRate
from backend.services.commands import CommandInvalid, CommandRejected, CommandService
from backend.services.excerpt import excerpt

router = APIRouter(tags=["websocket"])

SEND_TIMEOUT_S = 2.0


class _Telemetry:
    """One client: its subscription to the hub, its writer, and replies to its commands."""

    def __init__(self, ws: WebSocket, commands: CommandService, rate_hz: float) -> None:
        self.ws = ws
        self.commands = commands
        self.hub = commands.telemetry
        self.sub = self.hub.subscribe(rate_hz)
        self.lock = asyncio.Lock()

    def set_rate(self, rate_hz: float) -> None:
        self.sub.set_rate(rate_hz)

    async def reply(self, message: WsAck | WsError) -> None:
        async with self.lock, asyncio.timeout(SEND_TIMEOUT_S):
            await self.ws.send_text(message.model_dump_json())

    async def run(self) -> None:
        """Send the newest snapshot each time the hub says a frame is due."""
        sub = self.sub
        sub.writer = asyncio.current_task()
        try:
            while True:
                await sub.ready.wait()
                sub.ready.clear()
                sub.busy_since_s = self.hub.now_s()
                async with self.lock:
                    await self.ws.send_text(self.commands.state_json().decode())
                sub.busy_since_s = None
        finally:
            self.hub.unsubscribe(sub)


def _query_rate(text: str | None, max_hz: float) -> float:
    """The ``rate_hz`` query parameter, checked as a ``set_rate`` message's."""
    if text is None:
        return min(DEFAULT_RATE_HZ, max_hz)
    try:
        value = float(text)
    except ValueError:
        raise CommandInvalid("rate_hz", text, "must be a number") from None
    message = parse_client_message({"type": "set_rate", "rate_hz": value}, loop_rate_hz=max_hz)
    assert isinstance(message, WsSetRate)
    return message.rate_hz


async def _handle(message: Any, telemetry: _Telemetry) -> WsAck:
    commands = telemetry.commands
    command = parse_client_message(message, loop_rate_hz=commands.rate_hz)
    match command:
        case WsJog():
            await commands.jog(command.pitch_rate_deg_s, command.azimuth_rate_deg_s, source="ws")
        case WsStop():
            await commands.stop(source="ws")
        case WsEstop():
            await commands.estop(source="ws")
        case WsSetRate():
            telemetry.set_rate(command.rate_hz)
    return WsAck(command=command.type)


@router.websocket("/ws")
async def telemetry_socket(
    websocket: WebSocket, commands: CommandsDep, settings: SettingsDep
) -> None:
    max_hz = commands.rate_hz
    offered = websocket.scope.get("subprotocols", ())
    await websocket.accept(subprotocol=WS_SUBPROTOCOL if WS_SUBPROTOCOL in offered else None)
    try:
        rate = _query_rate(websocket.query_params.get("rate_hz"), max_hz)
    except CommandInvalid as exc:
        await websocket.send_text(WsError(status=422, detail=exc.msg).model_dump_json())
        await websocket.close(code=1008)
        return
    telemetry = _Telemetry(websocket, commands, rate)
    tasks = {
        asyncio.create_task(telemetry.run(), name="ws-telemetry"),
        asyncio.create_task(_receive(telemetry, settings.ws_messages_per_s), name="ws-commands"),
    }
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in tasks:
            task.cancel()
        for task in tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
        with contextlib.suppress(Exception):
            await websocket.close()


def _within_rate(message: Any, rate: MessageRate, now_s: float) -> bool:
    """Whether ``message`` may be handled: an estop always may, others within the rate."""
    if isinstance(message, dict) and message.get("type") == "estop":
        return True
    return rate.allow(now_s)


def _rate_error(rate: MessageRate) -> WsError:
    return WsError(status=429, detail=f"more than {rate.rate_per_s:g} messages/s: "
                   f"{rate.dropped} dropped so far (an estop is never dropped)")  # fmt: skip


async def _receive(telemetry: _Telemetry, rate_per_s: float) -> None:
    """Answer the client's commands until it disconnects (at most ``rate_per_s``, see
    :class:`MessageRate`)."""
    rate = MessageRate(rate_per_s, burst=max(1, round(rate_per_s)))
    clock = asyncio.get_running_loop().time
    taken = 0
    with contextlib.suppress(WebSocketDisconnect):
        while True:
            taken += 1
            if taken % WS_MESSAGES_PER_TURN == 0:
                await asyncio.sleep(0)  # queued frames are taken without waiting: yield
            message = await telemetry.ws.receive()
            if message["type"] == "websocket.disconnect":
                return
            reply = await _answer(message, telemetry, rate, clock())
            if reply is not None:
                await telemetry.reply(reply)


async def _answer(
    message: Mapping[str, Any], telemetry: _Telemetry, rate: MessageRate, now_s: float
) -> WsAck | WsError | None:
    """The reply to one client frame: an ack, or an error that quotes a short excerpt of the
    frame (never the frame itself: a 4 MB frame gets a 200-byte reply); None for a frame
    over the client's rate that is dropped without a word (the client was told within the
    last second)."""
    text = message.get("text")
    parsed: Any = None
    if text is not None:
        try:
            parsed = json.loads(text)
        except (RecursionError, ValueError):  # answered below, once within the rate
            parsed = None
    if not _within_rate(parsed, rate, now_s):
        return _rate_error(rate) if rate.should_tell(now_s) else None
    if text is None:
        return _error(422, "frames must be JSON text, not binary")
    try:
        parsed = json.loads(text) if parsed is None else parsed  # again only for the error
    except json.JSONDecodeError as exc:
        return _error(422, f"not JSON ({exc.msg} at char {exc.pos}): {excerpt(text)}")
    except (RecursionError, ValueError) as exc:  # nesting too deep, a 5000-digit integer
        return _error(422, f"not usable JSON ({type(exc).__name__}): {excerpt(text)}")
    try:
        return await _handle(parsed, telemetry)
    except CommandInvalid as exc:
        return _error(422, exc.msg)
    except CommandRejected as exc:
        return _error(409, exc.detail)
    except RecursionError:
        return _error(422, f"nesting too deep: {excerpt(text)}")


def _error(status: Literal[409, 422], detail: str) -> WsError:
    return WsError(status=status, detail=detail)

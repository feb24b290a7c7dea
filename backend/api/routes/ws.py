"""WebSocket /ws: telemetry at the client's rate, and jog/stop/estop for low latency.

Server -> client: ``{"type": "state", ...}`` frames at ``rate_hz`` (query parameter, default
50, at most the loop rate; ``set_rate`` changes it). Client -> server: ``jog``, ``stop``,
``estop``, ``set_rate``; each gets ``{"type": "ack", "command": ...}`` or
``{"type": "error", "status": 409|422, "detail": ...}`` (docs/architecture.md).

A slow client never slows the loop: the sender always sends the newest snapshot (the JSON is
encoded once per tick for all clients), so a client that cannot keep up skips frames; one
whose send has not completed within :data:`SEND_TIMEOUT_S` is dropped. A client that closes
changes nothing in the motion (a jog it started still stops by its dead-man).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
from typing import Any

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from backend.api.deps import CommandsDep
from backend.services.commands import CommandInvalid, CommandRejected, CommandService

router = APIRouter(tags=["websocket"])

DEFAULT_RATE_HZ = 50.0
SEND_TIMEOUT_S = 2.0


class _Telemetry:
    def __init__(self, ws: WebSocket, commands: CommandService, rate_hz: float) -> None:
        self.ws = ws
        self.commands = commands
        self.rate_hz = rate_hz
        self.lock = asyncio.Lock()

    async def send(self, text: str) -> None:
        async with self.lock, asyncio.timeout(SEND_TIMEOUT_S):  # no extra task per frame
            await self.ws.send_text(text)

    async def run(self) -> None:
        loop = asyncio.get_running_loop()
        deadline = loop.time()
        last_tick = -1
        while True:
            deadline += 1.0 / self.rate_hz
            delay = deadline - loop.time()
            if delay > 0:
                await asyncio.sleep(delay)
            else:
                deadline = loop.time()  # fell behind: skip frames, do not catch up
            tick = self.commands.control_loop.ticks
            if tick == last_tick:
                continue
            last_tick = tick
            await self.send(self.commands.state_json().decode())


def _check_rate(value: Any, max_hz: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise CommandInvalid("rate_hz", value, "must be a number") from None
    if not math.isfinite(value) or not 0.0 < value <= max_hz:
        raise CommandInvalid("rate_hz", value, f"must be in (0, {max_hz:g}] Hz (the loop rate)")
    return float(value)


async def _handle(message: Any, telemetry: _Telemetry) -> dict[str, Any]:
    commands = telemetry.commands
    if not isinstance(message, dict) or not isinstance(message.get("type"), str):
        raise CommandInvalid("type", message, 'must be an object with a "type"')
    kind = message["type"]
    if kind == "jog":
        for name in ("pitch_rate_deg_s", "azimuth_rate_deg_s"):
            if name not in message:
                raise CommandInvalid(name, None, "is required")
        await commands.jog(message["pitch_rate_deg_s"], message["azimuth_rate_deg_s"], source="ws")
    elif kind == "stop":
        await commands.stop(source="ws")
    elif kind == "estop":
        await commands.estop(source="ws")
    elif kind == "set_rate":
        telemetry.rate_hz = _check_rate(message.get("rate_hz"), commands.control_loop.rate_hz)
    else:
        raise CommandInvalid("type", kind, "must be one of jog, stop, estop, set_rate")
    return {"type": "ack", "command": kind}


@router.websocket("/ws")
async def telemetry_socket(websocket: WebSocket, commands: CommandsDep) -> None:
    max_hz = commands.control_loop.rate_hz
    await websocket.accept()
    try:
        rate = _check_rate(websocket.query_params.get("rate_hz", DEFAULT_RATE_HZ), max_hz)
    except CommandInvalid as exc:
        await websocket.send_text(json.dumps({"type": "error", "status": 422, "detail": exc.msg}))
        await websocket.close(code=1008)
        return
    telemetry = _Telemetry(websocket, commands, rate)
    tasks = {
        asyncio.create_task(telemetry.run(), name="ws-telemetry"),
        asyncio.create_task(_receive(telemetry), name="ws-commands"),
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


async def _receive(telemetry: _Telemetry) -> None:
    """Answer the client's commands until it disconnects."""
    with contextlib.suppress(WebSocketDisconnect):
        while True:
            text = await telemetry.ws.receive_text()
            try:
                reply = await _handle(json.loads(text), telemetry)
            except json.JSONDecodeError as exc:
                reply = {"type": "error", "status": 422, "detail": f"not JSON: {exc}"}
            except CommandInvalid as exc:
                reply = {"type": "error", "status": 422, "detail": exc.msg}
            except CommandRejected as exc:
                reply = {"type": "error", "status": 409, "detail": exc.detail}
            await telemetry.send(json.dumps(reply))

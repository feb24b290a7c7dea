"""Bounded work at every door of the service: no number of sockets, bytes or messages a
client sends can crash the service or hold its event loop (and so the control loop) long.

* HTTP (and the WebSockets upgraded from it): at most :data:`MAX_HTTP_CONNECTIONS` open
  connections. A new one beyond it closes the idle connection (no request in progress)
  opened last, or is refused when none is idle; a connection with no request in
  progress that sends nothing for :data:`HTTP_IDLE_TIMEOUT_S` is closed (also one that
  stalls in its headers or body); a request head larger than :data:`MAX_HEAD_BYTES` is
  refused with 431 (:func:`bounded_http_protocol`); a socket is read at most
  :data:`READ_CHUNK_BYTES` at a time, so one callback parses a bounded number of frames.
* Request bodies: :class:`BodyLimit` answers 413 naming the limit when ``Content-Length``
  says too much (before reading anything), or as soon as a streamed (chunked) body passes
  the route's limit, and closes the connection.
* rotctld (:mod:`backend.sky.rotctld`) and the WebSocket (:class:`MessageRate`, at the
  setting ``ws_messages_per_s``) use the constants here for their own clients.
"""

from __future__ import annotations

import json
import logging
import resource
from dataclasses import dataclass
from typing import Any

from starlette.types import ASGIApp, Message, Receive, Scope, Send
from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol

log = logging.getLogger(__name__)

MAX_HTTP_CONNECTIONS = 256
"""Open HTTP + WebSocket connections (a dashboard, 20 telemetry clients and scripts)."""
HTTP_IDLE_TIMEOUT_S = 10.0
"""A connection with no request in progress that sends nothing this long is closed."""
MAX_HEAD_BYTES = 64 * 1024
"""Request line and headers together."""
MAX_BODY_BYTES = 1024 * 1024
"""Request body limit of every route but those in :data:`BODY_LIMITS`."""
BODY_LIMITS: dict[str, int] = {"/api/v1/trajectories": 9 * 1024 * 1024}
"""Route prefixes with their own body limit (trajectory files: 8 MB plus the form's own)."""
WS_MAX_MESSAGE_BYTES = 64 * 1024
"""A WebSocket message larger than this closes the connection (the commands are ~100 B)."""
READ_CHUNK_BYTES = 4 * 1024
"""The most an HTTP or WebSocket connection's socket is read at once (asyncio reads 256 kB).
The WebSocket protocol parses every frame of a read in one callback: 256 kB of jog frames
(3,700 of them) held the event loop 20-30 ms, and five flooding clients in one turn up to
43 ms, so an estop request on another connection waited that long. 4 kB is about 57 frames.
Under the jog flood of bench_doors (sim, four runs of each, 2026-12-24) the estop's max was
1.47-1.93 periods (mean 1.71) with 16 kB reads, 1.24-1.65 (1.44) with 4 kB and 1.25-1.43
(1.34) with 2 kB; 4 kB keeps an 8 MB trajectory upload at about 2,000 reads. Set on the
transport (asyncio's ``max_size``, read per ``_read_ready``)."""
MAX_ROTCTLD_CLIENTS = 16
ROTCTLD_IDLE_TIMEOUT_S = 600.0
"""Gpredict and the SatNOGS client poll every second or so; a client silent 10 min goes."""
ROTCTLD_LINES_PER_TURN = 4
"""Pipelined rotctld lines answered before the client's task yields to the event loop. 16
made an estop's REST round trip under a 200,000-line pipeline 7.4-8.2 ms at the median (1.3-1.5
periods to the tick that applies it), 4 makes it 3.8-3.9 ms (0.9-1.0 periods; bench_doors,
two runs of each, 2026-12-23); Gpredict and the SatNOGS client send one or two lines a poll."""


@dataclass
class DoorStats:
    """What a door turned away, for the log and the tests."""

    refused: int = 0
    evicted: int = 0
    idle_closed: int = 0
    head_too_large: int = 0


def raise_open_file_limit() -> int:
    """Raise this process's soft limit of open descriptors to the hard one (a door's cap is
    far below either; the board, the data files and viser need descriptors too)."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if hard == resource.RLIM_INFINITY or hard > soft:
        target = 65536 if hard == resource.RLIM_INFINITY else hard
        try:
            resource.setrlimit(resource.RLIMIT_NOFILE, (target, hard))
            soft = target
        except (ValueError, OSError) as exc:
            log.warning("could not raise the open-file limit from %d: %s", soft, exc)
    return soft


class _BoundedHttpProtocol(HttpToolsProtocol):
    """uvicorn's httptools protocol with the connection cap and idle timeout (see module);
    :func:`bounded_http_protocol` makes a subclass with its limits and statistics."""

    max_connections: int = MAX_HTTP_CONNECTIONS
    idle_timeout_s: float = HTTP_IDLE_TIMEOUT_S
    stats: DoorStats = DoorStats()

    def connection_made(self, transport: Any) -> None:
        self._last_data_s = self._connected_s = self.loop.time()
        self._idle_timer: Any = None
        self._head_bytes = 0
        self._in_head = True
        full = len(self.connections) >= self.max_connections
        if hasattr(transport, "max_size"):  # asyncio's selector socket transport
            transport.max_size = READ_CHUNK_BYTES
        super().connection_made(transport)
        if full and not self._evict_idlest():
            self.stats.refused += 1
            transport.abort()
            return
        self._arm_idle(self.idle_timeout_s)

    def connection_lost(self, exc: Exception | None) -> None:
        if self._idle_timer is not None:
            self._idle_timer.cancel()
            self._idle_timer = None
        super().connection_lost(exc)

    def data_received(self, data: bytes) -> None:
        self._last_data_s = self.loop.time()
        if self._in_head:
            end = data.find(b"\r\n\r\n")  # the head's end, if it is in this chunk
            self._head_bytes += len(data) if end < 0 else end + 4
            if self._head_bytes > MAX_HEAD_BYTES:
                self.stats.head_too_large += 1
                self._in_head = False
                self._refuse_head()
                return
        super().data_received(data)

    def on_message_begin(self) -> None:
        # not reset here: the parser begins a message inside data_received, after the chunk
        # that begins it was counted (with reads of READ_CHUNK_BYTES a 66 kB head went through)
        self._in_head = True
        super().on_message_begin()

    def on_headers_complete(self) -> None:
        self._in_head = False
        self._head_bytes = 0
        super().on_headers_complete()

    def _refuse_head(self) -> None:
        body = json.dumps({"detail": f"request head is larger than {MAX_HEAD_BYTES} bytes"})
        self.transport.write(
            b"HTTP/1.1 431 Request Header Fields Too Large\r\ncontent-type: application/json"
            b"\r\nconnection: close\r\ncontent-length: " + str(len(body)).encode() + b"\r\n\r\n"
            + body.encode()
        )
        self.transport.close()

    def _busy(self) -> bool:
        """A request is being handled (its body has arrived, the response is not done)."""
        cycle = self.cycle
        if self.pipeline:
            return True
        return cycle is not None and not cycle.response_complete and not cycle.more_body

    def _arm_idle(self, delay_s: float) -> None:
        self._idle_timer = self.loop.call_later(delay_s, self._check_idle)

    def _check_idle(self) -> None:
        self._idle_timer = None
        transport = self.transport
        if transport.is_closing() or transport.get_protocol() is not self:
            return  # closed, or upgraded to a WebSocket (its own protocol pings it)
        quiet_s = self.loop.time() - self._last_data_s
        if quiet_s >= self.idle_timeout_s and not self._busy():
            self.stats.idle_closed += 1
            transport.abort()
            return
        self._arm_idle(max(self.idle_timeout_s - quiet_s, 0.0) or self.idle_timeout_s)

    def _evict_idlest(self) -> bool:
        """Close the idle connection opened last; False when every one is busy. The newest
        goes, not the oldest: a flood of new sockets then displaces itself, and the
        operator's established connection (and its estop) stays."""
        idle = [
            c for c in self.connections
            if isinstance(c, _BoundedHttpProtocol) and c is not self
            and not c.transport.is_closing() and c.transport.get_protocol() is c
            and not c._busy()
        ]  # fmt: skip
        if not idle:
            return False
        newest = max(idle, key=lambda c: c._connected_s)
        self.stats.evicted += 1
        newest.transport.abort()
        return True


def bounded_http_protocol(
    *,
    max_connections: int = MAX_HTTP_CONNECTIONS,
    idle_timeout_s: float = HTTP_IDLE_TIMEOUT_S,
    stats: DoorStats | None = None,
) -> type[_BoundedHttpProtocol]:
    """uvicorn's ``http=`` protocol class for one server: its own limits and statistics."""
    return type(
        "BoundedHttpProtocol",
        (_BoundedHttpProtocol,),
        {
            "max_connections": max_connections,
            "idle_timeout_s": idle_timeout_s,
            "stats": stats if stats is not None else DoorStats(),
        },
    )


class BodyTooLarge(Exception):
    """Raised into the app when a streamed body passes its limit (the 413 is already sent)."""


def body_limit_for(path: str) -> int:
    for prefix, limit in BODY_LIMITS.items():
        if path.startswith(prefix):
            return limit
    return MAX_BODY_BYTES


async def _send_too_large(send: Send, limit: int, size: int | None) -> None:
    detail = [{
        "loc": ["body"], "type": "too_large", "input": size, "ctx": {"limit_bytes": limit},
        "msg": f"the request body is larger than this route's limit of {limit} bytes",
    }]  # fmt: skip
    body = json.dumps({"detail": detail}).encode()
    await send({
        "type": "http.response.start", "status": 413,
        "headers": [(b"content-type", b"application/json"),
                    (b"content-length", str(len(body)).encode()), (b"connection", b"close")],
    })  # fmt: skip
    await send({"type": "http.response.body", "body": body})


class BodyLimit:
    """ASGI middleware: the body limit of :func:`body_limit_for` on every HTTP route, checked
    from ``Content-Length`` before the app reads anything and counted on a streamed body."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        limit = body_limit_for(scope["path"])
        for name, value in scope.get("headers", ()):
            if name == b"content-length":
                size = int(value) if value.isdigit() else None
                if size is None or size > limit:
                    await _send_too_large(send, limit, size)
                    return
        received = 0
        started = False
        answered = False

        async def limited_receive() -> Message:
            nonlocal received, answered
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    if not started:
                        await _send_too_large(send, limit, received)
                    answered = True
                    raise BodyTooLarge(received)
            return message

        async def guarded_send(message: Message) -> None:
            nonlocal started
            if answered:
                return  # the app's answer to the exception we raised into it
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, limited_receive, guarded_send)
        except BodyTooLarge:
            pass


WS_MESSAGES_PER_TURN = 4
"""Messages a WebSocket client's task handles before it yields to the event loop (queued
messages are taken without waiting, so a flood would otherwise run on)."""
WS_REFUSAL_INTERVAL_S = 1.0
"""A client over its rate is told so at most once per this interval (replies cost too)."""


class MessageRate:
    """A token bucket per WebSocket client: :meth:`allow` says whether a command may be
    handled now; :attr:`dropped` counts those that were not. An estop is never refused
    (the caller handles it whatever :meth:`allow` says)."""

    def __init__(self, rate_per_s: float, burst: int) -> None:
        self.rate_per_s = rate_per_s
        self.burst = float(burst)
        self._tokens = float(burst)
        self._at_s: float | None = None
        self._told_s = -float("inf")
        self.dropped = 0

    def allow(self, now_s: float) -> bool:
        if self._at_s is not None:
            self._tokens = min(self.burst, self._tokens + (now_s - self._at_s) * self.rate_per_s)
        self._at_s = now_s
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            return True
        self.dropped += 1
        return False

    def should_tell(self, now_s: float) -> bool:
        """Whether to answer a refused command (at most once per interval)."""
        if now_s - self._told_s >= WS_REFUSAL_INTERVAL_S:
            self._told_s = now_s
            return True
        return False

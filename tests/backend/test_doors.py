"""Every door of the service bounded (backend/doors.py): each attack on the doors run on the real
server with real sockets, asserting the outcome: the process lives, an estop sent during the
attack takes effect within 2 control periods counted by the loop's own ticks, and no fault.

The CPU-heavy attackers (the WebSocket flood, the rotctld pipeline) run as their own process
(tests/backend/attackers.py), so that they do not share the test process's GIL with the
in-process server; waits are bounds against hanging (wait_for), never timing assertions.
The attacks are sized to be still running when the estop goes out and no larger: other test
modules run beside this one (xdist), and some of them time a serial link.
"""

from __future__ import annotations

import collections
import json
import os
import selectors
import socket
import subprocess
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import httpx
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from websockets.sync.client import connect

from backend.doors import (
    MAX_BODY_BYTES,
    MAX_HEAD_BYTES,
    MAX_HTTP_CONNECTIONS,
    MAX_ROTCTLD_CLIENTS,
    MessageRate,
    raise_open_file_limit,
)
from backend.services.controller import MAX_LUT_SIZE
from backend.timer_selector import PreciseEpollSelector
from pedestal_core.orbits import Observer, Satellite, parse_tle
from tests.backend.attackers import JOG
from tests.backend.conftest import RunningConsole, wait_for

REPO = Path(__file__).resolve().parents[2]
TLE = (REPO / "tests" / "data" / "iss.tle").read_text()
LONDON = {"latitude_deg": 51.5, "longitude_deg": -0.13, "height_m": 20.0}
FROM_UNIX_S = Satellite(parse_tle(TLE), Observer(0.0, 0.0)).epoch_unix_s + 3600.0
"""Predictions start an hour after the element set's epoch, whatever today's date (from the
service's clock they would be refused once the set is past its age limit)."""
ESTOP_WITHIN_TICKS = 2


def _address(c: RunningConsole) -> tuple[str, int]:
    host, port = c.base_url.removeprefix("http://").rsplit(":", 1)
    return host, int(port)


def _request(c: RunningConsole, head: str, body: bytes = b"") -> socket.socket:
    """A fresh connection with one request written on it."""
    sock = socket.create_connection(_address(c), timeout=30)
    sock.sendall(head.encode() + b"\r\n" + body)
    return sock


def _response(sock: socket.socket) -> tuple[int, bytes]:
    """Status and body of one response (``connection: close`` or content-length)."""
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = sock.recv(65536)
        if not chunk:
            break
        data += chunk
    head, _, body = data.partition(b"\r\n\r\n")
    length = next((int(line.split(b":")[1]) for line in head.split(b"\r\n")
                   if line.lower().startswith(b"content-length:")), None)  # fmt: skip
    while length is not None and len(body) < length:
        chunk = sock.recv(65536)
        if not chunk:
            break
        body += chunk
    return int(head.split(b" ")[1]), body


HEALTH = b"GET /api/v1/health HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n"
ESTOP = b"POST /api/v1/estop HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 0\r\n\r\n"


class Ticks:
    """The loop's own tick samples (tick number, mode, faults) from a tick listener, and the
    operator's connection: opened before the attack and kept alive (a dashboard's)."""

    def __init__(self, c: RunningConsole) -> None:
        self.loop = c.app.state.console.control_loop
        self.samples: collections.deque[tuple[int, str, tuple[str, ...]]] = collections.deque(
            maxlen=200_000
        )
        self.remove = self.loop.add_tick_listener(
            lambda s: self.samples.append((s.tick, s.mode, s.faults))
        )
        self.operator = socket.create_connection(_address(c), timeout=30)
        self._lock = threading.Lock()
        self._closed = threading.Event()
        self._poller = threading.Thread(target=self._poll, daemon=True)
        self._poller.start()

    def _poll(self) -> None:
        """The dashboard polls /health every 2 s (its connection never goes idle)."""
        while not self._closed.wait(2.0):
            with self._lock:
                self._ask(HEALTH)

    def close(self) -> None:
        self._closed.set()
        self._poller.join(30)
        self.remove()
        self.operator.close()

    def _ask(self, request: bytes) -> int:
        self.operator.sendall(request)
        return _response(self.operator)[0]

    def estop_lag(self) -> int:
        """Ticks from the service taking the estop written on the operator's connection to
        the tick that sends it to the board, counted by the loop (the connection is checked
        alive first; the tick stream must show the estop too). How long the service took to
        read the request is the benchmark's (bench_doors): on a loaded machine it grows with
        the load, while this count does not."""
        with self._lock:
            assert self._ask(HEALTH) == 200
            sent = self.loop.ticks
            self.operator.sendall(ESTOP)
            assert _response(self.operator)[0] == 202
            written, applied = wait_for(self.loop.estop_ticks)
            assert written >= sent
            wait_for(lambda: any(mode == "estop" and t >= applied
                                 for t, mode, _ in list(self.samples)))  # fmt: skip
        return applied - written

    def faults(self) -> set[str]:
        return {f for _, _, faults in list(self.samples) for f in faults}


def _moving(c: RunningConsole) -> None:
    """A slow goto in progress, as during a real pass."""
    with c.client() as http:
        http.post("/reset")
        assert http.post("/goto", json={"pitch_deg": 70, "azimuth_deg": 20,
                                        "max_rate_deg_s": 5}).status_code == 202
        wait_for(lambda: http.get("/state").json()["mode"] == "goto")


def _alive_and_latched(c: RunningConsole, ticks: Ticks) -> None:
    with c.client() as http:
        assert http.get("/health").status_code == 200
        state = http.get("/state").json()
    assert state["mode"] == "estop"
    assert state["faults"] == [] and not ticks.faults()


@contextmanager
def _watched_while_moving(c: RunningConsole) -> Iterator[tuple[RunningConsole, Ticks]]:
    """``c`` in a goto, its ticks watched (for the estop's lag) until the block ends."""
    ticks = Ticks(c)
    _moving(c)
    try:
        yield c, ticks
    finally:
        ticks.close()


@pytest.fixture
def door(console: RunningConsole) -> Iterator[tuple[RunningConsole, Ticks]]:
    with _watched_while_moving(console) as watched:
        yield watched


def test_1100_idle_connections_per_door_crash_nothing_and_an_estop_gets_through(door):
    c, ticks = door
    rotctld = c.app.state.sky.rotctld
    stats = c.server.http_door
    socks: list[socket.socket] = []
    try:
        # descriptors beyond select()'s 1024 on both ends: the old selector crashed here
        for _ in range(1100):
            socks.append(socket.create_connection(_address(c), timeout=30))
        for _ in range(1100):
            socks.append(socket.create_connection(("127.0.0.1", rotctld.port), timeout=30))
        wait_for(lambda: stats.evicted + stats.refused >= 1100 - MAX_HTTP_CONNECTIONS, 120)
        wait_for(lambda: rotctld.evicted >= 1100 - MAX_ROTCTLD_CLIENTS, 120)
        assert len(c.server.server_state.connections) <= MAX_HTTP_CONNECTIONS
        assert rotctld.client_count <= MAX_ROTCTLD_CLIENTS
        # the operator's established connection stays (the newest idle one makes room)
        assert ticks.estop_lag() <= ESTOP_WITHIN_TICKS
        with _request(c, "GET /api/v1/health HTTP/1.1\r\nHost: 127.0.0.1\r\n") as fresh:
            assert _response(fresh)[0] == 200  # and a newcomer still gets in
        with socket.create_connection(("127.0.0.1", rotctld.port), timeout=30) as rot:
            rot.sendall(b"p\n")
            assert rot.recv(100).count(b"\n") == 2  # rotctld answers a newcomer too
        _alive_and_latched(c, ticks)
    finally:
        for s in socks:
            s.close()


def test_idle_connections_are_closed_at_each_door(console):
    rotctld = console.app.state.sky.rotctld
    rotctld.idle_timeout_s = 0.3
    console.server.config.http.idle_timeout_s = 0.3
    with (socket.create_connection(_address(console), timeout=30) as http_sock,
          socket.create_connection(("127.0.0.1", rotctld.port), timeout=30) as rot_sock):
        assert http_sock.recv(10) == b""  # closed by the server, having sent nothing
        assert rot_sock.recv(10) == b""
    assert console.server.http_door.idle_closed >= 1
    # half a request head then silence: closed too (no slowloris)
    with _request(console, "GET /api/v1/state HTTP/1.1\r\nHost: 127.0.0.1") as slow:
        assert slow.recv(10) == b""


def test_a_request_head_beyond_its_limit_is_refused_with_431(console):
    filler = "X-Filler: " + "a" * 1000 + "\r\n"
    head = ("GET /api/v1/state HTTP/1.1\r\nHost: 127.0.0.1\r\n"
            + filler * (MAX_HEAD_BYTES // 1000 + 2))
    with _request(console, head) as sock:
        status, body = _response(sock)
    assert status == 431 and str(MAX_HEAD_BYTES) in body.decode()


def test_a_2_mb_body_is_refused_before_it_is_read(door):
    c, ticks = door
    size = 2 * 1024 * 1024
    head = ("POST /api/v1/goto HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
            f"Content-Length: {size}\r\n")  # fmt: skip
    with _request(c, head) as sock:  # only the head is sent: the answer may not wait for more
        status, body = _response(sock)
    assert status == 413
    detail = json.loads(body)["detail"][0]
    assert detail["loc"] == ["body"] and detail["ctx"]["limit_bytes"] == MAX_BODY_BYTES
    assert detail["input"] == size and str(MAX_BODY_BYTES) in detail["msg"]
    assert ticks.estop_lag() <= ESTOP_WITHIN_TICKS
    _alive_and_latched(c, ticks)


def test_a_1_gb_streamed_body_is_cut_at_the_limit_and_an_estop_meanwhile_acts(door):
    c, ticks = door
    head = ("POST /api/v1/goto HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
            "Transfer-Encoding: chunked\r\n")  # fmt: skip
    sock = _request(c, head)
    chunk = b"%x\r\n%s\r\n" % (65536, b" " * 65536)
    sent = [0]
    lag: list[int] = []

    def send() -> None:
        try:
            for i in range(1024 * 1024 * 1024 // 65536):
                sock.sendall(chunk)
                sent[0] += 65536
                if i == 4:  # the body is streaming in: the operator hits the estop
                    threading.Thread(target=lambda: lag.append(ticks.estop_lag())).start()
        except OSError:
            pass  # the server closed the connection after its 413

    sender = threading.Thread(target=send)
    sender.start()
    with sock:
        status, body = _response(sock)
        sender.join(60)
    assert status == 413 and json.loads(body)["detail"][0]["ctx"]["limit_bytes"] == MAX_BODY_BYTES
    assert sent[0] < 64 * 1024 * 1024  # cut at the limit, not read to the end
    wait_for(lambda: lag)
    assert lag[0] <= ESTOP_WITHIN_TICKS
    _alive_and_latched(c, ticks)


def test_a_body_within_its_limit_is_still_read(console):
    with console.client() as http:
        padded = '{"pitch_deg": 50, "azimuth_deg": 0' + " " * 500_000 + "}"
        reply = http.post("/goto", content=padded, headers={"content-type": "application/json"})
    assert reply.status_code == 202


def test_the_rotctld_pipeline_is_answered_in_turns_and_an_estop_meanwhile_acts(door):
    c, ticks = door
    rotctld = c.app.state.sky.rotctld
    lines = 20_000  # the benchmark sends 2,000,000; here enough to be still running at the estop
    proc = subprocess.Popen(
        [sys.executable, "-m", "tests.backend.attackers", "rotctld-pipeline", "127.0.0.1",
         str(rotctld.port), str(lines)], cwd=REPO, stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        wait_for(lambda: rotctld.client_count >= 1 or proc.poll() is not None, 60)
        assert proc.poll() is None, "the pipeline ended before the estop: the test proves nothing"
        assert ticks.estop_lag() <= ESTOP_WITHIN_TICKS
        out, _ = proc.communicate(timeout=300)
    finally:
        proc.kill()
    assert json.loads(out) == {"lines": lines, "replies": lines}  # every line answered
    _alive_and_latched(c, ticks)


FLOOD_RATE_PER_S = 5.0
"""The flood test's ``ws_messages_per_s``: the limit is on the messages the server reads a
second, and a loaded machine's server read fewer than the default 50 of each client's (none
was refused). Each client sends 1500 as fast as it can, far beyond this."""


@pytest.fixture
def flood_door(console_factory) -> Iterator[tuple[RunningConsole, Ticks]]:
    with _watched_while_moving(console_factory(ws_messages_per_s=FLOOD_RATE_PER_S)) as watched:
        yield watched


def test_a_websocket_jog_flood_is_rate_limited_and_an_estop_meanwhile_acts(flood_door):
    c, ticks = flood_door
    proc = subprocess.Popen(
        [sys.executable, "-m", "tests.backend.attackers", "ws-flood", c.ws_url, "5", "1500"],
        cwd=REPO, stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        wait_for(lambda: any(m == "jog" for _, m, _ in list(ticks.samples))
                 or proc.poll() is not None, 60)  # fmt: skip
        assert proc.poll() is None, "the flood ended before the estop: the test proves nothing"
        assert ticks.estop_lag() <= ESTOP_WITHIN_TICKS
        out, _ = proc.communicate(timeout=300)
    finally:
        proc.kill()
    counts = json.loads(out)
    assert counts["sent"] == 5 * 1500
    assert counts["refused_429"] >= 1  # told it is over its rate
    assert counts["acks"] + counts["errors"] < counts["sent"]  # the excess was dropped
    _alive_and_latched(c, ticks)
    # the refusal names the configured rate
    with connect(c.ws_url, open_timeout=30) as ws:
        for _ in range(int(FLOOD_RATE_PER_S) * 4):
            ws.send(JOG)
        refusal = wait_for(lambda: _refusal(ws), 30)
    assert f"more than {FLOOD_RATE_PER_S:g} messages/s" in refusal["detail"]


def _refusal(ws: Any) -> dict[str, Any] | None:
    """The next 429 the socket reads, None for any other message."""
    reply = json.loads(ws.recv(timeout=30))
    return reply if reply.get("type") == "error" and reply.get("status") == 429 else None


def _controller_body(http: httpx.Client, lut_size: int) -> dict[str, Any]:
    body = http.get("/controller").json()
    return {**body, "inference": "lut", "lut_size": lut_size}


def test_a_lookup_table_beyond_its_bound_is_a_422_naming_lut_size(console):
    with console.client() as http:
        reply = http.put("/controller", json=_controller_body(http, MAX_LUT_SIZE + 899))
    assert reply.status_code == 422
    error = reply.json()["detail"][0]
    assert error["loc"][-1] == "lut_size" and str(MAX_LUT_SIZE) in error["msg"]


def test_a_lookup_table_is_built_off_the_event_loop_while_an_estop_acts(console):
    ticks = Ticks(console)
    order: list[str] = []
    with httpx.Client(base_url=console.api, timeout=120) as http:
        body = _controller_body(http, MAX_LUT_SIZE)

        def put() -> None:
            reply = http.put("/controller", json=body)
            order.append(f"put {reply.status_code}")

        builder = threading.Thread(target=put)
        builder.start()
        wait_for(lambda: any(t.name.startswith("asyncio_") for t in threading.enumerate()))
        lag = ticks.estop_lag()
        order.append("estop")
        builder.join(120)
        assert http.get("/controller").json()["lut_size"] == MAX_LUT_SIZE
    assert order == ["estop", "put 200"], "the table was built before the estop: proves nothing"
    assert lag <= ESTOP_WITHIN_TICKS
    _alive_and_latched(console, ticks)
    ticks.close()


def test_a_240_h_prediction_runs_off_the_event_loop_and_beyond_it_is_a_422(door):
    c, ticks = door
    with httpx.Client(base_url=c.api, timeout=120) as http:
        too_far = http.post("/track", json={"tle": TLE, "observer": LONDON, "hours": 241,
                                            "start": False,
                                            "from_unix_s": FROM_UNIX_S})  # fmt: skip
        assert too_far.status_code == 422 and too_far.json()["detail"][0]["loc"][-1] == "hours"
        replies: list[httpx.Response] = []
        predictor = threading.Thread(target=lambda: replies.append(http.post(
            "/track", json={"tle": TLE, "observer": LONDON, "hours": 240, "start": False,
                            "from_unix_s": FROM_UNIX_S})))
        predictor.start()
        lag = ticks.estop_lag()
        predictor.join(120)
    assert replies[0].status_code == 202 and len(replies[0].json()["passes"]) > 20
    assert lag <= ESTOP_WITHIN_TICKS
    _alive_and_latched(c, ticks)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 0.2), min_size=1, max_size=300))
def test_the_message_rate_never_lets_more_than_burst_plus_rate_times_elapsed(gaps):
    rate = MessageRate(rate_per_s=50.0, burst=10)
    t, allowed = 0.0, 0
    for gap in gaps:
        t += gap
        allowed += rate.allow(t)
    assert allowed <= 10 + 50.0 * t + 1e-9
    assert allowed + rate.dropped == len(gaps)


def test_the_precise_selector_watches_descriptors_beyond_select_s_1024():
    raise_open_file_limit()
    a, b = socket.socketpair()
    high = os.dup2(a.fileno(), 1500)
    selector = PreciseEpollSelector()
    try:
        assert selector.precise
        selector.register(high, selectors.EVENT_READ, "high")
        assert selector.select(0.002) == []  # the timer ends the wait; nothing is ready
        b.sendall(b"x")
        ready = selector.select(1.0)
        assert [(key.data, events) for key, events in ready] == [("high", selectors.EVENT_READ)]
    finally:
        selector.close()
        os.close(high)
        a.close()
        b.close()

"""WebSocket /api/v1/ws: telemetry at the client's rate, commands with ack/error replies, and a
client that does not read never holds up the loop or the other clients."""

from __future__ import annotations

import json
import socket
import time

import jsonschema_rs
from websockets.sync.client import connect

from tests.backend.conftest import wait_for


def _next(ws, kind: str) -> dict:
    while True:
        message = json.loads(ws.recv(timeout=10))
        if message["type"] == kind:
            return message


def test_frames_are_state_snapshots_with_the_contract_fields(shared_console):
    with connect(shared_console.ws_url) as ws:
        frame = _next(ws, "state")
    assert frame["mode"] == "idle"
    assert {"pitch_deg", "azimuth_deg", "motors", "loop", "link"} <= set(frame)


def test_a_lower_rate_gives_fewer_frames_than_the_default(shared_console):
    def frames_in(url: str, seconds: float) -> int:
        with connect(url) as ws:
            _next(ws, "state")
            end = time.monotonic() + seconds
            n = 0
            while time.monotonic() < end:
                ws.recv(timeout=10)
                n += 1
            return n

    slow = frames_in(shared_console.ws_url + "?rate_hz=5", 1.0)
    fast = frames_in(shared_console.ws_url + "?rate_hz=50", 1.0)
    assert slow < fast


def test_jog_stop_and_set_rate_are_acknowledged(console):
    with connect(console.ws_url) as ws:
        ws.send(json.dumps({"type": "jog", "pitch_rate_deg_s": 2, "azimuth_rate_deg_s": 0}))
        assert _next(ws, "ack") == {"type": "ack", "command": "jog"}
        assert _next(ws, "state")["mode"] in ("jog", "hold")
        ws.send(json.dumps({"type": "stop"}))
        assert _next(ws, "ack") == {"type": "ack", "command": "stop"}
        ws.send(json.dumps({"type": "set_rate", "rate_hz": 10}))
        assert _next(ws, "ack") == {"type": "ack", "command": "set_rate"}


def test_bad_commands_get_error_replies_and_the_socket_stays_open(console):
    with connect(console.ws_url) as ws:
        ws.send(json.dumps({"type": "jog", "pitch_rate_deg_s": 1e6, "azimuth_rate_deg_s": 0}))
        error = _next(ws, "error")
        assert error["status"] == 422 and "pitch_rate_deg_s" in error["detail"]
        ws.send(json.dumps({"type": "set_rate", "rate_hz": 5000}))
        assert "rate_hz" in _next(ws, "error")["detail"]
        ws.send("not json")
        assert _next(ws, "error")["status"] == 422
        ws.send(json.dumps({"type": "fly"}))
        assert _next(ws, "error")["status"] == 422
        ws.send(json.dumps({"type": "estop"}))
        _next(ws, "ack")
        ws.send(json.dumps({"type": "jog", "pitch_rate_deg_s": 1, "azimuth_rate_deg_s": 0}))
        refused = _next(ws, "error")
        assert refused["status"] == 409 and "estop is latched" in refused["detail"]
        assert _next(ws, "state")["mode"] == "estop"


def test_a_rate_above_the_loop_rate_is_refused_at_connect(shared_console):
    with connect(shared_console.ws_url + "?rate_hz=1000") as ws:
        error = _next(ws, "error")
    assert error["status"] == 422 and "[1, 200] Hz" in error["detail"]


def test_a_client_that_never_reads_does_not_hold_up_the_loop_or_other_clients(console):
    # a raw socket that completes the handshake and then never reads a byte
    host, port = console.base_url.removeprefix("http://").split(":")
    stuck = socket.create_connection((host, int(port)))
    stuck.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    stuck.sendall(
        b"GET /api/v1/ws?rate_hz=200 HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n"
        b"Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
        b"Sec-WebSocket-Version: 13\r\n\r\n"
    )
    try:
        with console.client() as http:
            ticks0 = http.get("/state").json()["loop"]["ticks"]
            with connect(console.ws_url + "?rate_hz=50") as ws:
                for _ in range(100):  # two seconds of frames while the stuck client piles up
                    _next(ws, "state")
            ticks1 = http.get("/state").json()["loop"]["ticks"]
            assert ticks1 - ticks0 > 200  # the loop kept ticking (200 Hz nominal)
            wait_for(lambda: http.get("/health").json()["control_loop_running"])
    finally:
        stuck.close()


def test_a_message_of_unknown_type_is_refused_naming_the_allowed_types(shared_console):
    with connect(shared_console.ws_url) as ws:
        ws.send(json.dumps({"type": "fly", "pitch_rate_deg_s": 1}))
        error = _next(ws, "error")
        ws.send(json.dumps({"pitch_rate_deg_s": 1}))
        untyped = _next(ws, "error")
    assert error == {"type": "error", "status": 422,
                     "detail": "type = 'fly' must be one of jog, stop, estop, set_rate"}
    assert untyped["status"] == 422 and 'must be an object with a "type"' in untyped["detail"]


def _validator(document: dict, component: str) -> jsonschema_rs.Draft202012Validator:
    """A validator for one component of the OpenAPI document (its references resolved in it)."""
    root = {"$ref": f"#/components/schemas/{component}", "components": document["components"]}
    return jsonschema_rs.Draft202012Validator(root)


def test_the_openapi_document_describes_the_messages_the_socket_takes_and_sends(shared_console):
    with shared_console.client() as http:
        document = http.get(shared_console.base_url + "/openapi.json").json()
        config = http.get("/config").json()
    schemas = document["components"]["schemas"]
    client = schemas["WsClientMessage"]
    assert client["discriminator"]["propertyName"] == "type"
    assert set(client["discriminator"]["mapping"]) == {"jog", "stop", "estop", "set_rate"}
    assert set(schemas["WsServerMessage"]["discriminator"]["mapping"]) == {"state", "ack", "error"}
    # narrowed to this console: the jog rates' limit and the loop rate
    limit = config["limits"]["max_rate_deg_s"]
    rate = schemas["WsJog"]["properties"]["pitch_rate_deg_s"]
    assert (rate["minimum"], rate["maximum"]) == (-limit, limit)
    rate_hz = schemas["WsSetRate"]["properties"]["rate_hz"]
    assert (rate_hz["minimum"], rate_hz["maximum"]) == (1, config["rates"]["loop_rate_hz"])

    takes, sends = _validator(document, "WsClientMessage"), _validator(document, "WsServerMessage")
    jog = {"type": "jog", "pitch_rate_deg_s": 0, "azimuth_rate_deg_s": 0}
    assert takes.is_valid(jog) and takes.is_valid({"type": "set_rate", "rate_hz": 20})
    assert not takes.is_valid({"type": "fly"})
    assert not takes.is_valid({"type": "set_rate", "rate_hz": 5000})
    with connect(shared_console.ws_url) as ws:
        frames = [_next(ws, "state")]
        ws.send(json.dumps({"type": "set_rate", "rate_hz": 20}))
        frames.append(_next(ws, "ack"))
        ws.send(json.dumps({"type": "set_rate", "rate_hz": "20"}))
        frames.append(_next(ws, "error"))
    for frame in frames:
        assert sends.is_valid(frame), (frame["type"], [e.message for e in sends.iter_errors(frame)])

"""Hostile inputs, tried at the doors where they were found, on a real console: every one of
them (and its neighbours) answers a 4xx naming the field, never a 500, never an
echo of more than a short excerpt, and nothing moves."""

from __future__ import annotations

import json

import httpx
import pytest
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect

from backend.doors import WS_MAX_MESSAGE_BYTES, body_limit_for
from tests.backend.conftest import run_console

API = "/api/v1"

BIG = "1" + "0" * 400
DEEP = "[" * 100_000 + "]" * 100_000
P2P = {"kind": "point-to-point", "start": {"pitch_deg": 40, "azimuth_deg": 0},
       "end": {"pitch_deg": 50, "azimuth_deg": 0}}

# (method, path, raw body, content type, the field the 422 names or None for the body)
REST_CASES: list[tuple[str, str, str | None, str | None, str | None]] = [
    ("GET", f"/sessions/{2**64}", None, None, "session_id"),
    ("GET", f"/sessions/{2**63}", None, None, "session_id"),
    ("GET", f"/sessions/{2**64}/download", None, None, "session_id"),
    ("DELETE", f"/sessions/{2**64}", None, None, "session_id"),
    ("POST", f"/sessions/{2**64}/stop", None, None, "session_id"),
    ("GET", f"/sessions?offset={2**64}", None, None, "offset"),
    ("GET", "/sessions?limit=100000", None, None, "limit"),
    ("POST", "/sessions", json.dumps({"name": "   "}), "application/json", "name"),
    ("POST", "/sessions", json.dumps({"name": "\t\n"}), "application/json", "name"),
    ("POST", "/sessions", json.dumps({"name": "a", "decimation": 1.5}), "application/json",
     "decimation"),
    ("POST", "/sessions", json.dumps({"name": "a", "decimation": "2"}), "application/json",
     "decimation"),
    ("POST", "/trajectories", json.dumps({"kind": "paper-sim", "duration_s": 1e308}),
     "application/json", "duration_s"),
    ("POST", "/trajectories", f'{{"kind": "paper-sim", "duration_s": {BIG}}}',
     "application/json", "duration_s"),
    ("POST", "/trajectories", json.dumps({"kind": "paper-exp", "duration_s": 0}),
     "application/json", "duration_s"),
    ("POST", "/trajectories", json.dumps({"kind": "waypoints", "points": [1, 2, 3]}),
     "application/json", "points"),
    ("POST", "/trajectories", json.dumps({"kind": "waypoints", "points": "abc"}),
     "application/json", "points"),
    ("POST", "/trajectories", json.dumps({"kind": "waypoints", "points": [[0, 45], [1, 2]]}),
     "application/json", "points"),
    ("POST", "/trajectories", json.dumps({"kind": ["sine"]}), "application/json", "kind"),
    ("POST", "/trajectories", json.dumps({"kind": {"a": 1}}), "application/json", "kind"),
    ("POST", "/trajectories", json.dumps({"kind": None}), "application/json", "kind"),
    ("POST", "/trajectories", json.dumps({**P2P, "dwell_s": "1"}), "application/json",
     "dwell_s"),
    ("POST", "/trajectories", json.dumps({**P2P, "dwell_s": None}), "application/json",
     "dwell_s"),
    ("POST", "/trajectories", json.dumps({**P2P, "max_rate_deg_s": 1e-300}),
     "application/json", "max_rate_deg_s"),
    ("POST", "/trajectories", json.dumps({"kind": "sine", "duration_s": 5,
                                          "pitch": {"omega_rad_s": 1e6}}),
     "application/json", "omega_rad_s"),
    ("POST", "/trajectories", DEEP, "application/json", None),
    ("POST", "/trajectories", json.dumps({"kind": "waypoints",
                                          "points": [[0, 45, 0], [0.005, 80, 0]]}),
     "application/json", "speed1_deg_s (slider D)"),
    ("POST", "/trajectories", "t_s,pitch_deg,azimuth_deg\n0,45,0\n0.005,80,0\n", "text/plain",
     "speed1_deg_s (slider D)"),
    ("POST", "/trajectories", "0,45,0\r1,46,0\r0\r", "text/csv", None),
    ("POST", "/trajectories", "0,45,0\n1,nan,0\n", "text/csv", None),
    ("GET", "/trajectories/" + "x" * 1000, None, None, "trajectory_id"),
    ("POST", "/goto", json.dumps({"pitch_deg": "45", "azimuth_deg": 0}), "application/json",
     "pitch_deg"),
    ("POST", "/goto", json.dumps({"pitch_deg": " 46 ", "azimuth_deg": 0}), "application/json",
     "pitch_deg"),
    ("POST", "/goto", json.dumps({"pitch_deg": True, "azimuth_deg": 0}), "application/json",
     "pitch_deg"),
    ("POST", "/goto", f'{{"pitch_deg": {BIG}, "azimuth_deg": 0}}', "application/json",
     "pitch_deg"),
    ("POST", "/goto", json.dumps({"pitch_deg": 50, "azimuth_deg": 0, "max_rate_deg_s": 1e-300}),
     "application/json", "max_rate_deg_s"),
    ("POST", "/goto", json.dumps({"pitch_deg": 50, "azimuth_deg": 0, "max_rate_deg_s": 0}),
     "application/json", "max_rate_deg_s"),
    ("POST", "/goto", DEEP, "application/json", None),
    ("POST", "/goto", "x" * 4_000_000, "application/json", None),
    ("POST", "/jog", json.dumps({"pitch_rate_deg_s": "5", "azimuth_rate_deg_s": 0}),
     "application/json", "pitch_rate_deg_s"),
    ("POST", "/jog", json.dumps({"pitch_rate_deg_s": 1e308, "azimuth_rate_deg_s": 0}),
     "application/json", "pitch_rate_deg_s"),
    ("POST", "/board/zero", json.dumps({"pitch_deg": False, "azimuth_deg": True}),
     "application/json", "pitch_deg"),
    ("PUT", "/controller", json.dumps({"preset": ["table-iii"]}), "application/json", "preset"),
    ("PUT", "/controller", json.dumps({"preset": {"a": 1}}), "application/json", "preset"),
    ("PUT", "/controller", json.dumps({"preset": None}), "application/json", "preset"),
    ("PUT", "/controller", DEEP, "application/json", None),
    ("PUT", "/pointing/offset", json.dumps({"pitch_deg": "1", "azimuth_deg": 0}),
     "application/json", "pitch_deg"),
    ("POST", "/pointing/sync", json.dumps({"pitch_deg": True, "azimuth_deg": 0}),
     "application/json", "pitch_deg"),
    ("POST", "/track", f'{{"tle": "x", "hours": {BIG}}}', "application/json", "hours"),
    ("POST", "/track", json.dumps({"tle": "x", "hours": 1e-300}), "application/json", "hours"),
    ("POST", "/track", json.dumps({"tle": "x", "pass_index": 10**30}), "application/json",
     "pass_index"),
]
GAINS = {"kp0": 35.0, "ki0": 87.0}
for name, value in (("kp0", -35), ("ki0", -1), ("kp0", 1e308), ("ki0", 1e308), ("k_e", 0),
                    ("k_ec", -1), ("ku1", -1), ("ku2", 1e6), ("rate_limit_deg_s", 1e308),
                    ("rate_limit_deg_s", 1e-300), ("kp0", "35")):
    REST_CASES.append(("PUT", "/controller", json.dumps(
        {"mode": "pi", "pitch": {**GAINS, name: value}, "azimuth": GAINS}), "application/json",
        name))


@pytest.fixture(scope="module")
def console(tmp_path_factory):
    with run_console(tmp_path_factory.mktemp("hostile")) as running:
        yield running


@pytest.mark.parametrize(("method", "path", "body", "ctype", "field"), REST_CASES,
                         ids=[f"{m} {p[:30]} {(b or '')[:40]}" for m, p, b, _, _ in REST_CASES])
def test_a_hostile_rest_input_gets_a_short_422_naming_the_field_and_nothing_moves(
    console, method, path, body, ctype, field
):
    with httpx.Client(base_url=console.api, timeout=60) as http:
        reply = http.request(method, path, content=body,
                             headers={"content-type": ctype} if ctype else {})
        # a body beyond the route's limit is refused before it is read (backend/doors.py)
        too_large = isinstance(body, str) and len(body) > body_limit_for(API + path)
        assert reply.status_code == (413 if too_large else 422), reply.text[:500]
        assert len(reply.content) < 2000  # an excerpt, not an echo of a 4 MB body
        detail = reply.json()["detail"]
        if too_large:
            assert detail[0]["ctx"]["limit_bytes"] == body_limit_for(API + path), detail
        if field is not None:
            assert any(field in map(str, d["loc"]) for d in detail), detail
        assert http.get("/state").json()["mode"] == "idle"


def test_options_answers_204_with_the_methods_and_no_cors_permission(console):
    reply = httpx.options(console.api + "/goto", headers={
        "Origin": "http://evil.example", "Access-Control-Request-Method": "POST"})
    assert reply.status_code == 204 and reply.headers["allow"] == "POST, OPTIONS"
    assert "access-control-allow-origin" not in reply.headers
    assert httpx.options(console.base_url + "/").status_code == 204
    wrong = httpx.get(console.api + "/estop")
    assert wrong.status_code == 405 and wrong.headers["allow"] == "POST, OPTIONS"


# --- the door policy: Origin and Host ---------------------------------------------------------

MOVES = [("POST", "/estop", None), ("POST", "/reset", None), ("POST", "/stop", None),
         ("POST", "/goto", {"pitch_deg": 50, "azimuth_deg": 0}),
         ("POST", "/jog", {"pitch_rate_deg_s": 1, "azimuth_rate_deg_s": 0}),
         ("PUT", "/controller", {"preset": "table-iii"})]


@pytest.mark.parametrize("headers", [
    {"Origin": "http://evil.example"},
    {"Origin": "null"},
    {"Origin": "http://127.0.0.1:1"},  # another port is another origin
    {"Sec-Fetch-Site": "cross-site"},
    {"Host": "evil.example"},  # DNS rebinding
    {"Host": "evil.example", "Origin": "http://evil.example"},
])
def test_a_request_from_another_origin_or_host_is_refused_403_and_changes_nothing(
    console, headers
):
    with console.client() as http:
        for method, path, body in MOVES:
            reply = http.request(method, path, json=body, headers=headers)
            assert reply.status_code == 403, (path, reply.text)
            assert "detail" in reply.json()
        created = http.post("/trajectories", content="0,45,0\n5,50,0\n",
                            headers={"content-type": "text/plain", **headers})
        assert created.status_code == 403
        assert http.get("/state").json()["mode"] == "idle"


def test_the_consoles_own_page_and_clients_without_origin_are_served(console):
    own = {"Origin": console.base_url}
    with console.client() as http:
        assert http.post("/stop", headers=own).status_code == 202
        assert http.post("/stop").status_code == 202  # curl, scripts: no Origin
        assert http.get("/state", headers={"Origin": "http://evil.example"}).status_code == 200
        assert httpx.get(console.base_url.replace("127.0.0.1", "localhost") + "/api/v1/state"
                         ).status_code == 200


def test_a_websocket_handshake_from_another_origin_or_host_is_refused(console):
    for headers in ({"Origin": "http://evil.example"}, {"Host": "evil.example"}):
        with pytest.raises(InvalidStatus) as refused:
            connect(console.ws_url, additional_headers=headers, open_timeout=20)
        assert refused.value.response.status_code == 403
    with connect(console.ws_url, additional_headers={"Origin": console.base_url}) as ws:
        assert json.loads(ws.recv(timeout=20))["type"] == "state"


# --- the WebSocket: replies for everything, short ---------------------------------------------

WS_CASES = [
    f'{{"type": "jog", "pitch_rate_deg_s": {BIG}, "azimuth_rate_deg_s": 0}}',
    DEEP,
    '{"type": "jog", "pitch_rate_deg_s": "5", "azimuth_rate_deg_s": 0}',
    '{"type": "jog", "pitch_rate_deg_s": true, "azimuth_rate_deg_s": 0}',
    '{"type": "set_rate", "rate_hz": 1e-300}',
    '{"type": "set_rate", "rate_hz": "20"}',
    f'{{"type": "set_rate", "rate_hz": {BIG}}}',
    '{"type": ["jog"]}',
    '[1, 2, 3]',
    '"x' + "y" * 4_000_000 + '"',
    "{not json" + "z" * 100_000,
    '{"type": "' + "q" * 100_000 + '"}',
]


def _reply(ws) -> dict:
    while True:
        message = json.loads(ws.recv(timeout=20))
        if message["type"] != "state":
            return message


def test_every_hostile_websocket_frame_gets_a_short_error_reply_and_the_socket_stays(console):
    with connect(console.ws_url, max_size=None) as ws:
        for frame in WS_CASES:
            if len(frame.encode()) > WS_MAX_MESSAGE_BYTES:
                continue  # the next test: closed by the protocol's size limit
            ws.send(frame)
            reply = _reply(ws)
            assert reply["type"] == "error" and reply["status"] == 422, (frame[:60], reply)
            assert len(json.dumps(reply)) < 400, reply
        ws.send(b"\x00binary")
        assert _reply(ws)["status"] == 422
        ws.send('{"type": "set_rate", "rate_hz": 20}')
        assert _reply(ws) == {"type": "ack", "command": "set_rate"}
        assert json.loads(ws.recv(timeout=20))["type"] == "state"  # telemetry still flows
    with console.client() as http:
        assert http.get("/state").json()["mode"] == "idle"


def test_a_frame_beyond_the_message_limit_closes_with_1009_and_nothing_moves(console):
    """Frames beyond WS_MAX_MESSAGE_BYTES are not read: the socket closes with 1009 (message
    too big, RFC 6455) naming the limit; a new connection works."""
    for frame in (f for f in WS_CASES if len(f.encode()) > WS_MAX_MESSAGE_BYTES):
        ws = connect(console.ws_url, max_size=None)
        # the server closes (1009) and drops the TCP connection, maybe while the frame is
        # still being sent: either the send or the next receive fails, never a reply
        with pytest.raises((ConnectionClosed, OSError)):
            ws.send(frame)
            _reply(ws)
        ws.close()
        received = ws.protocol.close_rcvd
        if received is not None:
            assert received.code == 1009, received
    with connect(console.ws_url) as ws:
        assert json.loads(ws.recv(timeout=20))["type"] == "state"
    with console.client() as http:
        assert http.get("/state").json()["mode"] == "idle"


def count_of_inputs_tried_by_hand() -> int:
    """For the closing note: every input these tests send with the expectation of a 4xx."""
    return (len(REST_CASES) + 6 * (len(MOVES) + 1) + 2 + len(WS_CASES) + 1
            + 3)  # OPTIONS/405 probes

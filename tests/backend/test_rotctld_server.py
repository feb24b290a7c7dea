"""The rotctld server of a real console (uvicorn, simulated pedestal), driven by Hamlib's own
client ``rotctl -m 2`` (Debian's libhamlib-utils) and by raw sockets replaying Gpredict."""

from __future__ import annotations

import logging
import shutil
import socket
import subprocess
import time
from collections.abc import Iterator

import pytest

from tests.backend.conftest import RunningConsole, run_console, wait_for

ROTCTL = shutil.which("rotctl") or "/usr/bin/rotctl"
pytestmark = pytest.mark.skipif(
    not shutil.which("rotctl"), reason="needs Hamlib's rotctl (apt-get install libhamlib-utils)"
)


def _rotctld_port(console) -> int:
    with console.client() as http:
        info = http.get("/rotctld").json()
    assert info["enabled"] and info["host"] == "127.0.0.1"
    return int(info["port"])


def _rotctl(port: int, *commands: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [ROTCTL, "-m", "2", "-r", f"127.0.0.1:{port}", *commands],
        capture_output=True, text=True, timeout=30, check=False,
    )


def _state(console) -> dict:
    with console.client() as http:
        return http.get("/state").json()


def _still_state(console) -> dict:
    """The state once the pose holds still (two reads 0.2 s apart within 0.002 deg): after a
    goto the mode is hold while the speed loop still settles (on a loaded machine pitch moved
    0.013 deg between a read and the sync that followed it)."""
    last = [_state(console)]

    def still() -> dict | None:
        time.sleep(0.2)
        now, before = _state(console), last[0]
        last[0] = now
        moved = max(abs(now["pitch_deg"] - before["pitch_deg"]),
                    abs(now["azimuth_deg"] - before["azimuth_deg"]))
        return now if moved < 0.002 else None

    return wait_for(still)


class RawClient:
    """A line-at-a-time TCP client like Gpredict's: one send, one recv per command."""

    def __init__(self, port: int) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=10)

    def ask(self, line: bytes, *, lines: int = 1) -> bytes:
        self.sock.sendall(line)
        data = b""
        while data.count(b"\n") < lines:
            chunk = self.sock.recv(4096)
            if not chunk:
                break
            data += chunk
        return data

    def close(self) -> None:
        self.sock.close()


AT_THE_SEAM = {"sim_start_pitch_deg": 30.0, "sim_start_azimuth_deg": 179.0}


@pytest.fixture(scope="module")
def _server(tmp_path_factory) -> Iterator[RunningConsole]:
    with run_console(tmp_path_factory.mktemp("rotctld"), viser=False) as running:
        yield running


@pytest.fixture
def pedestal(_server):
    """One console for the module, at rest before each test: estop cleared, motion stopped,
    no sync offset."""
    with _server.client() as http:
        http.post("/reset").raise_for_status()
        http.post("/stop").raise_for_status()
        http.put("/pointing/offset", json={"pitch_deg": 0.0, "azimuth_deg": 0.0})
    wait_for(lambda: _state(_server)["mode"] in ("idle", "hold"))
    return _server, _rotctld_port(_server)


@pytest.fixture(scope="module")
def _seam_server(tmp_path_factory) -> Iterator[RunningConsole]:
    """A console whose simulated pedestal starts beside the -180..180 seam (pitch 30,
    azimuth 179), for the tests at the seam: the turn there from anywhere else took as long
    as what they look at."""
    with run_console(tmp_path_factory.mktemp("seam"), viser=False, **AT_THE_SEAM) as running:
        yield running


@pytest.fixture
def at_the_seam(_seam_server):
    """The seam console, at rest before each test (as ``pedestal``)."""
    with _seam_server.client() as http:
        http.post("/reset").raise_for_status()
        http.post("/stop").raise_for_status()
    wait_for(lambda: _state(_seam_server)["mode"] in ("idle", "hold"))
    return _seam_server, _rotctld_port(_seam_server)


def test_rotctl_set_then_get_reaches_the_position(pedestal) -> None:
    console, port = pedestal
    result = _rotctl(port, "P", "30", "50")
    assert result.returncode == 0, result.stderr
    wait_for(lambda: abs(_state(console)["azimuth_deg"] - 30.0) < 0.2
             and abs(_state(console)["pitch_deg"] - 50.0) < 0.2, timeout_s=30)
    got = _rotctl(port, "p")
    assert got.returncode == 0, got.stderr
    az, el = (float(x) for x in got.stdout.split())
    assert az == pytest.approx(30.0, abs=0.2) and el == pytest.approx(50.0, abs=0.2)


def test_rotctl_dump_state_shows_the_limits_we_advertise(pedestal) -> None:
    _, port = pedestal
    # rotctl prints the state its NET backend read from our \\dump_state at open
    result = _rotctl(port, "dump_state")
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert "min_az=-180.000000" in out and "max_az=360.000000" in out
    assert "min_el=0.000000" in out and "max_el=90.000000" in out


def test_rotctl_refuses_out_of_range_positions_before_sending(pedestal) -> None:
    console, port = pedestal
    before = _state(console)
    result = _rotctl(port, "P", "10", "95")
    assert result.returncode != 0 or "error" in (result.stdout + result.stderr).lower()
    assert _state(console)["mode"] == before["mode"]


def test_rotctl_azimuth_270_is_minus_90_on_the_pedestal(pedestal) -> None:
    console, port = pedestal
    assert _rotctl(port, "P", "270", "40").returncode == 0
    goal = wait_for(lambda: _state(console)["goal"])
    assert goal["azimuth_deg"] == pytest.approx(-90.0) and goal["pitch_deg"] == pytest.approx(40.0)


def test_rotctl_stop_holds_and_park_goes_to_the_park_pose(pedestal) -> None:
    console, port = pedestal
    start = _state(console)["azimuth_deg"]
    target = start - 90.0 if start > -90.0 else start + 90.0
    assert _rotctl(port, "P", f"{target:.2f}", "10").returncode == 0
    wait_for(lambda: _state(console)["mode"] == "goto")
    assert _rotctl(port, "S").returncode == 0
    wait_for(lambda: _state(console)["mode"] == "hold")
    held = _state(console)["azimuth_deg"]
    assert min(start, target) < held < max(start, target)  # stopped on the way
    assert _rotctl(port, "K").returncode == 0
    wait_for(lambda: _state(console)["mode"] == "goto")
    assert _state(console)["goal"] == {"pitch_deg": 90.0, "azimuth_deg": 0.0}  # park pose


def test_rotctl_move_jogs_until_stop(pedestal) -> None:
    console, port = pedestal
    start = _state(console)["azimuth_deg"]
    # one rotctl process: move right at 20 %, wait 2 s (longer than the 0.5 s dead-man; 4.5.4
    # pauses whole seconds only), then stop; the server must keep the jog alive in between
    result = _rotctl(port, "M", "16", "20", "pause", "2", "S")
    assert result.returncode == 0, result.stderr
    wait_for(lambda: _state(console)["mode"] == "hold")
    moved = _state(console)["azimuth_deg"] - start
    assert moved > 4.0  # 20 % of 19.9 deg/s for 2 s is 8 deg, less the ramps


def test_rotctl_get_info_and_status(pedestal) -> None:
    _, port = pedestal
    info = _rotctl(port, "_")
    assert info.returncode == 0
    assert info.stdout.strip() == "Parallel antenna pedestal, 2-DOF (two sliders on a rail)"


def test_gpredict_replay_two_decimals_get_stop_quit(pedestal) -> None:
    console, port = pedestal
    gpredict = RawClient(port)
    try:
        assert gpredict.ask(b"P 45.00 30.00\n") == b"RPRT 0\n"
        time.sleep(0.1)
        reply = gpredict.ask(b"p\n", lines=2)
        az, el = (float(x) for x in reply.decode().split())
        assert -180.0 <= az <= 180.0 and 0.0 <= el <= 90.0
        assert reply.count(b"\n") == 2 and all(len(x.split(b".")[1]) == 2
                                               for x in reply.split())
        assert gpredict.ask(b"P 45.00 30.00\n") == b"RPRT 0\n"  # the same P again
        assert gpredict.ask(b"S\n") == b"RPRT 0\n"
        gpredict.sock.sendall(b"q\n")
        assert gpredict.sock.recv(100) == b""  # closed without a reply
    finally:
        gpredict.close()
    wait_for(lambda: _state(console)["mode"] in ("hold", "idle"))


def test_every_line_is_answered_even_unknown_and_malformed_ones(pedestal) -> None:
    _, port = pedestal
    client = RawClient(port)
    try:
        assert client.ask(b"Z\n") == b"RPRT -11\n"
        assert client.ask(b"\\frobnicate\n") == b"RPRT -11\n"
        assert client.ask(b"P abc 1\n") == b"RPRT -1\n"
        assert client.ask(b"P 10\n") == b"RPRT -1\n"
        assert client.ask(b"P 10 95\n") == b"RPRT -21\n"
        assert client.ask(b"P 600 10\n") == b"RPRT -21\n"
        assert client.ask(b"M 3 50\n") == b"RPRT -1\n"
        assert client.ask(b"\\set_level SPEED 3\n") == b"RPRT -4\n"
        assert client.ask(b"P 1,5 2,5\r\n") == b"RPRT 0\n"
        for lax in (b"P 1_0 4_5\n", b"P inf 10\n", b"P nan 10\n", b"P 0x10 10\n"):
            assert client.ask(lax) == b"RPRT -1\n", lax  # only plain decimals
        assert client.ask(b"+P 10 20\n", lines=2) == b"set_pos: 10 20\nRPRT 0\n"
        reply = client.ask(b";p\n")
        assert reply.startswith(b"get_pos:;Azimuth: ") and reply.endswith(b";RPRT 0\n")
        assert client.ask(b"+\\dump_state\n", lines=11).endswith(b"done\nRPRT 0\n")
        assert client.ask(b"s\n").endswith(b"\n")
    finally:
        client.close()


def test_several_clients_at_once_and_a_refusal_during_estop(pedestal) -> None:
    console, port = pedestal
    a, b = RawClient(port), RawClient(port)
    try:
        with console.client() as http:
            assert http.get("/rotctld").json()["clients"] == 2
            http.post("/estop")
        assert a.ask(b"P 10 20\n") == b"RPRT -9\n"  # rejected: estop is latched
        assert b.ask(b"R 1\n") == b"RPRT -9\n"  # R never clears an estop
        assert _state(console)["mode"] == "estop"
        with console.client() as http:
            assert http.post("/reset").status_code == 202  # the operator's act
        wait_for(lambda: _state(console)["mode"] == "idle")
        assert b.ask(b"R 1\n") == b"RPRT 0\n"  # outside estop/fault, R stops (nothing moves)
        assert a.ask(b"P 10 20\n") == b"RPRT 0\n"
        reply = b.ask(b"p\n", lines=2)
        assert len(reply.split()) == 2
    finally:
        a.close()
        b.close()


def test_sync_offset_is_applied_to_what_rotctld_reports_and_accepts(pedestal) -> None:
    console, port = pedestal
    client = RawClient(port)
    try:
        # At rest with the motors off (estop, then the operator's reset: idle), so that the
        # pose cannot move between the test's read and the sync's: in hold the speed loop
        # still settled by 0.013 deg under load, even after two reads 0.2 s apart agreed.
        with console.client() as http:
            http.post("/estop")
            assert http.post("/reset").status_code == 202
        wait_for(lambda: _state(console)["mode"] == "idle")
        here = _still_state(console)
        pitch, azimuth = here["pitch_deg"], here["azimuth_deg"]
        with console.client() as http:
            # the beam is really on a beacon 0.5 deg higher and 1 deg further clockwise
            off = http.post("/pointing/sync",
                            json={"pitch_deg": pitch + 0.5, "azimuth_deg": azimuth + 1.0})
            assert off.status_code == 200
            assert off.json()["azimuth_deg"] == pytest.approx(1.0, abs=0.01)
            assert off.json()["pitch_deg"] == pytest.approx(0.5, abs=0.01)
            assert http.put("/pointing/offset", json={"pitch_deg": 0.0, "azimuth_deg": 20.0}
                            ).status_code == 422
        az, el = (float(x) for x in client.ask(b"p\n", lines=2).split())
        assert az == pytest.approx(azimuth + 1.0, abs=0.02)
        assert el == pytest.approx(pitch + 0.5, abs=0.02)
        # a sky command goes to the mechanical pose minus the offset
        assert client.ask(b"P 31 50.5\n") == b"RPRT 0\n"
        # the goal (30, 50) while on the way, or the pose once there (one state per check)
        wait_for(lambda: (s := _state(console))["goal"] is not None
                 and abs(s["goal"]["azimuth_deg"] - 30.0) < 0.1
                 and abs(s["goal"]["pitch_deg"] - 50.0) < 0.1
                 or s["mode"] == "hold" and abs(s["azimuth_deg"] - 30.0) < 0.1
                 and abs(s["pitch_deg"] - 50.0) < 0.1)  # fmt: skip
    finally:
        client.close()


def test_no_rotctld_switches_the_server_off(console_factory) -> None:
    running = console_factory(rotctld=False)
    with running.client() as http:
        assert http.get("/rotctld").json() == {"enabled": False, "host": None, "port": None,
                                               "clients": 0}


def test_a_repeated_identical_p_sends_no_second_goto(pedestal, caplog) -> None:
    console, port = pedestal
    caplog.set_level(logging.INFO, logger="backend.services.commands")
    client = RawClient(port)
    try:
        here = _state(console)["azimuth_deg"]
        # 60 deg away from the seam (the module's earlier tests may leave it near +-180), a
        # move long enough that azimuth is still turning when the status is asked
        target = here - 60.0 if here > 0.0 else here + 60.0
        line = f"P {target % 360.0:.2f} 33.00\n".encode()
        assert client.ask(line) == b"RPRT 0\n"
        wait_for(lambda: _state(console)["mode"] == "goto")
        assert client.ask(line) == b"RPRT 0\n"  # Gpredict and SatNOGS repeat their P
        assert client.ask(line.replace(b"P ", b"P  ")) == b"RPRT 0\n"
        status = client.ask(b"s\n")
        assert status.startswith(b"MOVING ") and b"MOVING_AZ" in status
    finally:
        client.close()
    gotos = [r for r in caplog.records if r.getMessage().startswith("goto from rotctld")]
    assert len(gotos) == 1


def test_with_a_token_rotctld_is_off_unless_turned_on_explicitly(tmp_path) -> None:
    token = "correct-horse-battery"
    auth = {"Authorization": f"Bearer {token}"}
    with run_console(tmp_path / "a", token=token) as console:
        with console.client(headers=auth) as http:
            assert http.get("/rotctld").json()["enabled"] is False
    with run_console(tmp_path / "b", token=token, rotctld=True) as console:
        with console.client(headers=auth) as http:
            status = http.get("/rotctld").json()
        assert status["enabled"] is True and status["host"] == "127.0.0.1"


def _go_and_settle(console, client: RawClient, azimuth_deg: float, pitch_deg: float) -> None:
    assert client.ask(f"P {azimuth_deg:.2f} {pitch_deg:.2f}\n".encode()) == b"RPRT 0\n"
    wait_for(lambda: _state(console)["mode"] == "hold"
             and abs(_state(console)["azimuth_deg"] - azimuth_deg) < 0.2, timeout_s=60)


def test_rotctl_at_the_seam_stays_put_for_the_same_direction(at_the_seam) -> None:
    console, port = at_the_seam
    client = RawClient(port)
    try:
        _go_and_settle(console, client, 180.0, 20.0)
    finally:
        client.close()
    # -180 is where the pedestal points already: no 360 deg turn
    assert _rotctl(port, "P", "-180", "20").returncode == 0
    state = _state(console)
    assert state["goal"] is None or state["goal"]["azimuth_deg"] == pytest.approx(180.0)
    assert state["unwind"] is None
    # 0.3 deg past the seam is held at the envelope's edge (0.3 deg off), not unwound
    assert _rotctl(port, "P", "-179.7", "20").returncode == 0
    state = _state(console)
    assert state["unwind"] is None
    assert state["goal"] is None or state["goal"]["azimuth_deg"] == pytest.approx(180.0)
    got = _rotctl(port, "p")
    az = float(got.stdout.split()[0])
    assert -180.0 <= az <= 180.0 and abs(abs(az) - 180.0) < 0.2  # p reports -180..180


def test_a_p_across_the_seam_unwinds_at_the_rate_limit_logged_shown_and_flagged(
        at_the_seam, caplog) -> None:
    console, port = at_the_seam
    caplog.set_level(logging.INFO, logger="backend.sky.rotctld")
    client = RawClient(port)
    try:
        _go_and_settle(console, client, 179.0, 30.0)
        assert client.ask(b"P 181.00 30.00\n") == b"RPRT 0\n"  # 2 deg on, outside -180..180
        status = client.ask(b"s\n").decode().split()
        assert {"MOVING", "MOVING_AZ", "MOVING_LEFT"} <= set(status)  # the long way: left
        assert "MOVING_RIGHT" not in status
        unwind = _state(console)["unwind"]
        assert unwind is not None and unwind["source"] == "rotctld"
        assert unwind["to_azimuth_deg"] == pytest.approx(-179.0)
        assert unwind["turn_deg"] == pytest.approx(-358.0, abs=0.3)
        assert unwind["short_way_deg"] == pytest.approx(2.0, abs=0.3)
        rate = unwind["rate_deg_s"]
        assert rate > 10.0  # the rate limit, not the 10 deg/s goto rate
        assert unwind["expected_duration_s"] == pytest.approx(358.0 / rate, rel=0.1, abs=1.5)
        # the client's next step on the same side continues the unwind, same start
        assert client.ask(b"P 183.00 30.00\n") == b"RPRT 0\n"
        again = _state(console)["unwind"]
        assert again is not None and again["to_azimuth_deg"] == pytest.approx(-177.0)
        assert again["from_azimuth_deg"] == pytest.approx(unwind["from_azimuth_deg"])
        wait_for(lambda: _state(console)["mode"] == "hold", timeout_s=90)
        assert _state(console)["unwind"] is None
        assert _state(console)["azimuth_deg"] == pytest.approx(-177.0, abs=0.2)
    finally:
        client.close()
    events = [r for r in caplog.records
              if getattr(r, "pedestal_event", {}).get("event") == "unwind"]
    assert len(events) == 1 and "-179.00" in events[0].getMessage()


def test_an_overlapping_envelope_takes_the_short_way_and_dump_state_says_so(
        console_factory) -> None:
    console = console_factory(limits={"azimuth_min_deg": -270.0, "azimuth_max_deg": 270.0},
                              **AT_THE_SEAM)
    port = _rotctld_port(console)
    dumped = _rotctl(port, "dump_state")
    assert dumped.returncode == 0, dumped.stderr
    # the envelope in force, and 0..360 which clients with a 0..360 rotator send
    assert "min_az=-270.000000" in dumped.stdout and "max_az=360.000000" in dumped.stdout
    client = RawClient(port)
    try:
        _go_and_settle(console, client, 179.0, 30.0)
        assert client.ask(b"P 181.00 30.00\n") == b"RPRT 0\n"
        state = _state(console)
        assert state["unwind"] is None
        assert state["goal"] is None or state["goal"]["azimuth_deg"] == pytest.approx(181.0)
        wait_for(lambda: _state(console)["mode"] == "hold"
                 and abs(_state(console)["azimuth_deg"] - 181.0) < 0.2, timeout_s=60)
        az = float(client.ask(b"p\n", lines=2).split()[0])
        assert az == pytest.approx(-179.0, abs=0.2)  # p reports -180..180: 181 is -179
    finally:
        client.close()

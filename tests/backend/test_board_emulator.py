"""``pedestal board-emulator`` over a real pty, driven with pyserial: the board behaviour of
docs/serial-protocol.md (enable, speed, watchdog, estop, refusals) and the fault flags."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
import serial

from backend.boards.protocol import (
    PROTOCOL_VERSION,
    Clear,
    Enable,
    ErrorReply,
    Estop,
    Feedback,
    Frame,
    Hello,
    HelloInfo,
    MessageType,
    Query,
    ResultCode,
    Speed,
    StatusBit,
    Zero,
    encode_frame,
    encode_raw_frame,
)
from tests.backend.serial_fixtures import REPO, Client, Emulator


@pytest.fixture(scope="module")
def emulator(tmp_path_factory: pytest.TempPathFactory):
    """One emulator for the tests that leave no state behind a CLEAR + HELLO."""
    emu = Emulator(link=tmp_path_factory.mktemp("emu") / "board")
    yield emu
    emu.terminate()


@pytest.fixture
def client(emulator: Emulator):
    c = Client(emulator.path)
    c.request(Clear())
    c.request(Hello())  # a session starts disabled
    yield c
    c.close()


def _drive(client: Client, s1: float, s2: float, seconds: float) -> Feedback:
    """Keep sending SPEED at about 100 Hz for ``seconds``; the last feedback."""
    end = time.monotonic() + seconds
    fb = None
    while time.monotonic() < end:
        fb = client.request(Speed(s1, s2)) or fb
        time.sleep(0.01)
    assert isinstance(fb, Feedback)
    return fb


def test_emulator_prints_its_pty_path_links_it_and_removes_the_link_on_exit(
    tmp_path: Path,
) -> None:
    link = tmp_path / "board"
    emu = Emulator(link=link)
    assert emu.device.startswith("/dev/pts/")
    assert link.is_symlink() and str(link.readlink()) == emu.device
    log = emu.terminate()
    assert emu.proc.returncode == 0
    assert not link.exists() and not link.is_symlink()
    assert "115200 baud, watchdog 200 ms" in log


def test_hello_reports_version_watchdog_and_the_plants_encoder_scale(client: Client) -> None:
    info = client.request(Hello())
    assert isinstance(info, HelloInfo)
    assert info.protocol_version == PROTOCOL_VERSION
    assert info.watchdog_ms == 200
    assert info.counts_per_rev == pytest.approx(18 * 4 * 78 * 124.24 / 8, rel=1e-6)


def test_hello_with_another_protocol_version_is_refused(client: Client) -> None:
    assert client.request(Hello(protocol_version=99)) == ErrorReply(
        MessageType.HELLO, ResultCode.VERSION
    )


def test_speed_before_enable_is_refused_and_nothing_moves(client: Client) -> None:
    before = client.request(Query())
    for _ in range(20):
        fb = client.request(Speed(20.0, 20.0))
        assert fb.result == ResultCode.NOT_ENABLED
    time.sleep(0.1)
    after = client.request(Query())
    assert (after.counts1, after.counts2) == (before.counts1, before.counts2)
    assert after.voltage1_v == after.voltage2_v == 0.0
    assert not after.status & StatusBit.ENABLED


def test_an_enabled_board_turns_the_sliders_at_the_commanded_speeds(client: Client) -> None:
    start = client.request(Query())
    assert client.request(Enable()).status & StatusBit.ENABLED
    fb = _drive(client, 10.0, -10.0, 0.5)
    assert fb.speed1_deg_s > 5.0 and fb.speed2_deg_s < -5.0
    assert fb.counts1 > start.counts1 and fb.counts2 < start.counts2


def test_watchdog_stops_both_motors_when_speed_commands_stop(tmp_path: Path) -> None:
    emulator = Emulator(link=tmp_path / "board")
    client = Client(emulator.path)
    client.request(Enable())
    _drive(client, 10.0, 10.0, 0.3)
    time.sleep(0.5)  # more than the 200 ms watchdog; QUERY does not feed it
    fb = client.request(Query())
    assert fb.status & StatusBit.WATCHDOG and not fb.status & StatusBit.ENABLED
    assert fb.voltage1_v == fb.voltage2_v == 0.0
    assert abs(fb.speed1_deg_s) < 0.5 and abs(fb.speed2_deg_s) < 0.5
    assert client.request(Speed(10.0, 10.0)).result == ResultCode.NOT_ENABLED
    client.close()
    assert "watchdog: no SPEED/ENABLE for 200 ms; motors stopped" in emulator.terminate()


def test_queries_alone_do_not_feed_the_watchdog(client: Client) -> None:
    client.request(Enable())
    client.request(Speed(5.0, 5.0))
    end = time.monotonic() + 0.5
    while time.monotonic() < end:
        fb = client.request(Query())
    assert fb.status & StatusBit.WATCHDOG and fb.voltage1_v == 0.0


def test_estop_cuts_the_motors_and_latches_until_clear(client: Client) -> None:
    client.request(Enable())
    _drive(client, 10.0, 10.0, 0.2)
    fb = client.request(Estop())
    assert fb.status & StatusBit.ESTOP and not fb.status & StatusBit.ENABLED
    assert client.request(Enable()).result == ResultCode.LATCHED
    assert client.request(Speed(10.0, 10.0)).result == ResultCode.NOT_ENABLED
    assert client.request(Query()).voltage1_v == 0.0
    assert not client.request(Clear()).status & StatusBit.ESTOP
    assert client.request(Enable()).result == ResultCode.OK


def test_a_query_that_looks_like_a_speed_command_moves_nothing(client: Client) -> None:
    """QUERY's type with SPEED's payload, a SPEED frame turned into a reply, and a speed
    frame's bytes inside another frame's payload: none of them turns a motor."""
    client.request(Enable())
    client.request(Speed(0.0, 0.0))
    before = client.request(Query())
    speed_payload = (2000).to_bytes(2, "little", signed=True) * 2
    lookalikes = [
        encode_raw_frame(MessageType.QUERY, 77, speed_payload),
        encode_raw_frame(MessageType.SPEED | 0x80, 78, speed_payload),
        encode_raw_frame(MessageType.QUERY, 79, encode_frame(3, Speed(20.0, 20.0))[:-1]),
    ]
    replies = []
    for seq, raw in zip((77, 78, 79), lookalikes, strict=True):
        client.send_raw(raw)
        replies.append(client.reply(seq, timeout_s=0.3))
    assert replies[0] == Frame(77, ErrorReply(MessageType.QUERY, ResultCode.BAD_LENGTH))
    assert replies[1] is None  # a board->host type is never obeyed nor answered
    assert replies[2] == Frame(79, ErrorReply(MessageType.QUERY, ResultCode.BAD_LENGTH))
    client.request(Speed(0.0, 0.0))
    time.sleep(0.05)
    after = client.request(Speed(0.0, 0.0))
    assert abs(after.counts1 - before.counts1) < 20 and abs(after.counts2 - before.counts2) < 20
    assert abs(after.speed1_deg_s) < 0.5 and abs(after.speed2_deg_s) < 0.5


def test_a_frame_with_a_bad_crc_gets_no_reply_and_the_next_frame_is_answered(client) -> None:
    bad = bytearray(encode_frame(50, Query()))
    bad[-2] ^= 0x01
    client.send_raw(bytes(bad) + b"\x13\x37garbage")
    assert client.reply(50, timeout_s=0.2) is None
    client.send_raw(b"\x00")  # ends the unterminated garbage, as the host does after a loss
    assert isinstance(client.request(Query()), Feedback)


def test_zero_sets_the_counters_and_is_refused_while_enabled(client: Client) -> None:
    fb = client.request(Zero(1000, -1000))
    assert fb.result == ResultCode.OK and (fb.counts1, fb.counts2) == (1000, -1000)
    client.request(Enable())
    assert client.request(Zero(0, 0)).result == ResultCode.BUSY


def test_drop_and_corrupt_flags_lose_about_that_fraction_of_replies(tmp_path: Path) -> None:
    """--drop 0.1 --corrupt 0.1 on each direction: a request/reply pair survives with
    probability 0.8 x 0.8 = 0.64; 300 requests with the fixed seed land in a wide band."""
    emu = Emulator("--drop", "0.1", "--corrupt", "0.1", "--seed", "3", link=tmp_path / "b")
    client = Client(emu.path)
    try:
        answered = sum(client.request(Query(), timeout_s=0.05) is not None for _ in range(300))
    finally:
        client.close()
        emu.terminate()
    assert 0.5 * 300 < answered < 0.78 * 300


def test_latency_flag_delays_replies_but_they_still_arrive(tmp_path: Path) -> None:
    emu = Emulator("--latency-ms", "30", link=tmp_path / "b")
    client = Client(emu.path)
    try:
        seq = client.send(Query())
        assert client.reply(seq, timeout_s=0.015) is None
        assert isinstance(client.reply(seq, timeout_s=1.0), Frame)
    finally:
        client.close()
        emu.terminate()


def test_silent_after_stops_answering(tmp_path: Path) -> None:
    emu = Emulator("--silent-after", "1.0", link=tmp_path / "b")
    client = Client(emu.path)
    try:
        assert isinstance(client.request(Query()), Feedback)
        time.sleep(1.2)
        assert client.request(Query(), timeout_s=0.3) is None
    finally:
        client.close()
        assert "silent after 1 s" in emu.terminate()


def test_close_after_closes_the_port_under_the_console(tmp_path: Path) -> None:
    emu = Emulator("--close-after", "1.0", link=tmp_path / "b")
    client = Client(emu.path)
    try:
        assert isinstance(client.request(Query()), Feedback)
        assert "closing the port after 1 s" in emu.wait()
        with pytest.raises(serial.SerialException):
            for _ in range(50):
                client.port.write(encode_frame(1, Query()))
                client.port.read(1)
    finally:
        client.close()


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--drop", "1.5"], "--drop 1.5: must be a fraction in [0, 1]"),
        (["--baud", "10"], "--baud: 10 must lie in [50, 4000000]"),
        (["--latency-ms", "-1"], "--latency-ms -1: must lie in [0, 10000]"),
        (["--start-pitch", "900"], "--start-pitch/--start-azimuth"),
    ],
)
def test_bad_flags_exit_2_naming_the_flag_and_the_limit(flags: list[str], message: str) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "backend.cli", "board-emulator", *flags],
        cwd=REPO, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert proc.returncode == 2
    assert message in proc.stderr
    assert proc.stderr.count("\n") == 1

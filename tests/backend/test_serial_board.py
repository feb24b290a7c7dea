"""SerialBoard against the board emulator: connect, drive, faults, loss and reconnection, and
the rule that motion resumes only after a motors-off cycle (the reset).

Most tests run the emulator in this process on an in-process line
(:class:`backend.emulator.loopback.LoopbackEmulator`: the same server, firmware core and
fault injector, no pty); a few go end to end over a real pty to ``pedestal board-emulator``
in a subprocess (opening a device path, a killed board and the reconnection)."""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace

import pytest

from backend.boards.base import DISABLED, BoardCommand, BoardFeedback, BoardLinkError
from backend.boards.serial import SerialBoard
from backend.emulator.line import FaultConfig
from backend.emulator.loopback import LoopbackEmulator
from pedestal_core.geometry import TABLE_IV
from pedestal_core.kinematics import inverse
from tests.backend.serial_fixtures import Emulator

RATE_HZ = 200.0


def _board(path: str, **kw: object) -> SerialBoard:
    settings = SimpleNamespace(serial_port=path, serial_baud=115200)
    return SerialBoard(settings, TABLE_IV, **kw)  # type: ignore[arg-type]


def _loopback_board(emulator: LoopbackEmulator, **kw: object) -> SerialBoard:
    settings = SimpleNamespace(serial_port="loopback", serial_baud=115200)
    return SerialBoard(settings, TABLE_IV, opener=emulator.opener, **kw)  # type: ignore[arg-type]


async def _cycles_until(board: SerialBoard, command: BoardCommand,
                        done: Callable[[BoardFeedback], bool], bound: int = 400) -> BoardFeedback:
    """Cycles at 200 Hz until the feedback shows ``done`` (at least 10; a bound of ``bound``
    against hanging: replies take more cycles to come back on a loaded machine)."""
    fb = await _cycles(board, command, 10)
    for _ in range(bound):
        if done(fb):
            break
        fb = await _cycles(board, command, 1)
    return fb


async def _cycles(board: SerialBoard, command: BoardCommand, n: int) -> BoardFeedback:
    """``n`` cycles at 200 Hz. A fresh board first needs a motors-off cycle, as the control
    loop sends on start (SerialBoard refuses motion until it has seen one)."""
    fb = None
    for _ in range(n):
        fb = await board.exchange(command)
        await asyncio.sleep(1.0 / RATE_HZ)
    assert fb is not None
    return fb


async def _until_link_error(board: SerialBoard, command: BoardCommand, n: int) -> str:
    for _ in range(n):
        try:
            await board.exchange(command)
        except BoardLinkError as exc:
            return str(exc)
        await asyncio.sleep(1.0 / RATE_HZ)
    raise AssertionError(f"no BoardLinkError within {n} cycles")


@pytest.fixture
def emulator(tmp_path: Path):
    emu = Emulator(link=tmp_path / "board")
    yield emu
    emu.terminate()


@pytest.fixture
def loopback():
    with LoopbackEmulator() as emu:
        yield emu


def test_open_reads_the_start_pose_the_emulator_rests_at(emulator: Emulator) -> None:
    async def main() -> BoardFeedback:
        async with _board(emulator.path) as board:
            fb = await board.exchange(DISABLED)
            assert board.info is not None and board.info.watchdog_ms == 200
            return fb

    fb = asyncio.run(main())
    t1, t2 = (math.degrees(v) for v in inverse(math.radians(45.0), 0.0, TABLE_IV))
    count_deg = 360.0 / (18 * 4 * 78 * 124.24 / 8)
    assert fb.theta1_deg == pytest.approx(t1, abs=count_deg)
    assert fb.theta2_deg == pytest.approx(t2, abs=count_deg)
    assert "zeroed" in fb.status and "enabled" not in fb.status


def test_enabled_commands_move_the_sliders_and_the_link_is_counted(loopback) -> None:
    # no frame is lost on this line: a reply is counted lost only after 10 s, and the link
    # after 10 s of silence, instead of 0.1 s and 0.25 s (beside two busy processes the
    # in-process emulator answered late, and 4-13 of 102 replies were counted lost)
    async def main() -> tuple[BoardFeedback, BoardFeedback, SerialBoard]:
        async with _loopback_board(loopback, reply_timeout_s=10.0, link_timeout_s=10.0) as board:
            start = await board.exchange(DISABLED)
            fb = await _cycles(board, BoardCommand(True, 8.0, -8.0), 100)
            # the replies still in flight (many on a loaded machine) are counted at the next
            # cycle: give them time, then one more cycle publishes the count
            await asyncio.sleep(0.5)
            await board.exchange(DISABLED)
            return start, fb, board

    start, fb, board = asyncio.run(main())
    assert "enabled" in fb.status
    assert fb.theta1_deg - start.theta1_deg > 2.0 and fb.theta2_deg - start.theta2_deg < -2.0
    assert fb.speed1_deg_s > 4.0 and fb.speed2_deg_s < -4.0
    assert board.link.frames >= 101 and board.link.errors == 0  # of 102 sent
    assert 0.0 < board.link.details["rtt_p50_ms"] <= board.link.details["rtt_p99_ms"]


def test_estop_reaches_the_board_and_a_later_enable_clears_it(loopback) -> None:
    async def main() -> tuple[BoardFeedback, BoardFeedback]:
        async with _loopback_board(loopback) as board:
            await _cycles(board, DISABLED, 1)
            await _cycles(board, BoardCommand(True, 5.0, 5.0), 20)
            stopped = await _cycles_until(board, BoardCommand(False, 0.0, 0.0, estop=True),
                                          lambda fb: "estop" in fb.status)
            await _cycles(board, DISABLED, 3)
            again = await _cycles_until(board, BoardCommand(True, 5.0, 5.0),
                                        lambda fb: "enabled" in fb.status)
            return stopped, again

    stopped, again = asyncio.run(main())
    assert "estop" in stopped.status and stopped.voltage1_v == stopped.voltage2_v == 0.0
    assert "estop" not in again.status and "enabled" in again.status


def test_an_enable_after_an_estop_clears_first_even_when_the_replies_run_late() -> None:
    """Replies 90 ms late (18 cycles): when motion resumes, the newest feedback still predates
    the ESTOP and shows no latch; the host CLEARs anyway because it sent the ESTOP itself, so
    the ENABLE is not refused and the motors run again. (The link timeout is raised to 2 s:
    the point is the CLEAR, and 90 ms of latency leaves the default 250 ms little margin
    against the in-process emulator's thread on a loaded machine.)"""
    async def main(emu: LoopbackEmulator) -> BoardFeedback:
        async with _loopback_board(emu, link_timeout_s=2.0) as board:
            await _cycles(board, DISABLED, 1)
            await _cycles(board, BoardCommand(True, 5.0, 5.0), 20)
            await _cycles(board, BoardCommand(False, 0.0, 0.0, estop=True), 10)
            await _cycles(board, DISABLED, 3)
            return await _cycles_until(board, BoardCommand(True, 5.0, 5.0),
                                       lambda fb: "enabled" in fb.status)  # fmt: skip

    with LoopbackEmulator(faults=FaultConfig(latency_s=0.09)) as emu:
        again = asyncio.run(main(emu))
    assert "estop" not in again.status and "enabled" in again.status


def test_corrupted_and_dropped_frames_are_counted_and_the_link_survives() -> None:
    # 3 % of frames lost never silences the line for 50 cycles, nor leaves the board 200 ms
    # without a command; this test's loop and the emulator's thread starved beside busy
    # processes did both (LinkSilent after 250 ms; the board's watchdog, NOT_ENABLED): the
    # link and the board's watchdog are given 10 s
    async def main(emu: LoopbackEmulator) -> tuple[BoardFeedback, SerialBoard]:
        async with _loopback_board(emu, link_timeout_s=10.0) as board:
            await _cycles(board, DISABLED, 1)
            fb = await _cycles(board, BoardCommand(True, 5.0, 5.0), 300)
            return fb, board

    faults = FaultConfig(drop=0.03, corrupt=0.03, seed=5)
    with LoopbackEmulator(faults=faults, seed=5, watchdog_ms=10_000) as emu:
        fb, board = asyncio.run(main(emu))
    d = board.link.details
    assert "enabled" in fb.status and fb.speed1_deg_s > 2.0
    assert d["crc_errors"] + d["framing_errors"] > 0 and d["lost_replies"] > 0
    assert board.link.errors >= d["lost_replies"] and d["link_losses"] == 0


def test_a_speed_the_board_cannot_take_stops_the_motors_and_raises(loopback) -> None:
    async def main() -> str:
        async with _loopback_board(loopback) as board:
            await _cycles(board, DISABLED, 1)
            await _cycles(board, BoardCommand(True, 5.0, 5.0), 10)
            with pytest.raises(BoardLinkError) as info:
                await board.exchange(BoardCommand(True, 500.0, 0.0))
            fb = await _cycles(board, DISABLED, 10)
            assert "enabled" not in fb.status
            return str(info.value)

    message = asyncio.run(main())
    assert "speed1_ref_deg_s = 500.0" in message and "327.67" in message


def test_a_silent_board_is_a_lost_link_within_the_link_timeout() -> None:
    async def main(emu: LoopbackEmulator) -> str:
        async with _loopback_board(emu) as board:
            await _cycles(board, DISABLED, 1)
            await _cycles(board, BoardCommand(True, 5.0, 5.0), 20)
            return await _until_link_error(board, BoardCommand(True, 5.0, 5.0), 400)

    # the board's watchdog at 5 s, not 200 ms: it is not what this test is about, and on a
    # loaded machine two cycles can be 200 ms apart (it tripped first in a full run at load 9)
    with LoopbackEmulator(faults=FaultConfig(silent_after_s=1.5), watchdog_ms=5000) as emu:
        message = asyncio.run(main(emu))
        log = emu.stop()
    assert "no reply from the board for 250 ms" in message
    assert "silent after 1.5 s (--silent-after)" in log


def test_a_killed_board_faults_then_reconnects_and_waits_for_a_reset(tmp_path: Path) -> None:
    link = tmp_path / "board"
    first = Emulator(link=link)

    async def main() -> tuple[str, str, BoardFeedback, SerialBoard]:
        async with _board(str(link)) as board:
            await _cycles(board, DISABLED, 1)
            await _cycles(board, BoardCommand(True, 5.0, 5.0), 20)
            first.kill()
            lost = await _until_link_error(board, BoardCommand(True, 5.0, 5.0), 100)
            second = Emulator(link=link)
            try:
                for _ in range(600):  # wait for the reconnect (back-off up to 2 s)
                    try:
                        await board.exchange(DISABLED)
                        break
                    except BoardLinkError:
                        await asyncio.sleep(0.01)
                # connected again, but a motion command needs a motors-off cycle first: the
                # loop sends DISABLED in fault, so the DISABLED above already armed it; a
                # fresh loss without that cycle refuses motion:
                board._lost()
                with pytest.raises(BoardLinkError) as refused:
                    await board.exchange(BoardCommand(True, 5.0, 5.0))
                await _cycles(board, DISABLED, 2)
                moving = await _cycles(board, BoardCommand(True, 5.0, 5.0), 40)
            finally:
                second.terminate()
            return lost, str(refused.value), moving, board

    lost, refused, moving, board = asyncio.run(main())
    assert "serial port" in lost or "no reply" in lost or "serial write failed" in lost
    assert "only after the operator's reset" in refused
    assert "enabled" in moving.status and moving.speed1_deg_s > 2.0
    assert board.link.details["reconnects"] >= 1 and board.link.details["link_losses"] >= 1


def test_no_board_on_the_port_fails_open_with_the_path(tmp_path: Path) -> None:
    async def main() -> None:
        await _board(str(tmp_path / "nothing"), open_timeout_s=0.5).open()

    with pytest.raises(BoardLinkError, match="nothing"):
        asyncio.run(main())


def test_serve_with_the_serial_board_and_no_port_exits_2_naming_the_setting() -> None:
    import subprocess
    import sys

    from tests.backend.serial_fixtures import REPO

    proc = subprocess.run(
        [sys.executable, "-m", "backend.cli", "serve", "--board", "serial", "--port", "0"],
        cwd=REPO, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert proc.returncode == 2
    assert "serial_port" in proc.stderr and "--serial-port PATH" in proc.stderr

"""Zeroing the encoders of the real board's protocol (ZERO) through SerialBoard, on an
in-process line to the board emulator (the firmware's core): the counters read the requested
rail angles afterwards, and the HELLO_INFO figures a commissioning engineer checks are in the
link details."""

from __future__ import annotations

import asyncio
from types import SimpleNamespace

import pytest

from backend.boards.base import DISABLED, BoardCommand, BoardFeedback
from backend.boards.serial import SerialBoard
from backend.emulator.loopback import LoopbackEmulator
from pedestal_core.geometry import TABLE_IV

COUNT_DEG = 360.0 / (18 * 4 * 78 * 124.24 / 8)  # one encoder count on the rail


@pytest.fixture
def emulator():
    with LoopbackEmulator() as emu:
        yield emu


def test_zero_sets_the_counters_to_the_requested_rail_angles(emulator: LoopbackEmulator) -> None:
    async def main() -> tuple[SerialBoard, BoardFeedback]:
        settings = SimpleNamespace(serial_port="loopback", serial_baud=115200)
        board = SerialBoard(settings, TABLE_IV, opener=emulator.opener)  # type: ignore[arg-type]
        async with board:
            await board.exchange(DISABLED)
            zero = BoardCommand(False, 0.0, 0.0, zero_theta_deg=(100.0, -80.0))
            await board.exchange(zero)
            fb = None
            # the pipelined host sees the result a cycle or two later, many more on a loaded
            # machine: cycle until a feedback shows it (bounded), then check its value
            for _ in range(400):
                await asyncio.sleep(0.005)
                fb = await board.exchange(DISABLED)
                if abs(fb.theta1_deg - 100.0) < 1.0:
                    break
            assert fb is not None
            return board, fb

    board, fb = asyncio.run(main())
    assert board.supports_zero
    assert fb.theta1_deg == pytest.approx(100.0, abs=2 * COUNT_DEG)
    assert fb.theta2_deg == pytest.approx(-80.0, abs=2 * COUNT_DEG)
    details = board.link.details
    assert details["watchdog_ms"] == 200 and details["can_zero"] is True
    assert details["counts_per_rev"] == pytest.approx(18 * 4 * 78 * 124.24 / 8, rel=1e-6)

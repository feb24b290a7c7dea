"""Zeroing the encoders of the real board's protocol (ZERO) through SerialBoard, over a pty to
the board emulator: the counters read the requested rail angles afterwards, and the HELLO_INFO
figures a commissioning engineer checks are in the link details."""

from __future__ import annotations

import asyncio
from pathlib import Path
from types import SimpleNamespace

import pytest

from backend.boards.base import DISABLED, BoardCommand, BoardFeedback
from backend.boards.serial_board import SerialBoard
from pedestal_core.geometry import TABLE_IV
from tests.backend.serial_fixtures import Emulator

COUNT_DEG = 360.0 / (18 * 4 * 78 * 124.24 / 8)  # one encoder count on the rail


@pytest.fixture
def emulator(tmp_path: Path):
    emu = Emulator(link=tmp_path / "board")
    yield emu
    emu.terminate()


def test_zero_sets_the_counters_to_the_requested_rail_angles(emulator: Emulator) -> None:
    async def main() -> tuple[SerialBoard, BoardFeedback]:
        settings = SimpleNamespace(serial_port=emulator.path, serial_baud=115200)
        async with SerialBoard(settings, TABLE_IV) as board:  # type: ignore[arg-type]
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

"""The serial board path against the board emulator at 115200 baud over a real pty: the
highest cycle rate it sustains and its round-trip latency p50/p99.

A rate is *sustained* when, over ``SECONDS_PER_RATE`` of cycles at absolute deadlines, no
reply was lost, the link never dropped, and fewer than 1 % of the cycles returned feedback
older than the reply to the request before the previous one (``late_cycles``: the line keeps
up and the feedback is at most two periods old). ``stale`` counts the cycles whose reply to
the previous request had not arrived yet (feedback one period older than usual).

The baseline printed next to each figure is what the line allows: 11,520 B/s / 33 B per
FEEDBACK = 349 Hz, and 43 B = 3.73 ms of wire time per request/reply pair
(docs/serial-protocol.md).
"""

from __future__ import annotations

import asyncio
import tempfile
from pathlib import Path
from types import SimpleNamespace

from backend.boards.base import DISABLED, BoardCommand
from backend.boards.protocol import MessageType, wire_bytes
from backend.boards.serial_board import SerialBoard
from backend.server import new_event_loop
from benchmarks.timing import row

BAUD = 115200
RATES_HZ = (100, 200, 250, 300, 325, 350, 400)
SECONDS_PER_RATE = 2.0


async def _run_at(
    board: SerialBoard, rate_hz: float
) -> tuple[bool, float, float, int, int]:
    """(sustained, rtt p50 ms, rtt p99 ms, stale, late cycles) of cycles at ``rate_hz``."""
    await _settle(board)
    before = dict(board.link.details)
    board._rtts.clear()
    loop = asyncio.get_running_loop()
    period = 1.0 / rate_hz
    n = int(SECONDS_PER_RATE * rate_hz)
    deadline = loop.time()
    command = BoardCommand(True, 3.0, -3.0)
    for _ in range(n):
        await board.exchange(command)
        deadline += period
        await asyncio.sleep(max(0.0, deadline - loop.time()))
    d = board.link.details
    stale = int(d["stale_cycles"]) - int(before["stale_cycles"])
    late = int(d["late_cycles"]) - int(before["late_cycles"])
    lost = int(d["lost_replies"]) - int(before["lost_replies"])
    losses = int(d["link_losses"]) - int(before["link_losses"])
    sustained = late < 0.01 * n and lost == 0 and losses == 0
    return sustained, float(d["rtt_p50_ms"]), float(d["rtt_p99_ms"]), stale, late


async def _settle(board: SerialBoard) -> None:
    """Motors off for a moment so each rate starts with an empty line."""
    for _ in range(20):
        await board.exchange(DISABLED)
        await asyncio.sleep(0.01)


async def _bench(path: str) -> list[tuple[int, bool, float, float, int, int]]:
    settings = SimpleNamespace(serial_port=path, serial_baud=BAUD)
    results = []
    async with SerialBoard(settings) as board:  # type: ignore[arg-type]
        await board.exchange(DISABLED)
        for rate in RATES_HZ:
            results.append((rate, *await _run_at(board, rate)))
    return results


def run() -> None:
    from tests.backend.serial_fixtures import Emulator

    with tempfile.TemporaryDirectory() as tmp:
        emu = Emulator("--baud", str(BAUD), link=Path(tmp) / "board")
        try:
            loop = new_event_loop()
            results = loop.run_until_complete(_bench(emu.path))
            loop.close()
        finally:
            emu.terminate()
    bytes_per_s = BAUD / 10
    bound_hz = bytes_per_s / wire_bytes(MessageType.FEEDBACK)
    wire_ms = (wire_bytes(MessageType.SPEED) + wire_bytes(MessageType.FEEDBACK)) / bytes_per_s
    for rate, ok, p50, p99, stale, late in results:
        n = int(rate * SECONDS_PER_RATE)
        print(
            f"   {rate:4d} Hz: {'sustained' if ok else 'NOT sustained':13} rtt p50 {p50:6.2f} ms"
            f"  p99 {p99:6.2f} ms  stale {stale}/{n}  late {late}/{n}",
            flush=True,
        )
    best = max((r for r, ok, *_ in results if ok), default=0)
    at_200 = next(r for r in results if r[0] == 200)
    row("line bound at 115200 baud (baseline)", bound_hz, "Hz")
    row("highest sustained cycle rate, 115200 baud", best, "Hz", bound_hz)
    row("wire time of SPEED + FEEDBACK (baseline)", wire_ms * 1e3, "ms")
    row("round trip p50 at 200 Hz", at_200[2], "ms", wire_ms * 1e3)
    row("round trip p99 at 200 Hz", at_200[3], "ms", wire_ms * 1e3)

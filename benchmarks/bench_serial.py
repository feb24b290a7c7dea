"""The serial board path against the board emulator at 115200 baud over a real pty: the
highest cycle rate it sustains and its round-trip latency p50/p99.

Two figures per run of ``SECONDS_PER_RATE`` of cycles at absolute deadlines, each rate:

- *keeps up*: no reply lost, the link never dropped, and the median round trip is under two
  periods (the line carries the rate; replies do not queue up);
- *fresh*: that, and fewer than 1 % of the cycles returned feedback older than the reply to the
  request before the previous one (``late_cycles``: feedback at most two periods old in 99 %
  of the cycles). ``stale`` counts cycles whose reply to the previous request had not arrived
  yet (feedback one period older than usual).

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
from backend.boards.serial import SerialBoard
from backend.server import new_event_loop
from benchmarks.timing import row

BAUD = 115200
RATES_HZ = (100, 150, 200, 250, 300, 325, 350, 400)
SECONDS_PER_RATE = 2.0


async def _run_at(
    board: SerialBoard, rate_hz: float
) -> tuple[bool, bool, float, float, int, int]:
    """(keeps up, fresh, rtt p50 ms, rtt p99 ms, stale, late cycles) at ``rate_hz``."""
    await _settle(board)
    before = dict(board.link.details)
    board.session.rtts.clear()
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
    p50 = float(d["rtt_p50_ms"])
    keeps_up = lost == 0 and losses == 0 and p50 < 2e3 * period
    return keeps_up, late < 0.01 * n, p50, float(d["rtt_p99_ms"]), stale, late


async def _settle(board: SerialBoard) -> None:
    """Motors off for a moment so each rate starts with an empty line."""
    for _ in range(20):
        await board.exchange(DISABLED)
        await asyncio.sleep(0.01)


async def _bench(path: str) -> list[tuple[int, bool, bool, float, float, int, int]]:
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
    for rate, keeps_up, fresh, p50, p99, stale, late in results:
        n = int(rate * SECONDS_PER_RATE)
        verdict = "fresh" if keeps_up and fresh else "keeps up" if keeps_up else "falls behind"
        print(
            f"   {rate:4d} Hz: {verdict:12} rtt p50 {p50:6.2f} ms  p99 {p99:6.2f} ms"
            f"  stale {stale}/{n}  late {late}/{n}",
            flush=True,
        )
    keeps = max((r[0] for r in results if r[1]), default=0)
    fresh = max((r[0] for r in results if r[1] and r[2]), default=0)
    at_200 = next(r for r in results if r[0] == 200)
    row("line bound at 115200 baud (baseline)", bound_hz, "Hz")
    row("highest rate the serial path keeps up with", keeps, "Hz", bound_hz)
    row("highest rate with feedback <= 2 periods old (99 %)", fresh, "Hz", bound_hz)
    row("wire time of SPEED + FEEDBACK (baseline)", wire_ms * 1e3, "ms")
    row("round trip p50 at 200 Hz", at_200[3], "ms", wire_ms * 1e3)
    row("round trip p99 at 200 Hz", at_200[4], "ms", wire_ms * 1e3)

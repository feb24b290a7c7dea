"""Starting the motion process: forked from the zygote (backend/motion/forker.py) against
started on its own as ``python -m backend.motion`` (the baseline), each a real
:class:`~backend.motion.client.MotionClient` start (the simulated board, Table III's FPI,
the shipped settings) from the request to the loop's first message, and the motion process's
CPU time by then (from /proc). The zygote's own start, paid once per service, comes first.
"""

from __future__ import annotations

import os
import time

from backend.motion.client import MotionClient
from backend.motion.forker import FORKER
from backend.server import new_event_loop
from backend.settings import load_settings
from benchmarks.timing import row
from pedestal_core.control import PRESETS, DualLoopController
from pedestal_core.geometry import TABLE_IV

STARTS = 8
"""Starts of each kind, alternated."""


def _cpu_s(pid: int) -> float:
    with open(f"/proc/{pid}/stat", encoding="ascii") as stat:
        fields = stat.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


async def _start(fork: bool) -> tuple[float, float]:
    """(wall s from the request to the loop's Hello, the process's CPU s by then)."""
    client = MotionClient(load_settings({}, env={}), TABLE_IV,
                          DualLoopController(PRESETS["table-iii"]),
                          max_slider_speed_deg_s=30.0, max_rate_deg_s=20.0)  # fmt: skip
    client.fork = fork
    begin = time.perf_counter()
    await client.start()
    wall = time.perf_counter() - begin
    assert client.pid is not None
    cpu = _cpu_s(client.pid)
    await client.close()
    return wall, cpu


def run() -> None:
    loop = new_event_loop()
    try:
        begin = time.perf_counter()
        loop.run_until_complete(_start(fork=True))  # starts the zygote first
        print(f"   the zygote's start and a first fork: {time.perf_counter() - begin:.2f} s "
              f"(zygote {FORKER.zygote_pid})")
        results: dict[bool, list[tuple[float, float]]] = {False: [], True: []}
        for _ in range(STARTS):
            for fork in (False, True):
                results[fork].append(loop.run_until_complete(_start(fork)))
    finally:
        loop.close()
    spawned, forked = results[False], results[True]
    base_wall = min(w for w, _ in spawned)
    base_cpu = min(c for _, c in spawned)
    row("spawned (python -m backend.motion), wall, best (baseline)", base_wall * 1e3, "ms")
    row("spawned, CPU of the motion process, best (baseline)", base_cpu * 1e3, "ms")
    row("forked from the zygote, wall, best", min(w for w, _ in forked) * 1e3, "ms",
        base_wall * 1e3)
    row("forked from the zygote, CPU of the motion process, best",
        min(c for _, c in forked) * 1e3, "ms", base_cpu * 1e3)
    for name, runs in (("spawned", spawned), ("forked", forked)):
        walls = sorted(w * 1e3 for w, _ in runs)
        cpus = sorted(c * 1e3 for _, c in runs)
        print(f"   {name}: wall {walls[0]:.0f}-{walls[-1]:.0f} ms, CPU {cpus[0]:.0f}-{cpus[-1]:.0f}"
              f" ms over {len(runs)} starts (CPU in clock ticks of "
              f"{1e3 / os.sysconf('SC_CLK_TCK'):.0f} ms)")


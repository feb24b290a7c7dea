"""Closed-loop FPI simulation of paper-sim (Eq. 22, 210 s) on the simulated plant: wall time per
simulated second with exact fuzzy inference and with the lookup table; the ratio against the
1000 ms/s baseline is the real-time factor (target: >= 2000x with the lookup table, one core,
after compilation). Each case is also timed in this thread's CPU time, which other processes
on a shared machine disturb far less than the wall clock."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace

from benchmarks.timing import best_of, row
from pedestal_core.control import PRESETS, TABLE_III, TABLE_III_PI
from pedestal_core.simulate import prepare, run_itae, run_prepared
from pedestal_core.trajectory import paper_sim

REAL_TIME_MS = 1000.0


def best_cpu_of(fn: Callable[[], object], repeat: int = 5) -> float:
    """Best CPU time of this thread for one call, in seconds."""
    best = float("inf")
    for _ in range(repeat):
        start = time.thread_time()
        fn()
        best = min(best, time.thread_time() - start)
    return best


def run() -> None:
    prepared = prepare(paper_sim())
    sim_s = prepared.duration_s
    lut = replace(TABLE_III, inference="lut")
    cases = [
        ("FPI, exact centroid", TABLE_III),
        ("FPI, lookup table", lut),
        ("PI (no fuzzy)", TABLE_III_PI),
        ("nPCtrl (speed loops only)", PRESETS["none"]),
    ]
    row("real time (baseline: 1 simulated s per wall s)", REAL_TIME_MS, "ms/sim-s")
    for label, controller in cases:
        run_itae(prepared, controller)  # compile or load from the cache, fill the table

        def once(c=controller) -> None:
            run_itae(prepared, c)

        wall = best_of(once, repeat=3)
        cpu = best_cpu_of(once, repeat=3)
        row(f"{label}, {sim_s:g} s, ITAE only, wall", wall / sim_s * 1e3, "ms/sim-s", REAL_TIME_MS)
        row(f"{label}, {sim_s:g} s, ITAE only, CPU", cpu / sim_s * 1e3, "ms/sim-s", REAL_TIME_MS)
    t = best_of(lambda: run_prepared(prepared, lut), repeat=3)
    row(
        f"FPI, lookup table, {sim_s:g} s, recording the table, wall",
        t / sim_s * 1e3,
        "ms/sim-s",
        REAL_TIME_MS,
    )

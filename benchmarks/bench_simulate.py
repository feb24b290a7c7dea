"""Closed-loop FPI simulation of paper-sim (Eq. 22, 210 s) on the simulated plant: wall time per
simulated second with exact fuzzy inference and with the lookup table; the ratio against the
1000 ms/s baseline is the real-time factor (target: >= 2000x with the lookup table, one core,
after compilation). Each case is also timed in this thread's CPU time, which other processes
on a shared machine disturb far less than the wall clock.

Last, the compiled loop as built (:mod:`pedestal_core.jit`: numba's numpy error model and no
runtime reference counting) against the same loop compiled with numba's defaults (the
baseline) and with the numpy error model alone, alternated in this process on the same
inputs: the virtual machine's speed drifts by tens of percent between runs minutes apart,
so only a side-by-side comparison shows what each option is worth."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace

import numba as nb

import pedestal_core.simulate as simulate_module
from benchmarks.timing import best_of, row
from pedestal_core.control import PRESETS, TABLE_III, TABLE_III_PI
from pedestal_core.simulate import PreparedRun, prepare, run_itae, run_prepared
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
    build_rows(prepared)


def build_rows(prepared: PreparedRun, rounds: int = 3) -> None:
    """CPU time per simulated second of the loop as built (:mod:`pedestal_core.jit`) against
    the same loop compiled with numba's defaults, and with the numpy error model alone."""
    built = simulate_module._closed_loop
    variants = (
        ("numba's defaults", nb.njit(built.py_func)),
        ("numpy error model, with the runtime", nb.njit(error_model="numpy")(built.py_func)),
        ("as built", built),
    )
    cases = [("FPI, exact centroid", TABLE_III), ("PI (no fuzzy)", TABLE_III_PI)]
    best: dict[tuple[str, str], float] = {}
    itae: dict[tuple[str, str], tuple[float, float]] = {}
    try:
        for _, loop in variants:
            simulate_module._closed_loop = loop  # compile (or load) first
            for _, controller in cases:
                run_itae(prepared, controller)
        for _ in range(rounds):
            for build, loop in variants:
                simulate_module._closed_loop = loop
                for label, controller in cases:
                    start = time.thread_time()
                    itae[(label, build)] = run_itae(prepared, controller)
                    cpu = time.thread_time() - start
                    best[(label, build)] = min(best.get((label, build), float("inf")), cpu)
    finally:
        simulate_module._closed_loop = built
    sim_s = prepared.duration_s
    for label, _ in cases:
        base = best[(label, variants[0][0])] / sim_s * 1e3
        row(f"{label}, numba's defaults, CPU (baseline)", base, "ms/sim-s")
        for build, _ in variants[1:]:
            row(f"{label}, {build}, CPU", best[(label, build)] / sim_s * 1e3, "ms/sim-s", base)
        same = len({itae[(label, build)] for build, _ in variants}) == 1
        print(f"   {label}: ITAE of the three builds {'identical' if same else 'DIFFERENT'}")

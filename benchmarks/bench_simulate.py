"""Closed-loop FPI simulation of paper-sim (Eq. 22, 210 s) on the simulated plant: wall time per
simulated second with exact fuzzy inference and with the lookup table; the ratio against the
1000 ms/s baseline is the real-time factor (target: >= 2000x with the lookup table)."""

from __future__ import annotations

from dataclasses import replace

from benchmarks.timing import best_of, row
from pedestal_core.control import PRESETS, TABLE_III, TABLE_III_PI
from pedestal_core.simulate import prepare, run_itae, run_prepared
from pedestal_core.trajectory import paper_sim

REAL_TIME_MS = 1000.0


def run() -> None:
    prepared = prepare(paper_sim())
    sim_s = prepared.duration_s
    cases = [
        ("FPI, exact centroid", TABLE_III),
        ("FPI, lookup table", replace(TABLE_III, inference="lut")),
        ("PI (no fuzzy)", TABLE_III_PI),
        ("nPCtrl (speed loops only)", PRESETS["none"]),
    ]
    row("real time (baseline: 1 simulated s per wall s)", REAL_TIME_MS, "ms/sim-s")
    for label, controller in cases:
        run_itae(prepared, controller)  # compile / load from the cache, fill the table
        t = best_of(lambda c=controller: run_itae(prepared, c), repeat=3)
        row(f"{label}, {sim_s:g} s, ITAE only", t / sim_s * 1e3, "ms/sim-s", REAL_TIME_MS)
    lut = replace(TABLE_III, inference="lut")
    t = best_of(lambda: run_prepared(prepared, lut), repeat=3)
    row(
        f"FPI, lookup table, {sim_s:g} s, recording the table",
        t / sim_s * 1e3,
        "ms/sim-s",
        REAL_TIME_MS,
    )

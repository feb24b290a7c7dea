"""Small timing helpers shared by the benchmark modules."""

from __future__ import annotations

import os
import time
from collections.abc import Callable


def best_of(fn: Callable[[], object], repeat: int = 5, number: int = 1) -> float:
    """Best wall time of ``number`` calls, in seconds per call, over ``repeat`` rounds."""
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - start) / number)
    return best


def row(label: str, value: float, unit: str, baseline: float | None = None) -> None:
    """One result line; with ``baseline``, the ratio baseline / value beside it (none for a
    value of 0, e.g. bench_serial's highest rate kept up with when no rate was)."""
    ratio = f"  x{baseline / value:,.1f} vs baseline" if baseline and value else ""
    print(f"   {label:<52} {value:12.4g} {unit}{ratio}", flush=True)


LOOP_PERIOD_KEYS: tuple[tuple[str, str], ...] = (
    ("period_p50_ms", "loop period p50"),
    ("period_p99_ms", "loop period p99"),
    ("period_max_ms", "loop period max"),
    ("period_error_p99_ms", "loop period error p99"),
)
"""The control loop's period statistics in ``state["loop"]``, with their row labels."""


def loop_period_rows(
    baseline: dict[str, float], measured: dict[str, float], baseline_label: str, label: str
) -> None:
    """Rows of the loop's period statistics (``state["loop"]``), each beside its baseline."""
    for key, name in LOOP_PERIOD_KEYS:
        row(f"{name}, {baseline_label} (baseline)", baseline[key], "ms")
        row(f"{name}, {label}", measured[key], "ms", baseline[key])


def steal_s() -> float:
    """CPU time the hypervisor has taken from this virtual machine's processors so far, in
    seconds (the ``steal`` column of /proc/stat's ``cpu`` line; 0 on bare metal or where it is
    not reported). No scheduling class inside the guest protects a process from it: a window
    with steal can show late ticks that the guest never caused."""
    try:
        with open("/proc/stat") as stat:
            fields = stat.readline().split()
    except OSError:
        return 0.0
    return int(fields[8]) / os.sysconf("SC_CLK_TCK") if len(fields) > 8 else 0.0

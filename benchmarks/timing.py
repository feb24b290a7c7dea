"""Small timing helpers shared by the benchmark modules."""

from __future__ import annotations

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
    ratio = f"  x{baseline / value:,.1f} vs baseline" if baseline else ""
    print(f"   {label:<52} {value:12.4g} {unit}{ratio}", flush=True)

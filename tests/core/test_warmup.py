"""The kernel warm-up covers every outer loop the console offers and runs them."""

from __future__ import annotations

from pedestal_core.control import OUTER_MODES
from pedestal_core.warmup import controllers, warm_kernels


def test_the_warm_up_runs_every_outer_mode_with_both_inferences() -> None:
    configs = controllers()
    assert {c.mode for c in configs} == set(OUTER_MODES)
    assert {c.inference for c in configs if c.mode == "fpi"} == {"exact", "lut"}
    assert warm_kernels() > 0.0

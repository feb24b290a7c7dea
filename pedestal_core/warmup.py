"""Load every cached numba kernel of the engine once, compiling those numba's cache lacks.

A fresh checkout has no cache (``__pycache__/*.nbi``, ``*.nbc``): every process that uses a
kernel then compiles its own copy, and processes started together (a test suite's workers,
the consoles and motion processes they start, the command lines they run) compile the same
kernels at the same time, minutes of CPU on a small machine. ``python -m pedestal_core.warmup``
before them compiles each kernel once and writes the cache; afterwards it only loads it (about
a second). ``make test`` runs it beside the type checker.

It runs what the parts run, with every controller the console offers: a short closed-loop
simulation (:func:`pedestal_core.simulate.simulate`) and one :class:`DualLoopController`
step with the nPCtrl, the PI and the fuzzy PI of Table III (exact and lookup-table inference),
the fuzzy system's exact and sampled centroids (Table II), the simulated board's speed-loop
drive, and the kinematics table's per-tick lookup.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

from pedestal_core.control import TABLE_III, TABLE_III_PI, DualLoopController, OuterLoopConfig
from pedestal_core.drive import SpeedLoopDrive
from pedestal_core.fuzzy import table_ii_system
from pedestal_core.geometry import TABLE_IV
from pedestal_core.kinematics import inverse
from pedestal_core.kinematics_table import table_for
from pedestal_core.simulate import simulate
from pedestal_core.trajectory import paper_exp

WARM_DURATION_S = 0.05
"""Length of the warm-up simulations (ten controller periods: enough to run every branch)."""


def controllers() -> tuple[OuterLoopConfig, ...]:
    """The outer loops the console and the command line run: nPCtrl, PI, FPI (exact, LUT)."""
    return (
        replace(TABLE_III, mode="none"),
        TABLE_III_PI,
        TABLE_III,
        replace(TABLE_III, inference="lut", lut_size=11),
    )


def warm_kernels() -> float:
    """Run every cached kernel once; returns the seconds it took."""
    start = time.perf_counter()
    short = paper_exp(WARM_DURATION_S)
    for config in controllers():
        simulate(short, config)
    warm_console_kernels()
    return time.perf_counter() - start


def warm_console_kernels() -> None:
    """Run once every kernel that a console's control loop runs (:func:`warm_kernels` less
    the closed-loop simulations): the fuzzy system's centroids, a controller step with each
    of :func:`controllers`, the simulated board's drive and the kinematics table's lookup."""
    fis = table_ii_system()
    fis.evaluate(0.3, -0.2)
    fis.evaluate(0.3, -0.2, "sampled")
    for config in controllers():
        DualLoopController(config).step(
            pitch_ref_deg=45.0, azimuth_ref_deg=0.0, pitch_rate_ref_deg_s=0.0,
            azimuth_rate_ref_deg_s=0.0, pitch_deg=45.0, azimuth_deg=0.0,
            dtheta_dpitch=0.5, dt_s=0.005,
        )  # fmt: skip
    theta1, theta2 = inverse(math.radians(45.0), 0.0, TABLE_IV)
    theta1_deg, theta2_deg = math.degrees(float(theta1)), math.degrees(float(theta2))
    drive = SpeedLoopDrive(geometry=TABLE_IV, seed=0)
    drive.reset(theta1_deg=theta1_deg, theta2_deg=theta2_deg)
    drive.advance(1.0, -1.0, 0.005, enabled=True)
    table_for(TABLE_IV).forward_deg(theta1_deg, theta2_deg)


def main() -> int:
    print(f"numba kernels loaded or compiled in {warm_kernels():.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

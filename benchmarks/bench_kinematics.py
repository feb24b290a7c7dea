"""Vectorised inverse + forward kinematics of 1,000,000 poses against a plain-Python loop."""

from __future__ import annotations

import math

import numpy as np

from benchmarks.timing import best_of, row
from pedestal_core.geometry import TABLE_IV
from pedestal_core.kinematics import forward, inverse

N = 1_000_000
N_LOOP = 50_000


def _python_round_trip(pitch: list[float], azimuth: list[float]) -> None:
    """The same equations with the math module, one pose at a time (the baseline)."""
    g = TABLE_IV
    a = g.alpha_rad
    p_ = (g.d1_mm**2 + g.H0_mm**2 + g.Rp_mm**2 + g.R_mm**2 - g.L_mm**2) / (2 * g.R_mm)
    q_ = g.H0_mm * g.Rp_mm / g.R_mm
    for phi, gamma in zip(pitch, azimuth, strict=True):
        s, c = math.sin(phi - a), math.cos(phi - a)
        t_ = g.Rp_mm**2 * c * c + g.d1_mm**2
        theta = (
            math.pi - math.asin((p_ - q_ * s) / math.sqrt(t_)) - math.atan(g.Rp_mm * c / g.d1_mm)
        )
        t1, t2 = gamma + theta, gamma - theta
        th = 0.5 * (t1 - t2)
        eta = math.atan2(g.H0_mm, g.R_mm * math.cos(th))
        num = g.d1_mm**2 + g.H0_mm**2 + g.Rp_mm**2 + g.R_mm**2 - g.L_mm**2
        num -= 2 * g.d1_mm * g.R_mm * math.sin(th)
        den = 2 * g.Rp_mm * math.sqrt(g.R_mm**2 * math.cos(th) ** 2 + g.H0_mm**2)
        _ = eta + a - math.acos(num / den), 0.5 * (t1 + t2)


def run() -> None:
    rng = np.random.default_rng(1)
    pitch = np.radians(rng.uniform(0, 90, N))
    azimuth = np.radians(rng.uniform(-180, 180, N))

    def vectorised() -> None:
        forward(*inverse(pitch, azimuth))

    t_vec = best_of(vectorised, repeat=3) / N
    p_list, a_list = pitch[:N_LOOP].tolist(), azimuth[:N_LOOP].tolist()
    t_loop = best_of(lambda: _python_round_trip(p_list, a_list), repeat=3) / N_LOOP
    row("plain-Python loop, inverse+forward (baseline)", t_loop * 1e9, "ns/pose")
    row(f"numpy vectorised, inverse+forward, {N:,} poses", t_vec * 1e9, "ns/pose", t_loop * 1e9)

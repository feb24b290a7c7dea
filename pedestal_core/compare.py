"""Controllers compared over several plant seeds: mean and spread of both scores.

A single seed's ITAE is not a verdict: the seed draws each motor's friction mismatch and the
encoders' phase, and with Coulomb friction, backlash and integral action a long time-weighted
ITAE is close to chaotic (docs/plant.md). :func:`compare_over_seeds` runs every controller on
every seed of one setup (:class:`pedestal_core.calibration.PlantSetup`) and reports, per
controller and score (``measured``, ``true``), the mean, min and max over the seeds of the
ITAE (Eq. 23, pitch + azimuth and per axis) and of the error band's edges and width.

:func:`windows` cuts a recorded run into the stretches where controllers differ most on
Eq. 25 (start-up, a pitch reversal), and :func:`window_itae` scores one stretch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pedestal_core.calibration import PlantSetup
from pedestal_core.control import OuterLoopConfig
from pedestal_core.simulate import POSES, SimResult, prepare, run_scores
from pedestal_core.trajectory import Trajectory

METRICS: tuple[str, ...] = (
    "itae_total", "itae_pitch", "itae_azimuth", "pitch_min_deg", "pitch_max_deg",
    "pitch_width_deg", "azimuth_min_deg", "azimuth_max_deg", "azimuth_width_deg",
)


@dataclass(frozen=True, slots=True)
class Spread:
    """Mean, min and max of one figure over the seeds."""

    mean: float
    low: float
    high: float

    @classmethod
    def of(cls, values: list[float]) -> Spread:
        return cls(float(np.mean(values)), float(min(values)), float(max(values)))

    def to_dict(self) -> dict[str, float]:
        return {"mean": self.mean, "min": self.low, "max": self.high}


Comparison = dict[str, dict[str, dict[str, Spread]]]
"""``result[label][pose][metric]``."""


def compare_over_seeds(
    trajectory: Trajectory,
    controllers: dict[str, OuterLoopConfig],
    setup: PlantSetup,
    seeds: tuple[int, ...],
) -> Comparison:
    """Every controller on every seed; see the module docstring."""
    if not seeds:
        raise ValueError("seeds: at least one plant seed is needed")
    runs = [
        prepare(trajectory, plant=setup.plant, speed_gains=setup.speed_gains,
                config=setup.sim_config(seed=seed))
        for seed in seeds
    ]
    out: Comparison = {}
    for label, controller in controllers.items():
        values: dict[str, dict[str, list[float]]] = {p: {m: [] for m in METRICS} for p in POSES}
        for run in runs:
            sc = run_scores(run, controller)
            for pose in POSES:
                v = values[pose]
                v["itae_total"].append(sc.total_itae(pose))
                for axis in ("pitch", "azimuth"):
                    lo, hi = sc.band_deg(pose, axis)
                    v[f"itae_{axis}"].append(sc.itae(pose, axis))
                    v[f"{axis}_min_deg"].append(lo)
                    v[f"{axis}_max_deg"].append(hi)
                    v[f"{axis}_width_deg"].append(hi - lo)
        out[label] = {
            pose: {m: Spread.of(vals) for m, vals in values[pose].items()} for pose in POSES
        }
    return out


def comparison_to_dict(comparison: Comparison) -> dict[str, dict[str, dict[str, dict]]]:
    return {
        label: {
            pose: {m: s.to_dict() for m, s in metrics.items()} for pose, metrics in poses.items()
        }
        for label, poses in comparison.items()
    }


def windows(duration_s: float) -> dict[str, tuple[float, float]]:
    """Stretches of Eq. 25 where controllers differ: the start-up (the drives accelerate from
    rest) and the first pitch reversal after it (Eq. 25's pitch rate, -13.5 sin(0.6 t), is
    zero at t = k pi / 0.6: the sliders stop and start again, and the gap is crossed)."""
    reversal = math.pi / 0.6
    out = {"start-up": (0.0, min(3.0, duration_s))}
    if reversal + 1.5 <= duration_s:
        out["pitch reversal"] = (reversal - 1.5, reversal + 1.5)
    return out


def window_itae(result: SimResult, t0_s: float, t1_s: float, pose: str = "measured") -> float:
    """``sum t |e| dt`` of pitch + azimuth on ``[t0_s, t1_s]`` (Eq. 23's integrand, with t
    from the run's start, so a window's share of the whole run's ITAE)."""
    t = result.t_s
    suffix = "_error_deg" if pose == "measured" else "_error_true_deg"
    e = np.abs(result.column("pitch" + suffix)) + np.abs(result.column("azimuth" + suffix))
    dt = np.diff(t, append=t[-1] + (t[-1] - t[-2]))
    mask = (t >= t0_s) & (t <= t1_s)
    return float(np.sum(t[mask] * e[mask] * dt[mask]))

"""A satellite pass tracked offline: the track plan (:mod:`pedestal_core.trackplan`) run as a
waypoint trajectory through the closed-loop simulator (:mod:`pedestal_core.simulate`), and
the pointing error of the simulated dish against where the satellite really is.

The simulated clock starts when the first command is issued (``AOS - lead``) with the dish at
rest on the plan's first pose (where pre-positioning put it). The pointing error is the
great-circle angle between the dish's actual attitude (the sliders' true positions) and the
satellite's direction at the same instant, over AOS..LOS; it includes what the plan gives up
on purpose (keyhole, wrap: ``planned``) and what the loop adds (``tracking``). The error
outside the planned departures is reported separately, since that is the loop's own quality.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pedestal_core.control import OuterLoopConfig
from pedestal_core.geometry import TABLE_IV, Geometry
from pedestal_core.orbits import Pass, Satellite
from pedestal_core.plant import PlantParams
from pedestal_core.simulate import SimConfig, simulate
from pedestal_core.trackplan import (
    DEFAULT_LEAD_S,
    TrackLimits,
    TrackPlan,
    angular_separation_deg,
    plan_track,
)
from pedestal_core.trajectory import TrajectoryLimits, Waypoints

WAYPOINT_STEP_S = 0.5
"""Spacing of the waypoints handed to the simulator, as the console's tracker uses."""
PITCH_EDGE_DEG = 0.01
"""Waypoints stay this far inside the pitch envelope (the cubic spline must not overshoot)."""
EVAL_STEP_S = 0.1
"""The error is evaluated every 0.1 s of the pass (the satellite moves < 0.2 deg in that)."""
LAG_SEARCH_S = (-1.0, 2.0, 0.01)
"""The dish's lag behind the satellite is fitted over this range of time shifts (start,
stop, step)."""


@dataclass(frozen=True, slots=True)
class TrackSimResult:
    plan: TrackPlan
    t_unix_s: NDArray[np.float64]
    pointing_error_deg: NDArray[np.float64]
    outside_departures: NDArray[np.bool_]
    sim_s: float
    wall_s: float
    dish_lag_s: float | None = None
    """The time shift that best aligns the dish with the satellite outside the departures
    (least RMS): how far the dish trails the satellite (a lead would cancel it; the encoders
    follow the command within 0.01 s). None without samples outside the departures."""

    def summary(self) -> dict[str, Any]:
        err = self.pointing_error_deg
        clean = err[self.outside_departures]
        plan = self.plan.summary()
        return {
            "pass": plan.pop("pass"),
            "pointing_error_deg": {
                "max": float(err.max()),
                "rms": float(np.sqrt(np.mean(err**2))),
                "max_outside_planned_departures": float(clean.max()) if clean.size else None,
                "rms_outside_planned_departures": (
                    float(np.sqrt(np.mean(clean**2))) if clean.size else None),
            },
            "dish_lag_s": self.dish_lag_s,
            "plan": plan,
            "sim_s": self.sim_s,
            "wall_s": self.wall_s,
        }


def waypoint_rows(plan: TrackPlan, geometry: Geometry) -> list[list[float]]:
    """(t_s, pitch_deg, azimuth_deg) every WAYPOINT_STEP_S from the first command."""
    t_cmd = plan.command_unix_s
    grid = np.arange(float(t_cmd[0]), float(t_cmd[-1]), WAYPOINT_STEP_S)
    env = geometry.envelope
    pitch = np.clip(np.interp(grid, t_cmd, plan.command_pitch_deg),
                    env.pitch_min_deg + PITCH_EDGE_DEG, env.pitch_max_deg - PITCH_EDGE_DEG)
    azimuth = np.clip(np.interp(grid, t_cmd, plan.command_azimuth_deg),
                      env.azimuth_min_deg, env.azimuth_max_deg)
    return np.column_stack([grid - grid[0], pitch, azimuth]).tolist()


def simulate_pass(
    satellite: Satellite,
    pass_: Pass,
    limits: TrackLimits,
    controller: OuterLoopConfig,
    *,
    geometry: Geometry = TABLE_IV,
    plant: PlantParams | None = None,
    lead_s: float = DEFAULT_LEAD_S,
    seed: int = 0,
    controller_rate_hz: float = 200.0,
) -> TrackSimResult:
    """Plan ``pass_``, run it in the closed-loop simulator, measure the pointing error."""
    plan = plan_track(satellite, pass_, limits, geometry=geometry, lead_s=lead_s)
    trajectory = Waypoints(waypoint_rows(plan, geometry))
    result = simulate(
        trajectory, controller, plant=plant, geometry=geometry,
        config=SimConfig(controller_rate_hz=controller_rate_hz, seed=seed),
        limits=TrajectoryLimits(slider_speed_max_deg_s=limits.max_slider_rate_deg_s),
    )
    t0 = float(plan.command_unix_s[0])
    t_sim = result.column("t_s")
    t_eval = np.arange(pass_.aos_unix_s, min(pass_.los_unix_s, t0 + t_sim[-1]), EVAL_STEP_S)
    pitch = np.interp(t_eval - t0, t_sim, result.column("pitch_true_deg"))
    azimuth = np.interp(t_eval - t0, t_sim, result.column("azimuth_true_deg"))
    look = satellite.look_angles(t_eval)
    error = angular_separation_deg(pitch, azimuth, look.elevation_deg, look.azimuth_deg)
    clean = np.ones(t_eval.size, dtype=bool)
    for d in plan.deviations:
        clean &= ~((t_eval >= d.start_unix_s) & (t_eval <= d.end_unix_s))
    lag = _fitted_lag_s(satellite, t_eval[clean], pitch[clean], azimuth[clean])
    return TrackSimResult(plan, t_eval, error, clean, result.sim_s, result.wall_s, lag)


def _fitted_lag_s(
    satellite: Satellite, t_unix_s: NDArray[np.float64], pitch_deg: NDArray[np.float64],
    azimuth_deg: NDArray[np.float64],
) -> float | None:
    """The shift ``s`` minimising the RMS angle between the dish at ``t`` and the satellite at
    ``t - s`` (on a grid of LAG_SEARCH_S)."""
    if t_unix_s.size < 10:
        return None
    start, stop, step = LAG_SEARCH_S
    shifts = np.arange(start, stop + 0.5 * step, step)
    # the look angles once on a fine grid, then interpolated per shift
    grid = np.arange(t_unix_s[0] - stop - 1.0, t_unix_s[-1] - start + 1.0, 0.05)
    look = satellite.look_angles(grid)
    el = look.elevation_deg
    az = np.unwrap(look.azimuth_deg, period=360.0)
    rms = [float(np.sqrt(np.mean(angular_separation_deg(
        pitch_deg, azimuth_deg, np.interp(t_unix_s - s, grid, el),
        np.interp(t_unix_s - s, grid, az)) ** 2))) for s in shifts]
    return float(shifts[int(np.argmin(rms))])

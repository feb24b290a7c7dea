"""Motion limits of the console, derived from the plant and the geometry unless configured.

* ``max_slider_speed_deg_s``: the slider rail speed at the motor's rated output speed
  (Table V, 85 rpm; :func:`pedestal_core.plant.slider_speed_capacity_deg_s`, 32.8 deg/s with
  the default plant and Table IV). Speed references are clamped to it.
* ``max_rate_deg_s``: the largest attitude rate a goto or jog may ask of *both* axes at once:
  by Eq. 14 a slider moves at ``k |pitch rate| + |azimuth rate|`` with ``k = dtheta/dpitch``,
  so ``v_max = slider capacity / (1 + max k)`` over the pitch envelope (19.9 deg/s by default:
  max k = 0.649 at the envelope's edge).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from backend.settings import Settings
from pedestal_core.geometry import Geometry
from pedestal_core.kinematics import dtheta_dpitch
from pedestal_core.plant import DEFAULT_PLANT, slider_speed_capacity_deg_s


@dataclass(frozen=True, slots=True)
class MotionLimits:
    max_slider_speed_deg_s: float
    max_rate_deg_s: float
    max_dtheta_dpitch: float
    accel_deg_s2: float


def motion_limits(settings: Settings, geometry: Geometry) -> MotionLimits:
    env = geometry.envelope
    pitch = np.radians(np.linspace(env.pitch_min_deg, env.pitch_max_deg, 361))
    k_max = float(np.max(dtheta_dpitch(pitch, geometry)))
    slider = settings.max_slider_speed_deg_s or slider_speed_capacity_deg_s(
        DEFAULT_PLANT, geometry
    )
    rate = settings.max_rate_deg_s or slider / (1.0 + k_max)
    return MotionLimits(
        max_slider_speed_deg_s=slider,
        max_rate_deg_s=rate,
        max_dtheta_dpitch=k_max,
        accel_deg_s2=settings.accel_deg_s2,
    )

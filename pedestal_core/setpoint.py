"""Online setpoint generation for the console's goto, jog and stop (one axis at a time).

The reference (position ``pos`` and rate ``vel``) the outer loop tracks is moved each control
period by a rate- and acceleration-limited law, so any command can take over from any motion
in progress without a step in position or rate:

* :func:`toward_position` (goto): the rate heads for
  ``v* = sign(e) min(v_max, sqrt(2 a_max |e|))``, the largest rate from which the axis can
  still brake to rest at the goal at ``a_max``; the rate itself changes by at most
  ``a_max dt`` per period. Arrival snaps to the goal when it is within one period's travel.
* :func:`toward_rate` (jog, stop): the rate ramps to a wanted rate at ``a_max``; when
  ``low``/``high`` bounds are given the rate towards a bound is capped so that the axis can
  brake before it, so a jog stops at the envelope's edge instead of crossing it.

Units: degrees and seconds (the controllers work on attitude in degrees, see
docs/architecture.md). Plain floats: the control loop calls these twice per tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(slots=True)
class AxisSetpoint:
    """Reference position (deg) and rate (deg/s) of one attitude axis."""

    pos: float
    vel: float = 0.0


def _ramp(vel: float, wanted: float, step: float) -> float:
    if wanted > vel + step:
        return vel + step
    if wanted < vel - step:
        return vel - step
    return wanted


def braking_rate(distance: float, a_max: float) -> float:
    """Largest rate (deg/s) from which the axis stops within ``distance`` (deg) at ``a_max``."""
    return math.sqrt(2.0 * a_max * max(distance, 0.0))


def toward_position(
    sp: AxisSetpoint, goal: float, v_max: float, a_max: float, dt: float
) -> bool:
    """Advance ``sp`` one period towards ``goal``; True once it rests at the goal."""
    error = goal - sp.pos
    if abs(error) <= a_max * dt * dt and abs(sp.vel) <= a_max * dt:
        sp.pos, sp.vel = goal, 0.0
        return True
    wanted = math.copysign(min(v_max, braking_rate(abs(error), a_max)), error)
    vel = _ramp(sp.vel, wanted, a_max * dt)
    step = 0.5 * (sp.vel + vel) * dt
    if (error > 0.0 and step >= error) or (error < 0.0 and step <= error):
        if abs(vel) <= a_max * dt * 2.0:
            sp.pos, sp.vel = goal, 0.0
            return True
    sp.pos += step
    sp.vel = vel
    return False


def toward_rate(
    sp: AxisSetpoint,
    wanted: float,
    a_max: float,
    dt: float,
    low: float = -math.inf,
    high: float = math.inf,
) -> None:
    """Advance ``sp`` one period with its rate ramping to ``wanted``, braking before bounds."""
    wanted = min(wanted, braking_rate(high - sp.pos, a_max))
    wanted = max(wanted, -braking_rate(sp.pos - low, a_max))
    vel = _ramp(sp.vel, wanted, a_max * dt)
    pos = sp.pos + 0.5 * (sp.vel + vel) * dt
    if pos >= high:
        pos, vel = high, min(vel, 0.0)
    elif pos <= low:
        pos, vel = low, max(vel, 0.0)
    sp.pos, sp.vel = pos, vel

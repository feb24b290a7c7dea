"""The kinematics lookup table: Eq. 10 (pitch from theta) and Eq. 12 (dtheta/dpitch) on a
uniform grid of theta, half the slider angle (``theta = (theta1 - theta2) / 2``).

The compiled closed loop (:mod:`pedestal_core.simulate`) and the control loop's tick
(``backend/control_loop.py``) read the forward kinematics here: a lookup called from Python
costs under a microsecond where the exact numpy functions of :mod:`pedestal_core.kinematics`
cost tens of microseconds on scalars.

* A table is one float64 array ``[x0, dx, v0, v1, ..., v(n-1)]``, value ``v(j)`` at
  ``x0 + j dx`` (:func:`uniform_table`), read by the numba kernel :func:`table_lookup`
  (linear interpolation; the end values hold outside). The plant's load torque
  (:mod:`pedestal_core.plant`) is a table of the same form.
* :func:`kinematics_samples`: pitch, theta and dtheta/dpitch over the envelope's pitch range,
  widened where the rods still close: the span every table on theta covers.
* :class:`KinematicsTable`: the two tables of one geometry (:data:`KIN_TABLE_POINTS` points:
  pitch within 2e-7 deg and dtheta/dpitch within 1e-8 of Eqs. 10 and 12 over the whole
  range, 7e-8 deg and 3e-9 inside Table IV's envelope) and
  :meth:`KinematicsTable.forward_deg`, the per-tick forward kinematics: through the tables
  strictly inside their grid, the exact functions outside it. :func:`table_for` keeps one
  table per geometry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pedestal_core.geometry import Geometry, GeometryError
from pedestal_core.jit import kernel
from pedestal_core.kinematics import dtheta_dpitch, forward, theta_rad

KIN_TABLE_POINTS = 20001
"""Grid points of a :class:`KinematicsTable` (theta step about 4e-5 rad on Table IV)."""

_DEG = 180.0 / math.pi
_SAMPLE_POINTS = 401
"""Pitches :meth:`KinematicsTable.build` samples to find the span of theta it covers."""


def uniform_table(grid: NDArray[np.float64], values: NDArray[np.float64]) -> NDArray[np.float64]:
    """``[grid[0], grid[1] - grid[0], values...]``: ``values`` on the uniform ``grid``, packed
    for :func:`table_lookup`."""
    return np.concatenate([[grid[0], grid[1] - grid[0]], values])


@kernel(inline=True)
def table_lookup(table: NDArray[np.float64], x: float) -> float:
    """Linear interpolation in ``[x0, dx, v0, v1, ...]``; the end values hold outside."""
    n = table.shape[0] - 2
    f = (x - table[0]) / table[1]
    if f <= 0.0:
        return table[2]
    if f >= n - 1:
        return table[n + 1]
    j = int(f)
    a = f - j
    return table[2 + j] * (1.0 - a) + table[3 + j] * a


def kinematics_samples(
    geometry: Geometry, n: int
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(pitch_rad, theta_rad, dtheta_dpitch) on ``n`` pitches over the envelope, widened by the
    largest of 10, 5, 2 or 0 deg each side on which the rods close and theta still rises.

    Raises :class:`GeometryError` when not even the envelope itself qualifies."""
    env = geometry.envelope
    for margin in (10.0, 5.0, 2.0, 0.0):
        pitch = np.radians(np.linspace(env.pitch_min_deg - margin, env.pitch_max_deg + margin, n))
        try:
            theta = np.asarray(theta_rad(pitch, geometry, check_limits=False))
            k = np.asarray(dtheta_dpitch(pitch, geometry, check_limits=False))
        except ValueError:
            continue
        if np.all(k > 1e-6) and np.all(np.diff(theta) > 0.0):
            return pitch, theta, k
    raise GeometryError(
        f"geometry cannot serve its pitch envelope [{env.pitch_min_deg}, {env.pitch_max_deg}] deg"
    )


@dataclass(frozen=True, slots=True)
class KinematicsTable:
    """Eq. 10 (pitch from theta) and Eq. 12 (dtheta/dpitch) of one geometry on a uniform theta
    grid, each packed as ``[theta0_rad, dtheta_rad, values...]`` for :func:`table_lookup`.

    ``theta_min_rad < theta < theta_max_rad`` is where :meth:`forward_deg` reads the tables:
    one grid step inside either end, so that a lookup there interpolates and never holds an
    end value."""

    pitch_rad: NDArray[np.float64]
    dtheta_dpitch: NDArray[np.float64]
    theta_min_rad: float
    theta_max_rad: float
    geometry: Geometry

    @classmethod
    def build(cls, geometry: Geometry, n: int = KIN_TABLE_POINTS) -> KinematicsTable:
        """``n`` points over the span of :func:`kinematics_samples` (raises
        :class:`GeometryError` when the geometry cannot serve its envelope)."""
        _, theta, _ = kinematics_samples(geometry, _SAMPLE_POINTS)
        grid = np.linspace(theta[0], theta[-1], n)
        pitch, _ = forward(grid, -grid, geometry, check_limits=False)
        k = dtheta_dpitch(pitch, geometry, check_limits=False)
        pitch_table = uniform_table(grid, np.asarray(pitch))
        x0, dx = pitch_table[0], pitch_table[1]
        return cls(
            pitch_rad=pitch_table,
            dtheta_dpitch=uniform_table(grid, np.asarray(k)),
            theta_min_rad=float(x0 + dx),
            theta_max_rad=float(x0 + (n - 2) * dx),
            geometry=geometry,
        )

    def covers(self, theta_rad: float) -> bool:
        """Whether :meth:`forward_deg` reads the tables at this half slider angle."""
        return self.theta_min_rad < theta_rad < self.theta_max_rad

    def forward_deg(self, theta1_deg: float, theta2_deg: float) -> tuple[float, float, float]:
        """Eq. 10 and Eq. 12 at the sliders: ``(pitch_deg, azimuth_deg, dtheta_dpitch)``.

        Through the tables where they cover theta (:meth:`covers`); elsewhere the exact
        :func:`pedestal_core.kinematics.forward` and ``dtheta_dpitch`` without the envelope's
        limits (an overshoot is reported, not raised), which raise
        :class:`pedestal_core.kinematics.KinematicsError` for a slider pair no pose reaches."""
        theta = math.radians(0.5 * (theta1_deg - theta2_deg))
        if self.covers(theta):
            pitch = table_lookup(self.pitch_rad, theta)
            azimuth_deg = 0.5 * (theta1_deg + theta2_deg)
            return math.degrees(pitch), azimuth_deg, table_lookup(self.dtheta_dpitch, theta)
        g = self.geometry
        exact_pitch, exact_azimuth = forward(
            math.radians(theta1_deg), math.radians(theta2_deg), g, check_limits=False
        )
        k = float(np.asarray(dtheta_dpitch(exact_pitch, g, check_limits=False)))
        return math.degrees(exact_pitch), math.degrees(exact_azimuth), k

    def pitch_deg(self, theta1_deg: float, theta2_deg: float) -> float:
        """Eq. 10 through the pitch table alone, at any theta (the end values hold outside
        the grid): what the compiled closed loop computes."""
        return table_lookup(self.pitch_rad, math.radians(0.5 * (theta1_deg - theta2_deg))) * _DEG


_TABLES: dict[Geometry, KinematicsTable] = {}


def table_for(geometry: Geometry) -> KinematicsTable:
    """The :class:`KinematicsTable` of this geometry at :data:`KIN_TABLE_POINTS`, built once
    per process and shared (nothing writes to its arrays)."""
    if geometry not in _TABLES:
        _TABLES[geometry] = KinematicsTable.build(geometry)
    return _TABLES[geometry]

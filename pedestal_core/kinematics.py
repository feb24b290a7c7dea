"""Inverse and forward kinematics and the Jacobian of the pedestal (paper section 3).

* Constraint, Eq. 5:
  ``[H0 - Rp sin(phi - alpha)]^2 + [Rp cos(phi - alpha) - R cos theta]^2
  + (R sin theta - d1)^2 = L^2``.
* Inverse (the paper's Eqs. 6-9 are missing from its text; this is the branch its Jacobian and
  forward solution belong to, derived in ``docs/kinematics.md``):
  ``theta = pi - arcsin((P - Q sin(phi - alpha)) / sqrt(T)) - arctan(Rp cos(phi - alpha) / d1)``
  with P, Q, T of Eq. 13, and ``theta1 = gamma + theta`` (slider D),
  ``theta2 = gamma - theta`` (slider A).
* Forward, Eq. 10, with ``eta = atan2(H0, R cos theta)``.
* Jacobian, Eqs. 11-14: ``dtheta/dphi = m + n``; ``J = [[dtheta/dphi, 1], [-dtheta/dphi, 1]]``
  maps (pitch rate, azimuth rate) to (theta1 rate, theta2 rate).

Every public function takes scalars or numpy arrays (broadcast, no Python loops over poses)
and returns floats for scalar input. Angles are radians here; errors quote degrees, since that
is what a user typed. Nothing is clipped silently: out-of-envelope or unreachable input raises
:class:`KinematicsError` naming the quantity, the value and the limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pedestal_core.geometry import TABLE_IV, Geometry, GeometryError

FloatOrArray = float | NDArray[np.float64]

_LIMIT_TOL_DEG = 1e-9
"""Slack on the envelope's edges, so that a forward/inverse round trip at a limit passes."""
_BRANCH_TOL_RAD = 1e-7
"""How far a slider pair may be off the paper's assembly branch before it is refused."""


class KinematicsError(ValueError):
    """Input no pose (or no slider pair) satisfies; names the quantity, value and limit."""

    def __init__(self, quantity: str, value: float, limit: str, reason: str = "") -> None:
        self.quantity = quantity
        self.value = value
        self.limit = limit
        text = f"{quantity} = {value:.6g} is {limit}"
        super().__init__(text + (f": {reason}" if reason else ""))


def _as_array(x: ArrayLike, quantity: str) -> NDArray[np.float64]:
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise KinematicsError(quantity, float("nan"), "not a number") from exc
    bad = ~np.isfinite(arr)
    if bad.any():
        raise KinematicsError(quantity, float(arr[bad].flat[0]), "not a finite number")
    return arr


def _out(x: NDArray[np.float64]) -> FloatOrArray:
    return float(x) if np.ndim(x) == 0 else x


def _check_range(values_deg: NDArray[np.float64], quantity: str, low: float, high: float) -> None:
    outside = (values_deg < low - _LIMIT_TOL_DEG) | (values_deg > high + _LIMIT_TOL_DEG)
    if outside.any():
        value = float(values_deg[outside].flat[0])
        raise KinematicsError(quantity, value, f"outside the envelope [{low:g}, {high:g}] deg")


def _pqt(phi: NDArray[np.float64], g: Geometry) -> tuple[float, float, NDArray[np.float64]]:
    """P, Q and T of Eq. 13."""
    p = (g.d1_mm**2 + g.H0_mm**2 + g.Rp_mm**2 + g.R_mm**2 - g.L_mm**2) / (2.0 * g.R_mm)
    q = g.H0_mm * g.Rp_mm / g.R_mm
    t = g.Rp_mm**2 * np.cos(phi - g.alpha_rad) ** 2 + g.d1_mm**2
    return p, q, t


def _theta_unchecked(phi: NDArray[np.float64], g: Geometry) -> NDArray[np.float64]:
    """Half slider angle on the paper's branch; NaN where the rods cannot close."""
    p, q, t = _pqt(phi, g)
    s = np.sin(phi - g.alpha_rad)
    c = np.cos(phi - g.alpha_rad)
    with np.errstate(invalid="ignore"):
        return np.pi - np.arcsin((p - q * s) / np.sqrt(t)) - np.arctan(g.Rp_mm * c / g.d1_mm)


def _dtheta_dpitch_unchecked(phi: NDArray[np.float64], g: Geometry) -> NDArray[np.float64]:
    """m + n of Eq. 12 (dimensionless, rad per rad)."""
    p, q, t = _pqt(phi, g)
    s = np.sin(phi - g.alpha_rad)
    c = np.cos(phi - g.alpha_rad)
    with np.errstate(invalid="ignore", divide="ignore"):
        m = (
            c
            * (q * g.Rp_mm**2 + q * g.d1_mm**2 - p * g.Rp_mm**2 * s)
            / (t * np.sqrt(t - (p - q * s) ** 2))
        )
    n = g.Rp_mm * g.d1_mm * s / t
    return m + n


def _checked_pitch(pitch_rad: ArrayLike, g: Geometry, check_limits: bool) -> NDArray[np.float64]:
    phi = _as_array(pitch_rad, "pitch_deg")
    if check_limits:
        env = g.envelope
        _check_range(np.degrees(phi), "pitch_deg", env.pitch_min_deg, env.pitch_max_deg)
    return phi


def _checked_azimuth(
    azimuth_rad: ArrayLike, g: Geometry, check_limits: bool
) -> NDArray[np.float64]:
    gamma = _as_array(azimuth_rad, "azimuth_deg")
    if check_limits:
        env = g.envelope
        _check_range(np.degrees(gamma), "azimuth_deg", env.azimuth_min_deg, env.azimuth_max_deg)
    return gamma


def theta_rad(
    pitch_rad: ArrayLike, geometry: Geometry = TABLE_IV, *, check_limits: bool = True
) -> FloatOrArray:
    """Half the angle between the sliders for a pitch (inverse solution, paper's branch)."""
    phi = _checked_pitch(pitch_rad, geometry, check_limits)
    theta = _theta_unchecked(phi, geometry)
    _refuse_unreachable_pitch(phi, theta)
    return _out(theta)


def _refuse_unreachable_pitch(phi: NDArray[np.float64], theta: NDArray[np.float64]) -> None:
    bad = ~np.isfinite(theta)
    if bad.any():
        raise KinematicsError(
            "pitch_deg",
            float(np.degrees(phi[bad].flat[0])),
            "unreachable",
            "the rods cannot close Eq. 5 at this pitch (arcsin argument beyond 1)",
        )


def dtheta_dpitch(
    pitch_rad: ArrayLike, geometry: Geometry = TABLE_IV, *, check_limits: bool = True
) -> FloatOrArray:
    """dtheta/dphi = m + n, Eqs. 11-13."""
    phi = _checked_pitch(pitch_rad, geometry, check_limits)
    _refuse_unreachable_pitch(phi, _theta_unchecked(phi, geometry))
    return _out(_dtheta_dpitch_unchecked(phi, geometry))


def inverse(
    pitch_rad: ArrayLike,
    azimuth_rad: ArrayLike,
    geometry: Geometry = TABLE_IV,
    *,
    check_limits: bool = True,
) -> tuple[FloatOrArray, FloatOrArray]:
    """(pitch, azimuth) -> (theta1, theta2) slider rail angles, radians (Eq. 5 solved, Eq. 10
    inverted: theta1 = gamma + theta, theta2 = gamma - theta)."""
    phi = _checked_pitch(pitch_rad, geometry, check_limits)
    gamma = _checked_azimuth(azimuth_rad, geometry, check_limits)
    theta = _theta_unchecked(phi, geometry)
    _refuse_unreachable_pitch(phi, theta)
    return _out(gamma + theta), _out(gamma - theta)


def forward(
    theta1_rad: ArrayLike,
    theta2_rad: ArrayLike,
    geometry: Geometry = TABLE_IV,
    *,
    check_limits: bool = True,
) -> tuple[FloatOrArray, FloatOrArray]:
    """(theta1, theta2) -> (pitch, azimuth), radians, Eq. 10.

    A slider pair whose rods cannot close, or which lies on the other assembly branch, raises
    :class:`KinematicsError`. With ``check_limits`` the resulting pose must also lie inside the
    envelope; the control loop passes ``False`` so that an overshoot is reported, not raised.
    Slider angles are multi-turn rail positions and are not wrapped.
    """
    t1 = _as_array(theta1_rad, "theta1_deg")
    t2 = _as_array(theta2_rad, "theta2_deg")
    g = geometry
    gamma = 0.5 * (t1 + t2)
    theta = 0.5 * (t1 - t2)
    eta = np.arctan2(g.H0_mm, g.R_mm * np.cos(theta))
    num = (g.d1_mm**2 + g.H0_mm**2 + g.Rp_mm**2 + g.R_mm**2 - g.L_mm**2
           - 2.0 * g.d1_mm * g.R_mm * np.sin(theta))
    arg = num / (2.0 * g.Rp_mm * np.sqrt(g.R_mm**2 * np.cos(theta) ** 2 + g.H0_mm**2))
    bad = np.abs(arg) > 1.0
    if bad.any():
        raise KinematicsError(
            "theta_deg",
            float(np.degrees(np.broadcast_to(theta, bad.shape)[bad].flat[0])),
            "unreachable",
            "no pose reaches this slider pair (theta = (theta1 - theta2) / 2; the rods cannot "
            "close Eq. 5)",
        )
    phi = eta + g.alpha_rad - np.arccos(arg)
    back = _theta_unchecked(phi, g)
    off = ~(np.abs(back - theta) <= _BRANCH_TOL_RAD)
    if off.any():
        raise KinematicsError(
            "theta_deg",
            float(np.degrees(np.broadcast_to(theta, off.shape)[off].flat[0])),
            "unreachable on the paper's assembly branch",
            "this slider pair belongs to the other solution of Eq. 5",
        )
    if check_limits:
        env = g.envelope
        _check_range(np.degrees(phi), "pitch_deg", env.pitch_min_deg, env.pitch_max_deg)
        _check_range(np.degrees(gamma), "azimuth_deg", env.azimuth_min_deg, env.azimuth_max_deg)
    return _out(phi), _out(gamma)


def jacobian(
    pitch_rad: ArrayLike, geometry: Geometry = TABLE_IV, *, check_limits: bool = True
) -> NDArray[np.float64]:
    """J of Eq. 14, shape (..., 2, 2): [theta1_dot, theta2_dot] = J [pitch_dot, azimuth_dot]."""
    k = np.asarray(dtheta_dpitch(pitch_rad, geometry, check_limits=check_limits))
    one = np.ones_like(k)
    return np.stack([np.stack([k, one], -1), np.stack([-k, one], -1)], -2)


def slider_rates(
    pitch_rad: ArrayLike,
    pitch_rate: ArrayLike,
    azimuth_rate: ArrayLike,
    geometry: Geometry = TABLE_IV,
    *,
    check_limits: bool = True,
) -> tuple[FloatOrArray, FloatOrArray]:
    """Eq. 14: attitude rates -> slider rates (same time and angle unit in and out)."""
    k = np.asarray(dtheta_dpitch(pitch_rad, geometry, check_limits=check_limits))
    pr = _as_array(pitch_rate, "pitch_rate")
    ar = _as_array(azimuth_rate, "azimuth_rate")
    return _out(k * pr + ar), _out(-k * pr + ar)


def attitude_rates(
    pitch_rad: ArrayLike,
    theta1_rate: ArrayLike,
    theta2_rate: ArrayLike,
    geometry: Geometry = TABLE_IV,
    *,
    check_limits: bool = True,
) -> tuple[FloatOrArray, FloatOrArray]:
    """Inverse of Eq. 14: slider rates -> (pitch rate, azimuth rate)."""
    k = np.asarray(dtheta_dpitch(pitch_rad, geometry, check_limits=check_limits))
    r1 = _as_array(theta1_rate, "theta1_rate")
    r2 = _as_array(theta2_rate, "theta2_rate")
    return _out((r1 - r2) / (2.0 * k)), _out(0.5 * (r1 + r2))


@dataclass(frozen=True, slots=True)
class JointPositions:
    """3D points of the mechanism in a world frame x = east, y = north, z = up, in mm.

    Each field has shape (..., 3). Rod D runs slider_d -> hinge_p2, rod A runs
    slider_a -> hinge_p1; both are exactly L long (Eq. 5). ``boresight`` is a unit vector.
    """

    slider_d: NDArray[np.float64]
    slider_a: NDArray[np.float64]
    hinge_p1: NDArray[np.float64]
    hinge_p2: NDArray[np.float64]
    pivot: NDArray[np.float64]
    boresight: NDArray[np.float64]

    def rod_lengths_mm(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Lengths of rod A (P1A) and rod D (P2D)."""
        rod_a = np.linalg.norm(self.hinge_p1 - self.slider_a, axis=-1)
        rod_d = np.linalg.norm(self.hinge_p2 - self.slider_d, axis=-1)
        return rod_a, rod_d


def _bearing(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unit vector (east, north, 0) of a compass bearing."""
    return np.stack([np.sin(angle), np.cos(angle), np.zeros_like(angle)], -1)


def joint_positions(
    pitch_rad: ArrayLike,
    azimuth_rad: ArrayLike,
    geometry: Geometry = TABLE_IV,
    *,
    check_limits: bool = True,
) -> JointPositions:
    """The points the 3D view draws, for poses (broadcast over pitch and azimuth).

    In the frame that turns with the column (``h`` towards the hinges, i.e. behind the dish,
    ``r`` 90 deg clockwise from ``h``, ``z`` up): pivot (0, 0, H0); hinges
    P1,2 = (Rp cos(phi - alpha), -+d1, H0 - Rp sin(phi - alpha)); sliders
    (R cos theta, +-R sin theta, 0) (see ``docs/kinematics.md``).
    """
    g = geometry
    phi = _checked_pitch(pitch_rad, g, check_limits)
    gamma = _checked_azimuth(azimuth_rad, g, check_limits)
    phi, gamma = np.broadcast_arrays(phi, gamma)
    theta = _theta_unchecked(phi, g)
    _refuse_unreachable_pitch(phi, theta)
    h = _bearing(gamma + np.pi)
    r = _bearing(gamma + 1.5 * np.pi)
    up = np.broadcast_to(np.array([0.0, 0.0, 1.0]), h.shape)
    reach = (g.Rp_mm * np.cos(phi - g.alpha_rad))[..., None]
    drop = (g.H0_mm - g.Rp_mm * np.sin(phi - g.alpha_rad))[..., None]
    ct = np.cos(theta)[..., None]
    st = np.sin(theta)[..., None]
    return JointPositions(
        slider_d=g.R_mm * (ct * h + st * r),
        slider_a=g.R_mm * (ct * h - st * r),
        hinge_p1=reach * h - g.d1_mm * r + drop * up,
        hinge_p2=reach * h + g.d1_mm * r + drop * up,
        pivot=g.H0_mm * up.copy(),
        boresight=np.cos(phi)[..., None] * _bearing(gamma) + np.sin(phi)[..., None] * up,
    )


def check_geometry(geometry: Geometry, *, step_deg: float = 0.05) -> None:
    """Refuse a geometry that cannot serve its whole pitch envelope on the paper's branch.

    Samples the configured pitch range (and both of its ends): every pitch must close Eq. 5
    and dtheta/dphi (Eq. 12) must stay positive, so that theta rises monotonically with pitch
    and the inverse Jacobian exists. Raises :class:`GeometryError` naming the first pitch that
    fails and why.
    """
    env = geometry.envelope
    n = max(2, int(np.ceil((env.pitch_max_deg - env.pitch_min_deg) / step_deg)) + 1)
    pitch_deg = np.linspace(env.pitch_min_deg, env.pitch_max_deg, n)
    phi = np.radians(pitch_deg)
    theta = _theta_unchecked(phi, geometry)
    bad = ~np.isfinite(theta)
    if bad.any():
        raise GeometryError(
            f"pitch {pitch_deg[bad][0]:.3f} deg is unreachable: the rods (L = "
            f"{geometry.L_mm} mm) cannot close Eq. 5 there, so the configured pitch range "
            f"[{env.pitch_min_deg:g}, {env.pitch_max_deg:g}] deg cannot be served"
        )
    slope = _dtheta_dpitch_unchecked(phi, geometry)
    flat = ~(slope > 1e-6) | (np.diff(theta, prepend=-np.inf) <= 0.0)
    if flat.any():
        raise GeometryError(
            f"theta is not monotonic in pitch at {pitch_deg[flat][0]:.3f} deg (dtheta/dpitch = "
            f"{slope[flat][0]:.4g}): the inverse Jacobian (Eq. 14) does not exist there"
        )

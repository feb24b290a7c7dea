"""Controllers of the dual loop (paper section 4, Figs. 4-6, Eqs. 14-17), as compiled kernels.

Every controller is one compiled step function (:func:`pedestal_core.jit.kernel`) over
floats and a float64 state array, so the simulator's compiled loop, the simulated board and
the live console (through the dataclass wrappers below) compute identically.
Kernels (stable interface)::

    pd_speed_step(state, error, kp, kd, tau_d_s, dt_s, u_limit) -> u          # Eq. 15
        inner speed loop of one motor; error = speed ref - measured speed (deg/s), u in volts.
        state float64[PD_STATE_SIZE]: previous error, filtered derivative, primed flag.
        Derivative: backward-Euler first-order filter with time constant tau_d_s
        (tau_d_s = 0: plain difference); no derivative on the first step. u clipped to
        [-u_limit, u_limit].
    pi_step(state, error, kp, ki, dt_s, u_limit) -> u                         # PI
    fpi_step(state, error, fis, kp0, ki0, k_e, k_ec, ku1, ku2, dt_s, u_limit, tau_ec_s=0)
        -> u                                                                  # Eqs. 16-17
        state float64[PI_STATE_SIZE] (same layout for PI and FPI): integral of Ki e dt,
        previous error, primed flag, filtered ec. ec = (e - e_prev) / dt_s (0 on the first
        step), low-passed with time constant tau_ec_s when tau_ec_s > 0 (backward Euler,
        ec_f = (tau ec_f + dt ec) / (tau + dt)): raw differencing at 200 Hz puts the
        encoder's counts into ec, the filter keeps the trend.
        dKp, dKi = F[clip(k_e e), clip(k_ec ec)] (fis: a packed fuzzy system, see
        pedestal_core.fuzzy.kernels); Kp = max(kp0 + ku1 dKp, 0), Ki = max(ki0 + ku2 dKi, 0)
        (the paper does not say; a negative gain would make the feedback positive, and
        Table III's values never reach zero: pitch Kp >= 1.05, Ki >= 52.7);
        u = Kp e + integral(Ki e dt). Anti-windup by clamping: the integral does not grow
        while u is saturated in the same direction, and is itself kept within +-u_limit.
        With dKp = dKi = 0 fpi_step is pi_step exactly (same arithmetic).
    outer_step(mode, state, error, fis, params, dt_s) -> rate correction
        one axis of the outer attitude loop; mode OUTER_NONE | OUTER_PI | OUTER_FPI;
        params float64[OUTER_PARAM_SIZE] = (kp0, ki0, k_e, k_ec, ku1, ku2, u_limit, tau_ec_s);
        PI uses kp0, ki0 only. OUTER_NONE returns 0 and leaves the state alone (nPCtrl).
    dual_loop_step(mode, state_pitch, state_azimuth, fis_pitch, fis_azimuth, params_pitch,
                   params_azimuth, comp, comp_state, pitch_ref_deg, azimuth_ref_deg,
                   pitch_rate_ref_deg_s, azimuth_rate_ref_deg_s, pitch_deg, azimuth_deg,
                   dtheta_dpitch, dt_s)
        -> (speed1_ref_deg_s, speed2_ref_deg_s)                               # Fig. 6, Eq. 14
        outer loop on both axes: rate = trajectory rate + correction, mapped through Eq. 14,
        theta1' = dtheta/dphi pitch' + azimuth', theta2' = -dtheta/dphi pitch' + azimuth'.
        dtheta_dpitch is the caller's (pedestal_core.kinematics.dtheta_dpitch at the measured
        pitch, or a compiled equivalent). Backlash compensation (comp float64[COMP_SIZE] =
        (gap1_deg, gap2_deg, speed_scale_deg_s); gaps 0 = off, bit-identical to no
        compensation): the encoders see the pinions, a slider trails its pinion by half the
        gap in the direction it is driven, so the loop closes on the estimated slider angles
        theta_i - (gap_i / 2) tanh(v_i / speed_scale), v_i the slider speed commanded on the
        previous tick (comp_state float64[COMP_STATE_SIZE]); the estimate goes to attitude
        through Eq. 14's inverse, pitch += (d1 - d2) / (2 dtheta/dphi), azimuth += (d1 + d2) / 2.
        The tanh switches the side smoothly through a reversal instead of stepping by the gap.

Units: the outer loop works on attitude in degrees and outputs deg/s (Table III's gains are
in those units); the inner loop takes slider speeds in deg/s of rail angle and outputs volts.

Python level (the live loop and configuration): :class:`PDSpeedController`,
:class:`PIController`, :class:`FPIController` wrap the kernels one to one;
:class:`AxisGains` (one axis's kp0, ki0, k_e, k_ec, ku1, ku2, rate limit) and
:class:`OuterLoopConfig` (mode, both axes' gains and fuzzy systems, inference ``exact`` or
``lut`` with ``lut_size``; JSON via ``to_dict``/``from_dict``) describe the outer loop, and
:class:`DualLoopController` runs it through :func:`dual_loop_step`. Presets: :data:`TABLE_III`
(the paper's optimum), :data:`TABLE_III_PI` (plain PI with its Kp0/Ki0) and ``"none"``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from pedestal_core.fuzzy import (
    DEFAULT_LUT_SIZE,
    FuzzySystem,
    system_from_dict,
    system_to_dict,
    table_ii_system,
)
from pedestal_core.fuzzy.kernels import fis_eval
from pedestal_core.jit import kernel

PD_STATE_SIZE = 3
PI_STATE_SIZE = 4
OUTER_PARAM_SIZE = 8
COMP_SIZE = 3
COMP_STATE_SIZE = 2
OUTER_NONE = 0
OUTER_PI = 1
OUTER_FPI = 2
OUTER_MODES: dict[str, int] = {"none": OUTER_NONE, "pi": OUTER_PI, "fpi": OUTER_FPI}


@kernel(inline=True)
def _limit(u: float, u_limit: float) -> float:
    if u > u_limit:
        return u_limit
    if u < -u_limit:
        return -u_limit
    return u


@kernel(inline=True)
def pd_speed_step(
    state: np.ndarray, error: float, kp: float, kd: float, tau_d_s: float, dt_s: float,
    u_limit: float,
) -> float:
    """Eq. 15, ``u = Kp e + Kd de/dt`` with a filtered derivative; state float64[3]."""
    if state[2] == 0.0:
        deriv = 0.0
        state[2] = 1.0
    else:
        deriv = (tau_d_s * state[1] + (error - state[0])) / (tau_d_s + dt_s)
    state[0] = error
    state[1] = deriv
    return _limit(kp * error + kd * deriv, u_limit)


@kernel(inline=True)
def _pi_core(
    state: np.ndarray, error: float, kp: float, ki: float, dt_s: float, u_limit: float
) -> float:
    """``u = kp e + integral``, integral += ki e dt unless that deepens a saturation."""
    state[1] = error
    state[2] = 1.0
    p = kp * error
    integral = state[0] + ki * error * dt_s
    integral = _limit(integral, u_limit)
    u = p + integral
    if (u > u_limit and integral > state[0]) or (u < -u_limit and integral < state[0]):
        integral = state[0]
        u = p + integral
    state[0] = integral
    return _limit(u, u_limit)


@kernel(inline=True)
def pi_step(
    state: np.ndarray, error: float, kp: float, ki: float, dt_s: float, u_limit: float
) -> float:
    """Discrete PI with clamping anti-windup; state float64[3] (integral, e_prev, primed)."""
    return _pi_core(state, error, kp, ki, dt_s, u_limit)


@kernel(inline=True)
def fpi_step(
    state: np.ndarray, error: float, fis: np.ndarray, kp0: float, ki0: float, k_e: float,
    k_ec: float, ku1: float, ku2: float, dt_s: float, u_limit: float, tau_ec_s: float = 0.0,
) -> float:
    """Fuzzy PI, Eqs. 16-17: gains kp0 + ku1 dKp, ki0 + ku2 dKi from F[k_e e, k_ec ec];
    ec low-passed with time constant ``tau_ec_s`` (0: raw differencing)."""
    ec = (error - state[1]) / dt_s if state[2] != 0.0 else 0.0
    if tau_ec_s > 0.0:
        ec = (tau_ec_s * state[3] + dt_s * ec) / (tau_ec_s + dt_s)
        state[3] = ec
    dkp, dki = fis_eval(fis, k_e * error, k_ec * ec)
    kp = kp0 + ku1 * dkp
    ki = ki0 + ku2 * dki
    # a negative gain would turn the loop's feedback positive: the gains stop at zero
    return _pi_core(state, error, kp if kp > 0.0 else 0.0, ki if ki > 0.0 else 0.0, dt_s, u_limit)


@kernel(inline=True)
def outer_step(
    mode: int, state: np.ndarray, error: float, fis: np.ndarray, params: np.ndarray, dt_s: float
) -> float:
    """One axis of the outer attitude loop: rate correction in deg/s (0 for OUTER_NONE)."""
    if mode == OUTER_PI:
        return pi_step(state, error, params[0], params[1], dt_s, params[6])
    if mode == OUTER_FPI:
        return fpi_step(
            state, error, fis, params[0], params[1], params[2], params[3], params[4],
            params[5], dt_s, params[6], params[7],
        )
    return 0.0


@kernel(inline=True)
def dual_loop_step(
    mode: int, state_pitch: np.ndarray, state_azimuth: np.ndarray, fis_pitch: np.ndarray,
    fis_azimuth: np.ndarray, params_pitch: np.ndarray, params_azimuth: np.ndarray,
    comp: np.ndarray, comp_state: np.ndarray, pitch_ref_deg: float, azimuth_ref_deg: float,
    pitch_rate_ref_deg_s: float, azimuth_rate_ref_deg_s: float, pitch_deg: float,
    azimuth_deg: float, dtheta_dpitch: float, dt_s: float,
) -> tuple[float, float]:
    """Fig. 6's outer loop and Eq. 14: slider speed references (deg/s) for the inner loops,
    closed on the measured attitude, or on the backlash-compensated estimate (module doc)."""
    if comp[0] != 0.0 or comp[1] != 0.0:
        scale = comp[2]
        d1 = -0.5 * comp[0] * np.tanh(comp_state[0] / scale)
        d2 = -0.5 * comp[1] * np.tanh(comp_state[1] / scale)
        pitch_deg += (d1 - d2) / (2.0 * dtheta_dpitch)
        azimuth_deg += 0.5 * (d1 + d2)
    pitch_rate = pitch_rate_ref_deg_s + outer_step(
        mode, state_pitch, pitch_ref_deg - pitch_deg, fis_pitch, params_pitch, dt_s
    )
    azimuth_rate = azimuth_rate_ref_deg_s + outer_step(
        mode, state_azimuth, azimuth_ref_deg - azimuth_deg, fis_azimuth, params_azimuth, dt_s
    )
    s1 = dtheta_dpitch * pitch_rate + azimuth_rate
    s2 = -dtheta_dpitch * pitch_rate + azimuth_rate
    comp_state[0] = s1
    comp_state[1] = s2
    return s1, s2


# --------------------------------------------------------------------------------------------
# Python-level wrappers (the live control loop); each calls the kernel above with float
# scalars, whatever numbers it was given: an int would make numba compile another copy of the
# kernel (seconds, inside a control tick).


@dataclass
class PDSpeedController:
    """Inner speed loop of one motor (Eq. 15); ``step(error_deg_s, dt_s) -> volts``."""

    kp: float
    kd: float
    tau_d_s: float = 0.0
    u_limit: float = 12.0
    state: np.ndarray = field(default_factory=lambda: np.zeros(PD_STATE_SIZE))

    def step(self, error: float, dt_s: float) -> float:
        return pd_speed_step(
            self.state, float(error), float(self.kp), float(self.kd), float(self.tau_d_s),
            float(dt_s), float(self.u_limit),
        )

    def reset(self) -> None:
        self.state[:] = 0.0


@dataclass
class PIController:
    """Discrete PI with clamping anti-windup; ``step(error, dt_s) -> u``."""

    kp: float
    ki: float
    u_limit: float
    state: np.ndarray = field(default_factory=lambda: np.zeros(PI_STATE_SIZE))

    def step(self, error: float, dt_s: float) -> float:
        return pi_step(self.state, float(error), float(self.kp), float(self.ki), float(dt_s),
                       float(self.u_limit))  # fmt: skip

    def reset(self) -> None:
        self.state[:] = 0.0


@dataclass
class FPIController:
    """Fuzzy PI of Eqs. 16-17 over a packed fuzzy system ``fis``; ``step(error, dt_s) -> u``."""

    fis: np.ndarray
    kp0: float
    ki0: float
    k_e: float
    k_ec: float
    ku1: float
    ku2: float
    u_limit: float
    tau_ec_s: float = 0.0
    state: np.ndarray = field(default_factory=lambda: np.zeros(PI_STATE_SIZE))

    def step(self, error: float, dt_s: float) -> float:
        return fpi_step(
            self.state, float(error), self.fis, float(self.kp0), float(self.ki0),
            float(self.k_e), float(self.k_ec), float(self.ku1), float(self.ku2), float(dt_s),
            float(self.u_limit), float(self.tau_ec_s),
        )

    def reset(self) -> None:
        self.state[:] = 0.0


# --------------------------------------------------------------------------------------------
# The outer loop's configuration (both axes) and the paper's Table III preset.

DEFAULT_RATE_LIMIT_DEG_S = 10.0
"""Limit of the outer loop's attitude-rate correction, per axis. Chosen: the sliders reach
about 32.8 deg/s at the motor's rated 85 rpm (pedestal_core.plant) and Eq. 25's trajectory
needs up to about 22 deg/s, which leaves about 10 deg/s of headroom for corrections."""


@dataclass(frozen=True)
class AxisGains:
    """Outer-loop parameters of one axis (Eqs. 16-17), attitude in deg, output in deg/s.

    ``kp0`` (1/s), ``ki0`` (1/s^2): the PI initial values; ``k_e`` (1/deg), ``k_ec`` (s/deg):
    quantisation factors of e and ec; ``ku1``, ``ku2``: scaling factors of dKp and dKi;
    ``rate_limit_deg_s``: output and integrator limit; ``tau_ec_s``: time constant of the
    error-rate filter of the fuzzy input (0: raw differencing, as the paper).
    """

    kp0: float
    ki0: float
    k_e: float = 1.0
    k_ec: float = 1.0
    ku1: float = 1.0
    ku2: float = 1.0
    rate_limit_deg_s: float = DEFAULT_RATE_LIMIT_DEG_S
    tau_ec_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("kp0", "ki0", "k_e", "k_ec", "ku1", "ku2", "rate_limit_deg_s", "tau_ec_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value)):
                raise ValueError(f"{name} = {value!r} must be a finite number")
        if self.rate_limit_deg_s <= 0:
            raise ValueError(f"rate_limit_deg_s = {self.rate_limit_deg_s} must be > 0")
        if not 0.0 <= self.tau_ec_s <= 10.0:
            raise ValueError(f"tau_ec_s = {self.tau_ec_s} must lie in [0, 10] s")

    def params(self) -> np.ndarray:
        """The kernels' ``params`` array (kp0, ki0, k_e, k_ec, ku1, ku2, u_limit, tau_ec_s)."""
        return np.array(
            [self.kp0, self.ki0, self.k_e, self.k_ec, self.ku1, self.ku2,
             self.rate_limit_deg_s, self.tau_ec_s]
        )


@dataclass(frozen=True)
class BacklashCompensation:
    """Tooth-gap compensation of the outer loop (see :func:`dual_loop_step`): the gap of each
    slider on the rail (deg; measure it on the real pedestal, docs/hardware.md) and the
    slider speed over which the tanh switches sides (deg/s)."""

    gap1_deg: float = 0.0
    gap2_deg: float = 0.0
    speed_scale_deg_s: float = 0.5

    def __post_init__(self) -> None:
        for name in ("gap1_deg", "gap2_deg", "speed_scale_deg_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value)):
                raise ValueError(f"backlash.{name} = {value!r} must be a finite number")
        if not (0.0 <= self.gap1_deg <= 10.0 and 0.0 <= self.gap2_deg <= 10.0):
            raise ValueError(f"backlash gaps ({self.gap1_deg}, {self.gap2_deg}) deg must lie "
                             "in [0, 10]")
        if not self.speed_scale_deg_s > 0.0:
            raise ValueError(f"backlash.speed_scale_deg_s = {self.speed_scale_deg_s} must be > 0")

    def params(self) -> np.ndarray:
        """The kernels' ``comp`` array (gap1_deg, gap2_deg, speed_scale_deg_s)."""
        return np.array([self.gap1_deg, self.gap2_deg, self.speed_scale_deg_s])


NO_COMPENSATION = BacklashCompensation()


def _axis_dict(gains: AxisGains) -> dict[str, float]:
    """``asdict`` of one axis; ``tau_ec_s`` only when the filter is on, so that readers from
    before the filter (the API's axis model) still take every unfiltered configuration."""
    data = asdict(gains)
    if data["tau_ec_s"] == 0.0:
        del data["tau_ec_s"]
    return data


@dataclass(frozen=True, eq=False)
class OuterLoopConfig:
    """The outer attitude loop of Fig. 6 for both axes.

    ``mode``: "none" (nPCtrl: speed loops only), "pi" or "fpi"; ``inference``: "exact"
    (analytic centroid every step) or "lut" (bilinear lookup table, for long simulations);
    ``backlash``: tooth-gap compensation (gaps 0: off).
    """

    mode: str
    pitch: AxisGains
    azimuth: AxisGains
    fis_pitch: FuzzySystem = field(default_factory=table_ii_system)
    fis_azimuth: FuzzySystem = field(default_factory=table_ii_system)
    inference: str = "exact"
    lut_size: int = DEFAULT_LUT_SIZE
    backlash: BacklashCompensation = field(default_factory=BacklashCompensation)

    def __post_init__(self) -> None:
        if self.mode not in OUTER_MODES:
            raise ValueError(f"mode = {self.mode!r} must be one of {sorted(OUTER_MODES)}")
        if self.inference not in ("exact", "lut"):
            raise ValueError(f"inference = {self.inference!r} must be 'exact' or 'lut'")
        if not (isinstance(self.lut_size, int) and 2 <= self.lut_size <= 4001):
            raise ValueError(f"lut_size = {self.lut_size!r} must be an integer in [2, 4001]")

    @property
    def mode_code(self) -> int:
        return OUTER_MODES[self.mode]

    def packed(self) -> tuple[np.ndarray, np.ndarray]:
        """The packed fuzzy systems (pitch, azimuth) for the kernels."""
        n = self.lut_size if self.inference == "lut" else None
        return self.fis_pitch.pack(self.inference, n), self.fis_azimuth.pack(self.inference, n)

    def to_dict(self) -> dict[str, Any]:
        return {
            "mode": self.mode,
            "inference": self.inference,
            "lut_size": self.lut_size,
            "pitch": _axis_dict(self.pitch),
            "azimuth": _axis_dict(self.azimuth),
            "fis_pitch": system_to_dict(self.fis_pitch),
            "fis_azimuth": system_to_dict(self.fis_azimuth),
            "backlash": asdict(self.backlash),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> OuterLoopConfig:
        """Inverse of :meth:`to_dict`; missing fuzzy systems default to Table II."""
        try:
            kwargs: dict[str, Any] = {
                "mode": data["mode"],
                "pitch": AxisGains(**data["pitch"]),
                "azimuth": AxisGains(**data["azimuth"]),
                "inference": data.get("inference", "exact"),
                "lut_size": data.get("lut_size", DEFAULT_LUT_SIZE),
                "backlash": BacklashCompensation(**data.get("backlash", {})),
            }
        except KeyError as exc:
            raise ValueError(f"controller: missing field {exc.args[0]!r}") from exc
        except TypeError as exc:
            raise ValueError(f"controller: {exc}") from exc
        for name in ("fis_pitch", "fis_azimuth"):
            if data.get(name) is not None:
                kwargs[name] = system_from_dict(data[name])
        return cls(**kwargs)


TABLE_III = OuterLoopConfig(
    mode="fpi",
    pitch=AxisGains(kp0=35.516, ki0=87.139, k_e=1.0579, k_ec=0.001, ku1=11.4900, ku2=11.4649),
    azimuth=AxisGains(kp0=31.204, ki0=97.585, k_e=3.0, k_ec=1.1911, ku1=3.6270, ku2=6.6885),
)
"""Paper Table III (optimal FPI parameters). Reading of its names: ``k_*e_in`` and
``k_*ec_in`` are the quantisation factors k_e and k_ec of Eq. 16 (they bring e and ec
*into* the universe); ``k_*e_out`` and ``k_*ec_out`` are the scaling factors ku1 of dKp and
ku2 of dKi (they take the fuzzy outputs *out*; the table names them after the input column
they sit under). Table III gives no membership functions or rules (Figs. 13-14 show them
only as plots), so both axes keep the Table II system with the default sets."""

TABLE_III_PI = OuterLoopConfig(
    mode="pi",
    pitch=AxisGains(kp0=TABLE_III.pitch.kp0, ki0=TABLE_III.pitch.ki0),
    azimuth=AxisGains(kp0=TABLE_III.azimuth.kp0, ki0=TABLE_III.azimuth.ki0),
)
"""Plain PI with Table III's initial values: the fair PI baseline next to :data:`TABLE_III`."""

PRESETS: dict[str, OuterLoopConfig] = {
    "table-iii": TABLE_III,
    "table-iii-pi": TABLE_III_PI,
    "none": replace(TABLE_III, mode="none"),
}


class DualLoopController:
    """Python-level outer loop for the live control loop; calls :func:`dual_loop_step`.

    ``step(...)`` takes the trajectory's attitude and rates, the measured attitude (deg) and
    dtheta/dphi at the measured pitch, and returns the slider speed references (deg/s).
    """

    def __init__(self, config: OuterLoopConfig) -> None:
        self.config = config
        self._fis_pitch, self._fis_azimuth = config.packed()
        self._params_pitch = config.pitch.params()
        self._params_azimuth = config.azimuth.params()
        self._comp = config.backlash.params()
        self.state_pitch = np.zeros(PI_STATE_SIZE)
        self.state_azimuth = np.zeros(PI_STATE_SIZE)
        self.state_comp = np.zeros(COMP_STATE_SIZE)

    def reset(self) -> None:
        self.state_pitch[:] = 0.0
        self.state_azimuth[:] = 0.0
        self.state_comp[:] = 0.0

    def step(
        self,
        *,
        pitch_ref_deg: float,
        azimuth_ref_deg: float,
        pitch_rate_ref_deg_s: float,
        azimuth_rate_ref_deg_s: float,
        pitch_deg: float,
        azimuth_deg: float,
        dtheta_dpitch: float,
        dt_s: float,
    ) -> tuple[float, float]:
        """One tick of :func:`dual_loop_step` on this controller's state."""
        return dual_loop_step(
            self.config.mode_code,
            self.state_pitch,
            self.state_azimuth,
            self._fis_pitch,
            self._fis_azimuth,
            self._params_pitch,
            self._params_azimuth,
            self._comp,
            self.state_comp,
            float(pitch_ref_deg),
            float(azimuth_ref_deg),
            float(pitch_rate_ref_deg_s),
            float(azimuth_rate_ref_deg_s),
            float(pitch_deg),
            float(azimuth_deg),
            float(dtheta_dpitch),
            float(dt_s),
        )

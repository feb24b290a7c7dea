"""What a motor board does: two motors under their inner PD speed loops (Fig. 4, Eq. 15).

:class:`SpeedLoopDrive` holds the simulated plant of :mod:`pedestal_core.plant` and, every
plant step (1 ms by default), measures each slider's speed from its encoder, runs the PD speed
loop of :func:`pedestal_core.control.pd_speed_step` on the error, adds a back-EMF
feed-forward of the speed reference and applies the resulting armature voltage. The simulated
board of the service and the serial board emulator use it directly; the closed-loop simulator
calls the same compiled :func:`drive_step` from its own loop.

Speed measurement is what a small board does (M-method): the encoder count difference over a
sliding window (5 ms by default) divided by the window. Speeds are slider speeds on the rail,
deg/s; voltages in volts; currents in amperes.

Default speed-loop gains (:class:`SpeedGains`, Kp 0.7 V per deg/s, Kd 0.0003 V.s per deg/s)
were chosen on this plant for a step to 10 deg/s that reaches 90 % in 13 ms with about 15 %
overshoot, given the 5 ms measurement window; the paper gives no values ("adjusted by the
classical method", section 4.2). Being PD only (Eq. 15), the loop keeps a steady speed error
against friction and load (about 7 % at 10 deg/s): the error the outer loop has to remove.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pedestal_core.control import PD_STATE_SIZE, pd_speed_step
from pedestal_core.geometry import TABLE_IV, Geometry
from pedestal_core.jit import kernel
from pedestal_core.plant import (
    DEFAULT_PLANT,
    N_STATE,
    P_COUNTS_PER_RAD,
    P_KE,
    P_RAIL_PER_MOTOR,
    S_COUNTS,
    S_I,
    S_TLOAD,
    S_U,
    S_W,
    S_X,
    PackedPlant,
    PlantParams,
    measured_rail_rad,
    pack,
    plant_reset,
    plant_step,
)

_RAD = math.pi / 180.0

G_KP, G_KD, G_TAU_D, G_U_LIMIT, G_FF, G_WINDOW = range(6)
N_GAINS = 6
M_SPEED, M_INDEX, M_WINDOW = 0, 1, 2
M_RING = 3
MAX_WINDOW_STEPS = 256


class DriveError(ValueError):
    """A drive setting or command out of range; names the field, value and limit."""


@dataclass(frozen=True, slots=True)
class SpeedGains:
    """Inner speed loop of each motor (Eq. 15) and the board's speed measurement.

    ``kp_v_per_deg_s``, ``kd_v_s_per_deg_s``: PD gains on the slider speed error (deg/s on the
    rail) giving volts; ``tau_d_s``: derivative filter; ``feedforward``: add the back-EMF
    voltage Ke w_ref of the reference speed (as motor boards do; off = Eq. 15 alone);
    ``speed_window_s``: encoder-difference window of the speed measurement.
    """

    kp_v_per_deg_s: float = 0.7
    kd_v_s_per_deg_s: float = 0.0003
    tau_d_s: float = 0.002
    feedforward: bool = True
    speed_window_s: float = 0.005

    def __post_init__(self) -> None:
        for name in ("kp_v_per_deg_s", "kd_v_s_per_deg_s", "tau_d_s", "speed_window_s"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0.0):
                raise DriveError(f"SpeedGains.{name} = {value!r} must be a finite number >= 0")


DEFAULT_GAINS = SpeedGains()


@dataclass(frozen=True, slots=True)
class DriveFeedback:
    """One reading of the board: rail angles (encoder-quantised), measured speeds, volts, amps."""

    t_s: float
    theta1_deg: float
    theta2_deg: float
    speed1_deg_s: float
    speed2_deg_s: float
    voltage1_v: float
    voltage2_v: float
    current1_a: float
    current2_a: float


def pack_gains(gains: SpeedGains, packed: PackedPlant, plant_step_s: float) -> NDArray[np.float64]:
    """Gains as the float64 array :func:`drive_step` reads (``G_*`` indices)."""
    window = max(1, round(gains.speed_window_s / plant_step_s))
    if window > MAX_WINDOW_STEPS:
        raise DriveError(
            f"SpeedGains.speed_window_s = {gains.speed_window_s} is {window} plant steps; "
            f"at most {MAX_WINDOW_STEPS}"
        )
    pp = packed.params
    out = np.zeros(N_GAINS)
    out[G_KP] = gains.kp_v_per_deg_s
    out[G_KD] = gains.kd_v_s_per_deg_s
    out[G_TAU_D] = gains.tau_d_s
    out[G_U_LIMIT] = packed.plant.motor.supply_v
    # volts per (deg/s on the rail): Ke / (rail rad per motor rad) in V per rail rad/s
    out[G_FF] = (pp[0, P_KE] / pp[0, P_RAIL_PER_MOTOR]) * _RAD if gains.feedforward else 0.0
    out[G_WINDOW] = window
    return out


@kernel()
def drive_reset(
    pp: NDArray[np.float64],
    s: NDArray[np.float64],
    pd: NDArray[np.float64],
    meas: NDArray[np.float64],
    window: int,
    theta1_rad: float,
    theta2_rad: float,
) -> None:
    """At rest at these rail angles; speed loops and the measurement history cleared."""
    plant_reset(pp, s, theta1_rad, theta2_rad)
    for m in range(2):
        pd[m, :] = 0.0
        meas[m, :] = 0.0
        meas[m, M_WINDOW] = window
        for k in range(window):
            meas[m, M_RING + k] = s[m, S_COUNTS]


@kernel(inline=True)
def _measure(
    pp: NDArray[np.float64], s: NDArray[np.float64], meas: NDArray[np.float64], h_s: float
) -> None:
    """Encoder-difference speed over the window (rail rad/s stored in ``meas[:, M_SPEED]``)."""
    for m in range(2):
        c = pp[m, P_COUNTS_PER_RAD]
        g = pp[m, P_RAIL_PER_MOTOR]
        if c > 0.0:
            w = int(meas[m, M_WINDOW])
            j = int(meas[m, M_INDEX])
            old = meas[m, M_RING + j]
            now = s[m, S_COUNTS]
            meas[m, M_RING + j] = now
            meas[m, M_INDEX] = (j + 1) % w
            meas[m, M_SPEED] = (now - old) / (w * h_s) / c * g
        else:
            meas[m, M_SPEED] = s[m, S_W] * g


@kernel(inline=True)
def drive_step(
    pp: NDArray[np.float64],
    lt: NDArray[np.float64],
    s: NDArray[np.float64],
    pd: NDArray[np.float64],
    meas: NDArray[np.float64],
    gains: NDArray[np.float64],
    ref1_deg_s: float,
    ref2_deg_s: float,
    h_s: float,
    enabled: bool,
) -> None:
    """One plant step of the board: PD speed loops (Eq. 15) + feed-forward -> volts -> plant."""
    u1 = 0.0
    u2 = 0.0
    if enabled:
        e1 = ref1_deg_s - meas[0, M_SPEED] / _RAD
        e2 = ref2_deg_s - meas[1, M_SPEED] / _RAD
        lim = gains[G_U_LIMIT]
        u1 = gains[G_FF] * ref1_deg_s + pd_speed_step(
            pd[0], e1, gains[G_KP], gains[G_KD], gains[G_TAU_D], h_s, lim
        )
        u2 = gains[G_FF] * ref2_deg_s + pd_speed_step(
            pd[1], e2, gains[G_KP], gains[G_KD], gains[G_TAU_D], h_s, lim
        )
    else:
        pd[0, :] = 0.0
        pd[1, :] = 0.0
    plant_step(pp, lt, s, u1, u2, h_s)
    _measure(pp, s, meas, h_s)


@kernel()
def drive_advance(
    pp: NDArray[np.float64],
    lt: NDArray[np.float64],
    s: NDArray[np.float64],
    pd: NDArray[np.float64],
    meas: NDArray[np.float64],
    gains: NDArray[np.float64],
    ref1_deg_s: float,
    ref2_deg_s: float,
    h_s: float,
    n_steps: int,
    enabled: bool,
) -> None:
    """``n_steps`` plant steps with constant speed references."""
    for _ in range(n_steps):
        drive_step(pp, lt, s, pd, meas, gains, ref1_deg_s, ref2_deg_s, h_s, enabled)


class SpeedLoopDrive:
    """Two motors under their inner PD speed loops, advanced in fixed plant steps.

    ``advance`` runs whole plant steps; a duration that is not a multiple of the plant step
    carries its remainder to the next call, so the simulated clock never drifts.
    """

    def __init__(
        self,
        plant_params: PlantParams | None = None,
        speed_gains: SpeedGains | None = None,
        geometry: Geometry = TABLE_IV,
        seed: int = 0,
        *,
        plant_step_s: float = 1e-3,
    ) -> None:
        if not (math.isfinite(plant_step_s) and 1e-5 <= plant_step_s <= 1e-2):
            raise DriveError(f"plant_step_s = {plant_step_s!r} must lie in [1e-5, 1e-2] s")
        self.plant_params = plant_params or DEFAULT_PLANT
        self.speed_gains = speed_gains or DEFAULT_GAINS
        self.geometry = geometry
        self.seed = seed
        self.plant_step_s = plant_step_s
        self.packed = pack(self.plant_params, geometry, seed)
        self.gains = pack_gains(self.speed_gains, self.packed, plant_step_s)
        self._state = np.zeros((2, N_STATE))
        self._pd = np.zeros((2, PD_STATE_SIZE))
        self._meas = np.zeros((2, M_RING + MAX_WINDOW_STEPS))
        self._steps = 0
        self._carry_s = 0.0
        self.reset(theta1_deg=0.0, theta2_deg=0.0)

    def reset(self, *, theta1_deg: float, theta2_deg: float) -> DriveFeedback:
        """Both motors at rest with the sliders at these rail angles (deg); clock to zero."""
        for name, value in (("theta1_deg", theta1_deg), ("theta2_deg", theta2_deg)):
            if not math.isfinite(value):
                raise DriveError(f"{name} = {value!r} must be a finite number")
        drive_reset(
            self.packed.params,
            self._state,
            self._pd,
            self._meas,
            int(self.gains[G_WINDOW]),
            math.radians(theta1_deg),
            math.radians(theta2_deg),
        )
        self._steps = 0
        self._carry_s = 0.0
        return self.feedback()

    def advance(
        self,
        speed1_ref_deg_s: float,
        speed2_ref_deg_s: float,
        duration_s: float,
        enabled: bool = True,
    ) -> DriveFeedback:
        """Hold these slider speed references for ``duration_s``; ``enabled=False`` cuts both
        motors (zero volts) for that interval. Returns the feedback at the end."""
        for name, value in (
            ("speed1_ref_deg_s", speed1_ref_deg_s),
            ("speed2_ref_deg_s", speed2_ref_deg_s),
            ("duration_s", duration_s),
        ):
            if not math.isfinite(value):
                raise DriveError(f"{name} = {value!r} must be a finite number")
        if duration_s < 0.0:
            raise DriveError(f"duration_s = {duration_s} must be >= 0")
        total = self._carry_s + duration_s
        n = int(math.floor(total / self.plant_step_s + 1e-9))
        self._carry_s = max(0.0, total - n * self.plant_step_s)
        drive_advance(
            self.packed.params,
            self.packed.load_table,
            self._state,
            self._pd,
            self._meas,
            self.gains,
            float(speed1_ref_deg_s),
            float(speed2_ref_deg_s),
            self.plant_step_s,
            n,
            bool(enabled),
        )
        self._steps += n
        return self.feedback()

    def feedback(self) -> DriveFeedback:
        """The board's reading now (no time passes)."""
        pp, s, meas = self.packed.params, self._state, self._meas
        return DriveFeedback(
            t_s=self._steps * self.plant_step_s,
            theta1_deg=math.degrees(measured_rail_rad(pp, s, 0)),
            theta2_deg=math.degrees(measured_rail_rad(pp, s, 1)),
            speed1_deg_s=math.degrees(meas[0, M_SPEED]),
            speed2_deg_s=math.degrees(meas[1, M_SPEED]),
            voltage1_v=float(s[0, S_U]),
            voltage2_v=float(s[1, S_U]),
            current1_a=float(s[0, S_I]),
            current2_a=float(s[1, S_I]),
        )

    def true_rail_deg(self) -> tuple[float, float]:
        """The sliders' actual rail angles (after the tooth gap), which no board can read."""
        return math.degrees(self._state[0, S_X]), math.degrees(self._state[1, S_X])

    def load_torques_motor_nm(self) -> tuple[float, float]:
        """The weight's load torque on each motor shaft in the last step, N.m."""
        return float(self._state[0, S_TLOAD]), float(self._state[1, S_TLOAD])

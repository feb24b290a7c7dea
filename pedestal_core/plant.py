"""The simulated drive train of one pedestal: two DC gear motors pushing sliders round the rail.

This replaces the "error generation module" of the paper's Simulink model (Fig. 10) with a
physical model of what the paper blames for its tracking errors (sections 4.1 and 5.2):
nonlinear friction, tooth gap, a load that changes with attitude and differs between the two
motors, the 12 V supply, and the encoder's resolution. Each effect can be switched off and
scaled (:class:`Disturbances`).

Per motor ``i`` (both referred to the motor shaft, angles in rad, SI units)::

    L di/dt = u - R i - Ke w                                  armature, u clipped to +-V_supply
    J dw/dt = Kt i - T_f(w) - T_load,i                        rotor + gearbox + reflected slider
    T_f(w)  = sqrt(2e) (T_brk - T_C) exp(-(w/w_St)^2) (w/w_St)
              + T_C tanh(w / w_Coul) + b w                    Stribeck + Coulomb + viscous
    w_St = w_brk sqrt(2), w_Coul = w_brk / 10                 (MathWorks Simscape convention)

The pinion (radius r_p) on the gearbox's output meshes with the ring gear of the rail
(radius R, Table IV), so a motor angle ``q`` moves the pinion's point on the rail by
``q r_p / (R N)`` rail radians. Between pinion and slider sits the tooth gap (backlash, width
``b``): the slider follows the pinion only when a flank touches (Simulink's Backlash block)
and carries no load to the motor while the pinion crosses the gap.

Load torque (attitude dependent, asynchronous): the platform's weight, ``m g r_cg
cos(pitch + pitch_cg)`` about the pitch axis, is balanced by the two sliders through the
Jacobian of Eq. 14 (virtual work, ``J^T [T1, T2] = [dV/dpitch, 0]``), so the rail torques are
``T1 = +dV/dpitch / (2 dtheta/dpitch)`` and ``T2 = -T1``: one motor lifts while the other
holds back, and the split changes with pitch.

The encoder is a quadrature Hall encoder on the motor shaft; a motor board reports the
pinion's rail position from its counts (quantised), not the slider's (the backlash sits
between them).

Integration is one linearly implicit (backward) Euler step per plant step for (i, w),
friction linearised about the current speed: stable at 1 ms although the electrical time
constant (0.27 ms) and the friction slope near zero speed are far faster than the step.

Constants (defaults of :class:`MotorParams`, :class:`DriveTrainParams`, :class:`LoadParams`):

================  ======================  ===================================================
constant          value                   source / derivation
================  ======================  ===================================================
supply            12 V                    Table V, rated voltage
rated speed       85 rpm at the output    Table V
rated power       2.2 W                   Table V. 0.333 N.m x 85 rpm = 2.96 W > 2.2 W, so
                                          Table V's 0.333 N.m is read as a peak torque and
                                          2.2 W at 85 rpm (0.247 N.m) as the rated point
gear ratio N      78                      not in the paper; JGA25-370-class gearboxes near
                                          85-100 rpm at 12 V are 1:78 (docs/plant.md)
no-load speed     100 rpm (output), 12 V  chosen: 15 % droop to the rated point
no-load current   0.10 A                  370-size motor + gearbox, vendor listings 0.05-0.15
armature R        7.3 ohm                 gives 0.254 N.m (2.26 W) at 85 rpm with the Ke
                                          below; Pololu 25D medium winding is 6.7 ohm
Ke = Kt           0.013798 V.s/rad        (V - R I0) / w0, w0 = 100 rpm x 78 (docs/plant.md)
armature L        2.0 mH                  370-size motors 1-3 mH (tau_e = 0.27 ms)
inertia J         1.25e-7 kg.m^2          rotor 1.0e-7 (1 g.cm^2) + gearbox input 0.2e-7 +
                                          slider and rods through (r_p/(R N))^2, ~5e-9
T_C, b            0.966e-3 N.m,           Kt I0 split 70 % Coulomb / 30 % viscous at the
                  5.07e-7 N.m.s/rad       no-load speed
T_brk             1.3 T_C                 Simscape's default breakaway/Coulomb is 1.25;
                                          rounded up for plastic gears and a rail carriage
w_brk             2 rad/s (motor shaft)   0.09 deg/s on the rail: the dip sits at creep
pinion r_p        8 mm                    module 0.5, 32 teeth: 32.8 deg/s on the rail at
                                          85 rpm, above the 22 deg/s Eq. 25 needs
backlash          0.2 deg on the rail     1.5 deg at a hobby gearbox's output / (R / r_p)
                                          plus a 0.1 mm mesh gap / R
encoder           18 P/rev x 4, motor     Table V's 18 P/rev, on the motor shaft as on JGA25
                  shaft                   encoder motors: 0.0041 deg on the rail per count
platform mass     0.8 kg                  not in the paper; dish, platform and fork arm
r_cg, pitch_cg    40 mm, 0 deg            CG on the boresight, in front of the pitch pivot
spread            10 %                    motor-to-motor friction mismatch, from the seed
================  ======================  ===================================================

Everything is deterministic: a :class:`PlantParams` and a seed give bit-identical runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pedestal_core.geometry import TABLE_IV, Geometry, GeometryError
from pedestal_core.jit import kernel
from pedestal_core.kinematics_table import kinematics_samples, table_lookup, uniform_table

G_ACCEL = 9.80665
"""Standard gravity, m/s^2."""


class PlantError(ValueError):
    """A plant parameter outside what the model can run; names the field, value and limit."""


@dataclass(frozen=True, slots=True)
class MotorParams:
    """One DC gear motor after Table V (JGA25-2418), referred to the motor shaft (SI units)."""

    supply_v: float = 12.0
    rated_output_rpm: float = 85.0
    resistance_ohm: float = 7.3
    inductance_h: float = 2.0e-3
    ke_v_s_rad: float = 0.013798
    inertia_kg_m2: float = 1.25e-7
    gear_ratio: float = 78.0
    coulomb_nm: float = 0.966e-3
    breakaway_nm: float = 1.3 * 0.966e-3
    breakaway_speed_rad_s: float = 2.0
    viscous_nm_s_rad: float = 5.07e-7
    encoder_pulses_per_rev: float = 18.0
    encoder_quadrature: float = 4.0
    encoder_on_output_shaft: bool = False


@dataclass(frozen=True, slots=True)
class DriveTrainParams:
    """Pinion on the rail's ring gear and the tooth gap between them."""

    pinion_radius_mm: float = 8.0
    backlash_rail_deg: float = 0.2


@dataclass(frozen=True, slots=True)
class LoadParams:
    """The platform's weight, reflected to the sliders through the kinematics (Eq. 14)."""

    platform_mass_kg: float = 0.8
    cg_radius_mm: float = 40.0
    cg_pitch_offset_deg: float = 0.0


@dataclass(frozen=True, slots=True)
class Disturbances:
    """Switches and scales of the disturbances; ``scale`` multiplies the model's constant.

    ``friction``: Stribeck + Coulomb + viscous; ``backlash``: tooth gap; ``load``: attitude
    dependent weight torque; ``supply_limit``: clip the armature voltage at the supply;
    ``encoder``: quantise positions to encoder counts (off: ideal position sensor).
    """

    friction: bool = True
    friction_scale: float = 1.0
    backlash: bool = True
    backlash_scale: float = 1.0
    load: bool = True
    load_scale: float = 1.0
    supply_limit: bool = True
    encoder: bool = True
    spread: float = 0.10


@dataclass(frozen=True, slots=True)
class PlantParams:
    """Everything the plant needs; all defaults are documented in the module docstring."""

    motor: MotorParams = field(default_factory=MotorParams)
    drive_train: DriveTrainParams = field(default_factory=DriveTrainParams)
    load: LoadParams = field(default_factory=LoadParams)
    disturbances: Disturbances = field(default_factory=Disturbances)

    def __post_init__(self) -> None:
        for group in (self.motor, self.drive_train, self.load, self.disturbances):
            for f in fields(group):
                value = getattr(group, f.name)
                if isinstance(value, bool):
                    continue
                name = f"{type(group).__name__}.{f.name}"
                if not (isinstance(value, int | float) and math.isfinite(value)):
                    raise PlantError(f"{name} = {value!r} must be a finite number")
                if value < 0.0 and f.name != "cg_pitch_offset_deg":
                    raise PlantError(f"{name} = {value} must be >= 0")
        m = self.motor
        # breakaway_speed_rad_s divides in friction_torque (a Stribeck speed of 0 is no model)
        positive = (
            "supply_v", "resistance_ohm", "ke_v_s_rad", "inertia_kg_m2", "gear_ratio",
            "breakaway_speed_rad_s",
        )
        for name in positive:
            if getattr(m, name) <= 0.0:
                raise PlantError(f"MotorParams.{name} = {getattr(m, name)} must be > 0")
        if self.drive_train.pinion_radius_mm <= 0.0:
            raise PlantError(
                f"DriveTrainParams.pinion_radius_mm = {self.drive_train.pinion_radius_mm} "
                "must be > 0"
            )
        if m.breakaway_nm < m.coulomb_nm:
            raise PlantError(
                f"MotorParams.breakaway_nm = {m.breakaway_nm} must be >= coulomb_nm = "
                f"{m.coulomb_nm} (Stribeck: breakaway above Coulomb)"
            )
        if self.disturbances.spread >= 1.0:
            raise PlantError(f"Disturbances.spread = {self.disturbances.spread} must be < 1")

    def with_disturbances(self, **changes: Any) -> PlantParams:
        """A copy with some :class:`Disturbances` fields replaced."""
        return replace(self, disturbances=replace(self.disturbances, **changes))

    def ideal(self) -> PlantParams:
        """The same motors with every disturbance switched off."""
        return self.with_disturbances(
            friction=False, backlash=False, load=False, supply_limit=False, encoder=False
        )


DEFAULT_PLANT = PlantParams()


def plant_params_from_mapping(data: dict[str, Any]) -> PlantParams:
    """Build from ``{"motor": {...}, "drive_train": {...}, "load": {...}, "disturbances": {...}}``.

    Unknown sections or keys are refused by name.
    """
    groups = {
        "motor": MotorParams,
        "drive_train": DriveTrainParams,
        "load": LoadParams,
        "disturbances": Disturbances,
    }
    if not isinstance(data, dict):
        raise PlantError("plant parameters must be a mapping of sections")
    unknown = set(data) - set(groups)
    if unknown:
        raise PlantError(f"unknown plant section(s) {sorted(unknown)}; allowed: {sorted(groups)}")
    built: dict[str, Any] = {}
    for name, cls in groups.items():
        table = data.get(name, {})
        if not isinstance(table, dict):
            raise PlantError(f"plant.{name} must be a mapping")
        allowed = {f.name for f in fields(cls)}
        bad = set(table) - allowed
        if bad:
            raise PlantError(
                f"unknown key(s) {sorted(bad)} in plant.{name}; allowed: {sorted(allowed)}"
            )
        built[name] = cls(**table)
    return PlantParams(**built)


# ---- derived figures (used by tests, the drive and trajectory checks) ----------------------


def rail_per_motor_rad(params: PlantParams = DEFAULT_PLANT, geometry: Geometry = TABLE_IV) -> float:
    """Rail radians per motor radian: r_p / (R N)."""
    return params.drive_train.pinion_radius_mm / (geometry.R_mm * params.motor.gear_ratio)


def no_load_motor_speed_rad_s(params: PlantParams = DEFAULT_PLANT) -> float:
    """Steady motor speed at full supply, no load: Kt (V - R i) / R = T_C + b w solved for w.

    With friction off this is V / Ke.
    """
    m = params.motor
    tc, b = _friction_constants(params)[0:3:2]
    k = m.ke_v_s_rad
    return (k * m.supply_v / m.resistance_ohm - tc) / (k * k / m.resistance_ohm + b)


def stall_torque_output_nm(params: PlantParams = DEFAULT_PLANT) -> float:
    """Output-shaft torque at stall and full supply: N Kt V / R (friction not subtracted)."""
    m = params.motor
    return m.gear_ratio * m.ke_v_s_rad * m.supply_v / m.resistance_ohm


def slider_speed_capacity_deg_s(
    params: PlantParams = DEFAULT_PLANT, geometry: Geometry = TABLE_IV
) -> float:
    """Rail speed of a slider at the motor's rated output speed (Table V, 85 rpm): what a
    trajectory may ask of one slider. With the defaults 85 rpm x 6 x r_p / R = 32.8 deg/s."""
    return params.motor.rated_output_rpm * 6.0 * params.drive_train.pinion_radius_mm / geometry.R_mm


def _friction_constants(params: PlantParams) -> tuple[float, float, float, float]:
    """(T_C, T_brk, b, w_brk) after the friction switch and scale."""
    m, d = params.motor, params.disturbances
    s = d.friction_scale if d.friction else 0.0
    return m.coulomb_nm * s, m.breakaway_nm * s, m.viscous_nm_s_rad * s, m.breakaway_speed_rad_s


# ---- packed arrays for the compiled kernels ------------------------------------------------

P_R, P_L, P_KE, P_J, P_RAIL_PER_MOTOR = 0, 1, 2, 3, 4
P_TC, P_TBRK, P_WBRK, P_VISC, P_BACKLASH, P_VMAX = 5, 6, 7, 8, 9, 10
P_COUNTS_PER_RAD, P_ENC_PHASE, P_LOAD_SIGN = 11, 12, 13
N_PARAMS = 14

S_I, S_W, S_Q, S_X, S_P0, S_U, S_TLOAD, S_COUNTS, S_COUNTS0, S_CONTACT = range(10)
N_STATE = 10


@dataclass(frozen=True, slots=True)
class PackedPlant:
    """Plain arrays the compiled plant step runs on (one row per motor; motor 0 is slider D,
    theta1; motor 1 is slider A, theta2).

    ``load_table`` is ``[theta0_rad, dtheta_rad, G_0, G_1, ...]``: the rail torque in N.m
    motor 0 must supply against the platform's weight, on a uniform grid of theta (half the
    slider angle); motor 1 supplies ``-G``.
    """

    params: NDArray[np.float64]
    load_table: NDArray[np.float64]
    geometry: Geometry
    plant: PlantParams
    seed: int


def pack(
    params: PlantParams = DEFAULT_PLANT, geometry: Geometry = TABLE_IV, seed: int = 0
) -> PackedPlant:
    """Turn parameters, switches and scales into the arrays of :func:`plant_step`.

    The seed draws each motor's friction mismatch (uniform in +-spread) and the encoder's
    phase; the same seed gives the same arrays.
    """
    rng = np.random.default_rng(seed)
    m, d = params.motor, params.disturbances
    tc, tbrk, visc, wbrk = _friction_constants(params)
    backlash = math.radians(params.drive_train.backlash_rail_deg) * d.backlash_scale
    counts_per_rad = m.encoder_pulses_per_rev * m.encoder_quadrature / (2.0 * math.pi)
    if m.encoder_on_output_shaft:
        counts_per_rad /= m.gear_ratio
    arr = np.zeros((2, N_PARAMS))
    for i in range(2):
        mismatch = 1.0 + d.spread * rng.uniform(-1.0, 1.0)
        phase = rng.uniform(0.0, 1.0)
        arr[i, P_R] = m.resistance_ohm
        arr[i, P_L] = m.inductance_h
        arr[i, P_KE] = m.ke_v_s_rad
        arr[i, P_J] = m.inertia_kg_m2
        arr[i, P_RAIL_PER_MOTOR] = rail_per_motor_rad(params, geometry)
        arr[i, P_TC] = tc * mismatch
        arr[i, P_TBRK] = tbrk * mismatch
        arr[i, P_WBRK] = wbrk
        arr[i, P_VISC] = visc * mismatch
        arr[i, P_BACKLASH] = backlash if d.backlash else 0.0
        arr[i, P_VMAX] = m.supply_v if d.supply_limit else np.inf
        arr[i, P_COUNTS_PER_RAD] = counts_per_rad if d.encoder else 0.0
        arr[i, P_ENC_PHASE] = phase
        arr[i, P_LOAD_SIGN] = (1.0 if i == 0 else -1.0) if d.load else 0.0
    return PackedPlant(arr, _load_table(params, geometry), geometry, params, seed)


def _load_table(params: PlantParams, geometry: Geometry, n: int = 4001) -> NDArray[np.float64]:
    """Rail torque of motor 0 against the weight, tabulated on theta (see :class:`PackedPlant`).

    Built from :mod:`pedestal_core.kinematics` over the span of
    :func:`pedestal_core.kinematics_table.kinematics_samples` (the envelope's pitch range,
    widened by up to 10 deg each side where the rods still close), in the table form of
    :mod:`pedestal_core.kinematics_table`; outside the table the end values hold.
    """
    try:
        pitch, theta, k = kinematics_samples(geometry, n)
    except GeometryError as exc:
        raise PlantError(str(exc)) from None
    ld = params.load
    scale = params.disturbances.load_scale
    dv = (
        scale
        * ld.platform_mass_kg
        * G_ACCEL
        * ld.cg_radius_mm
        * 1e-3
        * np.cos(pitch + math.radians(ld.cg_pitch_offset_deg))
    )
    g = dv / (2.0 * k)
    grid = np.linspace(theta[0], theta[-1], n)
    return uniform_table(grid, np.interp(grid, theta, g))


# ---- compiled kernels ----------------------------------------------------------------------

_SQRT_2E = math.sqrt(2.0 * math.e)


@kernel(inline=True)
def friction_torque(
    w: float, tc: float, tbrk: float, wbrk: float, visc: float
) -> tuple[float, float]:
    """Stribeck + Coulomb + viscous friction at speed ``w`` and its slope dT/dw."""
    if tc == 0.0 and tbrk == 0.0 and visc == 0.0:
        return 0.0, 0.0
    inv_st = 1.0 / (wbrk * 1.4142135623730951)
    inv_c = 10.0 / wbrk
    x = w * inv_st
    xx = x * x
    # Beyond these bounds exp(-xx) < 2e-22 and tanh is exactly +-1.0 in double precision, so
    # skipping the calls changes no bit of the result (and halves the cost while moving).
    stribeck = 0.0
    d_stribeck = 0.0
    if xx < 50.0:
        a_ex = _SQRT_2E * (tbrk - tc) * math.exp(-xx)
        stribeck = a_ex * x
        d_stribeck = a_ex * (1.0 - 2.0 * xx) * inv_st
    z = w * inv_c
    if z > 20.0:
        th = 1.0
    elif z < -20.0:
        th = -1.0
    else:
        th = math.tanh(z)
    t = stribeck + tc * th + visc * w
    dt = d_stribeck + tc * (1.0 - th * th) * inv_c + visc
    return t, dt


@kernel()
def plant_reset(
    pp: NDArray[np.float64], s: NDArray[np.float64], theta1_rad: float, theta2_rad: float
) -> None:
    """At rest, sliders at these rail angles, pinions centred in the tooth gap."""
    x = (theta1_rad, theta2_rad)
    for m in range(2):
        s[m, :] = 0.0
        s[m, S_X] = x[m]
        s[m, S_P0] = x[m]
        c = pp[m, P_COUNTS_PER_RAD]
        s[m, S_COUNTS0] = math.floor(pp[m, P_ENC_PHASE]) if c > 0.0 else 0.0
        s[m, S_COUNTS] = s[m, S_COUNTS0]
        s[m, S_CONTACT] = 1.0 if pp[m, P_BACKLASH] == 0.0 else 0.0


@kernel(inline=True)
def plant_step(
    pp: NDArray[np.float64],
    lt: NDArray[np.float64],
    s: NDArray[np.float64],
    u1_v: float,
    u2_v: float,
    h_s: float,
) -> None:
    """Advance both motors by one plant step ``h_s`` under armature commands ``u1_v, u2_v``.

    State rows as in ``S_*``; see the module docstring for the equations.
    """
    theta_half = 0.5 * (s[0, S_X] - s[1, S_X])
    g_load = table_lookup(lt, theta_half)
    inv_h = 1.0 / h_s
    for m in range(2):
        u = u1_v if m == 0 else u2_v
        vmax = pp[m, P_VMAX]
        if u > vmax:
            u = vmax
        elif u < -vmax:
            u = -vmax
        r = pp[m, P_R]
        ind = pp[m, P_L]
        k = pp[m, P_KE]
        jm = pp[m, P_J]
        g = pp[m, P_RAIL_PER_MOTOR]
        i0 = s[m, S_I]
        w0 = s[m, S_W]
        t_load = 0.0
        if s[m, S_CONTACT] != 0.0:
            t_load = pp[m, P_LOAD_SIGN] * g_load * g
        tf, dtf = friction_torque(w0, pp[m, P_TC], pp[m, P_TBRK], pp[m, P_WBRK], pp[m, P_VISC])
        jh = jm * inv_h
        if dtf < -0.5 * jh:
            dtf = -0.5 * jh
        # backward Euler on (i, w), friction linearised about w0
        ind_h = ind * inv_h
        a11 = ind_h + r
        a12 = k
        b1 = u + ind_h * i0
        a21 = -k
        a22 = jh + dtf
        b2 = jh * w0 - tf + dtf * w0 - t_load
        inv_det = 1.0 / (a11 * a22 - a12 * a21)
        i1 = (b1 * a22 - a12 * b2) * inv_det
        w1 = (a11 * b2 - a21 * b1) * inv_det
        q = s[m, S_Q] + 0.5 * (w0 + w1) * h_s
        s[m, S_I] = i1
        s[m, S_W] = w1
        s[m, S_Q] = q
        s[m, S_U] = u
        s[m, S_TLOAD] = t_load
        # tooth gap between pinion (p) and slider (x)
        p = s[m, S_P0] + q * g
        half = 0.5 * pp[m, P_BACKLASH]
        x = s[m, S_X]
        if p - x >= half:
            s[m, S_X] = p - half
            s[m, S_CONTACT] = 1.0
        elif x - p >= half:
            s[m, S_X] = p + half
            s[m, S_CONTACT] = -1.0
        else:
            s[m, S_CONTACT] = 0.0
        c = pp[m, P_COUNTS_PER_RAD]
        if c > 0.0:
            s[m, S_COUNTS] = math.floor(q * c + pp[m, P_ENC_PHASE])


@kernel(inline=True)
def measured_rail_rad(pp: NDArray[np.float64], s: NDArray[np.float64], m: int) -> float:
    """The rail angle a motor board reports: the pinion's position from the encoder counts
    (exact pinion position when the encoder is switched off)."""
    c = pp[m, P_COUNTS_PER_RAD]
    g = pp[m, P_RAIL_PER_MOTOR]
    if c > 0.0:
        return s[m, S_P0] + (s[m, S_COUNTS] - s[m, S_COUNTS0]) / c * g
    return s[m, S_P0] + s[m, S_Q] * g

"""The closed loop of Figs. 6 and 10 on the simulated plant: what replaces the paper's Simulink.

Trajectory generator -> outer attitude loop (none | PI | FPI, :mod:`pedestal_core.control`)
-> Jacobian (Eq. 14) -> slider speed references -> the board's PD speed loops and the plant
(:mod:`pedestal_core.drive`, :mod:`pedestal_core.plant`) -> encoders -> forward kinematics
(Eq. 10) -> attitude feedback. The controller runs at ``controller_rate_hz`` (200 Hz by
default), the plant at ``plant_rate_hz`` (1 kHz); the controller rate must divide the plant
rate.

Everything in the loop is one numba-compiled function (:func:`_closed_loop`, compiled once and
cached on disk), run in chunks so that a caller can show progress. Every kernel is built as
:mod:`pedestal_core.jit` says (numba's numpy error model, no runtime reference counting):
the same results to the bit as numba's defaults, for about half the cost of the loop
(``make bench``, bench_simulate's last rows). The kinematics inside it
are the two tables of :class:`pedestal_core.kinematics_table.KinematicsTable` (Eq. 10 forward
and Eq. 12 dtheta/dpitch on a uniform grid of theta, half the slider angle, interpolated
linearly; pitch within 2e-7 deg).

Every run is scored twice (:data:`POSES`), with the same names everywhere a run is scored
(``pedestal simulate``, ``pedestal paper``, the tuner, recorded sessions):

* ``measured``: desired minus the *encoder-derived* attitude (Eq. 10 on the motor encoders'
  rail angles), the only pose the controller, a real motor board and the paper's prototype
  can see (section 4.1: attitude by forward kinematics "assuming that there is no error in
  the feedback of the encoder"), so the paper's Table VI and Figs. 20-23 are this score;
* ``true``: desired minus the attitude of the sliders' true positions behind the tooth gap,
  which no encoder sees and only a simulation knows.

ITAE (Eq. 23) is the rectangle sum of ``t |e| dt`` at the controller rate, per axis, in
deg.s^2; the error band is (min, max) of the signed error.

For the tuner: :func:`prepare` builds a picklable :class:`PreparedRun` once, and
:func:`run_itae` evaluates a controller on it returning only the two ITAE values, with no
recording; it is safe to call from worker processes (numba's cache is shared on disk).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pedestal_core.control import (
    COMP_STATE_SIZE,
    PI_STATE_SIZE,
    OuterLoopConfig,
    dual_loop_step,
)
from pedestal_core.drive import (
    DEFAULT_GAINS,
    G_WINDOW,
    M_RING,
    M_SPEED,
    MAX_WINDOW_STEPS,
    SpeedGains,
    drive_reset,
    drive_step,
    pack_gains,
)
from pedestal_core.geometry import TABLE_IV, Geometry
from pedestal_core.itae import AxisScore
from pedestal_core.jit import kernel
from pedestal_core.kinematics import KinematicsError, inverse
from pedestal_core.kinematics_table import table_for, table_lookup
from pedestal_core.plant import (
    DEFAULT_PLANT,
    N_STATE,
    S_I,
    S_U,
    S_X,
    PlantParams,
    measured_rail_rad,
    pack,
)
from pedestal_core.trajectory import Trajectory, TrajectoryError, TrajectoryLimits

_PD_SIZE = 3

COLUMNS: tuple[str, ...] = (
    "t_s",
    "pitch_ref_deg",
    "azimuth_ref_deg",
    "pitch_deg",
    "azimuth_deg",
    "pitch_error_deg",
    "azimuth_error_deg",
    "theta1_deg",
    "theta2_deg",
    "pitch_true_deg",
    "azimuth_true_deg",
    "pitch_error_true_deg",
    "azimuth_error_true_deg",
    "theta1_true_deg",
    "theta2_true_deg",
    "speed1_ref_deg_s",
    "speed2_ref_deg_s",
    "speed1_deg_s",
    "speed2_deg_s",
    "voltage1_v",
    "voltage2_v",
    "current1_a",
    "current2_a",
)
"""Columns of :attr:`SimResult.table`, named as a recorded session's: ``pitch_deg``,
``theta1_deg``, ``pitch_error_deg`` etc. are the *measured* pose (encoder-derived, what the
board reports); the ``*_true_*`` columns are the pose behind the tooth gap. Speeds are what the
board measures; errors are desired minus that pose."""
N_COLUMNS = len(COLUMNS)

POSES: tuple[str, ...] = ("measured", "true")
"""The two scores of a run (module docstring); ``measured`` is the paper's."""
A_ITAE_P, A_ITAE_A, A_MIN_P, A_MAX_P, A_MIN_A, A_MAX_A = range(6)
A_POSE = 6
"""Accumulator stride: ``acc[A_POSE * j + A_*]`` for pose ``POSES[j]``."""
N_ACC = A_POSE * len(POSES)


class SimulationError(ValueError):
    """A simulation setting out of range; names the field, the value and the limit."""


@dataclass(frozen=True, slots=True)
class SimConfig:
    """Rates, duration, start pose and seed of one run.

    ``duration_s``: ``None`` runs the trajectory's own duration. ``start_pose_deg``:
    ``(pitch, azimuth)`` to start at rest elsewhere than the trajectory's first pose (the
    error at the start is then part of the result, as on the prototype).
    """

    controller_rate_hz: float = 200.0
    plant_rate_hz: float = 1000.0
    duration_s: float | None = None
    start_pose_deg: tuple[float, float] | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("controller_rate_hz", "plant_rate_hz"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise SimulationError(f"{name} = {value!r} must be a finite number > 0")
        if not 1.0 <= self.controller_rate_hz <= 10_000.0:
            raise SimulationError(
                f"controller_rate_hz = {self.controller_rate_hz} must lie in [1, 10000] Hz"
            )
        if not 100.0 <= self.plant_rate_hz <= 100_000.0:
            raise SimulationError(
                f"plant_rate_hz = {self.plant_rate_hz} must lie in [100, 100000] Hz"
            )
        ratio = self.plant_rate_hz / self.controller_rate_hz
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-9:
            raise SimulationError(
                f"plant_rate_hz = {self.plant_rate_hz} must be a whole multiple of "
                f"controller_rate_hz = {self.controller_rate_hz}"
            )
        if self.duration_s is not None and not (
            math.isfinite(self.duration_s) and 0.0 < self.duration_s <= 86_400.0
        ):
            raise SimulationError(f"duration_s = {self.duration_s!r} must lie in (0, 86400] s")

    @property
    def substeps(self) -> int:
        return round(self.plant_rate_hz / self.controller_rate_hz)


@dataclass(frozen=True, slots=True)
class PreparedRun:
    """Everything a run needs except the controller: plain arrays, picklable."""

    trajectory_name: str
    config: SimConfig
    plant_params: NDArray[np.float64]
    load_table: NDArray[np.float64]
    gains: NDArray[np.float64]
    kin_pitch: NDArray[np.float64]
    kin_k: NDArray[np.float64]
    refs: NDArray[np.float64]
    start_theta_rad: tuple[float, float]
    window_steps: int
    plant_step_s: float
    controller_dt_s: float
    plant: PlantParams = field(default=DEFAULT_PLANT)
    geometry: Geometry = field(default=TABLE_IV)

    @property
    def n_ticks(self) -> int:
        return int(self.refs.shape[0])

    @property
    def duration_s(self) -> float:
        return (self.n_ticks - 1) * self.controller_dt_s


@dataclass(frozen=True, slots=True)
class RunScores:
    """ITAE (Eq. 23, deg.s^2) and error band (deg) per pose (:data:`POSES`) and axis."""

    measured: dict[str, AxisScore]
    true: dict[str, AxisScore]

    @classmethod
    def from_acc(cls, acc: NDArray[np.float64]) -> RunScores:
        def pose(j: int) -> dict[str, AxisScore]:
            a = acc[A_POSE * j : A_POSE * (j + 1)]
            return {
                "pitch": AxisScore(float(a[A_ITAE_P]), (float(a[A_MIN_P]), float(a[A_MAX_P]))),
                "azimuth": AxisScore(
                    float(a[A_ITAE_A]), (float(a[A_MIN_A]), float(a[A_MAX_A]))
                ),
            }

        return cls(pose(0), pose(1))

    def pose(self, name: str) -> dict[str, AxisScore]:
        if name not in POSES:
            raise SimulationError(f"score = {name!r} must be one of {', '.join(POSES)}")
        return self.measured if name == "measured" else self.true

    def itae(self, pose: str, axis: str) -> float:
        return self.pose(pose)[axis].itae

    def band_deg(self, pose: str, axis: str) -> tuple[float, float]:
        return self.pose(pose)[axis].band_deg

    def total_itae(self, pose: str) -> float:
        """Pitch + azimuth ITAE of one pose."""
        p = self.pose(pose)
        return p["pitch"].itae + p["azimuth"].itae

    def to_dict(self) -> dict[str, Any]:
        """``{"measured": {"pitch": {"itae", "error_band_deg"}, "azimuth": ...}, "true": ...}``."""
        return {
            name: {
                axis: {"itae": sc.itae, "error_band_deg": list(sc.band_deg)}
                for axis, sc in self.pose(name).items()
            }
            for name in POSES
        }


@dataclass(frozen=True, slots=True)
class SimResult:
    """Arrays of one run (one row per controller tick, columns :data:`COLUMNS`) and its
    :class:`RunScores` (``measured`` and ``true``)."""

    trajectory_name: str
    controller_mode: str
    table: NDArray[np.float64]
    scores: RunScores
    sim_s: float
    wall_s: float
    config: SimConfig

    def column(self, name: str) -> NDArray[np.float64]:
        try:
            return self.table[:, COLUMNS.index(name)]
        except ValueError:
            raise KeyError(f"no column {name!r}; columns: {', '.join(COLUMNS)}") from None

    def __getattr__(self, name: str) -> Any:  # result.pitch_error_deg etc.
        if name in COLUMNS:
            return self.column(name)
        raise AttributeError(name)

    def summary(self) -> dict[str, Any]:
        """The JSON of ``pedestal simulate --json``."""
        return {
            "trajectory": self.trajectory_name,
            "controller": self.controller_mode,
            "scores": self.scores.to_dict(),
            "sim_s": self.sim_s,
            "wall_s": self.wall_s,
        }


# ---- the compiled loop ---------------------------------------------------------------------


@kernel(inline=True)
def _score(
    acc: NDArray[np.float64], o: int, k: int, t: float, dt_c: float, e_p: float, e_a: float
) -> None:
    """Add one tick's errors to one pose's ITAE (Eq. 23) and bands at ``acc[o:o + A_POSE]``."""
    acc[o + A_ITAE_P] += t * abs(e_p) * dt_c
    acc[o + A_ITAE_A] += t * abs(e_a) * dt_c
    if k == 0:
        acc[o + A_MIN_P] = e_p
        acc[o + A_MAX_P] = e_p
        acc[o + A_MIN_A] = e_a
        acc[o + A_MAX_A] = e_a
    else:
        acc[o + A_MIN_P] = min(acc[o + A_MIN_P], e_p)
        acc[o + A_MAX_P] = max(acc[o + A_MAX_P], e_p)
        acc[o + A_MIN_A] = min(acc[o + A_MIN_A], e_a)
        acc[o + A_MAX_A] = max(acc[o + A_MAX_A], e_a)


@kernel()
def _closed_loop(
    k0: int,
    k1: int,
    pp: NDArray[np.float64],
    lt: NDArray[np.float64],
    gains: NDArray[np.float64],
    kin_pitch: NDArray[np.float64],
    kin_k: NDArray[np.float64],
    refs: NDArray[np.float64],
    mode: int,
    fis_p: NDArray[np.float64],
    fis_a: NDArray[np.float64],
    par_p: NDArray[np.float64],
    par_a: NDArray[np.float64],
    comp: NDArray[np.float64],
    st_c: NDArray[np.float64],
    dt_c: float,
    h: float,
    n_sub: int,
    s: NDArray[np.float64],
    pd: NDArray[np.float64],
    meas: NDArray[np.float64],
    st_p: NDArray[np.float64],
    st_a: NDArray[np.float64],
    acc: NDArray[np.float64],
    out: NDArray[np.float64],
    stop_pose: int,
    stop_prev: float,
    stop_runs: float,
    stop_above: float,
) -> int:
    """Controller ticks ``k0 .. k1 - 1``; every state array is carried between calls.

    ``refs[k] = (pitch, azimuth, pitch rate, azimuth rate)`` at ``t = k dt_c`` (deg, deg/s).
    ``out`` has one row per tick (or zero rows: no recording, ITAE only).

    Early stop (the tuner's, :func:`run_total_itae_bounded`): after each tick, if
    ``(stop_prev + ITAE pitch + ITAE azimuth of pose stop_pose) / stop_runs > stop_above``
    the run returns; ``stop_above = inf`` never stops. Returns the next tick to run (k1 when
    not stopped).
    """
    record = out.shape[0] > 0
    n = refs.shape[0]
    o_stop = A_POSE * stop_pose
    for k in range(k0, k1):
        t = k * dt_c
        # what the controller sees: encoders -> Eq. 10
        t1m = measured_rail_rad(pp, s, 0)
        t2m = measured_rail_rad(pp, s, 1)
        th_m = 0.5 * (t1m - t2m)
        pitch_m = table_lookup(kin_pitch, th_m) * 57.29577951308232
        az_m = 0.5 * (t1m + t2m) * 57.29577951308232
        kk = table_lookup(kin_k, th_m)
        # what the dish does: the sliders' true positions
        x1 = s[0, S_X]
        x2 = s[1, S_X]
        pitch_a = table_lookup(kin_pitch, 0.5 * (x1 - x2)) * 57.29577951308232
        az_a = 0.5 * (x1 + x2) * 57.29577951308232
        e_pm = refs[k, 0] - pitch_m
        e_am = refs[k, 1] - az_m
        e_p = refs[k, 0] - pitch_a
        e_a = refs[k, 1] - az_a
        _score(acc, 0, k, t, dt_c, e_pm, e_am)
        _score(acc, A_POSE, k, t, dt_c, e_p, e_a)
        r1, r2 = dual_loop_step(
            mode,
            st_p,
            st_a,
            fis_p,
            fis_a,
            par_p,
            par_a,
            comp,
            st_c,
            refs[k, 0],
            refs[k, 1],
            refs[k, 2],
            refs[k, 3],
            pitch_m,
            az_m,
            kk,
            dt_c,
        )
        if record:
            row = out[k]
            row[0] = t
            row[1] = refs[k, 0]
            row[2] = refs[k, 1]
            row[3] = pitch_m
            row[4] = az_m
            row[5] = e_pm
            row[6] = e_am
            row[7] = t1m * 57.29577951308232
            row[8] = t2m * 57.29577951308232
            row[9] = pitch_a
            row[10] = az_a
            row[11] = e_p
            row[12] = e_a
            row[13] = x1 * 57.29577951308232
            row[14] = x2 * 57.29577951308232
            row[15] = r1
            row[16] = r2
            row[17] = meas[0, M_SPEED] * 57.29577951308232
            row[18] = meas[1, M_SPEED] * 57.29577951308232
            row[19] = s[0, S_U]
            row[20] = s[1, S_U]
            row[21] = s[0, S_I]
            row[22] = s[1, S_I]
        if (stop_prev + (acc[o_stop + A_ITAE_P] + acc[o_stop + A_ITAE_A])) / stop_runs > stop_above:
            return k + 1
        if k < n - 1:
            for _ in range(n_sub):
                drive_step(pp, lt, s, pd, meas, gains, r1, r2, h, True)
    return k1


# ---- preparing and running -----------------------------------------------------------------


def prepare(
    trajectory: Trajectory,
    *,
    plant: PlantParams | None = None,
    speed_gains: SpeedGains | None = None,
    geometry: Geometry = TABLE_IV,
    config: SimConfig | None = None,
    limits: TrajectoryLimits | None = None,
    check: bool = True,
) -> PreparedRun:
    """Check the trajectory (raises :class:`TrajectoryError`) and build the run's arrays."""
    config = config or SimConfig()
    plant = plant or DEFAULT_PLANT
    speed_gains = speed_gains or DEFAULT_GAINS
    if check:
        trajectory.check(geometry, limits)
    duration = config.duration_s if config.duration_s is not None else trajectory.duration_s
    dt_c = 1.0 / config.controller_rate_hz
    h = dt_c / config.substeps
    n_ticks = int(math.floor(duration / dt_c + 1e-9)) + 1
    t = np.arange(n_ticks) * dt_c
    refs = np.ascontiguousarray(np.stack(trajectory.sample_array(t), axis=1))
    if config.start_pose_deg is not None:
        start_pitch, start_az = config.start_pose_deg
    else:
        start_pitch, start_az = float(refs[0, 0]), float(refs[0, 1])
    try:
        t1, t2 = inverse(math.radians(start_pitch), math.radians(start_az), geometry)
    except KinematicsError as exc:
        raise TrajectoryError("start_pose_deg", exc.value, exc.limit, time_s=0.0) from None
    packed = pack(plant, geometry, config.seed)
    gains = pack_gains(speed_gains, packed, h)
    kin = table_for(geometry)
    return PreparedRun(
        trajectory_name=trajectory.name,
        config=config,
        plant_params=packed.params,
        load_table=packed.load_table,
        gains=gains,
        kin_pitch=kin.pitch_rad,
        kin_k=kin.dtheta_dpitch,
        refs=refs,
        start_theta_rad=(float(t1), float(t2)),
        window_steps=int(gains[G_WINDOW]),
        plant_step_s=h,
        controller_dt_s=dt_c,
        plant=plant,
        geometry=geometry,
    )


def _controller_arrays(controller: OuterLoopConfig) -> tuple[Any, ...]:
    fis_p, fis_a = controller.packed()
    return (
        controller.mode_code,
        fis_p,
        fis_a,
        controller.pitch.params(),
        controller.azimuth.params(),
        controller.backlash.params(),
    )


def _execute(
    run: PreparedRun,
    controller: OuterLoopConfig,
    *,
    record: bool,
    progress: Callable[[float], None] | None = None,
    chunk_ticks: int = 2000,
    stop: tuple[int, float, float, float] = (0, 0.0, 1.0, math.inf),
) -> tuple[NDArray[np.float64], NDArray[np.float64], int]:
    mode, fis_p, fis_a, par_p, par_a, comp = _controller_arrays(controller)
    s = np.zeros((2, N_STATE))
    pd = np.zeros((2, _PD_SIZE))
    meas = np.zeros((2, M_RING + MAX_WINDOW_STEPS))
    drive_reset(run.plant_params, s, pd, meas, run.window_steps, *run.start_theta_rad)
    st_p = np.zeros(PI_STATE_SIZE)
    st_a = np.zeros(PI_STATE_SIZE)
    st_c = np.zeros(COMP_STATE_SIZE)
    acc = np.zeros(N_ACC)
    n = run.n_ticks
    out = np.zeros((n if record else 0, N_COLUMNS))
    step = n if progress is None else max(1, chunk_ticks)
    reached = 0
    for k0 in range(0, n, step):
        k1 = min(n, k0 + step)
        reached = _closed_loop(
            k0,
            k1,
            run.plant_params,
            run.load_table,
            run.gains,
            run.kin_pitch,
            run.kin_k,
            run.refs,
            mode,
            fis_p,
            fis_a,
            par_p,
            par_a,
            comp,
            st_c,
            run.controller_dt_s,
            run.plant_step_s,
            run.config.substeps,
            s,
            pd,
            meas,
            st_p,
            st_a,
            acc,
            out,
            *stop,
        )
        if progress is not None:
            progress(reached / n)
        if reached < k1:
            break
    return acc, out, reached


def run_scores(run: PreparedRun, controller: OuterLoopConfig) -> RunScores:
    """Both scores (``measured`` and ``true``) of this controller on a prepared run, no
    recording: the lean entry point for the tuner (picklable inputs)."""
    acc, _, _ = _execute(run, controller, record=False)
    return RunScores.from_acc(acc)


def run_total_itae_bounded(
    run: PreparedRun,
    controller: OuterLoopConfig,
    pose: str,
    *,
    prev: float = 0.0,
    runs: int = 1,
    above: float = math.inf,
) -> tuple[float, bool]:
    """Pitch + azimuth ITAE of one pose, stopping as soon as ``(prev + ITAE so far) / runs``
    exceeds ``above``: ``(ITAE, complete)``. ITAE only grows with time (Eq. 23 adds
    ``t |e| dt >= 0`` each tick, and floating-point addition and division by a positive number
    are monotone), so a stopped run's full value would exceed ``above`` too. The tuner passes
    a candidate's parent's score: a trial that cannot win its place is not run to the end,
    and the evolution is unchanged (:func:`pedestal_core.tuning.tune`). A complete run gives
    exactly :meth:`RunScores.total_itae`."""
    if pose not in POSES:
        raise SimulationError(f"score = {pose!r} must be one of {', '.join(POSES)}")
    acc, _, reached = _execute(
        run, controller, record=False, stop=(POSES.index(pose), prev, float(runs), above)
    )
    total = RunScores.from_acc(acc).total_itae(pose)
    return total, reached >= run.n_ticks


def run_itae(
    run: PreparedRun, controller: OuterLoopConfig, pose: str = "measured"
) -> tuple[float, float]:
    """ITAE (Eq. 23) of pitch and azimuth of one pose (:data:`POSES`), no recording."""
    sc = run_scores(run, controller)
    return sc.itae(pose, "pitch"), sc.itae(pose, "azimuth")


def run_prepared(
    run: PreparedRun,
    controller: OuterLoopConfig,
    *,
    progress: Callable[[float], None] | None = None,
) -> SimResult:
    """Run with recording; ``progress(fraction)`` is called after each chunk if given."""
    start = time.perf_counter()
    acc, out, _ = _execute(run, controller, record=True, progress=progress)
    wall = time.perf_counter() - start
    return SimResult(
        trajectory_name=run.trajectory_name,
        controller_mode=controller.mode,
        table=out,
        scores=RunScores.from_acc(acc),
        sim_s=run.duration_s,
        wall_s=wall,
        config=run.config,
    )


def simulate(
    trajectory: Trajectory,
    controller: OuterLoopConfig,
    *,
    plant: PlantParams | None = None,
    speed_gains: SpeedGains | None = None,
    geometry: Geometry = TABLE_IV,
    config: SimConfig | None = None,
    limits: TrajectoryLimits | None = None,
    progress: Callable[[float], None] | None = None,
) -> SimResult:
    """Check the trajectory, then run the closed loop of Fig. 6 on the simulated plant."""
    run = prepare(
        trajectory,
        plant=plant,
        speed_gains=speed_gains,
        geometry=geometry,
        config=config,
        limits=limits,
    )
    return run_prepared(run, controller, progress=progress)


def simulate_itae(
    trajectory: Trajectory,
    controller: OuterLoopConfig,
    pose: str = "measured",
    **kwargs: Any,
) -> tuple[float, float]:
    """:func:`prepare` then :func:`run_itae` (keywords as :func:`prepare`)."""
    return run_itae(prepare(trajectory, **kwargs), controller, pose)

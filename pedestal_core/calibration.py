"""Calibrating the simulated plant against the paper's prototype (section 5.2, Figs. 20-23,
Table VI), on its PI and nPCtrl results only; the FPI is held out as the validation.

What the prototype's figures say, scored as the prototype could score them (the ``measured``
pose of :mod:`pedestal_core.simulate`, encoder-derived): on Eq. 25, PI keeps the pitch error
within [-1.5, 1.3] deg and the azimuth error within [-0.7, 0.8] deg, and nPCtrl's ITAE is
33,339 / 13,665 = 2.44 times PI's (Table VI). Our default plant gives PI bands 44-47 times
narrower and a ratio near 3,000: the prototype's board and drive were much coarser than ours.

The unknowns fitted (:data:`KNOBS`, each with the range searched and why):

=======================  ===========================  ==========================================
knob                     range                        why it is unknown
=======================  ===========================  ==========================================
``encoder``              motor x4 / output x4 /       Table V's "18 P/rev" does not say which
                         output x1 (index 0..2)       shaft or whether quadrature is counted
``controller_rate_hz``   20 / 50 / 100 / 200 Hz       the prototype's outer-loop period is not
                                                      given
``speed_window_s``       [0.005, 0.2] s               its speed measurement (M-method window)
``speed_kp``             [0.05, 3] V per deg/s        Eq. 15's gains "by the classical method"
``friction_scale``       [0.3, 3]                     friction of its gears and rail carriages
``backlash_rail_deg``    [0.05, 1.5] deg              its tooth gap
=======================  ===========================  ==========================================

The objective is the sum of squared residuals of five published figures (:data:`TARGETS`):
the four PI band edges, relative to the paper's value, and ``ln(ratio / 2.44)``; each
candidate runs PI and nPCtrl on Eq. 25 for every calibration seed and averages. The search is
:func:`scipy.optimize.differential_evolution` (integer knobs by ``integrality``), seeded, so
a run is reproducible. Five targets and six knobs: the fit picks one plant that reproduces
the figures, not the prototype's true parameters; the knobs it leaves unconstrained show as
such in the result (the search ranges are written next to the values).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from pedestal_core.control import PRESETS, TABLE_III, TABLE_III_PI, OuterLoopConfig
from pedestal_core.drive import DEFAULT_GAINS, SpeedGains
from pedestal_core.plant import DEFAULT_PLANT, PlantParams
from pedestal_core.simulate import SimConfig, prepare, run_scores
from pedestal_core.trajectory import paper_exp

PAPER_PI_BANDS_DEG = {"pitch": (-1.5, 1.3), "azimuth": (-0.7, 0.8)}
"""Section 5.2: PI's error ranges on the prototype, Eq. 25."""
PAPER_FPI_BANDS_DEG = {"pitch": (-1.4, 1.1), "azimuth": (-0.7, 0.7)}
"""Section 5.2: FPI's error ranges (held out: the validation)."""
TABLE_VI_ITAE = {"none": 33339.0, "pi": 13665.0, "fpi": 10783.0}
PAPER_RATIO_NONE_PI = TABLE_VI_ITAE["none"] / TABLE_VI_ITAE["pi"]
PAPER_RATIO_FPI_PI = TABLE_VI_ITAE["fpi"] / TABLE_VI_ITAE["pi"]

ENCODERS: tuple[tuple[str, bool, float], ...] = (
    ("motor shaft, x4 quadrature (72 counts per motor rev)", False, 4.0),
    ("output shaft, x4 quadrature (72 counts per output rev)", True, 4.0),
    ("output shaft, x1 (18 counts per output rev)", True, 1.0),
)
RATES_HZ: tuple[float, ...] = (20.0, 50.0, 100.0, 200.0)


class CalibrationError(ValueError):
    """Bad calibration input; names the field, the value and the limit."""


@dataclass(frozen=True, slots=True)
class Knob:
    name: str
    low: float
    high: float
    integer: bool
    why: str


KNOBS: tuple[Knob, ...] = (
    Knob("encoder", 0, len(ENCODERS) - 1, True, "Table V's 18 P/rev: shaft and quadrature"),
    Knob("controller_rate", 0, len(RATES_HZ) - 1, True, "outer-loop period not given"),
    Knob("speed_window_s", 0.005, 0.2, False, "speed measurement window not given"),
    Knob("speed_kp", 0.05, 3.0, False, "Eq. 15 gains not given"),
    Knob("friction_scale", 0.3, 3.0, False, "gear and rail friction not given"),
    Knob("backlash_rail_deg", 0.05, 1.5, False, "tooth gap not given"),
)

TARGETS: tuple[str, ...] = (
    "pi_pitch_min_deg", "pi_pitch_max_deg", "pi_azimuth_min_deg", "pi_azimuth_max_deg",
    "ln_ratio_none_pi",
)


@dataclass(frozen=True, slots=True)
class PlantSetup:
    """A simulated pedestal as a plant file describes it: the plant, the board's speed loops
    and the outer loop's rate (``None``: the simulator's default)."""

    plant: PlantParams = field(default_factory=lambda: DEFAULT_PLANT)
    speed_gains: SpeedGains = field(default_factory=lambda: DEFAULT_GAINS)
    controller_rate_hz: float | None = None

    def sim_config(self, **kwargs: Any) -> SimConfig:
        """A :class:`SimConfig` with this setup's controller rate (unless given)."""
        if self.controller_rate_hz is not None:
            kwargs.setdefault("controller_rate_hz", self.controller_rate_hz)
        return SimConfig(**kwargs)


def setup_from_vector(x: np.ndarray | list[float], base: PlantSetup | None = None) -> PlantSetup:
    """The knobs' values (in :data:`KNOBS` order) applied to ``base`` (default plant)."""
    base = base or PlantSetup()
    x = [float(v) for v in x]
    if len(x) != len(KNOBS):
        raise CalibrationError(f"vector has {len(x)} values; the knobs are {len(KNOBS)}")
    for knob, v in zip(KNOBS, x, strict=True):
        if not (knob.low - 1e-9 <= v <= knob.high + 1e-9):
            raise CalibrationError(f"{knob.name} = {v} must lie in [{knob.low}, {knob.high}]")
    _, on_output, quadrature = ENCODERS[round(x[0])]
    p = base.plant
    plant = replace(
        p,
        motor=replace(p.motor, encoder_on_output_shaft=on_output, encoder_quadrature=quadrature),
        drive_train=replace(p.drive_train, backlash_rail_deg=x[5]),
        disturbances=replace(p.disturbances, friction_scale=x[4]),
    )
    gains = replace(base.speed_gains, speed_window_s=x[2], kp_v_per_deg_s=x[3])
    return PlantSetup(plant, gains, RATES_HZ[round(x[1])])


def figures(
    setup: PlantSetup,
    seeds: tuple[int, ...] = (0, 1),
    duration_s: float = 60.0,
    controllers: dict[str, OuterLoopConfig] | None = None,
) -> dict[str, float]:
    """The published figures on this setup (Eq. 25, ``measured`` score), mean over seeds:
    PI band edges, nPCtrl/PI ITAE; with ``controllers`` including "fpi", FPI's too."""
    controllers = controllers or {"none": PRESETS["none"], "pi": TABLE_III_PI}
    acc: dict[str, list[float]] = {}
    traj = paper_exp(duration_s)
    for seed in seeds:
        run = prepare(
            traj, plant=setup.plant, speed_gains=setup.speed_gains,
            config=setup.sim_config(seed=seed),
        )
        sc = {m: run_scores(run, c) for m, c in controllers.items()}
        row = {
            "pi_pitch_min_deg": sc["pi"].band_deg("measured", "pitch")[0],
            "pi_pitch_max_deg": sc["pi"].band_deg("measured", "pitch")[1],
            "pi_azimuth_min_deg": sc["pi"].band_deg("measured", "azimuth")[0],
            "pi_azimuth_max_deg": sc["pi"].band_deg("measured", "azimuth")[1],
            "itae_pi_measured": sc["pi"].total_itae("measured"),
            "itae_none_measured": sc["none"].total_itae("measured"),
            "itae_pi_true": sc["pi"].total_itae("true"),
        }
        if "fpi" in sc:
            f = sc["fpi"]
            row.update(
                fpi_pitch_min_deg=f.band_deg("measured", "pitch")[0],
                fpi_pitch_max_deg=f.band_deg("measured", "pitch")[1],
                fpi_azimuth_min_deg=f.band_deg("measured", "azimuth")[0],
                fpi_azimuth_max_deg=f.band_deg("measured", "azimuth")[1],
                itae_fpi_measured=f.total_itae("measured"),
            )
        for key, value in row.items():
            acc.setdefault(key, []).append(value)
    out = {key: float(np.mean(v)) for key, v in acc.items()}
    out["ratio_none_pi"] = out["itae_none_measured"] / out["itae_pi_measured"]
    if "itae_fpi_measured" in out:
        out["ratio_fpi_pi"] = out["itae_fpi_measured"] / out["itae_pi_measured"]
    return out


def residuals(fig: dict[str, float]) -> dict[str, float]:
    """Residuals of :data:`TARGETS`: band edges relative to the paper's, ln of the ratio's."""
    paper = {
        "pi_pitch_min_deg": PAPER_PI_BANDS_DEG["pitch"][0],
        "pi_pitch_max_deg": PAPER_PI_BANDS_DEG["pitch"][1],
        "pi_azimuth_min_deg": PAPER_PI_BANDS_DEG["azimuth"][0],
        "pi_azimuth_max_deg": PAPER_PI_BANDS_DEG["azimuth"][1],
    }
    out = {k: (fig[k] - v) / abs(v) for k, v in paper.items()}
    ratio = fig["ratio_none_pi"]
    out["ln_ratio_none_pi"] = math.log(ratio / PAPER_RATIO_NONE_PI) if ratio > 0 else 50.0
    return out


@dataclass(frozen=True)
class CalibrationObjective:
    """Picklable: the sum of squared residuals of a knob vector."""

    seeds: tuple[int, ...]
    duration_s: float

    def __call__(self, x: np.ndarray) -> float:
        r = residuals(figures(setup_from_vector(x), self.seeds, self.duration_s))
        total = float(sum(v * v for v in r.values()))
        return total if math.isfinite(total) else 1e12


@dataclass
class CalibrationResult:
    x: np.ndarray
    setup: PlantSetup
    cost: float
    figures: dict[str, float]
    residuals: dict[str, float]
    validation: dict[str, float]
    settings: dict[str, Any]
    wall_s: float


def calibrate(
    *,
    seeds: tuple[int, ...] = (0, 1),
    duration_s: float = 60.0,
    generations: int = 12,
    popsize: int = 12,
    seed: int = 0,
    workers: Any = 1,
    validation_seeds: tuple[int, ...] = (10, 11, 12, 13),
) -> CalibrationResult:
    """Fit :data:`KNOBS` to the PI/nPCtrl figures; then score FPI (held out) and PI on
    ``validation_seeds`` (never fitted on)."""
    if not (isinstance(generations, int) and 1 <= generations <= 1000):
        raise CalibrationError(f"generations = {generations!r} must be an integer in [1, 1000]")
    if not (isinstance(popsize, int) and 5 <= popsize <= 200):
        raise CalibrationError(f"popsize = {popsize!r} must be an integer in [5, 200]")
    if not seeds:
        raise CalibrationError("seeds: at least one plant seed is needed")
    from scipy.optimize import Bounds, differential_evolution
    from scipy.stats import qmc

    start = time.perf_counter()
    bounds = [(k.low, k.high) for k in KNOBS]
    integ = np.array([k.integer for k in KNOBS])
    rng = np.random.default_rng(seed)
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    init = lo + qmc.LatinHypercube(d=len(KNOBS), rng=rng).random(popsize) * (hi - lo)
    init[:, integ] = np.round(init[:, integ])
    objective = CalibrationObjective(tuple(seeds), duration_s)
    res = differential_evolution(
        objective, Bounds(lo, hi), maxiter=generations, popsize=1, init=init, rng=rng, polish=False,
        updating="deferred", workers=workers, integrality=integ, tol=0.0, atol=0.0,
    )
    x = np.asarray(res.x, dtype=np.float64)
    x[integ] = np.round(x[integ])
    setup = setup_from_vector(x)
    fig = figures(setup, tuple(seeds), duration_s)
    validation = figures(
        setup, tuple(validation_seeds), duration_s,
        {"none": PRESETS["none"], "pi": TABLE_III_PI, "fpi": TABLE_III},
    )
    return CalibrationResult(
        x=x, setup=setup, cost=float(res.fun), figures=fig, residuals=residuals(fig),
        validation=validation,
        settings={
            "seeds": list(seeds), "duration_s": duration_s, "generations": generations,
            "popsize": popsize, "seed": seed, "validation_seeds": list(validation_seeds),
            "evaluations": int(res.nfev),
        },
        wall_s=time.perf_counter() - start,
    )


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(i) for i in v) + "]"
    raise CalibrationError(f"cannot write {v!r} to TOML")


def result_to_toml(result: CalibrationResult, command: str) -> str:
    """The plant file: every value with its source or fitted range, and the residuals.

    Sections ``motor``, ``drive_train``, ``disturbances`` (as :func:`pedestal_core.plant.
    plant_params_from_mapping` reads them), ``speed_loop`` (:class:`SpeedGains`), ``board``
    (the outer loop's rate), and ``calibration`` (how it was made; not read back as values).
    """
    s = result.setup
    m, d, dt = s.plant.motor, s.plant.disturbances, s.plant.drive_train
    fitted = {
        "motor.encoder_on_output_shaft": ("encoder", m.encoder_on_output_shaft),
        "motor.encoder_quadrature": ("encoder", m.encoder_quadrature),
        "board.controller_rate_hz": ("controller_rate", s.controller_rate_hz),
        "speed_loop.speed_window_s": ("speed_window_s", s.speed_gains.speed_window_s),
        "speed_loop.kp_v_per_deg_s": ("speed_kp", s.speed_gains.kp_v_per_deg_s),
        "disturbances.friction_scale": ("friction_scale", d.friction_scale),
        "drive_train.backlash_rail_deg": ("backlash_rail_deg", dt.backlash_rail_deg),
    }
    knobs = {k.name: k for k in KNOBS}
    lines = [
        "# The paper's prototype as a simulated plant: fitted to its PI and nPCtrl results",
        "# (section 5.2 error ranges, Table VI nPCtrl/PI) on Eq. 25; FPI held out.",
        f"# Written by: {command}",
        "# Every other value is pedestal_core.plant's default (sources in its docstring).",
        "",
    ]

    def section(name: str, values: dict[str, Any]) -> None:
        lines.append(f"[{name}]")
        for key, value in values.items():
            note = ""
            ref = fitted.get(f"{name}.{key}")
            if ref is not None:
                knob = knobs[ref[0]]
                if knob.name == "encoder":
                    rng = "; ".join(e[0] for e in ENCODERS)
                elif knob.name == "controller_rate":
                    rng = ", ".join(f"{r:g}" for r in RATES_HZ) + " Hz"
                else:
                    rng = f"[{knob.low:g}, {knob.high:g}]"
                note = f"  # fitted over {rng} ({knob.why})"
            lines.append(f"{key} = {_toml_value(value)}{note}")
        lines.append("")

    section("motor", {
        "encoder_on_output_shaft": m.encoder_on_output_shaft,
        "encoder_quadrature": m.encoder_quadrature,
    })
    section("drive_train", {"backlash_rail_deg": dt.backlash_rail_deg})
    section("disturbances", {"friction_scale": d.friction_scale})
    section("speed_loop", {
        "kp_v_per_deg_s": s.speed_gains.kp_v_per_deg_s,
        "speed_window_s": s.speed_gains.speed_window_s,
    })
    section("board", {"controller_rate_hz": s.controller_rate_hz})
    lines.append("[calibration]")
    for key, value in result.settings.items():
        lines.append(f"{key} = {_toml_value(value)}")
    lines.append(f"cost = {_toml_value(result.cost)}")
    lines.append(f"wall_s = {_toml_value(round(result.wall_s, 1))}")
    lines.append("")
    lines.append("[calibration.targets]  # the paper's figures (measured = encoder pose)")
    lines.append(f"pi_pitch_band_deg = {_toml_value(list(PAPER_PI_BANDS_DEG['pitch']))}")
    lines.append(f"pi_azimuth_band_deg = {_toml_value(list(PAPER_PI_BANDS_DEG['azimuth']))}")
    lines.append(f"ratio_none_pi = {_toml_value(round(PAPER_RATIO_NONE_PI, 4))}")
    lines.append("")
    lines.append("[calibration.fitted]  # ours on the fit seeds, mean")
    for key, value in result.figures.items():
        lines.append(f"{key} = {_toml_value(value)}")
    lines.append("")
    lines.append("[calibration.residuals]  # band edges: (ours - paper) / |paper|; ln ratio")
    for key, value in result.residuals.items():
        lines.append(f"{key} = {_toml_value(value)}")
    lines.append("")
    lines.append("[calibration.validation]  # FPI held out; seeds never fitted on")
    lines.append(f"paper_fpi_pitch_band_deg = {_toml_value(list(PAPER_FPI_BANDS_DEG['pitch']))}")
    lines.append(
        f"paper_fpi_azimuth_band_deg = {_toml_value(list(PAPER_FPI_BANDS_DEG['azimuth']))}"
    )
    lines.append(f"paper_ratio_fpi_pi = {_toml_value(round(PAPER_RATIO_FPI_PI, 4))}")
    for key, value in result.validation.items():
        lines.append(f"{key} = {_toml_value(value)}")
    return "\n".join(lines) + "\n"


def setup_from_mapping(data: dict[str, Any]) -> PlantSetup:
    """A plant file's mapping (plant sections, ``speed_loop``, ``board``; ``calibration`` is
    only a record) as a :class:`PlantSetup`; unknown keys refused by name."""
    from pedestal_core.plant import plant_params_from_mapping

    if not isinstance(data, dict):
        raise CalibrationError("plant file must be a mapping of sections")
    rest = {k: v for k, v in data.items() if k not in ("speed_loop", "board", "calibration")}
    plant = plant_params_from_mapping(rest)
    gains = DEFAULT_GAINS
    loop = data.get("speed_loop", {})
    if loop:
        allowed = set(SpeedGains.__dataclass_fields__)
        bad = set(loop) - allowed
        if bad:
            raise CalibrationError(
                f"unknown key(s) {sorted(bad)} in speed_loop; allowed: {sorted(allowed)}"
            )
        gains = replace(DEFAULT_GAINS, **loop)
    board = data.get("board", {})
    bad = set(board) - {"controller_rate_hz"}
    if bad:
        raise CalibrationError(f"unknown key(s) {sorted(bad)} in board; allowed: "
                               "['controller_rate_hz']")
    rate = board.get("controller_rate_hz")
    return PlantSetup(plant, gains, None if rate is None else float(rate))

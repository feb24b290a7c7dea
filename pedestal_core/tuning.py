"""Controller tuning by differential evolution (paper section 5.1, Eq. 24, Fig. 12, Table III).

Eq. 24: find Z = (PI initial values, quantisation and scaling factors, membership-function
parameters, rule-base parameters) of both axes minimising the ITAE (Eq. 23) of the closed-loop
simulation (:func:`pedestal_core.simulate.run_scores`, pitch + azimuth) within bounds
L <= Z <= U. The objective is one of the simulator's two scores (``measured``, the
encoder-derived pose as the paper scored it, by default; or ``true``, the pose behind the
tooth gap), averaged over one or more prepared runs (plant seeds): a single-seed optimum
overfits that seed's friction mismatch and encoder phase, so ``pedestal tune --seeds N`` tunes
on the mean of N seeds and reports seeds it never saw.

Codings (per axis; the vector is pitch's block, then azimuth's):

* ``feature`` (16 per axis, 32 in all as in the paper): kp0, ki0, k_e, k_ec, ku1, ku2,
  (M, l) of e, (M, l) of ec, (M, l) of the outputs, (theta, j) of the dKp rule base,
  (theta, j) of the dKi rule base (:func:`pedestal_core.fuzzy.coding.feature_system`).
  l and j are integer variables b in {0, 1} with l = 2 b - 1, so integrality keeps them
  in {-1, 1}.
* ``full`` (6 + 160 per axis): the six gains and every centre, width, vertex and rule
  (:func:`pedestal_core.fuzzy.coding.full_system`; the 98 rules per axis are integers).
* ``pi``: plain PI (kp, ki per axis), tuned the same way so that comparisons are fair.

Switchable additions, tuned by the same DE: ``ec_filter`` appends the error-rate
filter's time constant ``tau_ec_s`` to each FPI axis block; ``compensation`` appends the
tooth-gap compensation (gap of slider 1, gap of slider 2, switching speed; see
:func:`pedestal_core.control.dual_loop_step`) after both blocks.

The optimiser is :func:`scipy.optimize.differential_evolution` with ``polish=False``,
``updating="deferred"`` (a whole generation is evaluated at once, serially, on local processes
or on a Dask cluster, with the same result), ``integrality`` and a seeded generator. The
population size is the number of individuals (scipy's ``init`` array: Latin hypercube of that
many points, the first one the coding's starting point, i.e. Table III's gains with the
untuned Table II system, or Table III's Kp0/Ki0 for ``pi``).

Checkpoints (:class:`Checkpoint`) hold the population, its ITAE values, the generator's state
and the history after every generation; resuming passes them back as ``init`` (the population
is scored once more) with the saved generator state, and the generation count goes on. A
resumed run is not bit-identical to an uninterrupted one: scipy also keeps a permutation of
the population's indices between generations (``_select_samples``), which its public interface
neither reports nor accepts, and it reports integer variables rounded.

Bounds (:class:`Bounds`) default to ranges that hold Table III's values with room around
them; the paper's k_e = 3 and k_ec = 0.001 suggest it used [0.001, 3] for the quantisation
factors, which is our default too. kp0 and ki0 were [1, 60] and [0, 150] until a tune with
wide bounds found them binding (ki0 pinned near 150, the optimum with wide bounds near
1,700-2,300): they are [1, 150] and [0, 3000] now.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import InitVar, asdict, dataclass, field, fields
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from pedestal_core.control import (
    NO_COMPENSATION,
    TABLE_III,
    AxisGains,
    BacklashCompensation,
    OuterLoopConfig,
)
from pedestal_core.fuzzy import (
    FuzzySystem,
    feature_system,
    full_bounds,
    full_integrality,
    full_size,
    full_system,
    full_vector,
    table_ii_system,
)
from pedestal_core.simulate import POSES, PreparedRun, run_scores, run_total_itae_bounded

if TYPE_CHECKING:  # scipy is imported where it is used (scipy.stats costs ~1 s)
    from scipy.optimize import OptimizeResult

CODINGS: tuple[str, ...] = ("feature", "full", "pi")
PENALTY_ITAE = 1e12
"""Objective value of a candidate whose simulation diverges (non-finite ITAE)."""
TUNING_LUT_SIZE = 61
"""Lookup-table size the tuner's candidates use by default: building a 61 x 61 table per axis
costs about 7,400 exact inferences, far fewer than running exact inference for every tick of
a 210 s run (84,000); the result file records it so `pedestal simulate` reproduces it."""
FEATURE_LABELS: tuple[str, ...] = (
    "kp0", "ki0", "k_e", "k_ec", "ku1", "ku2", "M_e", "b_l_e", "M_ec", "b_l_ec",
    "M_out", "b_l_out", "theta_dkp_deg", "b_j_dkp", "theta_dki_deg", "b_j_dki",
)


class TuningError(ValueError):
    """Bad tuning input; names the field, the value and the limit."""


@dataclass(frozen=True)
class Bounds:
    """Lower and upper limits of Eq. 24 (per axis, the same for pitch and azimuth)."""

    kp0: tuple[float, float] = (1.0, 150.0)
    ki0: tuple[float, float] = (0.0, 3000.0)
    k_e: tuple[float, float] = (0.001, 3.0)
    k_ec: tuple[float, float] = (0.001, 3.0)
    ku1: tuple[float, float] = (0.0, 15.0)
    ku2: tuple[float, float] = (0.0, 15.0)
    m: tuple[float, float] = (0.1, 1.0)
    theta_deg: tuple[float, float] = (0.0, 179.9)
    tau_ec_s: tuple[float, float] = (0.0, 0.2)
    gap_deg: tuple[float, float] = (0.0, 2.0)
    comp_speed_deg_s: tuple[float, float] = (0.05, 5.0)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            try:
                lo, hi = (float(v) for v in value)
            except (TypeError, ValueError):
                raise TuningError(f"bounds.{f.name} = {value!r} must be [low, high]") from None
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise TuningError(f"bounds.{f.name} = {value!r} must be finite with low < high")
            object.__setattr__(self, f.name, (lo, hi))
        if self.m[0] <= 0:
            raise TuningError(f"bounds.m = {self.m}: M must stay above 0 (paper: [0.1, 1])")
        if not (0.0 <= self.theta_deg[0] and self.theta_deg[1] < 180.0):
            raise TuningError(f"bounds.theta_deg = {self.theta_deg} must lie in [0, 180)")
        if self.k_e[0] <= 0 or self.k_ec[0] <= 0:
            raise TuningError("bounds.k_e and bounds.k_ec must stay above 0")
        if self.tau_ec_s[0] < 0 or self.gap_deg[0] < 0 or self.comp_speed_deg_s[0] <= 0:
            raise TuningError("bounds.tau_ec_s and bounds.gap_deg must stay >= 0, "
                              "bounds.comp_speed_deg_s above 0")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Bounds:
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise TuningError(f"bounds: unknown field {unknown[0]!r}; known: {sorted(names)}")
        return cls(**{k: tuple(v) for k, v in data.items()})

    def gains(self) -> list[tuple[float, float]]:
        return [self.kp0, self.ki0, self.k_e, self.k_ec, self.ku1, self.ku2]


@dataclass(frozen=True)
class Coding:
    """How a vector Z maps to an :class:`OuterLoopConfig` (one of :data:`CODINGS`)."""

    name: str
    bounds: Bounds = field(default_factory=Bounds)
    inference: str = "lut"
    lut_size: int = TUNING_LUT_SIZE
    ec_filter: bool = False
    compensation: bool = False

    def __post_init__(self) -> None:
        if self.name not in CODINGS:
            raise TuningError(f"coding = {self.name!r} must be one of {', '.join(CODINGS)}")
        if self.inference not in ("exact", "lut"):
            raise TuningError(f"inference = {self.inference!r} must be 'exact' or 'lut'")
        if self.ec_filter and self.name == "pi":
            raise TuningError("ec_filter: the pi coding has no fuzzy input to filter")

    # -- layout ------------------------------------------------------------------------------

    def axis_labels(self) -> list[str]:
        if self.name == "pi":
            return ["kp", "ki"]
        tail = ["tau_ec_s"] if self.ec_filter else []
        if self.name == "feature":
            return list(FEATURE_LABELS) + tail
        return ["kp0", "ki0", "k_e", "k_ec", "ku1", "ku2"] + [
            f"fis_{i}" for i in range(full_size())
        ] + tail

    def tail_labels(self) -> list[str]:
        """The variables after both axis blocks (tooth-gap compensation)."""
        if not self.compensation:
            return []
        return ["backlash.gap1_deg", "backlash.gap2_deg", "backlash.speed_scale_deg_s"]

    def tail_bounds(self) -> list[tuple[float, float]]:
        b = self.bounds
        return [b.gap_deg, b.gap_deg, b.comp_speed_deg_s] if self.compensation else []

    def labels(self) -> list[str]:
        a = self.axis_labels()
        return [f"pitch.{x}" for x in a] + [f"azimuth.{x}" for x in a] + self.tail_labels()

    def axis_bounds(self) -> list[tuple[float, float]]:
        b = self.bounds
        if self.name == "pi":
            return [b.kp0, b.ki0]
        tail = [b.tau_ec_s] if self.ec_filter else []
        if self.name == "feature":
            bit = (0.0, 1.0)
            return b.gains() + [
                b.m, bit, b.m, bit, b.m, bit, b.theta_deg, bit, b.theta_deg, bit
            ] + tail
        return b.gains() + full_bounds() + tail

    def axis_integrality(self) -> NDArray[np.bool_]:
        if self.name == "pi":
            return np.zeros(2, bool)
        tail = np.zeros(1 if self.ec_filter else 0, bool)
        if self.name == "feature":
            return np.concatenate([np.array([lbl.startswith("b_") for lbl in FEATURE_LABELS]),
                                   tail])
        return np.concatenate([np.zeros(6, bool), full_integrality(), tail])

    def all_bounds(self) -> list[tuple[float, float]]:
        return self.axis_bounds() * 2 + self.tail_bounds()

    def integrality(self) -> NDArray[np.bool_]:
        return np.concatenate(
            [self.axis_integrality()] * 2 + [np.zeros(len(self.tail_bounds()), bool)]
        )

    @property
    def axis_size(self) -> int:
        return len(self.axis_bounds())

    @property
    def size(self) -> int:
        return 2 * self.axis_size + len(self.tail_bounds())

    # -- decoding and encoding ---------------------------------------------------------------

    def _axis(self, x: NDArray[np.float64]) -> tuple[AxisGains, FuzzySystem | None]:
        if self.name == "pi":
            return AxisGains(kp0=float(x[0]), ki0=float(x[1])), None
        tau = 0.0
        if self.ec_filter:
            tau, x = float(x[-1]), x[:-1]
        kp0, ki0, k_e, k_ec, ku1, ku2 = (float(v) for v in x[:6])
        gains = AxisGains(kp0, ki0, k_e, k_ec, ku1, ku2, tau_ec_s=tau)
        if self.name == "full":
            return gains, full_system(x[6:])

        def sign(b: float) -> int:
            return 1 if round(float(b)) >= 1 else -1

        fs = feature_system(
            ((float(x[6]), sign(x[7])), (float(x[8]), sign(x[9]))),
            (float(x[10]), sign(x[11])),
            ((float(x[12]), sign(x[13])), (float(x[14]), sign(x[15]))),
        )
        return gains, fs

    def decode(self, z: ArrayLikeF) -> OuterLoopConfig:
        """Z -> controller (Eq. 24's vector for both axes)."""
        z = np.asarray(z, dtype=np.float64)
        if z.shape != (self.size,):
            raise TuningError(f"Z has {z.size} values; coding {self.name!r} needs {self.size}")
        n = self.axis_size
        gp, fp = self._axis(z[:n])
        ga, fa = self._axis(z[n : 2 * n])
        comp = NO_COMPENSATION
        if self.compensation:
            gap1, gap2, speed = (float(v) for v in z[2 * n : 2 * n + 3])
            comp = BacklashCompensation(gap1, gap2, speed)
        if self.name == "pi":
            return OuterLoopConfig(mode="pi", pitch=gp, azimuth=ga, backlash=comp)
        assert fp is not None and fa is not None
        return OuterLoopConfig(
            mode="fpi", pitch=gp, azimuth=ga, fis_pitch=fp, fis_azimuth=fa,
            inference=self.inference, lut_size=self.lut_size, backlash=comp,
        )

    def start(self) -> NDArray[np.float64]:
        """The starting point: Table III's gains and the untuned Table II system, clipped into
        the bounds (feature coding: P = 1, theta = 45 deg, j = +1 for dKp and -1 for dKi;
        ec filter: off; compensation: gaps 0, i.e. off)."""
        parts = []
        filt = [0.0] if self.ec_filter else []
        for g in (TABLE_III.pitch, TABLE_III.azimuth):
            if self.name == "pi":
                parts.append(np.array([g.kp0, g.ki0]))
                continue
            head = [g.kp0, g.ki0, g.k_e, g.k_ec, g.ku1, g.ku2]
            if self.name == "feature":
                tail = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 45.0, 1.0, 45.0, 0.0]
                parts.append(np.array(head + tail + filt))
            else:
                parts.append(np.concatenate([head, full_vector(table_ii_system()), filt]))
        if self.compensation:
            parts.append(np.array([0.0, 0.0, NO_COMPENSATION.speed_scale_deg_s]))
        z = np.concatenate(parts)
        b = np.array(self.all_bounds())
        return np.clip(z, b[:, 0], b[:, 1])


ArrayLikeF = NDArray[np.float64] | list[float]


def _as_runs(run: PreparedRun | tuple[PreparedRun, ...]) -> tuple[PreparedRun, ...]:
    runs = (run,) if isinstance(run, PreparedRun) else tuple(run)
    if not runs:
        raise TuningError("runs: at least one prepared run is needed")
    return runs


def check_score(score: str) -> str:
    if score not in POSES:
        raise TuningError(f"score = {score!r} must be one of {', '.join(POSES)}")
    return score


@dataclass(frozen=True)
class Objective:
    """Picklable objective of Eq. 24: pitch + azimuth ITAE of the decoded controller in one
    score (``measured`` or ``true``), the mean over the runs (plant seeds). ``run``: one
    prepared run or several, kept as the tuple :attr:`runs`."""

    coding: Coding
    run: InitVar[PreparedRun | tuple[PreparedRun, ...]]
    score: str = "measured"
    runs: tuple[PreparedRun, ...] = field(init=False)

    def __post_init__(self, run: PreparedRun | tuple[PreparedRun, ...]) -> None:
        object.__setattr__(self, "runs", _as_runs(run))
        check_score(self.score)

    def __call__(self, z: NDArray[np.float64]) -> float:
        try:
            controller = self.coding.decode(z)
        except ValueError:
            return PENALTY_ITAE  # a decoded system the core refuses (cannot happen in bounds)
        total = 0.0
        for run in self.runs:
            total += run_scores(run, controller).total_itae(self.score)
        total /= len(self.runs)
        return total if math.isfinite(total) else PENALTY_ITAE

    def bounded(self, z: NDArray[np.float64], above: float) -> float:
        """:meth:`__call__`, but the seeds' runs stop as soon as the running mean exceeds
        ``above`` (:func:`pedestal_core.simulate.run_total_itae_bounded`): then a value above
        ``above`` that is at most the full objective; else exactly :meth:`__call__`'s."""
        try:
            controller = self.coding.decode(z)
        except ValueError:
            return PENALTY_ITAE
        n = len(self.runs)
        total = 0.0
        for run in self.runs:
            value, complete = run_total_itae_bounded(
                run, controller, self.score, prev=total, runs=n, above=above
            )
            total += value
            if not complete:
                break
        total /= n
        return total if math.isfinite(total) else PENALTY_ITAE


@dataclass(frozen=True)
class _BoundedCall:
    """``(z, above) -> Objective.bounded(z, above)``, one picklable object for a whole run (a
    Dask mapper scatters it once)."""

    objective: Objective

    def __call__(self, item: tuple[NDArray[np.float64], float]) -> float:
        return self.objective.bounded(item[0], item[1])


class _EarlyStopMapper:
    """The map scipy's differential evolution calls, stopping trials that cannot win.

    With ``updating="deferred"`` scipy builds trial i of a generation against population
    member i and keeps the trial only if its score is lower than or equal to the member's.
    After each generation the callback hands this mapper the population's scores; the next
    map (the trials, in member order) then runs trial i with ``above`` = member i's score, and
    a trial stopped early returns a value above it, so it is rejected exactly as its full
    score would have been, and accepted trials always run to the end: the evolution, the
    population and every reported score are the same as without early stopping, for less
    simulation. Maps of another length (the initial population) run unbounded (``above`` =
    inf, exactly the objective's value). Every map is of :attr:`call` over ``(z, above)``."""

    def __init__(self, base: Mapper, call: _BoundedCall) -> None:
        self.base = base
        self.call = call
        self.parent_scores: NDArray[np.float64] | None = None

    def __call__(self, func: Callable[[Any], float], iterable: Iterable[Any]) -> list[float]:
        items = list(iterable)
        scores = self.parent_scores
        self.parent_scores = None  # one use: the callback sets them again after each map
        if scores is None or len(scores) != len(items):
            bounds = [math.inf] * len(items)
        else:
            bounds = scores.tolist()
        return list(self.base(self.call, list(zip(items, bounds, strict=True))))


_WORKER_CALL: _BoundedCall | None = None
"""In a worker of :class:`_ForkedPool`: the call it runs, inherited when the pool forked."""


def _install_call(call: _BoundedCall) -> None:
    global _WORKER_CALL
    _WORKER_CALL = call


def _run_installed(item: tuple[NDArray[np.float64], float]) -> float:
    assert _WORKER_CALL is not None, "not a worker of a _ForkedPool"
    return _WORKER_CALL(item)


class _ForkedPool:
    """Local worker processes (fork) that hold the tune's call from their start: a map sends
    only the ``(z, above)`` items. Handing the call to ``Pool.map`` pickled the whole objective
    (5.8 MB for 4 seeds of paper-sim) with every chunk, about 3 % of a generation's CPU."""

    def __init__(self, processes: int | None, call: _BoundedCall) -> None:
        import multiprocessing  # the pool scipy would make for an int, made here

        self.call = call
        self.pool = multiprocessing.get_context("fork").Pool(
            processes, initializer=_install_call, initargs=(call,)
        )

    def __call__(
        self, func: Callable[[Any], float], items: Iterable[tuple[NDArray[np.float64], float]]
    ) -> list[float]:
        if func is not self.call:
            raise TuningError("this pool's workers run only the call they were started with")
        return self.pool.map(_run_installed, items)

    def close(self) -> None:
        self.pool.terminate()
        self.pool.join()


@dataclass
class Checkpoint:
    """The state after a generation: enough to resume (JSON-ready via :meth:`to_dict`)."""

    generation: int
    population: NDArray[np.float64]
    energies: NDArray[np.float64]
    rng_state: Mapping[str, Any]
    history: list[dict[str, float]]
    nfev: int
    start_itae: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "generation": self.generation,
            "population": self.population.tolist(),
            "energies": self.energies.tolist(),
            "rng_state": _jsonable(self.rng_state),
            "history": self.history,
            "nfev": self.nfev,
            "start_itae": self.start_itae,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Checkpoint:
        try:
            return cls(
                generation=int(data["generation"]),
                population=np.array(data["population"], dtype=np.float64),
                energies=np.array(data["energies"], dtype=np.float64),
                rng_state=data["rng_state"],
                history=list(data["history"]),
                nfev=int(data.get("nfev", 0)),
                start_itae=float(data["start_itae"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise TuningError(f"checkpoint: malformed ({exc})") from exc

    @property
    def best(self) -> NDArray[np.float64]:
        return self.population[int(np.argmin(self.energies))]


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, np.integer):
        return int(x)
    return x


@dataclass
class TuneResult:
    """Outcome of :func:`tune`: the best Z, its controller and the per-generation history."""

    coding: Coding
    z: NDArray[np.float64]
    controller: OuterLoopConfig
    itae: float
    start_itae: float
    history: list[dict[str, float]]
    checkpoint: Checkpoint
    status: str  # "finished" | "stopped" (by on_generation, e.g. Ctrl-C)
    wall_s: float


Mapper = Callable[[Callable[[Any], float], Iterable[Any]], Iterable[float]]


def initial_population(coding: Coding, size: int, seed: int) -> NDArray[np.float64]:
    """``size`` Latin-hypercube points in the bounds, the first replaced by the start point."""
    if not (isinstance(size, int) and 5 <= size <= 10_000):
        raise TuningError(f"popsize = {size!r} must be an integer in [5, 10000]")
    from scipy.stats import qmc  # imported here: scipy.stats costs ~1 s, `pedestal` loads us

    b = np.array(coding.all_bounds())
    sample = qmc.LatinHypercube(d=coding.size, rng=np.random.default_rng(seed)).random(size)
    pop = b[:, 0] + sample * (b[:, 1] - b[:, 0])
    integ = coding.integrality()
    pop[:, integ] = np.round(pop[:, integ])
    pop[0] = coding.start()
    return pop


def tune(
    run: PreparedRun | tuple[PreparedRun, ...],
    coding: Coding,
    *,
    generations: int,
    score: str = "measured",
    popsize: int = 32,
    seed: int = 0,
    workers: int | Mapper = 1,
    resume: Checkpoint | None = None,
    on_generation: Callable[[Checkpoint], bool | None] | None = None,
    early_stop: bool = True,
) -> TuneResult:
    """Run differential evolution for ``generations`` (counted from the start of the run, so a
    resumed run goes on to the same total). ``workers``: a process count or a map-like callable
    (Dask). ``run``: one prepared run or several (plant seeds; the objective is their mean);
    ``score``: ``measured`` or ``true`` (:data:`pedestal_core.simulate.POSES`).
    ``on_generation(checkpoint)`` is called after every generation; returning True stops the
    run cleanly after that generation. ``early_stop``: trials that cannot replace their
    population member stop simulating once their ITAE passes the member's
    (:class:`_EarlyStopMapper`; same evolution, less work).
    """
    if not (isinstance(generations, int) and 1 <= generations <= 100_000):
        raise TuningError(f"generations = {generations!r} must be an integer in [1, 100000]")
    from scipy.optimize import Bounds, differential_evolution  # imported here, as qmc above

    start_time = time.perf_counter()
    objective = Objective(coding, run, score)
    rng = np.random.default_rng(seed)
    history: list[dict[str, float]] = []
    done = 0
    nfev0 = 0
    if resume is not None:
        if resume.population.shape[1] != coding.size:
            raise TuningError(
                f"checkpoint has {resume.population.shape[1]} variables; coding "
                f"{coding.name!r} needs {coding.size}"
            )
        rng.bit_generator.state = resume.rng_state
        init = resume.population
        history = list(resume.history)
        done = resume.generation
        nfev0 = resume.nfev
    else:
        init = initial_population(coding, popsize, seed)
    start_itae = resume.start_itae if resume is not None else objective(coding.start())
    remaining = generations - done
    last_cp: Checkpoint | None = resume
    new_entries: list[dict[str, float]] = []  # this call's generations
    state = {"status": "finished"}

    def callback(intermediate_result: OptimizeResult) -> None:
        """After each generation; raising StopIteration is scipy's way to halt the run."""
        nonlocal last_cp
        gen = done + len(new_entries)
        energies = np.asarray(intermediate_result.population_energies, dtype=np.float64)
        entry = {
            "generation": gen + 1,
            "best_itae": float(energies.min()),
            "mean_itae": float(np.mean(energies[energies < PENALTY_ITAE]))
            if np.any(energies < PENALTY_ITAE) else PENALTY_ITAE,
            "wall_s": time.perf_counter() - start_time,
        }
        history.append(entry)
        new_entries.append(entry)
        if mapper is not None:
            mapper.parent_scores = energies.copy()
        cp = Checkpoint(
            generation=gen + 1,
            population=np.array(intermediate_result.population, dtype=np.float64),
            energies=energies.copy(),
            rng_state=rng.bit_generator.state,
            history=list(history),
            nfev=nfev0 + int(intermediate_result.nfev),
            start_itae=float(start_itae),
        )
        last_cp = cp
        if on_generation is not None and on_generation(cp):
            state["status"] = "stopped"
            raise StopIteration

    pool: _ForkedPool | None = None
    mapper: _EarlyStopMapper | None = None
    de_workers: int | Mapper = workers
    if early_stop:
        call = _BoundedCall(objective)
        base: Mapper = map
        if callable(workers):
            base = workers
        elif workers != 1:
            pool = _ForkedPool(None if workers == -1 else int(workers), call)
            base = pool
        mapper = _EarlyStopMapper(base, call)
        de_workers = mapper
    try:
        if remaining > 0:
            lower, upper = np.array(coding.all_bounds()).T
            differential_evolution(
                objective,
                Bounds(lower, upper),
                maxiter=remaining,
                popsize=1,  # ignored: init sets the population
                init=init,
                rng=rng,
                polish=False,
                updating="deferred",
                workers=de_workers,
                integrality=coding.integrality(),
                callback=callback,
                tol=0.0,
                atol=0.0,
            )
    finally:
        if pool is not None:
            pool.close()
    cp = last_cp
    if cp is None:  # maxiter reached before a generation was reported (remaining == 0)
        raise TuningError(f"nothing to do: the checkpoint is already at {done} generations")
    z = cp.best
    return TuneResult(
        coding=coding,
        z=z,
        controller=coding.decode(z),
        itae=float(cp.energies.min()),
        start_itae=float(start_itae),
        history=list(cp.history),
        checkpoint=cp,
        status=state["status"],
        wall_s=time.perf_counter() - start_time,
    )


def itae_breakdown(
    run: PreparedRun | tuple[PreparedRun, ...], controller: OuterLoopConfig
) -> dict[str, dict[str, float]]:
    """ITAE per axis and total of both scores, re-evaluated (Eq. 23, deg.s^2):
    ``{"measured": {"pitch", "azimuth", "total"}, "true": {...}}``; over several runs the mean,
    with the spread of the total (``total_min``, ``total_max``)."""
    runs = _as_runs(run)
    per_run = [run_scores(r, controller) for r in runs]
    out: dict[str, dict[str, float]] = {}
    for pose in POSES:
        totals = [sc.total_itae(pose) for sc in per_run]
        out[pose] = {
            "pitch": float(np.mean([sc.itae(pose, "pitch") for sc in per_run])),
            "azimuth": float(np.mean([sc.itae(pose, "azimuth") for sc in per_run])),
            "total": float(np.mean(totals)),
            "total_min": float(min(totals)),
            "total_max": float(max(totals)),
        }
    return out


def coding_to_dict(coding: Coding) -> dict[str, Any]:
    return {
        "name": coding.name,
        "inference": coding.inference,
        "lut_size": coding.lut_size,
        "ec_filter": coding.ec_filter,
        "compensation": coding.compensation,
        "bounds": {k: list(v) for k, v in asdict(coding.bounds).items()},
    }


def coding_from_dict(data: dict[str, Any]) -> Coding:
    try:
        return Coding(
            name=data["name"],
            bounds=Bounds.from_dict(data.get("bounds", {})),
            inference=data.get("inference", "lut"),
            lut_size=int(data.get("lut_size", TUNING_LUT_SIZE)),
            ec_filter=bool(data.get("ec_filter", False)),
            compensation=bool(data.get("compensation", False)),
        )
    except KeyError as exc:
        raise TuningError(f"coding: missing field {exc.args[0]!r}") from exc

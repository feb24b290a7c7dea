"""``pedestal tune``: tune the outer loop by differential evolution (paper sec. 5.1, Eq. 24).

A progress line per generation (generation, best ITAE, time left) on stderr; a checkpoint
``OUT.checkpoint.json`` after every generation; Ctrl-C stops after the running generation
(a second Ctrl-C at once) and still writes the best so far; ``--resume`` continues from the
checkpoint. ``--workers N`` evaluates each generation on N local processes, ``--dask ADDRESS``
on an existing Dask distributed cluster (the ``dask`` extra).
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from backend.cli import CliError
from backend.cli.simulate_cmd import PLANT_HELP, load_setup, load_trajectory
from pedestal_core.calibration import PlantSetup
from pedestal_core.simulate import POSES, PreparedRun, SimulationError, prepare
from pedestal_core.trajectory import TrajectoryError
from pedestal_core.tuning import (
    CODINGS,
    TUNING_LUT_SIZE,
    Bounds,
    Checkpoint,
    Coding,
    TuneResult,
    TuningError,
    coding_to_dict,
    itae_breakdown,
    tune,
)

FORMAT = "pedestal-tune/1"
DEFAULT_VALIDATION = {"paper-sim": "paper-exp", "paper-exp": "paper-sim"}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("tune", help="tune PI/FPI by differential evolution (sec. 5.1, Eq. 24)")
    p.add_argument("--coding", choices=CODINGS, required=True,
                   help="feature (32 variables), full (every set and rule) or pi")
    p.add_argument("--trajectory", default="paper-sim", metavar="NAME",
                   help="trajectory to tune on (paper-sim, paper-exp, .csv, .json)")
    p.add_argument("--validate", default=None, metavar="NAME",
                   help="second trajectory, not tuned on (default: the other paper one)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="simulated seconds of the tuning trajectory (default: all of it)")
    p.add_argument("--validate-duration", type=float, default=None, metavar="S")
    p.add_argument("--generations", type=int, required=True, metavar="N")
    p.add_argument("--popsize", type=int, default=32, metavar="N",
                   help="individuals per generation (default 32)")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="local processes evaluating a generation (default 1)")
    p.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="scheduler address of a Dask cluster, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the optimiser")
    p.add_argument("--score", choices=POSES, default="measured",
                   help="objective: measured (encoder-derived pose, as the paper scored; "
                   "default) or true (the pose behind the tooth gap)")
    p.add_argument("--plant", default="default", metavar="NAME|FILE", help=PLANT_HELP)
    p.add_argument("--seeds", type=int, default=1, metavar="N",
                   help="plant seeds 0..N-1 tuned on (objective: their mean; default 1)")
    p.add_argument("--held-out-seeds", type=int, default=4, metavar="M",
                   help="plant seeds N..N+M-1 never tuned on, scored after (default 4)")
    p.add_argument("--inference", choices=("exact", "lut"), default="lut",
                   help="fuzzy inference of the candidates (default lut)")
    p.add_argument("--lut-size", type=int, default=TUNING_LUT_SIZE, metavar="N")
    p.add_argument("--bounds", metavar="FILE", help="JSON of bounds, e.g. {\"kp0\": [1, 80]}")
    p.add_argument("--ec-filter", action="store_true",
                   help="also tune a low-pass filter of the fuzzy input's error rate (FPI)")
    p.add_argument("--compensation", action="store_true",
                   help="also tune tooth-gap compensation (gap per slider, switching speed)")
    p.add_argument("--out", required=True, metavar="FILE.json")
    p.add_argument("--resume", action="store_true",
                   help="continue from OUT.checkpoint.json with the same settings")
    p.set_defaults(func=_run)


def checkpoint_path(out: str) -> Path:
    return Path(out + ".checkpoint.json") if not out.endswith(".json") else Path(
        out[: -len(".json")] + ".checkpoint.json"
    )


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def check_positive_int(name: str, value: int, low: int, high: int) -> None:
    if not low <= value <= high:
        raise CliError(f"argument {name}: {value} must be within [{low}, {high}]")


def _prepare(
    name: str,
    duration: float | None,
    arg: str,
    seeds: Iterable[int] = (0,),
    setup: PlantSetup | None = None,
) -> tuple[PreparedRun, ...]:
    """One prepared run per plant seed."""
    trajectory = load_trajectory(name)
    setup = setup or PlantSetup()
    try:
        return tuple(
            prepare(
                trajectory, plant=setup.plant, speed_gains=setup.speed_gains,
                config=setup.sim_config(duration_s=duration, seed=seed),
            )
            for seed in seeds
        )
    except SimulationError as exc:
        raise CliError(f"argument {arg}: {exc}") from exc
    except TrajectoryError as exc:
        raise CliError(f"argument --trajectory {name}: {exc}") from exc


def _read_json(path: str | Path, argument: str) -> Any:
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise CliError(f"argument {argument}: cannot read {path}: {exc.strerror}") from exc
    except json.JSONDecodeError as exc:
        raise CliError(f"argument {argument}: {path} is not JSON ({exc.msg})") from exc


def _bounds(path: str | None) -> Bounds:
    if not path:
        return Bounds()
    data = _read_json(path, "--bounds")
    if not isinstance(data, dict):
        raise CliError(f"argument --bounds: {path} must hold a JSON object")
    try:
        return Bounds.from_dict(data)
    except TuningError as exc:
        raise CliError(f"argument --bounds: {path}: {exc}") from exc


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def local_pool(n: int) -> Any:
    """N worker processes that ignore Ctrl-C (the parent stops the run cleanly instead)."""
    ctx = multiprocessing.get_context("fork" if sys.platform == "linux" else "spawn")
    return ctx.Pool(n, initializer=_ignore_sigint)


def _apply(func: Callable[[Any], float], x: Any) -> float:
    return func(x)


class DaskMapper:
    """A map-like callable for scipy that evaluates a generation on a Dask cluster; the
    objective (with its prepared run) is scattered to the workers once."""

    def __init__(self, address: str) -> None:
        try:
            from dask.distributed import Client
        except ImportError as exc:
            raise CliError("argument --dask: install the dask extra (pip install "
                           "'pedestal[dask]')") from exc
        try:
            self.client = Client(address, timeout=15)
        except (OSError, TimeoutError) as exc:
            raise CliError(f"argument --dask: cannot reach {address}: {exc}") from exc
        self._func: Any = None
        self._future: Any = None

    def __call__(self, func: Callable[[Any], float], iterable: Iterable[Any]) -> list[float]:
        items = list(iterable)
        if func is not self._func:
            self._future = self.client.scatter(func, broadcast=True, hash=False)
            self._func = func
        futures = self.client.map(_apply, [self._future] * len(items), items, pure=False)
        return self.client.gather(futures)

    def close(self) -> None:
        self.client.close()


class _Progress:
    """One line per generation (rewritten in place on a terminal) and the checkpoint."""

    def __init__(self, total: int, path: Path, settings: dict[str, Any]) -> None:
        self.total = total
        self.path = path
        self.settings = settings
        self.start = time.perf_counter()
        self.first_gen: int | None = None
        self.stop_requested = False
        self.tty = sys.stderr.isatty()

    def __call__(self, cp: Checkpoint) -> bool:
        _write_json(self.path, {"settings": self.settings, "checkpoint": cp.to_dict()})
        if self.first_gen is None:
            self.first_gen = cp.generation - 1
        done_here = cp.generation - self.first_gen
        per_gen = (time.perf_counter() - self.start) / max(done_here, 1)
        left = per_gen * (self.total - cp.generation)
        line = (f"gen {cp.generation}/{self.total}  best ITAE {cp.energies.min():.6g}  "
                f"left {int(left // 60):02d}:{int(left % 60):02d}")
        sys.stderr.write(("\r" + line) if self.tty else (line + "\n"))
        sys.stderr.flush()
        return self.stop_requested


def _settings(args: argparse.Namespace, coding: Coding) -> dict[str, Any]:
    return {
        "coding": coding_to_dict(coding),
        "trajectory": args.trajectory,
        "duration_s": args.duration,
        "seed": args.seed,
        "popsize": args.popsize,
        "score": args.score,
        "seeds": args.seeds,
        "plant": args.plant,
    }


def _load_checkpoint(path: Path, settings: dict[str, Any]) -> Checkpoint:
    data = _read_json(path, "--resume")
    saved = data.get("settings", {})
    for key, value in settings.items():
        if saved.get(key) != value:
            raise CliError(
                f"argument --resume: {path} was written with {key} = {saved.get(key)!r}, "
                f"this run has {value!r}"
            )
    try:
        return Checkpoint.from_dict(data["checkpoint"])
    except (KeyError, TuningError) as exc:
        raise CliError(f"argument --resume: {path}: malformed checkpoint ({exc})") from exc


def _output(
    args: argparse.Namespace,
    result: TuneResult,
    tuned_run: tuple[PreparedRun, ...],
    validation_name: str,
    validation_run: tuple[PreparedRun, ...],
    held_out: tuple[PreparedRun, ...],
) -> dict[str, Any]:
    start = result.coding.decode(result.coding.start())
    return {
        "format": FORMAT,
        "status": result.status,
        "coding": coding_to_dict(result.coding),
        "trajectory": args.trajectory,
        "duration_s": tuned_run[0].duration_s,
        "validation_trajectory": validation_name,
        "validation_duration_s": validation_run[0].duration_s,
        "seed": args.seed,
        "score": args.score,
        "plant": args.plant,
        "plant_seeds": [r.config.seed for r in tuned_run],
        "held_out_plant_seeds": [r.config.seed for r in held_out],
        "popsize": args.popsize,
        "generations_requested": args.generations,
        "generations_done": result.checkpoint.generation,
        "sim": {
            "controller_rate_hz": tuned_run[0].config.controller_rate_hz,
            "plant_rate_hz": tuned_run[0].config.plant_rate_hz,
            "plant_seed": tuned_run[0].config.seed,
        },
        "labels": result.coding.labels(),
        "z": result.z.tolist(),
        "controller": result.controller.to_dict(),
        "start_controller": start.to_dict(),
        "history": result.history,
        "itae": {
            "start": itae_breakdown(tuned_run, start),
            "tuned": itae_breakdown(tuned_run, result.controller),
            "best_during_tuning": result.itae,
            "validation_start": itae_breakdown(validation_run, start),
            "validation": itae_breakdown(validation_run, result.controller),
            **(
                {
                    "held_out_start": itae_breakdown(held_out, start),
                    "held_out": itae_breakdown(held_out, result.controller),
                }
                if held_out
                else {}
            ),
        },
        "wall_s": result.wall_s,
    }


def _run(args: argparse.Namespace) -> int:
    check_positive_int("--generations", args.generations, 1, 100_000)
    check_positive_int("--popsize", args.popsize, 5, 10_000)
    check_positive_int("--workers", args.workers, 1, 256)
    check_positive_int("--lut-size", args.lut_size, 2, 4001)
    for name in ("duration", "validate_duration"):
        value = getattr(args, name)
        if value is not None and not (math.isfinite(value) and value > 0):
            raise CliError(f"argument --{name.replace('_', '-')}: {value} must be > 0 s")
    if args.dask and args.workers != 1:
        raise CliError("argument --dask: use either --dask or --workers, not both")
    try:
        coding = Coding(args.coding, _bounds(args.bounds), args.inference, args.lut_size,
                        ec_filter=args.ec_filter, compensation=args.compensation)
    except TuningError as exc:
        raise CliError(f"argument --coding: {exc}") from exc
    validation = args.validate or DEFAULT_VALIDATION.get(args.trajectory, "paper-exp")
    check_positive_int("--seeds", args.seeds, 1, 64)
    check_positive_int("--held-out-seeds", args.held_out_seeds, 0, 64)
    setup = load_setup(args.plant)
    tuned_run = _prepare(args.trajectory, args.duration, "--duration", range(args.seeds), setup)
    held_out = _prepare(
        args.trajectory, args.duration, "--duration",
        range(args.seeds, args.seeds + args.held_out_seeds), setup,
    )
    validation_run = _prepare(
        validation, args.validate_duration, "--validate-duration", range(args.seeds), setup
    )
    out = Path(args.out)
    if not out.parent.exists():
        raise CliError(f"argument --out: directory {out.parent} does not exist")
    cp_path = checkpoint_path(args.out)
    settings = _settings(args, coding)
    resume = _load_checkpoint(cp_path, settings) if args.resume else None
    progress = _Progress(args.generations, cp_path, settings)

    def on_sigint(signum: int, frame: Any) -> None:
        if progress.stop_requested:
            raise KeyboardInterrupt
        progress.stop_requested = True
        sys.stderr.write("\nstopping after this generation (Ctrl-C again to stop now)\n")

    pool = None
    dask: DaskMapper | None = None
    workers: Any = 1
    if args.dask:
        dask = DaskMapper(args.dask)
        workers = dask
    elif args.workers > 1:
        pool = local_pool(args.workers)
        workers = pool.map
    previous = signal.signal(signal.SIGINT, on_sigint)
    try:
        result = tune(
            tuned_run, coding, generations=args.generations, popsize=args.popsize,
            seed=args.seed, workers=workers, resume=resume, on_generation=progress,
            score=args.score,
        )
    except KeyboardInterrupt:
        result = None
    except TuningError as exc:
        raise CliError(str(exc)) from exc
    finally:
        signal.signal(signal.SIGINT, previous)
        if pool is not None:
            pool.terminate()
            pool.join()
        if dask is not None:
            dask.close()
    if progress.tty:
        sys.stderr.write("\n")
    if result is None:  # stopped mid-generation: the best of the last finished generation
        if not cp_path.exists():
            sys.stderr.write("interrupted before the first generation finished; nothing to write\n")
            return 130
        cp = _load_checkpoint(cp_path, settings)
        result = TuneResult(coding, cp.best, coding.decode(cp.best), float(cp.energies.min()),
                            cp.start_itae, cp.history, cp, "stopped", 0.0)
    data = _output(args, result, tuned_run, validation, validation_run, held_out)
    _write_json(out, data)
    it = data["itae"]
    sc = args.score
    held = (
        f", held-out seeds {it['held_out_start'][sc]['total']:.6g} -> "
        f"{it['held_out'][sc]['total']:.6g}" if held_out else ""
    )
    print(
        f"{result.status}: {result.checkpoint.generation} generations, {sc} ITAE on "
        f"{args.trajectory} {it['start'][sc]['total']:.6g} -> {it['tuned'][sc]['total']:.6g}"
        f"{held}, on {validation} {it['validation_start'][sc]['total']:.6g} -> "
        f"{it['validation'][sc]['total']:.6g}; wrote {out}"
    )
    return 0

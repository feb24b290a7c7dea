"""``pedestal calibrate``: fit the simulated plant to the paper's prototype (section 5.2).

Fits the plant's unknowns (:data:`pedestal_core.calibration.KNOBS`) to the published PI error
ranges and Table VI's nPCtrl/PI ratio on Eq. 25, scores the held-out FPI on other seeds, and
writes a plant file (TOML) that ``--plant FILE`` reads back. The checked-in preset
``--plant prototype`` (backend/plants/prototype.toml) was written by the command the file
names in its first lines.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from backend.cli import CliError
from backend.cli.simulate_cmd import PLANT_PRESETS
from pedestal_core.calibration import TARGETS, CalibrationError, calibrate, result_to_toml


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="fit the simulated plant to the paper's prototype")
    p.add_argument("--out", default=str(PLANT_PRESETS["prototype"]), metavar="FILE.toml",
                   help="plant file to write (default: the prototype preset)")
    p.add_argument("--generations", type=int, default=15, metavar="N",
                   help="differential-evolution generations (default 15)")
    p.add_argument("--popsize", type=int, default=16, metavar="N",
                   help="candidates per generation (default 16)")
    p.add_argument("--seeds", type=int, default=2, metavar="N",
                   help="plant seeds 0..N-1 each candidate is scored on (default 2)")
    p.add_argument("--duration", type=float, default=60.0, metavar="S",
                   help="seconds of Eq. 25 (default 60; the paper does not say)")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the search")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="local processes evaluating a generation (default 1)")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from backend.cli.tune_cmd import local_pool

    for flag, value, low, high in (("--seeds", args.seeds, 1, 16),
                                   ("--workers", args.workers, 1, 64)):
        if not low <= value <= high:
            raise CliError(f"argument {flag}: {value} must be within [{low}, {high}]")
    if not 1.0 <= args.duration <= 600.0:
        raise CliError(f"argument --duration: {args.duration} must lie in [1, 600] s")
    out = Path(args.out)
    if not out.parent.exists():
        raise CliError(f"argument --out: directory {out.parent} does not exist")
    pool = local_pool(args.workers) if args.workers > 1 else None
    try:
        result = calibrate(
            seeds=tuple(range(args.seeds)), duration_s=args.duration,
            generations=args.generations, popsize=args.popsize, seed=args.seed,
            workers=pool.map if pool is not None else 1,
        )
    except CalibrationError as exc:
        raise CliError(str(exc)) from exc
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()
    command = "pedestal calibrate " + " ".join(
        shlex.quote(a) for a in (
            "--generations", str(args.generations), "--popsize", str(args.popsize),
            "--seeds", str(args.seeds), "--duration", f"{args.duration:g}",
            "--seed", str(args.seed),
        )
    )
    try:
        out.write_text(result_to_toml(result, command), encoding="utf-8")
    except OSError as exc:
        raise CliError(f"argument --out: cannot write {out}: {exc.strerror}") from exc
    res = ", ".join(f"{k} {result.residuals[k]:+.3f}" for k in TARGETS)
    sys.stdout.write(
        f"fitted in {result.wall_s:.0f} s ({result.settings['evaluations']} candidates): "
        f"cost {result.cost:.4g}; residuals {res}; wrote {out}\n"
    )
    return 0

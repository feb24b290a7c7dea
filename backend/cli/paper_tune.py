"""``pedestal paper --tune``: the paper's tuning section (Fig. 12 and Table III on our plant).

Tunes PI and the feature- and full-coded FPI by differential evolution (Eq. 24) on Eq. 22,
scores them on Eq. 25 too, plots Fig. 12 and returns the report's Markdown and numbers.
The tuner and its helpers are ``pedestal tune``'s (:mod:`backend.cli.tune_cmd`).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from backend.cli import CliError
from backend.cli.tune_cmd import check_positive_int, local_pool
from pedestal_core.control import TABLE_III
from pedestal_core.simulate import prepare
from pedestal_core.trajectory import paper_exp, paper_sim
from pedestal_core.tuning import TUNING_LUT_SIZE, Coding, TuneResult, itae_breakdown, tune

FIG12_FPI_GAIN = 0.1296
"""Section 5.1: FPI reduces the simulated ITAE by 12.96 % against PI(D)."""


TUNE_CURVES = ("pi", "feature", "full")


def add_paper_arguments(p: argparse.ArgumentParser) -> None:
    """The ``--tune`` options of ``pedestal paper``."""
    p.add_argument("--tune", action="store_true",
                   help="also tune PI, feature- and full-coded FPI on Eq. 22 (Fig. 12, Table III)")
    p.add_argument("--tune-generations", type=int, default=10, metavar="N",
                   help="generations per coding (default 10; the paper ran 150)")
    p.add_argument("--tune-popsize", type=int, default=16, metavar="N",
                   help="individuals per generation (default 16)")
    p.add_argument("--tune-workers", type=int, default=1, metavar="N")
    p.add_argument("--tune-duration", type=float, default=None, metavar="S",
                   help="seconds of Eq. 22 the tuner simulates (default: --sim-duration)")


def paper_tune_section(args: argparse.Namespace, out: Path) -> tuple[str, dict[str, Any]]:
    """Tune the three codings, plot Fig. 12 and return the report's Markdown and numbers."""
    check_positive_int("--tune-generations", args.tune_generations, 1, 100_000)
    check_positive_int("--tune-popsize", args.tune_popsize, 5, 10_000)
    check_positive_int("--tune-workers", args.tune_workers, 1, 256)
    duration = args.tune_duration or args.sim_duration
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise CliError(f"argument --tune-duration: {duration} must be > 0 s")
    run = prepare(paper_sim(duration) if duration else paper_sim())
    validation = prepare(paper_exp(args.exp_duration))
    results: dict[str, TuneResult] = {}
    pool = local_pool(args.tune_workers) if args.tune_workers > 1 else None
    try:
        for name in TUNE_CURVES:
            sys.stderr.write(f"tuning {name} ...\n")
            results[name] = tune(
                run, Coding(name), generations=args.tune_generations,
                popsize=args.tune_popsize, seed=args.seed,
                workers=pool.map if pool is not None else 1,
            )
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()
    untuned = replace(TABLE_III, inference="lut", lut_size=TUNING_LUT_SIZE)
    scores = {
        "untuned_fpi": itae_breakdown(run, untuned),
        **{n: itae_breakdown(run, r.controller) for n, r in results.items()},
    }
    scores_validation = {
        "untuned_fpi": itae_breakdown(validation, untuned),
        **{n: itae_breakdown(validation, r.controller) for n, r in results.items()},
    }
    m = "measured"
    figure = plot_fig12(results, scores["untuned_fpi"][m]["total"], out / "fig12_tuning.png")
    pi = scores["pi"][m]["total"]
    pi_v = scores_validation["pi"][m]["total"]
    reduction = {k: (pi - v[m]["total"]) / pi for k, v in scores.items() if k != "pi"}
    reduction_v = {k: (pi_v - v[m]["total"]) / pi_v for k, v in scores_validation.items()
                   if k != "pi"}
    numbers = {
        "generations": args.tune_generations,
        "popsize": args.tune_popsize,
        "tuning_duration_s": run.duration_s,
        "itae": scores,
        "itae_validation": scores_validation,
        "reduction_vs_tuned_pi": reduction,
        "reduction_vs_tuned_pi_validation": reduction_v,
        "history": {n: [h["best_itae"] for h in r.history] for n, r in results.items()},
        "controllers": {n: r.controller.to_dict() for n, r in results.items()},
    }
    lines = [
        "\n## Tuning by differential evolution (Eq. 24, Fig. 12, Table III)\n",
        f"`pedestal paper --tune`: {args.tune_generations} generations of {args.tune_popsize} "
        f"individuals per coding (the paper ran 150), seed {args.seed}, on Eq. 22 for "
        f"{run.duration_s:g} s; candidates use a {TUNING_LUT_SIZE} x {TUNING_LUT_SIZE} "
        "inference table. Every coding starts from Table III's gains (full coding: with the "
        "Table II system, the untuned FPI). ITAE is the `measured` score (encoder-derived "
        "pose, as the paper scored), pitch + azimuth, deg.s^2.\n",
        f"![Fig. 12 on our plant]({figure})\n",
        "| controller | ITAE Eq. 22 | vs tuned PI | ITAE Eq. 25 (not tuned on) | vs tuned PI |",
        "|---|---:|---:|---:|---:|",
    ]
    label = {"pi": "PI (tuned)", "untuned_fpi": "FPI, untuned (Table III + Table II)",
             "feature": "FPI, feature coding", "full": "FPI, full coding"}
    for key in ("pi", "untuned_fpi", "feature", "full"):
        r = f"{-reduction[key] * 100:+.2f} %" if key != "pi" else "-"
        rv = f"{-reduction_v[key] * 100:+.2f} %" if key != "pi" else "-"
        lines.append(f"| {label[key]} | {scores[key][m]['total']:.6g} | {r} | "
                     f"{scores_validation[key][m]['total']:.6g} | {rv} |")
    lines.append(
        f"\nThe paper: FPI {-FIG12_FPI_GAIN * 100:+.2f} % against PI. Here untuned FPI "
        f"is {-reduction['untuned_fpi'] * 100:+.2f} %, feature coding "
        f"{-reduction['feature'] * 100:+.2f} %, full coding {-reduction['full'] * 100:+.2f} %"
        " (negative = lower ITAE than PI).\n"
    )
    lines += [
        "Our tuned parameters next to Table III (k_e_in = k_e, k_ec_in = k_ec, "
        "k_e_out = ku1, k_ec_out = ku2):\n",
        "| parameter | paper | feature coding | full coding | tuned PI |",
        "|---|---:|---:|---:|---:|",
    ]
    for axis in ("pitch", "azimuth"):
        for key in ("kp0", "ki0", "k_e", "k_ec", "ku1", "ku2"):
            vals = []
            for name in ("feature", "full", "pi"):
                gains = getattr(results[name].controller, axis)
                vals.append(f"{getattr(gains, key):.4g}" if name != "pi" or key in
                            ("kp0", "ki0") else "-")
            paper = getattr(getattr(TABLE_III, axis), key)
            lines.append(f"| {axis} {key} | {paper:g} | "
                         + " | ".join(vals) + " |")
    return "\n".join(lines) + "\n", numbers


def plot_fig12(results: dict[str, TuneResult], untuned: float, path: Path) -> str:
    from backend.cli.sim_report import pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    names = {"pi": "PI", "feature": "ShapeCode (feature)", "full": "ALLCodeFPI (full)"}
    for name, r in results.items():
        best = [h["best_itae"] for h in r.history]
        ax.plot(range(1, len(best) + 1), best, marker="o", ms=3, label=names[name])
    n = max(len(r.history) for r in results.values())
    ax.plot([1, n], [untuned, untuned], "k--", label="FPI (untuned)")
    ax.set_xlabel("generation")
    ax.set_ylabel("best ITAE, deg.s^2 (pitch + azimuth)")
    ax.set_title("Fig. 12 on our plant: ITAE over the generations")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name

"""`pedestal paper`'s honest comparison: the paper's controllers, tuned ones and the best with
compensation on the calibrated plant (`--plant prototype`), each over several plant seeds
with its spread, next to the paper's figures, with plots of where FPI and PI differ.

Controllers: nPCtrl, PI and FPI with Table III's values, plus every ``--compare LABEL=FILE``
(a ``pedestal tune`` result or an OuterLoopConfig JSON). The accuracy targets are checked on
the one with the lowest mean true ITAE: its measured error band at most a third of the
paper's FPI band on each axis, and its true ITAE at most 10 % of Table III PI's.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
from typing import Any

from backend.cli import CliError
from backend.cli.simulate_cmd import CONTROLLERS, PLANT_HELP, load_setup, read_controller_file
from pedestal_core.calibration import PAPER_FPI_BANDS_DEG, PAPER_PI_BANDS_DEG, TABLE_VI_ITAE
from pedestal_core.compare import (
    Comparison,
    compare_over_seeds,
    comparison_to_dict,
    window_itae,
    windows,
)
from pedestal_core.control import OuterLoopConfig
from pedestal_core.simulate import SimResult, simulate
from pedestal_core.trajectory import paper_exp

BASE_LABELS = {"none": "nPCtrl", "pi": "PI (Table III)", "fpi": "FPI (Table III)"}
FIRST_SEED = 2
"""The comparison's seeds start here: `pedestal calibrate` and the tunes in
backend/plants/prototype-tuned fitted on seeds 0 and 1, so seeds 2.. are held out for both."""
STEP_DEG = 3.0
"""The step of the step test: start at rest this far below Eq. 25's first pitch."""


def add_compare_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--plant", default="prototype", metavar="NAME|FILE",
                   help=PLANT_HELP + "; of the seed comparison (default prototype)")
    p.add_argument("--seeds", type=int, default=4, metavar="N",
                   help="plant seeds of the comparison (default 4)")
    p.add_argument("--first-seed", type=int, default=FIRST_SEED, metavar="N",
                   help=f"first of them (default {FIRST_SEED}: seeds the calibration and the "
                   "checked-in tunes never used)")
    p.add_argument("--compare", action="append", default=[], metavar="LABEL=FILE",
                   help="also compare this controller (a tune result or controller JSON)")


def _load(spec: str) -> tuple[str, OuterLoopConfig]:
    label, sep, path = spec.partition("=")
    if not sep or not label or not path:
        raise CliError(f"argument --compare: {spec!r} must be LABEL=FILE")
    return label, read_controller_file(path, "--compare")


def _fmt(s: Any, digits: int = 1) -> str:
    return f"{s.mean:,.{digits}f} [{s.low:,.{digits}f}, {s.high:,.{digits}f}]"


def compare_section(
    args: argparse.Namespace, out: Path, inference: str
) -> tuple[str, dict[str, Any], list[str]]:
    """The report's Markdown, its numbers and the plots' file names."""
    from backend.cli.sim_report import plot_windows

    if not 1 <= args.seeds <= 32:
        raise CliError(f"argument --seeds: {args.seeds} must be within [1, 32]")
    setup = load_setup(args.plant)
    controllers = {BASE_LABELS[m]: replace(c, inference=inference) for m, c in CONTROLLERS.items()}
    for spec in args.compare:
        label, c = _load(spec)
        controllers[label] = c
    traj = paper_exp(args.exp_duration)
    if not 0 <= args.first_seed <= 10_000:
        raise CliError(f"argument --first-seed: {args.first_seed} must be within [0, 10000]")
    seeds = tuple(range(args.first_seed, args.first_seed + args.seeds))
    cmp = compare_over_seeds(traj, controllers, setup, seeds)
    pi, fpi = BASE_LABELS["pi"], BASE_LABELS["fpi"]

    # where FPI and PI differ: the first seed's runs, a start-up, a reversal and a step
    seed0 = seeds[0]
    runs: dict[str, SimResult] = {}
    for label in (pi, fpi):
        runs[label] = simulate(traj, controllers[label], config=setup.sim_config(seed=seed0),
                               plant=setup.plant, speed_gains=setup.speed_gains)
        first = traj.sample_array(0.0)
        step = setup.sim_config(seed=seed0, duration_s=min(6.0, args.exp_duration),
                                start_pose_deg=(float(first[0]) - STEP_DEG, float(first[1])))
        runs[f"{label}|step"] = simulate(traj, controllers[label], config=step,
                                         plant=setup.plant, speed_gains=setup.speed_gains)
    wins = windows(args.exp_duration)
    plot_wins = {**wins, "step": (0.0, min(6.0, args.exp_duration))}
    fig = "fpi_vs_pi_windows.png"
    plot_windows(runs, plot_wins, out / fig,
                 title=f"Eq. 25 on the {args.plant} plant, seed {seed0}: measured pitch error, "
                 "PI against FPI (Table III)")
    fig_true = "fpi_vs_pi_windows_true.png"
    plot_windows(runs, plot_wins, out / fig_true, column="pitch_error_true_deg",
                 title=f"Eq. 25 on the {args.plant} plant, seed {seed0}: true pitch error")
    window_rows = []
    for name, (t0, t1) in plot_wins.items():
        key = (lambda lbl: f"{lbl}|step") if name == "step" else (lambda lbl: lbl)
        a = window_itae(runs[key(pi)], t0, t1)
        b = window_itae(runs[key(fpi)], t0, t1)
        window_rows.append((name, t0, t1, a, b))

    lines = [
        f"\n## Controllers compared over {len(seeds)} plant seeds ({args.plant} plant)\n",
        f"Eq. 25 for {args.exp_duration:g} s on `--plant {args.plant}`, seeds "
        f"{', '.join(map(str, seeds))}; every figure is the mean over the seeds with "
        "[min, max]. `measured` is the encoder-derived pose (the paper's), `true` the pose "
        "behind the tooth gap. ITAE pitch + azimuth, deg.s^2; band widths in deg.\n",
        "| controller | measured ITAE | / PI | measured pitch width | measured azimuth width "
        "| true ITAE | true pitch width | true azimuth width |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    pi_m = cmp[pi]["measured"]["itae_total"].mean
    for label, poses in cmp.items():
        m, t = poses["measured"], poses["true"]
        lines.append(
            f"| {label} | {_fmt(m['itae_total'])} | {m['itae_total'].mean / pi_m:.3f} | "
            f"{_fmt(m['pitch_width_deg'], 2)} | {_fmt(m['azimuth_width_deg'], 2)} | "
            f"{_fmt(t['itae_total'])} | {_fmt(t['pitch_width_deg'], 2)} | "
            f"{_fmt(t['azimuth_width_deg'], 2)} |"
        )
    pw = PAPER_PI_BANDS_DEG
    fw = PAPER_FPI_BANDS_DEG
    lines += [
        f"| paper, prototype: nPCtrl | {TABLE_VI_ITAE['none']:,.0f} | "
        f"{TABLE_VI_ITAE['none'] / TABLE_VI_ITAE['pi']:.3f} | - | - | - | - | - |",
        f"| paper, prototype: PI | {TABLE_VI_ITAE['pi']:,.0f} | 1.000 | "
        f"{pw['pitch'][1] - pw['pitch'][0]:.2f} | {pw['azimuth'][1] - pw['azimuth'][0]:.2f} "
        "| - | - | - |",
        f"| paper, prototype: FPI | {TABLE_VI_ITAE['fpi']:,.0f} | "
        f"{TABLE_VI_ITAE['fpi'] / TABLE_VI_ITAE['pi']:.3f} | "
        f"{fw['pitch'][1] - fw['pitch'][0]:.2f} | {fw['azimuth'][1] - fw['azimuth'][0]:.2f} "
        "| - | - | - |",
        "",
    ]
    f_m = cmp[fpi]["measured"]["itae_total"]
    p_m = cmp[pi]["measured"]["itae_total"]
    gain = 1.0 - f_m.mean / p_m.mean
    overlap = f_m.low <= p_m.high and p_m.low <= f_m.high
    paper_gain = 1.0 - TABLE_VI_ITAE["fpi"] / TABLE_VI_ITAE["pi"]
    lines.append(
        f"- FPI (Table III) against PI, measured ITAE: paper {100 * paper_gain:.1f} % lower, "
        f"ours {100 * gain:+.1f} % (mean over the seeds; the seeds' ranges "
        f"{'overlap' if overlap else 'do not overlap'}): "
        f"{'FPI wins' if gain > 0.05 and not overlap else 'FPI does not win here'}."
    )
    best = min(cmp, key=lambda lbl: cmp[lbl]["true"]["itae_total"].mean)
    b_m, b_t = cmp[best]["measured"], cmp[best]["true"]
    pi_true = cmp[pi]["true"]["itae_total"].mean
    target_p = (fw["pitch"][1] - fw["pitch"][0]) / 3
    target_a = (fw["azimuth"][1] - fw["azimuth"][0]) / 3
    checks = {
        "measured pitch width <= 1/3 of the paper's FPI band": (
            b_m["pitch_width_deg"].mean, target_p),
        "measured azimuth width <= 1/3 of the paper's FPI band": (
            b_m["azimuth_width_deg"].mean, target_a),
        "true ITAE <= 10 % of Table III PI's": (b_t["itae_total"].mean, 0.1 * pi_true),
    }
    lines.append(f"- Lowest mean true ITAE: **{best}**. Accuracy targets (mean over the seeds):")
    for name, (value, limit) in checks.items():
        lines.append(f"  - {name}: {value:,.3f} against {limit:,.3f}: "
                     f"{'met' if value <= limit else 'not met'}")
    lines += [
        "",
        f"Where PI and FPI (Table III) differ on seed {seed0}: `sum t |e| dt` of pitch + azimuth "
        "(measured) in each window, and the enlarged errors below (the step: start at rest "
        f"{STEP_DEG:g} deg below Eq. 25's first pitch).\n",
        "| window | t (s) | PI | FPI | FPI - PI |",
        "|---|---|---:|---:|---:|",
    ]
    for name, t0, t1, a, b in window_rows:
        lines.append(f"| {name} | {t0:.2f}-{t1:.2f} | {a:,.2f} | {b:,.2f} | {b - a:+,.2f} |")
    lines += ["", f"![PI and FPI where they differ]({fig})\n", f"![true pose]({fig_true})\n"]
    numbers = {
        "plant": args.plant,
        "seeds": list(seeds),
        "duration_s": args.exp_duration,
        "controllers": comparison_to_dict(cmp),
        "best": best,
        "targets": {k: {"value": v, "limit": lim, "met": v <= lim}
                    for k, (v, lim) in checks.items()},
        "windows": [{"window": n, "t0_s": t0, "t1_s": t1, "pi": a, "fpi": b}
                    for n, t0, t1, a, b in window_rows],
    }
    return "\n".join(lines) + "\n", numbers, [fig, fig_true]


__all__ = ["Comparison", "add_compare_arguments", "compare_section"]

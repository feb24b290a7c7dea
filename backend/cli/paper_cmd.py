"""``pedestal paper``: the paper's comparisons (section 5) rerun on our simulated plant.

Runs nPCtrl, PI and FPI on Eq. 22 (the paper's simulation, Figs. 15-18) and on Eq. 25 (its
prototype experiment, Figs. 20-23, Table VI), plus two plant variants that probe what the
prototype may have had, and writes ``report.md`` with PNG plots next to the paper's numbers.
Then the honest comparison of :mod:`backend.cli.paper_compare`: on the calibrated plant
(``--plant prototype``), over ``--seeds`` plant seeds, with tuned controllers (``--compare``).
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from backend.cli import CliError
from backend.cli.paper_compare import add_compare_arguments, compare_section
from backend.cli.paper_tune import FIG12_FPI_GAIN, add_paper_arguments, paper_tune_section
from backend.cli.simulate_cmd import CONTROLLERS
from pedestal_core.control import OuterLoopConfig
from pedestal_core.plant import DEFAULT_PLANT, PlantParams, slider_speed_capacity_deg_s
from pedestal_core.simulate import SimConfig, SimResult, simulate
from pedestal_core.trajectory import PAPER_EXP_DURATION_S, paper_exp, paper_sim

TABLE_VI = {"none": 33339.0, "pi": 13665.0, "fpi": 10783.0}
"""Paper Table VI: ITAE on the prototype, Eq. 25 (units and duration not given)."""
QUOTED_BANDS = {
    "pi": {"pitch": (-1.5, 1.3), "azimuth": (-0.7, 0.8)},
    "fpi": {"pitch": (-1.4, 1.1), "azimuth": (-0.7, 0.7)},
}
"""Error ranges quoted in section 5.2 for the prototype on Eq. 25, degrees."""
LABEL = {"none": "nPCtrl", "pi": "PI", "fpi": "FPI"}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("paper", help="rerun the paper's comparisons and write a report")
    p.add_argument(
        "--out",
        default="paper-report",
        metavar="DIR",
        help="directory for report.md and the PNG plots (default paper-report)",
    )
    p.add_argument(
        "--inference",
        choices=("exact", "lut"),
        default="lut",
        help="fuzzy inference of FPI (default lut)",
    )
    p.add_argument("--seed", type=int, default=0, metavar="N")
    p.add_argument(
        "--exp-duration",
        type=float,
        default=PAPER_EXP_DURATION_S,
        metavar="S",
        help=f"seconds of Eq. 25 (default {PAPER_EXP_DURATION_S:g}; the paper does not say)",
    )
    p.add_argument(
        "--sim-duration",
        type=float,
        default=None,
        metavar="S",
        help="seconds of Eq. 22 (default 210)",
    )
    p.add_argument("--json", action="store_true", help="print the numbers as JSON too")
    add_paper_arguments(p)  # --tune: Fig. 12 and Table III (backend/cli/paper_tune.py)
    add_compare_arguments(p)  # --plant, --seeds, --compare (backend/cli/paper_compare.py)
    p.set_defaults(func=_run)


def _controllers(inference: str) -> dict[str, OuterLoopConfig]:
    return {mode: replace(c, inference=inference) for mode, c in CONTROLLERS.items()}


def _runs(
    trajectory: Any, controllers: dict[str, OuterLoopConfig], plant: PlantParams, seed: int
) -> dict[str, SimResult]:
    return {
        mode: simulate(trajectory, c, plant=plant, config=SimConfig(seed=seed))
        for mode, c in controllers.items()
    }


def variants() -> dict[str, PlantParams]:
    """Plant variants of the report's sensitivity table."""
    p = DEFAULT_PLANT
    return {
        "ours (defaults)": p,
        "encoder on the output shaft, 18 counts/rev": replace(
            p, motor=replace(p.motor, encoder_on_output_shaft=True, encoder_quadrature=1.0)
        ),
        "backlash 1.0 deg on the rail": replace(
            p, drive_train=replace(p.drive_train, backlash_rail_deg=1.0)
        ),
    }


def _total(r: SimResult, pose: str = "measured") -> float:
    """Pitch + azimuth ITAE of one score (``measured``: the paper's, Table VI)."""
    return r.scores.total_itae(pose)


def _mitae(r: SimResult, axis: str) -> float:
    return r.scores.itae("measured", axis)


def _mband(r: SimResult, axis: str) -> str:
    return _band(r.scores.band_deg("measured", axis))


def _growth(r: SimResult) -> float:
    """Mean pitch error of the last quarter minus that of the first quarter, deg."""
    e = r.pitch_error_deg
    n = len(e)
    return float(np.mean(e[-n // 4 :]) - np.mean(e[: n // 4]))


def _band(b: tuple[float, float]) -> str:
    return f"[{b[0]:+.2f}, {b[1]:+.2f}]"


def _run(args: argparse.Namespace) -> int:
    from backend.cli.sim_report import EXP_FIGURES, SIM_FIGURES, plot_figures

    for flag, value in (
        ("--exp-duration", args.exp_duration),
        ("--sim-duration", args.sim_duration),
    ):
        if value is not None and not (0.0 < value <= 3600.0):
            raise CliError(f"argument {flag}: {value} must lie in (0, 3600] s")
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CliError(f"argument --out: cannot create {out}: {exc.strerror}") from exc
    start = time.perf_counter()
    controllers = _controllers(args.inference)
    sim_traj = paper_sim(args.sim_duration) if args.sim_duration else paper_sim()
    exp_traj = paper_exp(args.exp_duration)
    sim = _runs(sim_traj, controllers, DEFAULT_PLANT, args.seed)
    exp = _runs(exp_traj, controllers, DEFAULT_PLANT, args.seed)
    sens = {
        name: _runs(exp_traj, {m: controllers[m] for m in ("pi", "fpi")}, plant, args.seed)
        for name, plant in variants().items()
    }
    figures = plot_figures({m: sim[m] for m in ("pi", "fpi")}, SIM_FIGURES, out)
    figures += plot_figures(exp, EXP_FIGURES, out)
    compare_md, compare_numbers, compare_figures = compare_section(args, out, args.inference)
    wall = time.perf_counter() - start
    report = render(sim, exp, sens, figures, args, wall) + compare_md
    figures += compare_figures
    numbers = summary(sim, exp, sens)
    numbers["comparison"] = compare_numbers
    if args.tune:
        tune_md, numbers["tune"] = paper_tune_section(args, out)
        report += tune_md
    (out / "report.md").write_text(report, encoding="utf-8")
    (out / "results.json").write_text(json.dumps(numbers, indent=2), encoding="utf-8")
    if args.json:
        print(json.dumps(numbers))
    else:
        print(f"wrote {out / 'report.md'} and {len(figures)} plots in {wall:.1f} s")
    return 0


def summary(
    sim: dict[str, SimResult], exp: dict[str, SimResult], sens: dict[str, dict[str, SimResult]]
) -> dict[str, Any]:
    def one(r: SimResult) -> dict[str, Any]:
        s = r.summary()
        s["pitch_error_growth_deg"] = _growth(r)
        return s

    return {
        "eq22": {m: one(r) for m, r in sim.items()},
        "eq25": {m: one(r) for m, r in exp.items()},
        "sensitivity_eq25": {v: {m: one(r) for m, r in runs.items()} for v, runs in sens.items()},
        "paper": {"table_vi": TABLE_VI, "quoted_bands_deg": QUOTED_BANDS},
    }


def render(
    sim: dict[str, SimResult],
    exp: dict[str, SimResult],
    sens: dict[str, dict[str, SimResult]],
    figures: list[str],
    args: argparse.Namespace,
    wall_s: float,
) -> str:
    """The Markdown report; every statement of agreement is computed from the runs."""
    lines: list[str] = []
    add = lines.append
    exp_s = exp["pi"].sim_s
    sim_s = sim["pi"].sim_s
    add("# The paper's comparisons on our simulated pedestal\n")
    add(
        f"Generated by `pedestal paper` in {wall_s:.1f} s (seed {args.seed}, FPI inference "
        f"`{args.inference}`, controller 200 Hz, plant 1 kHz). Plant: `pedestal_core.plant` "
        f"defaults (JGA25 gear motors after Table V, ratio 1:78, 8 mm pinion, slider capacity "
        f"{slider_speed_capacity_deg_s():.1f} deg/s, friction, 0.2 deg backlash, weight load, "
        "12 V, 72-count motor-shaft encoder). Controllers: nPCtrl = speed loops only; PI = "
        "Table III's Kp0/Ki0; FPI = Table III with the Table II rule base. Two scores: "
        "`measured` = desired - encoder-derived attitude (Eq. 10 on the motor encoders, what "
        "the prototype could see, section 4.1), `true` = desired - the attitude behind the "
        "tooth gap (simulation only). Table VI and the quoted error ranges are compared with "
        "`measured`, as the paper measured them. ITAE (Eq. 23) in deg.s^2.\n"
    )

    add(f"## Eq. 25 (prototype experiment, {exp_s:g} s) against Table VI\n")
    add(
        "The paper gives neither the duration of the experiment nor the units of Table VI, so "
        "only ratios can be compared; ours is pitch + azimuth.\n"
    )
    add(
        "| controller | paper ITAE | paper / PI | measured pitch | measured azimuth "
        "| measured total | measured / PI | true total | true / PI |"
    )
    add("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for m in ("none", "pi", "fpi"):
        r = exp[m]
        add(
            f"| {LABEL[m]} | {TABLE_VI[m]:,.0f} | {TABLE_VI[m] / TABLE_VI['pi']:.2f} | "
            f"{_mitae(r, 'pitch'):.1f} | {_mitae(r, 'azimuth'):.1f} | {_total(r):.1f} | "
            f"{_total(r) / _total(exp['pi']):.2f} | {_total(r, 'true'):.1f} | "
            f"{_total(r, 'true') / _total(exp['pi'], 'true'):.2f} |"
        )
    add("")
    add("| controller | axis | paper's range (deg) | ours (deg) |")
    add("|---|---|---|---|")
    for m in ("none", "pi", "fpi"):
        for axis in ("pitch", "azimuth"):
            band = exp[m].scores.band_deg("measured", axis)
            quoted = _band(QUOTED_BANDS[m][axis]) if m in QUOTED_BANDS else "not quoted"
            add(f"| {LABEL[m]} | {axis} | {quoted} | {_band(band)} |")
    add("")

    add(f"## Eq. 22 (the paper's simulation, {sim_s:g} s)\n")
    add("| controller | ITAE pitch | ITAE azimuth | pitch band (deg) | azimuth band (deg) |")
    add("|---|---:|---:|---|---|")
    for m in ("none", "pi", "fpi"):
        r = sim[m]
        add(
            f"| {LABEL[m]} | {_mitae(r, 'pitch'):.1f} | {_mitae(r, 'azimuth'):.1f} | "
            f"{_mband(r, 'pitch')} | {_mband(r, 'azimuth')} |"
        )
    add("")

    add("## Where we agree with the paper and where we do not\n")
    g_none, g_pi = _growth(exp["none"]), _growth(exp["pi"])
    add(
        f"- nPCtrl accumulates pitch error on Eq. 25 (paper: yes). Ours: the mean pitch error "
        f"grows by {g_none:+.2f} deg from the first to the last quarter of the run: "
        f"{'agrees' if g_none > 0.5 else 'does not agree'}."
    )
    add(
        f"- PI removes the accumulated pitch error (paper: yes). Ours: growth {g_pi:+.3f} deg: "
        f"{'agrees' if abs(g_pi) < 0.25 else 'does not agree'}."
    )
    ratio_none = _total(exp["none"]) / _total(exp["pi"])
    add(
        f"- nPCtrl / PI ITAE: paper {TABLE_VI['none'] / TABLE_VI['pi']:.2f}, ours "
        f"{ratio_none:.1f}: {'same order' if 1.0 < ratio_none < 10.0 else 'does not agree'} "
        "(ours drifts further because nothing on our plant stops the drift; ITAE weights late "
        "error by t)."
    )
    gain_exp = 1.0 - _total(exp["fpi"]) / _total(exp["pi"])
    paper_gain = 1.0 - TABLE_VI["fpi"] / TABLE_VI["pi"]
    add(
        f"- FPI beats PI on Eq. 25: paper {100 * paper_gain:.1f} % lower ITAE, ours "
        f"{100 * gain_exp:+.1f} %: "
        f"{'agrees' if gain_exp > 0.05 else 'does not agree (FPI and PI are practically equal)'}."
    )
    gain_sim = 1.0 - _total(sim["fpi"]) / _total(sim["pi"])
    add(
        f"- FPI beats PI on Eq. 22: paper {100 * FIG12_FPI_GAIN:.2f} % (Fig. 12), ours "
        f"{100 * gain_sim:+.1f} %: "
        f"{'agrees' if gain_sim > 0.05 else 'does not agree (FPI and PI are practically equal)'}."
    )
    pi_width = np.ptp(exp["pi"].scores.band_deg("measured", "pitch"))
    paper_width = QUOTED_BANDS["pi"]["pitch"][1] - QUOTED_BANDS["pi"]["pitch"][0]
    add(
        f"- Error ranges on Eq. 25: the paper's PI pitch range is {paper_width:.1f} deg wide, "
        f"ours {pi_width:.2f} deg: ours is {paper_width / max(pi_width, 1e-9):.0f} times "
        "narrower. Our dominant remaining error is the tooth gap (see the variants below); "
        "the prototype evidently had more (coarser feedback, more backlash, or compliance "
        "we do not model)."
    )
    az_same = abs(_mitae(sim["fpi"], "azimuth") / _mitae(sim["pi"], "azimuth") - 1.0)
    add(
        f"- Azimuth under FPI and PI is almost the same in simulation (paper, section 5.1): "
        f"ours differ by {100 * az_same:.1f} %: {'agrees' if az_same < 0.05 else 'differs'}."
    )
    add(
        "- Why FPI adds little here: with Table III's k_e = 1.06 and k_ec = 0.001 (pitch), "
        "our errors (tenths of a degree) stay near the centre of the universe, where "
        "Table II's rule base gives dKp and dKi near zero, so FPI acts as the PI of Table "
        "III's Kp0/Ki0. Errors large enough to move the fuzzy gains (above about 0.3 deg) "
        "drive Kp0 e = 35 e deg/s into the outer loop's rate limit, where PI and FPI give the "
        "same output. The paper tuned Table III on its Simulink plant, which is not "
        "published; the tuner (`pedestal tune`) can retune on ours.\n"
    )

    add("## Sensitivity: what the prototype may have had (Eq. 25)\n")
    add("| plant | controller | ITAE total | pitch band (deg) | azimuth band (deg) |")
    add("|---|---|---:|---|---|")
    for name, runs in sens.items():
        for m, r in runs.items():
            add(
                f"| {name} | {LABEL[m]} | {_total(r):.1f} | {_mband(r, 'pitch')} | "
                f"{_mband(r, 'azimuth')} |"
            )
    add("")
    quoted_deg = QUOTED_BANDS["pi"]["pitch"][1] - QUOTED_BANDS["pi"]["pitch"][0]
    for name, runs in sens.items():
        width = float(np.ptp(runs["pi"].scores.band_deg("measured", "pitch")))
        add(
            f"- {name}: PI pitch error range {width:.2f} deg wide, {width / quoted_deg:.0%} of the "
            f"paper's {quoted_deg:.1f} deg."
        )
    add("")

    add("## Figures\n")
    add(
        "Eq. 22, PI and FPI (the paper's Figs. 15-18), and Eq. 25, nPCtrl, PI and FPI (Figs. "
        "20-23); the right panel enlarges the first 10 s as the paper does.\n"
    )
    for name in figures:
        add(f"![{name}]({name})\n")
    return "\n".join(lines) + "\n"

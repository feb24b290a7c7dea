"""Files from simulation results: CSV tables, PNG plots and the Markdown report of ``pedestal
paper`` (the paper's Figs. 15-18 and 20-23 and Table VI, next to ours).

Plots use matplotlib's Agg backend (no screen needed), loaded by the first plot
(:func:`pyplot`): matplotlib costs 0.4-0.7 s of CPU to import, which a run that writes only
JSON or CSV does not need.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import numpy as np

from pedestal_core.simulate import COLUMNS, SimResult

LABELS = {"none": "nPCtrl", "pi": "PI", "fpi": "FPI"}
COLOURS = {"none": "tab:gray", "pi": "tab:blue", "fpi": "tab:red"}
STYLES = {"none": "-", "pi": "-", "fpi": "--"}
"""FPI dashed, so that it stays visible where it lies on top of PI."""


def pyplot() -> ModuleType:
    """``matplotlib.pyplot`` on the Agg backend (imported at the first call)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_csv(result: SimResult, path: str | Path) -> None:
    """One row per controller tick, the columns of :data:`pedestal_core.simulate.COLUMNS`."""
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(COLUMNS)
        for row in result.table:
            writer.writerow([f"{v:.9g}" for v in row])


def plot_result(result: SimResult, path: str | Path) -> None:
    """Four panels: pitch and azimuth (desired, measured and true), and their errors (measured
    solid, true dotted)."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    t = result.t_s
    for col, axis in enumerate(("pitch", "azimuth")):
        ax = axes[0, col]
        ax.plot(t, result.column(f"{axis}_ref_deg"), "k--", lw=1, label="desired")
        ax.plot(
            t,
            result.column(f"{axis}_deg"),
            color=COLOURS[result.controller_mode],
            lw=1,
            label=LABELS[result.controller_mode],
        )
        ax.set_ylabel(f"{axis} (deg)")
        ax.legend(loc="best", fontsize=8)
        ax.grid(alpha=0.3)
        ax = axes[1, col]
        colour = COLOURS[result.controller_mode]
        ax.plot(t, result.column(f"{axis}_error_deg"), color=colour, lw=1, label="measured")
        ax.plot(t, result.column(f"{axis}_error_true_deg"), ":", color=colour, lw=1, label="true")
        ax.legend(loc="best", fontsize=8)
        ax.set_ylabel(f"{axis} error (deg)")
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3)
    sc = result.scores
    fig.suptitle(
        f"{result.trajectory_name}, {LABELS[result.controller_mode]}: ITAE measured pitch "
        f"{sc.itae('measured', 'pitch'):.4g}, azimuth {sc.itae('measured', 'azimuth'):.4g}; "
        f"true {sc.itae('true', 'pitch'):.4g}, {sc.itae('true', 'azimuth'):.4g} deg.s^2"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_comparison(
    results: Mapping[str, SimResult],
    column: str,
    path: str | Path,
    *,
    title: str,
    reference: str | None = None,
    zoom_s: tuple[float, float] = (0.0, 10.0),
) -> None:
    """One quantity of several runs on one axis (like Figs. 15-18, 20-23), with the first
    seconds enlarged in a second panel as the paper does."""
    plt = pyplot()
    fig, (ax, zoom) = plt.subplots(1, 2, figsize=(12, 4.2), gridspec_kw={"width_ratios": [3, 1.4]})
    for target in (ax, zoom):
        if reference is not None:
            first = next(iter(results.values()))
            target.plot(first.t_s, first.column(reference), "k--", lw=1.2, label="desired")
        for mode, r in results.items():
            target.plot(
                r.t_s,
                r.column(column),
                STYLES.get(mode, "-"),
                color=COLOURS.get(mode),
                lw=1,
                label=LABELS.get(mode, mode),
            )
        target.grid(alpha=0.3)
        target.set_xlabel("t (s)")
    unit = "deg"
    ax.set_ylabel(f"{column.removesuffix('_deg').replace('_', ' ')} ({unit})")
    ax.legend(loc="best", fontsize=8)
    lo, hi = zoom_s
    zoom.set_xlim(lo, hi)
    first = next(iter(results.values()))
    mask = (first.t_s >= lo) & (first.t_s <= hi)
    values = [r.column(column)[mask] for r in results.values()]
    if reference is not None:
        values.append(first.column(reference)[mask])
    vmin = min(float(np.min(v)) for v in values)
    vmax = max(float(np.max(v)) for v in values)
    pad = 0.05 * (vmax - vmin) + 1e-3
    zoom.set_ylim(vmin - pad, vmax + pad)
    zoom.set_title(f"{lo:g}-{hi:g} s enlarged", fontsize=9)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


@dataclass(frozen=True, slots=True)
class PaperFigure:
    """One of the paper's figures and what we plot in its place."""

    number: int
    title: str
    column: str
    reference: str | None


SIM_FIGURES: Sequence[PaperFigure] = (
    PaperFigure(15, "Antenna pitch simulation trajectory (Eq. 22)", "pitch_deg", "pitch_ref_deg"),
    PaperFigure(
        16, "Antenna azimuth simulation trajectory (Eq. 22)", "azimuth_deg", "azimuth_ref_deg"
    ),
    PaperFigure(17, "Pitch error curve (Eq. 22)", "pitch_error_deg", None),
    PaperFigure(18, "Azimuth error curve (Eq. 22)", "azimuth_error_deg", None),
)
EXP_FIGURES: Sequence[PaperFigure] = (
    PaperFigure(20, "Pitch in operation (Eq. 25)", "pitch_deg", "pitch_ref_deg"),
    PaperFigure(21, "Azimuth in operation (Eq. 25)", "azimuth_deg", "azimuth_ref_deg"),
    PaperFigure(22, "Pitch error in operation (Eq. 25)", "pitch_error_deg", None),
    PaperFigure(23, "Azimuth error in operation (Eq. 25)", "azimuth_error_deg", None),
)


def plot_figures(
    results: Mapping[str, SimResult], figures: Sequence[PaperFigure], out_dir: Path
) -> list[str]:
    """Write one PNG per figure; returns the file names."""
    names = []
    for fig in figures:
        name = f"fig{fig.number}_{fig.column.removesuffix('_deg')}.png"
        plot_comparison(
            results,
            fig.column,
            out_dir / name,
            title=f"Fig. {fig.number} (ours): {fig.title}",
            reference=fig.reference,
        )
        names.append(name)
    return names


def plot_windows(
    results: Mapping[str, SimResult],
    windows: Mapping[str, tuple[float, float]],
    path: str | Path,
    *,
    title: str,
    column: str = "pitch_error_deg",
) -> None:
    """One panel per time window (start-up, a reversal, a step ...), one line per run: where
    controllers differ, enlarged. ``results`` keys are labels; a window may name its own runs
    as ``{window: (t0, t1)}`` with results keyed ``"label|window"`` (e.g. a step run)."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(windows), figsize=(4.6 * len(windows), 3.8), squeeze=False)
    palette = ("tab:blue", "tab:red", "tab:green", "tab:purple", "tab:orange", "tab:gray")
    for ax, (name, (lo, hi)) in zip(axes[0], windows.items(), strict=True):
        own = {k.split("|")[0]: r for k, r in results.items() if k.endswith(f"|{name}")}
        runs = own or {k: r for k, r in results.items() if "|" not in k}
        for j, (label, r) in enumerate(runs.items()):
            mask = (r.t_s >= lo) & (r.t_s <= hi)
            ax.plot(r.t_s[mask], r.column(column)[mask], "--" if j % 2 else "-",
                    color=palette[j % len(palette)], lw=1, label=label)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel(f"{column.removesuffix('_deg').replace('_', ' ')} (deg)")
    axes[0, 0].legend(loc="best", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

"""One FPI fuzzy evaluation (both outputs), exact and lookup table, against scikit-fuzzy.

The baseline is scikit-fuzzy's ControlSystemSimulation computing the same Table II system
(same Gaussian input sets, same triangles, min/min/max, centroid) in the same run, on
6001-point universes (then within about 1e-6 of the exact centroid, like ours; 601 points is
shown too, within about 1e-4); our
figures are measured inside a compiled loop, as the simulator calls them, on random inputs
over the universe (the worst case for branch prediction) and on a smooth sweep (what the
simulator's slowly varying errors give). Targets: exact inference at least 1000 x faster than
scikit-fuzzy and under 5 us per call; the exact centroid (one call, both outputs)
at most 0.3 us.
"""

from __future__ import annotations

import time

import numba
import numpy as np

from benchmarks.timing import best_of, row
from pedestal_core.control import TABLE_III, fpi_step
from pedestal_core.fuzzy import SET_NAMES_7, FuzzySystem, table_ii_system
from pedestal_core.fuzzy.kernels import fis_eval

N_LOOP = 200_000
N_SKFUZZY = 30


@numba.njit(cache=True)
def _loop_eval(fis: np.ndarray, xs: np.ndarray) -> float:
    acc = 0.0
    for i in range(xs.shape[0]):
        a, b = fis_eval(fis, xs[i, 0], xs[i, 1])
        acc += a + b
    return acc


@numba.njit(cache=True)
def _loop_fpi(fis: np.ndarray, errors: np.ndarray, k_e: float, k_ec: float) -> float:
    state = np.zeros(3)
    acc = 0.0
    for i in range(errors.shape[0]):
        acc += fpi_step(state, errors[i], fis, 35.5, 87.1, k_e, k_ec, 11.49, 11.46, 0.001, 10.0)
    return acc


def _skfuzzy_system(fs: FuzzySystem, points: int):  # noqa: ANN202 - scikit-fuzzy has no hints
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl

    universe = np.linspace(fs.universe[0], fs.universe[1], points)
    e = ctrl.Antecedent(universe, "e")
    ec = ctrl.Antecedent(universe, "ec")
    dkp = ctrl.Consequent(universe, "dkp", defuzzify_method="centroid")
    dki = ctrl.Consequent(universe, "dki", defuzzify_method="centroid")
    for var, v in ((e, 0), (ec, 1)):
        for s, name in enumerate(SET_NAMES_7):
            c, sg = fs.input_sets[v, s]
            var[name] = fuzz.gaussmf(universe, c, sg)
    for var, o in ((dkp, 0), (dki, 1)):
        for s, name in enumerate(SET_NAMES_7):
            var[name] = fuzz.trimf(universe, list(fs.output_sets[o, s]))
    rules = []
    for i_ec in range(7):
        for i_e in range(7):
            ante = e[SET_NAMES_7[i_e]] & ec[SET_NAMES_7[i_ec]]
            cons = (
                dkp[SET_NAMES_7[fs.rules[0, i_ec, i_e]]],
                dki[SET_NAMES_7[fs.rules[1, i_ec, i_e]]],
            )
            rules.append(ctrl.Rule(ante, cons))
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))


def run() -> None:
    fs = table_ii_system()
    rng = np.random.default_rng(5)
    xs = rng.uniform(-3, 3, (N_LOOP, 2))
    exact, lut = fs.pack("exact"), fs.pack("lut")
    _loop_eval(exact, xs[:10])
    _loop_eval(lut, xs[:10])

    pts = xs[:N_SKFUZZY]

    def skf(points: int) -> tuple[float, float]:
        sim = _skfuzzy_system(fs, points)
        worst = 0.0

        def once() -> None:
            nonlocal worst
            for x_e, x_ec in pts:
                sim.input["e"] = x_e
                sim.input["ec"] = x_ec
                sim.compute()
                ref = fis_eval(exact, x_e, x_ec)
                worst = max(
                    worst, abs(sim.output["dkp"] - ref[0]), abs(sim.output["dki"] - ref[1])
                )

        wall = best_of(once, repeat=2) / N_SKFUZZY  # the first round also builds its caches
        c0 = time.process_time()
        once()
        cpu_skf[points] = (time.process_time() - c0) / N_SKFUZZY
        return wall, worst

    cpu_skf: dict[int, float] = {}
    t_skf, worst = skf(6001)
    t_skf601, worst601 = skf(601)
    t_exact = best_of(lambda: _loop_eval(exact, xs), repeat=3) / N_LOOP
    sweep = np.stack([np.sin(np.arange(N_LOOP) * 1e-3) * 2.5,
                      np.cos(np.arange(N_LOOP) * 7e-4) * 2.5], axis=1)
    t_sweep = best_of(lambda: _loop_eval(exact, sweep), repeat=3) / N_LOOP
    t_lut = best_of(lambda: _loop_eval(lut, xs), repeat=3) / N_LOOP
    errors = np.sin(np.arange(N_LOOP) * 1e-3) * 2.0
    p = TABLE_III.pitch
    _loop_fpi(exact, errors[:10], p.k_e, p.k_ec)
    t_fpi = best_of(lambda: _loop_fpi(exact, errors, p.k_e, p.k_ec), repeat=3) / N_LOOP
    cpu = {}
    for name, fis, inputs in (("exact", exact, xs), ("exact_sweep", exact, sweep),
                              ("lut", lut, xs)):
        c0 = time.process_time()
        _loop_eval(fis, inputs)
        cpu[name] = (time.process_time() - c0) / N_LOOP
    t_py = best_of(lambda: [fis_eval(exact, a, b) for a, b in xs[:2000]], repeat=3) / 2000

    row("scikit-fuzzy, 6001-point universes (baseline)", t_skf * 1e6, "us/call")
    row("scikit-fuzzy, 601-point universes", t_skf601 * 1e6, "us/call", t_skf * 1e6)
    row("exact centroid, compiled loop", t_exact * 1e6, "us/call", t_skf * 1e6)
    row("exact centroid, compiled loop, smooth sweep", t_sweep * 1e6, "us/call", t_skf * 1e6)
    row("lookup table 241 x 241 bilinear, compiled loop", t_lut * 1e6, "us/call", t_skf * 1e6)
    row("fpi_step (exact inference + PI), compiled loop", t_fpi * 1e6, "us/call", t_skf * 1e6)
    row("exact centroid, one call from Python", t_py * 1e6, "us/call", t_skf * 1e6)
    base_cpu = cpu_skf[6001] * 1e6
    row("CPU time: scikit-fuzzy, 6001 points (baseline)", base_cpu, "us/call")
    row("CPU time: exact centroid, compiled loop", cpu["exact"] * 1e6, "us/call", base_cpu)
    row("CPU time: exact centroid, smooth sweep", cpu["exact_sweep"] * 1e6, "us/call", base_cpu)
    row("CPU time: lookup table, compiled loop", cpu["lut"] * 1e6, "us/call", base_cpu)
    print(f"   scikit-fuzzy vs exact, largest difference: {worst:.1e} (6001 points), "
          f"{worst601:.1e} (601 points)")
    print(f"   ratio exact vs scikit-fuzzy 601 points: x{t_skf601 / t_exact:,.0f}")
    print(f"   exact centroid, CPU: {cpu['exact'] * 1e6:.3f} us random, "
          f"{cpu['exact_sweep'] * 1e6:.3f} us sweep (target 0.3 us)")

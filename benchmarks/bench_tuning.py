"""Cost of the issue-18 tune: 150 generations x population 32 x 4 plant seeds on paper-sim
(Eq. 22, 210 s) with exact fuzzy inference, feature coding, objective the mean over the seeds.

A whole run is 19,200 closed-loop simulations, too long to run inside ``make bench`` on a
shared machine, so the benchmark measures candidates of a real initial population (each
candidate = 4 simulations, one per seed) serially and on 2 local processes, as
`pedestal tune --workers 2 --seeds 4 --inference exact` does, and projects the run from the
measured per-simulation cost. Target (issue 18): under 5 minutes on this 2-core machine.
"""

from __future__ import annotations

import multiprocessing
import time

from benchmarks.timing import best_of, row
from pedestal_core.simulate import SimConfig, prepare
from pedestal_core.trajectory import paper_sim
from pedestal_core.tuning import Coding, Objective, initial_population

POPSIZE = 32
GENERATIONS = 150
SEEDS = 4
MEASURED = 8
"""Candidates timed (of the population of 32): 8 x 4 = 32 simulations of 210 s."""
TARGET_MIN = 5.0


def run() -> None:
    coding = Coding("feature", inference="exact")
    runs = tuple(prepare(paper_sim(), config=SimConfig(seed=s)) for s in range(SEEDS))
    objective = Objective(coding, runs)
    population = list(initial_population(coding, POPSIZE, seed=0))[:MEASURED]
    objective(population[0])  # load the compiled loop

    cpu0 = time.process_time()
    t_serial = best_of(lambda: list(map(objective, population)), repeat=1)
    cpu = time.process_time() - cpu0
    with multiprocessing.get_context("fork").Pool(2) as pool:
        pool.map(objective, population[:2])  # warm the workers
        t_pool = best_of(lambda: pool.map(objective, population), repeat=1)
    n_sims = MEASURED * SEEDS
    per_sim_wall = t_serial / n_sims
    per_sim_cpu = cpu / n_sims
    total_sims = GENERATIONS * POPSIZE * SEEDS
    row("one simulation, paper-sim 210 s, exact FPI, wall (baseline)", per_sim_wall, "s")
    row("one simulation, paper-sim 210 s, exact FPI, CPU", per_sim_cpu, "s")
    row(f"{MEASURED} candidates x {SEEDS} seeds, serial, wall", t_serial, "s")
    row(f"{MEASURED} candidates x {SEEDS} seeds, 2 worker processes, wall", t_pool, "s",
        t_serial)
    print(f"   {GENERATIONS} gen x pop {POPSIZE} x {SEEDS} seeds = {total_sims:,} simulations, "
          f"projected: {per_sim_cpu * total_sims / 2 / 60:.1f} min from CPU time on 2 idle "
          f"cores, {t_pool / n_sims * total_sims / 60:.1f} min from the 2-worker wall time "
          f"here (target {TARGET_MIN:g} min)")

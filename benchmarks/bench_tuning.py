"""Wall time of one tuning generation: population 32, feature coding, paper-sim (Eq. 22, 210 s).

A generation is 32 closed-loop simulations of the decoded candidates (each with its own
61 x 61 inference table per axis), evaluated serially and on 2 local processes, as
`pedestal tune --workers 2` does. Target (issue 5): the paper's 150 generations in under
5 minutes on a 2-core machine, i.e. 2 s per generation.
"""

from __future__ import annotations

import multiprocessing
import time

from benchmarks.timing import best_of, row
from pedestal_core.simulate import prepare
from pedestal_core.trajectory import paper_sim
from pedestal_core.tuning import Coding, Objective, initial_population

POPSIZE = 32
GENERATIONS = 150


def run() -> None:
    coding = Coding("feature")
    objective = Objective(coding, prepare(paper_sim()))
    population = list(initial_population(coding, POPSIZE, seed=0))
    objective(population[0])  # load the compiled loop

    cpu0 = time.process_time()
    t_serial = best_of(lambda: list(map(objective, population)), repeat=1)
    cpu = time.process_time() - cpu0
    with multiprocessing.get_context("fork").Pool(2) as pool:
        pool.map(objective, population[:2])  # warm the workers
        t_pool = best_of(lambda: pool.map(objective, population), repeat=1)
    row("one generation, serial (baseline)", t_serial, "s")
    row("one generation, 2 worker processes", t_pool, "s", t_serial)
    row("one generation, serial, CPU time (load-independent)", cpu, "s")
    print(f"   150 generations projected: {t_serial * GENERATIONS / 60:.1f} min serial, "
          f"{t_pool * GENERATIONS / 60:.1f} min with 2 workers, "
          f"{cpu * GENERATIONS / 2 / 60:.1f} min from CPU time on 2 idle cores (target 5 min)")

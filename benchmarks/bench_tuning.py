"""Cost of the issue-18 tune: 150 generations x population 32 x 4 plant seeds on paper-sim
(Eq. 22, 210 s) with exact fuzzy inference, feature coding, objective the mean over the seeds.

A whole run is 4,832 candidates (the initial population and 150 generations of 32) of 4
simulations each, too long for ``make bench`` on a shared machine. The benchmark measures

* the cost of one full simulation (candidates of a real initial population, serially: CPU and
  wall time), the baseline;
* a real tune of the same settings for ``MEASURED_GENERATIONS`` generations on 2 local
  processes, as `pedestal tune --workers 2 --seeds 4 --inference exact` runs it, with early
  stopping (trials stop once they cannot replace their population member;
  :func:`pedestal_core.tuning.tune`), in wall time and in CPU time of this process and its
  workers, and projects the 150 generations from it;

and prints the load average next to every timing: the machine is shared, and wall time on a
loaded machine says little. Target: under 5 minutes on this 2-core machine.
"""

from __future__ import annotations

import os
import resource
import time

from benchmarks.timing import best_of, row
from pedestal_core.simulate import SimConfig, prepare
from pedestal_core.trajectory import paper_sim
from pedestal_core.tuning import Coding, Objective, initial_population, tune

POPSIZE = 32
GENERATIONS = 150
SEEDS = 4
MEASURED = 8
"""Candidates timed serially (of the population of 32): 8 x 4 = 32 simulations of 210 s."""
MEASURED_GENERATIONS = 8
TARGET_MIN = 5.0


def _load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.1f} (1 min), {five:.1f} (5 min), {os.cpu_count()} cores"


def _cpu_s() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def run() -> None:
    coding = Coding("feature", inference="exact")
    runs = tuple(prepare(paper_sim(), config=SimConfig(seed=s)) for s in range(SEEDS))
    objective = Objective(coding, runs)
    population = list(initial_population(coding, POPSIZE, seed=0))[:MEASURED]
    objective(population[0])  # load the compiled loop

    print(f"   before: {_load()}")
    cpu0 = time.process_time()
    t_serial = best_of(lambda: list(map(objective, population)), repeat=1)
    cpu = time.process_time() - cpu0
    n_sims = MEASURED * SEEDS
    per_sim_wall = t_serial / n_sims
    per_sim_cpu = cpu / n_sims
    total_sims = (GENERATIONS + 1) * POPSIZE * SEEDS
    row("one simulation, paper-sim 210 s, exact FPI, wall (baseline)", per_sim_wall, "s")
    row("one simulation, paper-sim 210 s, exact FPI, CPU", per_sim_cpu, "s")
    full_cpu_min = per_sim_cpu * total_sims / 60
    print(f"   without early stopping: {total_sims:,} simulations = {full_cpu_min:.1f} CPU min, "
          f"{full_cpu_min / 2:.1f} min on 2 idle cores ({_load()})")

    cpu0 = _cpu_s()
    start = time.perf_counter()
    result = tune(runs, coding, generations=MEASURED_GENERATIONS, popsize=POPSIZE, seed=0,
                  workers=2)
    wall = time.perf_counter() - start
    cpu = _cpu_s() - cpu0
    sims = (MEASURED_GENERATIONS + 1) * POPSIZE * SEEDS + SEEDS  # + the start point
    print(f"   {MEASURED_GENERATIONS} generations measured ({_load()}): wall {wall:.1f} s, "
          f"CPU {cpu:.1f} s (this process and its 2 workers), "
          f"{cpu / (sims * per_sim_cpu):.0%} of the CPU of {sims:,} full simulations")
    per_gen_wall = wall / (MEASURED_GENERATIONS + 1)
    per_gen_cpu = cpu / (MEASURED_GENERATIONS + 1)
    row(f"{MEASURED_GENERATIONS}-generation tune, wall per generation", per_gen_wall, "s",
        POPSIZE * SEEDS * per_sim_wall)
    row(f"{MEASURED_GENERATIONS}-generation tune, CPU per generation", per_gen_cpu, "s",
        POPSIZE * SEEDS * per_sim_cpu)
    print(f"   projected {GENERATIONS} generations: {per_gen_cpu * (GENERATIONS + 1) / 2 / 60:.1f}"
          f" min on 2 idle cores (from CPU time), {per_gen_wall * (GENERATIONS + 1) / 60:.1f} min "
          f"wall at this load (target {TARGET_MIN:g} min); best ITAE {result.itae:,.1f} "
          f"from {result.start_itae:,.1f}")

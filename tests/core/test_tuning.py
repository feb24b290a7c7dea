"""Tuning by differential evolution (sec. 5.1, Eq. 24): codings, integrality, runs, resume."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pedestal_core.control import TABLE_III
from pedestal_core.fuzzy import feature_rules, table_ii_system
from pedestal_core.simulate import SimConfig, prepare, run_itae, run_scores
from pedestal_core.trajectory import paper_sim
from pedestal_core.tuning import (
    Bounds,
    Checkpoint,
    Coding,
    Objective,
    TuningError,
    initial_population,
    itae_breakdown,
    tune,
)


@pytest.fixture(scope="module")
def short_run():  # 3 s of Eq. 22: enough for the start-up transient the tuner can improve
    return prepare(paper_sim(), config=SimConfig(duration_s=3.0))


def test_feature_coding_has_the_papers_32_variables() -> None:
    coding = Coding("feature")
    assert coding.size == 32 and len(coding.labels()) == 32
    assert coding.labels()[0] == "pitch.kp0" and coding.labels()[16] == "azimuth.kp0"
    assert coding.integrality().sum() == 10  # l of e, ec, outputs; j of dKp, dKi; per axis


def test_full_coding_counts_every_set_and_rule() -> None:
    coding = Coding("full")
    assert coding.size == 2 * (6 + 160)
    assert coding.integrality().sum() == 2 * 98


def test_pi_coding_is_kp_ki_per_axis() -> None:
    coding = Coding("pi")
    cfg = coding.decode([1.0, 2.0, 3.0, 4.0])
    assert cfg.mode == "pi" and (cfg.pitch.kp0, cfg.pitch.ki0) == (1.0, 2.0)
    assert (cfg.azimuth.kp0, cfg.azimuth.ki0) == (3.0, 4.0)


def test_feature_start_point_is_table_iii_with_the_untuned_system() -> None:
    cfg = Coding("feature").decode(Coding("feature").start())
    assert cfg.pitch == TABLE_III.pitch and cfg.azimuth == TABLE_III.azimuth
    ref = table_ii_system()
    np.testing.assert_allclose(cfg.fis_pitch.input_sets, ref.input_sets, atol=1e-15)
    np.testing.assert_array_equal(cfg.fis_pitch.rules[0], feature_rules(1, 1, 45, 1))
    np.testing.assert_array_equal(cfg.fis_azimuth.rules[1], feature_rules(1, 1, 45, -1))


def test_full_start_point_decodes_to_table_ii() -> None:
    cfg = Coding("full").decode(Coding("full").start())
    np.testing.assert_array_equal(cfg.fis_pitch.rules, table_ii_system().rules)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_integer_variables_decode_l_and_j_to_plus_or_minus_one(seed: int) -> None:
    coding = Coding("feature")
    pop = initial_population(coding, 8, seed)
    integ = coding.integrality()
    assert set(np.unique(pop[:, integ])) <= {0.0, 1.0}
    b = np.array(coding.all_bounds())
    assert np.all(pop >= b[:, 0]) and np.all(pop <= b[:, 1])
    for z in pop:
        coding.decode(z)  # every point in the bounds is a valid controller


def test_wrong_vector_length_is_refused() -> None:
    with pytest.raises(TuningError, match="Z has 3 values; coding 'pi' needs 4"):
        Coding("pi").decode([1.0, 2.0, 3.0])


def test_bad_bounds_are_refused_naming_the_field() -> None:
    with pytest.raises(TuningError, match="bounds.kp0"):
        Bounds(kp0=(5.0, 1.0))
    with pytest.raises(TuningError, match="unknown field 'kp'"):
        Bounds.from_dict({"kp": [0, 1]})


def test_a_short_tune_lowers_itae_below_its_start_and_keeps_l_j_binary(short_run) -> None:
    coding = Coding("feature")
    result = tune(short_run, coding, generations=3, popsize=8, seed=3)
    assert result.itae < result.start_itae
    assert result.itae == pytest.approx(sum(run_itae(short_run, result.controller)), rel=1e-12)
    assert set(result.z[coding.integrality()]) <= {0.0, 1.0}
    assert [h["generation"] for h in result.history] == [1, 2, 3]
    best = [h["best_itae"] for h in result.history]
    assert best == sorted(best, reverse=True)  # elitist: never worse from one to the next


def test_the_objective_is_one_named_score_averaged_over_the_plant_seeds(short_run) -> None:
    coding = Coding("pi")
    z = coding.start()
    controller = coding.decode(z)
    seeds = tuple(
        prepare(paper_sim(), config=SimConfig(duration_s=3.0, seed=s)) for s in (0, 1, 2)
    )
    per_seed = [run_scores(r, controller) for r in seeds]
    for pose in ("measured", "true"):
        mean = sum(sc.total_itae(pose) for sc in per_seed) / 3
        assert Objective(coding, seeds, pose)(z) == pytest.approx(mean, rel=1e-12)
        b = itae_breakdown(seeds, controller)[pose]
        assert b["total"] == pytest.approx(mean, rel=1e-12)
        assert b["total_min"] <= b["total"] <= b["total_max"]
    assert Objective(coding, short_run)(z) == sum(run_itae(short_run, controller, "measured"))
    assert Objective(coding, short_run, "true")(z) > Objective(coding, short_run)(z)
    with pytest.raises(TuningError, match="score = 'both'"):
        Objective(coding, short_run, "both")
    result = tune(seeds, coding, generations=2, popsize=6, seed=1, score="true")
    assert result.itae == pytest.approx(Objective(coding, seeds, "true")(result.z), rel=1e-12)


def test_pi_tune_is_deterministic_for_a_seed(short_run) -> None:
    a = tune(short_run, Coding("pi"), generations=2, popsize=6, seed=7)
    b = tune(short_run, Coding("pi"), generations=2, popsize=6, seed=7)
    np.testing.assert_array_equal(a.z, b.z)


def test_a_map_like_worker_gives_the_serial_result(short_run) -> None:
    calls = []

    def mapper(func, iterable):  # what Dask or a process pool does: map over a generation
        items = list(iterable)
        calls.append(len(items))
        return list(map(func, items))

    a = tune(short_run, Coding("pi"), generations=2, popsize=6, seed=2)
    b = tune(short_run, Coding("pi"), generations=2, popsize=6, seed=2, workers=mapper)
    np.testing.assert_array_equal(a.z, b.z)
    assert calls and calls[0] == 6  # whole generations at once (deferred updating)


def test_two_local_worker_processes_give_the_serial_result(short_run) -> None:
    a = tune(short_run, Coding("pi"), generations=2, popsize=6, seed=2)
    b = tune(short_run, Coding("pi"), generations=2, popsize=6, seed=2, workers=2)
    np.testing.assert_array_equal(a.z, b.z)
    np.testing.assert_array_equal(a.checkpoint.energies, b.checkpoint.energies)


def test_early_stopping_gives_the_same_evolution_and_stops_some_trials(short_run) -> None:
    seeds = (short_run, prepare(paper_sim(), config=SimConfig(duration_s=3.0, seed=1)))
    calls = []

    def mapper(func, iterable):  # records what each generation's map was asked to do
        items = list(iterable)
        values = list(map(func, items))
        calls.append((items, values))
        return values

    full = tune(seeds, Coding("pi"), generations=4, popsize=8, seed=3, early_stop=False)
    fast = tune(seeds, Coding("pi"), generations=4, popsize=8, seed=3, workers=mapper)
    np.testing.assert_array_equal(full.checkpoint.population, fast.checkpoint.population)
    np.testing.assert_array_equal(full.checkpoint.energies, fast.checkpoint.energies)
    assert full.history == [dict(h, wall_s=f["wall_s"]) for h, f in zip(
        fast.history, full.history, strict=True)]
    objective = Objective(Coding("pi"), seeds)
    bounded = [(z, above, v) for items, values in calls[2:] for (z, above), v in
               zip(items, values, strict=True)]  # generations 2..4: trials with their bounds
    assert len(bounded) == 3 * 8
    stopped = 0
    for z, above, value in bounded:
        exact = objective(z)
        if value == exact:
            continue
        stopped += 1
        assert above < value <= exact  # stopped early: above its member, so rejected anyway
    assert stopped > 0


def test_bounded_objective_is_exact_when_it_stays_below_and_stops_above(short_run) -> None:
    coding = Coding("pi")
    z = coding.start()
    objective = Objective(coding, short_run)
    exact = objective(z)
    assert objective.bounded(z, float("inf")) == exact
    assert objective.bounded(z, exact) == exact  # never above: runs to the end
    partial = objective.bounded(z, exact / 10)
    assert exact / 10 < partial < exact


def test_resume_continues_the_run_from_its_checkpoint(short_run) -> None:
    coding = Coding("pi")
    first = tune(short_run, coding, generations=2, popsize=6, seed=5)
    cp = Checkpoint.from_dict(json.loads(json.dumps(first.checkpoint.to_dict())))
    resumed = tune(short_run, coding, generations=4, popsize=6, seed=5, resume=cp)
    assert [h["generation"] for h in resumed.history] == [1, 2, 3, 4]
    assert resumed.history[:2] == first.history
    assert resumed.itae <= first.itae  # the saved population (and its best) carried over
    assert resumed.start_itae == first.start_itae
    assert resumed.checkpoint.nfev == first.checkpoint.nfev + 6 + 2 * 6  # re-score + 2 gens


def test_resume_of_feature_coding_continues_from_the_checkpoint(short_run) -> None:
    coding = Coding("feature")
    first = tune(short_run, coding, generations=1, popsize=6, seed=4)
    resumed = tune(short_run, coding, generations=3, popsize=6, seed=4, resume=first.checkpoint)
    assert [h["generation"] for h in resumed.history] == [1, 2, 3]
    assert resumed.history[0] == first.history[0]
    assert resumed.itae <= first.itae


def test_on_generation_returning_true_stops_cleanly_with_the_best_so_far(short_run) -> None:
    seen = []

    def stop_after_first(cp: Checkpoint) -> bool:
        seen.append(cp.generation)
        return True

    result = tune(short_run, Coding("pi"), generations=10, popsize=6, seed=1,
                  on_generation=stop_after_first)
    assert seen == [1] and result.status == "stopped"
    assert result.checkpoint.generation == 1


def test_resume_with_another_coding_is_refused(short_run) -> None:
    first = tune(short_run, Coding("pi"), generations=1, popsize=6, seed=1)
    with pytest.raises(TuningError, match="checkpoint has 4 variables"):
        tune(short_run, Coding("feature"), generations=2, popsize=6, resume=first.checkpoint)


def test_ec_filter_and_compensation_extend_the_vector_and_decode_to_the_controller() -> None:
    coding = Coding("feature", ec_filter=True, compensation=True)
    assert coding.size == 2 * 17 + 3
    assert coding.labels()[16] == "pitch.tau_ec_s" and coding.labels()[-3:] == [
        "backlash.gap1_deg", "backlash.gap2_deg", "backlash.speed_scale_deg_s"]
    assert len(coding.all_bounds()) == len(coding.integrality()) == coding.size
    start = coding.decode(coding.start())  # the start: filter and compensation off
    assert start.pitch.tau_ec_s == 0.0 and start.backlash.gap1_deg == 0.0
    z = coding.start().copy()
    z[16], z[33], z[34:] = 0.03, 0.05, (0.4, 0.3, 1.5)
    c = coding.decode(z)
    assert (c.pitch.tau_ec_s, c.azimuth.tau_ec_s) == (0.03, 0.05)
    assert (c.backlash.gap1_deg, c.backlash.gap2_deg, c.backlash.speed_scale_deg_s) == (
        0.4, 0.3, 1.5)
    pi = Coding("pi", compensation=True)
    assert pi.size == 7 and pi.decode(pi.start()).mode == "pi"
    with pytest.raises(TuningError, match="no fuzzy input"):
        Coding("pi", ec_filter=True)


def test_default_bounds_hold_the_wide_optimum_of_ki0() -> None:
    b = Bounds()
    assert b.ki0[1] >= 2300 and b.kp0[1] >= 100  # issue 18: the optimum near 1,700-2,300


def test_on_generation_returning_true_stops_the_run_after_that_generation(short_run) -> None:
    seen: list[int] = []

    def stop_after_two(cp: Checkpoint) -> bool:
        seen.append(cp.generation)
        return cp.generation >= 2

    result = tune(short_run, Coding("pi"), generations=5, popsize=6, seed=5,
                  on_generation=stop_after_two)  # fmt: skip
    assert result.status == "stopped"
    assert seen == [1, 2]
    assert [h["generation"] for h in result.history] == [1, 2]
    assert result.checkpoint.generation == 2
    assert result.itae == float(result.checkpoint.energies.min())

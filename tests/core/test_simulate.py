"""Closed loop of Figs. 6 and 10 on the simulated plant: tracking, drift, ITAE, determinism."""

import math
import pickle
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np
import pytest

from pedestal_core.control import PRESETS, TABLE_III, TABLE_III_PI
from pedestal_core.geometry import TABLE_IV
from pedestal_core.itae import error_band, itae
from pedestal_core.kinematics_table import KinematicsTable
from pedestal_core.plant import DEFAULT_PLANT
from pedestal_core.simulate import (
    COLUMNS,
    POSES,
    SimConfig,
    SimulationError,
    prepare,
    run_itae,
    run_scores,
    simulate,
)
from pedestal_core.trajectory import AxisSine, SineTrajectory, TrajectoryError, paper_exp

NONE = PRESETS["none"]
SHORT = paper_exp(20.0)


@pytest.fixture(scope="module")
def runs():
    return {
        name: simulate(SHORT, c)
        for name, c in (("none", NONE), ("pi", TABLE_III_PI), ("fpi", TABLE_III))
    }


def test_result_has_one_row_per_controller_tick_and_every_column(runs):
    r = runs["pi"]
    assert r.table.shape == (20 * 200 + 1, len(COLUMNS))
    np.testing.assert_allclose(r.t_s[:3], [0.0, 0.005, 0.010])
    assert r.sim_s == pytest.approx(20.0)
    summary = r.summary()
    assert set(summary) == {"trajectory", "controller", "scores", "sim_s", "wall_s"}
    assert set(summary["scores"]) == set(POSES) == {"measured", "true"}
    for pose in POSES:
        assert set(summary["scores"][pose]) == {"pitch", "azimuth"}
        assert set(summary["scores"][pose]["pitch"]) == {"itae", "error_band_deg"}


def test_run_starts_at_rest_on_the_first_pose(runs):
    r = runs["pi"]
    assert r.pitch_deg[0] == pytest.approx(90.0, abs=1e-6)
    assert r.azimuth_deg[0] == pytest.approx(45 * math.sin(math.radians(-45)) + 45, abs=1e-9)
    assert r.pitch_error_deg[0] == pytest.approx(0.0, abs=1e-6)
    assert r.speed1_deg_s[0] == r.speed2_deg_s[0] == 0.0
    assert r.voltage1_v[0] == r.current1_a[0] == 0.0


def test_a_given_start_pose_puts_the_start_error_into_the_result():
    r = simulate(paper_exp(3.0), TABLE_III_PI, config=SimConfig(start_pose_deg=(85.0, 20.0)))
    assert r.pitch_error_deg[0] == pytest.approx(5.0, abs=1e-6)
    assert r.azimuth_error_deg[0] == pytest.approx(13.180194846605364 - 20.0, abs=1e-6)
    assert r.scores.itae("measured", "pitch") > 0.0
    assert abs(r.pitch_error_deg[-1]) < 0.5  # the loop has closed the gap


@pytest.mark.parametrize("name", ["pi", "fpi"])
def test_pi_and_fpi_track_paper_exp_within_half_a_degree(runs, name):
    r = runs[name]
    for pose in POSES:
        for axis in ("pitch", "azimuth"):
            lo, hi = r.scores.band_deg(pose, axis)
            assert -0.5 < lo <= hi < 0.5


def test_npctrl_follows_paper_exp_but_drifts_in_pitch(runs):
    r = runs["none"]
    e = r.pitch_error_deg
    n = len(e)
    first, last = np.mean(e[: n // 4]), np.mean(e[-n // 4 :])
    assert last > first + 1.0  # the pitch error accumulates (paper, section 5.2)
    assert np.max(np.abs(r.azimuth_error_deg)) < 10.0  # it still moves along the path
    corr = np.corrcoef(r.pitch_ref_deg, r.pitch_deg)[0, 1]
    assert corr > 0.95


def test_pi_removes_the_pitch_drift(runs):
    none, pi = runs["none"], runs["pi"]
    n = len(pi.t_s)

    def growth(e):
        return np.mean(e[-n // 4 :]) - np.mean(e[: n // 4])

    assert abs(growth(pi.pitch_error_deg)) < 0.25 < 1.0 < growth(none.pitch_error_deg)
    assert abs(np.mean(pi.pitch_error_true_deg[-1000:])) < 0.2  # left: half the tooth gap
    assert none.scores.itae("measured", "pitch") > 10 * pi.scores.itae("measured", "pitch")


def test_itae_and_bands_of_the_loop_equal_those_of_the_recorded_table(runs):
    columns = {"measured": "{}_error_deg", "true": "{}_error_true_deg"}
    for r in runs.values():
        for pose, column in columns.items():
            for axis in ("pitch", "azimuth"):
                e = r.column(column.format(axis))
                assert r.scores.itae(pose, axis) == pytest.approx(itae(r.t_s, e), rel=1e-12)
                assert r.scores.band_deg(pose, axis) == error_band(e)


def test_measured_is_the_encoder_pose_and_true_the_pose_behind_the_gap(runs):
    r = runs["pi"]
    kin = KinematicsTable.build(TABLE_IV)
    for j in range(0, r.table.shape[0], 397):  # measured pose = Eq. 10 on the encoder angles
        assert r.pitch_deg[j] == pytest.approx(kin.pitch_deg(r.theta1_deg[j], r.theta2_deg[j]),
                                               abs=1e-9)
        assert r.pitch_true_deg[j] == pytest.approx(
            kin.pitch_deg(r.theta1_true_deg[j], r.theta2_true_deg[j]), abs=1e-9)
    np.testing.assert_allclose(r.pitch_error_deg, r.pitch_ref_deg - r.pitch_deg, atol=1e-12)
    # the encoders sit before the 0.2 deg tooth gap: the rail angles differ by up to half of it
    # plus one encoder count (0.0041 deg on the rail)
    gap = np.abs(r.theta1_deg - r.theta1_true_deg)
    assert 0.05 < gap.max() <= 0.1 + 0.0042
    # the controller closes its loop on what it sees, so the true score is the worse one
    assert r.scores.total_itae("true") > 3 * r.scores.total_itae("measured")
    ideal = simulate(SHORT, TABLE_III_PI, plant=DEFAULT_PLANT.with_disturbances(backlash=False))
    diff = np.abs(ideal.pitch_error_deg - ideal.pitch_error_true_deg)
    assert diff.max() < 0.01  # without the gap they differ by encoder quantisation only


def test_run_itae_equals_the_full_run_and_works_from_a_worker_process(runs):
    prepared = prepare(SHORT)
    again = pickle.loads(pickle.dumps(prepared))
    sc = runs["pi"].scores
    for pose in POSES:
        itae_p, itae_a = run_itae(again, TABLE_III_PI, pose)
        assert (itae_p, itae_a) == (sc.itae(pose, "pitch"), sc.itae(pose, "azimuth"))
    assert run_scores(again, TABLE_III_PI) == sc
    with ProcessPoolExecutor(max_workers=1) as pool:
        remote = pool.submit(run_itae, prepared, TABLE_III_PI).result(timeout=240)
    assert remote == run_itae(again, TABLE_III_PI, "measured")


def test_same_seed_is_bit_identical_and_another_seed_differs():
    traj = paper_exp(4.0)
    a = simulate(traj, TABLE_III, config=SimConfig(seed=5))
    b = simulate(traj, TABLE_III, config=SimConfig(seed=5))
    c = simulate(traj, TABLE_III, config=SimConfig(seed=6))
    assert np.array_equal(a.table, b.table)
    assert not np.array_equal(a.table, c.table)


def test_lookup_table_inference_is_close_to_exact():
    traj = paper_exp(6.0)
    exact = simulate(traj, TABLE_III)
    lut = simulate(traj, replace(TABLE_III, inference="lut"))
    for pose in POSES:
        for axis in ("pitch", "azimuth"):
            assert lut.scores.itae(pose, axis) == pytest.approx(
                exact.scores.itae(pose, axis), rel=0.05
            )


def test_rates_are_the_users_to_choose():
    r = simulate(
        paper_exp(2.0),
        TABLE_III_PI,
        config=SimConfig(controller_rate_hz=100.0, plant_rate_hz=2000.0),
    )
    assert r.table.shape[0] == 201
    assert np.max(np.abs(r.pitch_error_deg)) < 0.5


def test_duration_overrides_the_trajectorys():
    r = simulate(paper_exp(), TABLE_III_PI, config=SimConfig(duration_s=1.0))
    assert r.sim_s == pytest.approx(1.0) and r.table.shape[0] == 201


def test_refused_trajectory_gets_its_message_and_nothing_runs():
    fast = SineTrajectory(AxisSine(45, 40, 2.0), AxisSine(), 5.0, "fast")
    with pytest.raises(TrajectoryError, match=r"at t = 0.000 s: speed1_deg_s .* beyond the slider"):
        simulate(fast, TABLE_III)
    with pytest.raises(TrajectoryError, match="start_pose_deg"):
        simulate(SHORT, TABLE_III, config=SimConfig(start_pose_deg=(95.0, 0.0)))


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"plant_rate_hz": 1500.0}, "whole multiple"),
        ({"controller_rate_hz": 0.0}, "controller_rate_hz = 0.0"),
        ({"plant_rate_hz": 10.0}, "plant_rate_hz = 10.0"),
        ({"duration_s": -1.0}, "duration_s = -1.0"),
    ],
)
def test_bad_settings_are_refused_by_name(kwargs, words):
    with pytest.raises(SimulationError) as exc:
        SimConfig(**kwargs)
    assert words in str(exc.value)


def test_npctrl_mode_is_the_speed_loops_alone():
    assert NONE.mode == "none"

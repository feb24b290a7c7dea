"""The simulated drive train: motor constants, friction, backlash, load, supply, encoder, seed."""

import math
from dataclasses import replace

import numpy as np
import pytest

from pedestal_core.geometry import TABLE_IV
from pedestal_core.plant import (
    DEFAULT_PLANT,
    N_STATE,
    S_I,
    S_TLOAD,
    S_U,
    S_W,
    S_X,
    PlantError,
    PlantParams,
    measured_rail_rad,
    no_load_motor_speed_rad_s,
    pack,
    plant_params_from_mapping,
    plant_reset,
    plant_step,
    rail_per_motor_rad,
    slider_speed_capacity_deg_s,
    stall_torque_output_nm,
)

START = (math.radians(133.3), math.radians(-113.3))  # pitch 45 deg, azimuth 10 deg


def run(params: PlantParams, u1: float, u2: float, steps: int, seed: int = 0, h: float = 1e-3):
    """Constant armature voltages from rest; returns the state after each step."""
    packed = pack(params, TABLE_IV, seed)
    s = np.zeros((2, N_STATE))
    plant_reset(packed.params, s, *START)
    out = np.empty((steps, 2, N_STATE))
    for k in range(steps):
        plant_step(packed.params, packed.load_table, s, u1, u2, h)
        out[k] = s
    return out, packed


def test_no_load_speed_at_full_supply_matches_the_constants():
    params = DEFAULT_PLANT.with_disturbances(load=False, backlash=False, spread=0.0)
    out, _ = run(params, 12.0, 12.0, 400)
    w = out[-1, 0, S_W]
    assert w == pytest.approx(no_load_motor_speed_rad_s(params), rel=1e-3)
    # 100 rpm at the output shaft, as chosen in the docstring table
    assert w / DEFAULT_PLANT.motor.gear_ratio * 60 / (2 * math.pi) == pytest.approx(100, rel=2e-3)
    assert out[-1, 0, S_I] == pytest.approx(0.10, rel=0.02)  # the no-load current


def test_stall_current_and_torque_match_the_constants():
    blocked = replace(DEFAULT_PLANT, motor=replace(DEFAULT_PLANT.motor, inertia_kg_m2=1e6))
    out, _ = run(blocked.with_disturbances(load=False), 12.0, 12.0, 30)
    m = blocked.motor
    assert out[-1, 0, S_I] == pytest.approx(m.supply_v / m.resistance_ohm, rel=1e-4)
    torque = m.gear_ratio * m.ke_v_s_rad * out[-1, 0, S_I]
    assert torque == pytest.approx(stall_torque_output_nm(blocked), rel=1e-4)


def test_rated_point_is_about_2_2_watts_at_85_rpm():
    m = DEFAULT_PLANT.motor
    w = 85 * m.gear_ratio * 2 * math.pi / 60
    i = (m.supply_v - m.ke_v_s_rad * w) / m.resistance_ohm
    friction = m.coulomb_nm + m.viscous_nm_s_rad * w
    torque_out = m.gear_ratio * (m.ke_v_s_rad * i - friction)
    assert torque_out * w / m.gear_ratio == pytest.approx(2.2, rel=0.03)


def test_slider_speed_capacity_covers_eq_25():
    assert slider_speed_capacity_deg_s() == pytest.approx(32.84, abs=0.01)
    assert slider_speed_capacity_deg_s() > 0.4850557 * 13.5 + 13.5


def test_friction_visibly_changes_the_step_response():
    base = DEFAULT_PLANT.with_disturbances(load=False, backlash=False)
    with_f, _ = run(base, 3.0, 3.0, 60)
    without, _ = run(base.with_disturbances(friction=False), 3.0, 3.0, 60)
    assert without[-1, 0, S_W] > 1.2 * with_f[-1, 0, S_W]


def test_friction_scale_scales_the_friction():
    base = DEFAULT_PLANT.with_disturbances(load=False, backlash=False, spread=0.0)
    one, _ = run(base, 3.0, 3.0, 200)
    double, _ = run(base.with_disturbances(friction_scale=2.0), 3.0, 3.0, 200)
    assert double[-1, 0, S_I] == pytest.approx(2 * one[-1, 0, S_I], rel=0.05)


def test_backlash_delays_the_slider_until_the_gap_is_crossed():
    base = DEFAULT_PLANT.with_disturbances(load=False)
    gap, _ = run(base, 2.0, 2.0, 150)
    tight, _ = run(base.with_disturbances(backlash=False), 2.0, 2.0, 150)
    half_gap = 0.5 * math.radians(DEFAULT_PLANT.drive_train.backlash_rail_deg)
    moved_gap = gap[:, 0, S_X] - START[0]
    moved_tight = tight[:, 0, S_X] - START[0]
    assert moved_tight[-1] > 2 * half_gap  # the move is longer than the gap
    assert moved_tight[-1] - moved_gap[-1] == pytest.approx(half_gap, rel=1e-6)
    assert moved_gap[5] == 0.0 < moved_tight[5]


def test_load_torque_differs_between_motors_and_changes_with_pitch():
    params = DEFAULT_PLANT.with_disturbances(backlash=False)
    # slider D forwards, slider A backwards: pitch rises from 45 deg
    out, packed = run(params, 3.0, -3.0, 1000)
    t1, t2 = out[:, 0, S_TLOAD], out[:, 1, S_TLOAD]
    assert np.all(t1[1:] > 0) and np.all(t2[1:] < 0)
    np.testing.assert_allclose(t1, -t2)
    assert abs(t1[-1]) < 0.9 * abs(t1[1])  # less weight torque as the dish rises
    none, _ = run(params.with_disturbances(load=False), 6.0, -6.0, 10)
    assert np.all(none[:, :, S_TLOAD] == 0.0)


def test_load_is_the_weight_balanced_through_the_jacobian():
    from pedestal_core.kinematics import dtheta_dpitch

    params = DEFAULT_PLANT.with_disturbances(backlash=False)
    out, _ = run(params, 0.0, 0.0, 1)
    ld = params.load
    k = dtheta_dpitch(math.radians(45.0))
    rail_torque = (
        ld.platform_mass_kg
        * 9.80665
        * ld.cg_radius_mm
        * 1e-3
        * math.cos(math.radians(45.0))
        / (2 * k)
    )
    expected = rail_torque * rail_per_motor_rad(params)
    assert out[0, 0, S_TLOAD] == pytest.approx(expected, rel=1e-3)


def test_supply_limit_clips_the_armature_voltage():
    out, _ = run(DEFAULT_PLANT, 30.0, -30.0, 3)
    assert out[-1, 0, S_U] == 12.0 and out[-1, 1, S_U] == -12.0
    free, _ = run(DEFAULT_PLANT.with_disturbances(supply_limit=False), 30.0, -30.0, 3)
    assert free[-1, 0, S_U] == 30.0


def test_encoder_quantises_the_reported_rail_angle():
    out, packed = run(DEFAULT_PLANT, 4.0, 4.0, 50)
    m = DEFAULT_PLANT.motor
    count_rad = 2 * math.pi / (m.encoder_pulses_per_rev * m.encoder_quadrature)
    step = count_rad * rail_per_motor_rad(DEFAULT_PLANT)
    assert math.degrees(step) == pytest.approx(0.0041, abs=1e-4)
    reported = measured_rail_rad(packed.params, out[-1], 0)
    counts = (reported - START[0]) / step
    assert counts == pytest.approx(round(counts), abs=1e-6)
    ideal, pk = run(DEFAULT_PLANT.with_disturbances(encoder=False), 4.0, 4.0, 50)
    exact = measured_rail_rad(pk.params, ideal[-1], 0)
    assert abs(exact - reported) < step and exact != reported


def test_same_seed_gives_bit_identical_runs_and_another_seed_differs():
    a, _ = run(DEFAULT_PLANT, 5.0, -4.0, 300, seed=7)
    b, _ = run(DEFAULT_PLANT, 5.0, -4.0, 300, seed=7)
    c, _ = run(DEFAULT_PLANT, 5.0, -4.0, 300, seed=8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_ideal_plant_has_no_disturbance_left():
    d = DEFAULT_PLANT.ideal().disturbances
    assert not (d.friction or d.backlash or d.load or d.supply_limit or d.encoder)


@pytest.mark.parametrize(
    ("data", "words"),
    [
        ({"motor": {"resistance_ohm": -1.0}}, "resistance_ohm = -1.0"),
        ({"motor": {"resistance_ohm": float("nan")}}, "resistance_ohm"),
        ({"motor": {"breakaway_nm": 1e-4}}, "breakaway_nm"),
        ({"motor": {"breakaway_speed_rad_s": 0.0}}, "breakaway_speed_rad_s = 0.0 must be > 0"),
        ({"motor": {"ohms": 3}}, "unknown key(s) ['ohms']"),
        ({"gearbox": {}}, "unknown plant section(s) ['gearbox']"),
        ({"disturbances": {"spread": 1.5}}, "spread = 1.5"),
    ],
)
def test_bad_parameters_are_refused_by_name(data, words):
    with pytest.raises(PlantError) as exc:
        plant_params_from_mapping(data)
    assert words in str(exc.value)


def test_parameters_from_a_mapping_replace_only_what_is_given():
    p = plant_params_from_mapping({"drive_train": {"pinion_radius_mm": 10.0}})
    assert p.drive_train.pinion_radius_mm == 10.0
    assert p.motor == DEFAULT_PLANT.motor


def test_a_geometry_that_cannot_serve_its_envelope_is_refused_as_a_plant_error():
    with pytest.raises(PlantError, match="cannot serve its pitch envelope"):
        pack(DEFAULT_PLANT, replace(TABLE_IV, L_mm=120.0), 0)

"""Controllers of the dual loop: PD speed loop (Eq. 15), PI, FPI (Eqs. 16-17), Fig. 6 + Eq. 14."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pedestal_core.control import (
    COMP_STATE_SIZE,
    NO_COMPENSATION,
    OUTER_FPI,
    OUTER_NONE,
    OUTER_PI,
    PI_STATE_SIZE,
    PRESETS,
    TABLE_III,
    TABLE_III_PI,
    AxisGains,
    BacklashCompensation,
    DualLoopController,
    FPIController,
    OuterLoopConfig,
    PDSpeedController,
    PIController,
    dual_loop_step,
    fpi_step,
    outer_step,
    pd_speed_step,
    pi_step,
)
from pedestal_core.fuzzy import FuzzySystem, table_ii_system

DT = 0.001
NO_COMP = NO_COMPENSATION.params()


def zero_output_system() -> FuzzySystem:
    """Every rule concludes Z, whose triangle is symmetric about 0: dKp = dKi = 0 exactly."""
    base = table_ii_system()
    return FuzzySystem(base.input_sets, base.output_sets, np.full((2, 7, 7), 3))


@settings(max_examples=20, deadline=None)
@given(st.lists(st.floats(-5, 5), min_size=1, max_size=60), st.floats(0.5, 50), st.floats(0, 100))
def test_fpi_with_zero_gain_changes_is_exactly_pi(
    errors: list[float], kp: float, ki: float
) -> None:
    # ku1 = ku2 = 0 makes Kp = kp0 + 0 dKp, Ki = ki0 + 0 dKi: bit-identical to PI
    fis = table_ii_system().pack()
    s_pi, s_fpi = np.zeros(PI_STATE_SIZE), np.zeros(PI_STATE_SIZE)
    for e in errors:
        u_pi = pi_step(s_pi, e, kp, ki, DT, 10.0)
        u_fpi = fpi_step(s_fpi, e, fis, kp, ki, 1.0, 0.01, 0.0, 0.0, DT, 10.0)
        assert u_fpi == u_pi
    np.testing.assert_array_equal(s_pi, s_fpi)


@settings(max_examples=20, deadline=None)
@given(st.lists(st.floats(-5, 5), min_size=1, max_size=60), st.floats(0.5, 50), st.floats(0, 100))
def test_fpi_whose_rules_all_conclude_z_behaves_as_pi(
    errors: list[float], kp: float, ki: float
) -> None:
    # every rule concludes Z (a triangle symmetric about 0): dKp = dKi = 0 up to rounding
    fs = zero_output_system()
    assert max(abs(v) for v in fs.evaluate(1.3, -0.4)) < 1e-15
    fis = fs.pack()
    s_pi, s_fpi = np.zeros(PI_STATE_SIZE), np.zeros(PI_STATE_SIZE)
    for e in errors:
        u_pi = pi_step(s_pi, e, kp, ki, DT, 10.0)
        u_fpi = fpi_step(s_fpi, e, fis, kp, ki, 1.0, 0.01, 11.5, 11.5, DT, 10.0)
        assert u_fpi == pytest.approx(u_pi, rel=1e-12, abs=1e-12)


def test_fpi_gains_follow_eq_17() -> None:
    # first step: ec = 0, so the fuzzy inputs are (k_e e, 0); u = (kp0 + ku1 dKp) e + Ki e dt
    fs = table_ii_system()
    e, k_e, ku1, ku2 = 0.4, 2.0, 3.0, 5.0
    dkp, dki = fs.evaluate(k_e * e, 0.0)
    u = fpi_step(np.zeros(PI_STATE_SIZE), e, fs.pack(), 10.0, 20.0, k_e, 0.1, ku1, ku2, DT, 100.0)
    assert u == pytest.approx((10 + ku1 * dkp) * e + (20 + ku2 * dki) * e * DT, rel=1e-12)


def test_fpi_gains_stop_at_zero_instead_of_turning_negative() -> None:
    fs = table_ii_system()
    assert fs.evaluate(3.0, 0.0)[0] < -1.0  # large positive e: dKp strongly negative
    # kp0 + ku1 dKp < 0 and Ki = 0: a negative Kp would push the error further; u stays 0
    u = fpi_step(np.zeros(PI_STATE_SIZE), 0.5, fs.pack(), 1.0, 0.0, 6.0, 0.0, 10.0, 0.0, DT, 100.0)
    assert u == 0.0


def test_pi_integrates_a_constant_error() -> None:
    state = np.zeros(PI_STATE_SIZE)
    for _ in range(1000):
        u = pi_step(state, 0.5, 2.0, 4.0, DT, 100.0)
    assert u == pytest.approx(2.0 * 0.5 + 4.0 * 0.5 * 1.0, rel=1e-9)


def test_pi_output_is_limited_and_integrator_does_not_wind_up() -> None:
    state = np.zeros(PI_STATE_SIZE)
    for _ in range(5000):  # 5 s saturated at +limit
        u = pi_step(state, 10.0, 1.0, 50.0, DT, 3.0)
        assert u <= 3.0
    # the error reverses: a wound-up integrator would hold u at +3 for seconds
    u = pi_step(state, -1.0, 1.0, 50.0, DT, 3.0)
    assert u < 3.0 - 0.9
    assert abs(state[0]) <= 3.0


def test_pd_speed_loop_is_eq_15_with_plain_difference() -> None:
    assert PDSpeedController(kp=0.5, kd=0.01).step(2.0, DT) == 1.0  # no derivative kick
    u0 = PDSpeedController(kp=0.5, kd=0.01)
    u0.step(2.0, DT)
    assert u0.step(3.0, DT) == pytest.approx(0.5 * 3 + 0.01 * (3 - 2) / DT)


def test_pd_speed_loop_filter_smooths_the_derivative() -> None:
    raw, filt = PDSpeedController(kp=0, kd=1, u_limit=1e9), PDSpeedController(
        kp=0, kd=1, tau_d_s=0.01, u_limit=1e9
    )
    for c in (raw, filt):
        c.step(0.0, DT)
    assert filt.step(1.0, DT) == pytest.approx(raw.step(1.0, DT) * DT / (0.01 + DT))


def test_pd_output_is_clipped_to_the_supply() -> None:
    assert PDSpeedController(kp=100, kd=0).step(1.0, DT) == 12.0
    assert PDSpeedController(kp=100, kd=0).step(-1.0, DT) == -12.0


def test_outer_none_is_npctrl_speed_loop_only() -> None:
    params = TABLE_III.pitch.params()
    state = np.zeros(PI_STATE_SIZE)
    assert outer_step(OUTER_NONE, state, 5.0, TABLE_III.fis_pitch.pack(), params, DT) == 0.0
    assert not state.any()


def test_dual_loop_maps_rates_through_eq_14() -> None:
    fis = TABLE_III.fis_pitch.pack()
    p = TABLE_III.pitch.params()
    s1, s2 = dual_loop_step(
        OUTER_NONE, np.zeros(PI_STATE_SIZE), np.zeros(PI_STATE_SIZE), fis, fis, p, p, NO_COMP,
        np.zeros(COMP_STATE_SIZE), 10.0, 20.0, 2.0, 3.0, 10.0, 20.0, 0.5, DT,
    )
    assert (s1, s2) == (0.5 * 2 + 3, -0.5 * 2 + 3)


def test_dual_loop_adds_the_outer_correction_to_the_trajectory_rate() -> None:
    fis = TABLE_III.fis_pitch.pack()
    pp, pa = TABLE_III.pitch.params(), TABLE_III.azimuth.params()
    for mode in (OUTER_PI, OUTER_FPI):
        sp, sa = np.zeros(PI_STATE_SIZE), np.zeros(PI_STATE_SIZE)
        s1, s2 = dual_loop_step(mode, sp, sa, fis, fis, pp, pa, NO_COMP,
                                np.zeros(COMP_STATE_SIZE), 10.2, 20.0, 0.0, 0.0, 10.0, 20.0,
                                0.6, DT)  # fmt: skip
        corr = outer_step(mode, np.zeros(PI_STATE_SIZE), 0.2, fis, pp, DT)
        assert corr > 0  # pitch below target -> positive pitch-rate correction
        assert (s1, s2) == pytest.approx((0.6 * corr, -0.6 * corr), rel=1e-12)


def test_python_wrappers_compute_what_the_kernels_compute() -> None:
    errors = np.sin(np.arange(200) * 0.05)
    fpi = FPIController(TABLE_III.fis_pitch.pack(), 35.5, 87.1, 1.06, 0.001, 11.49, 11.46, 20.0)
    pi = PIController(35.5, 87.1, 20.0)
    s_f, s_p = np.zeros(PI_STATE_SIZE), np.zeros(PI_STATE_SIZE)
    for e in errors:
        assert fpi.step(e, DT) == fpi_step(
            s_f, e, TABLE_III.fis_pitch.pack(), 35.5, 87.1, 1.06, 0.001, 11.49, 11.46, DT, 20.0
        )
        assert pi.step(e, DT) == pi_step(s_p, e, 35.5, 87.1, DT, 20.0)


def test_dual_loop_controller_matches_the_kernel_step_by_step() -> None:
    ctrl = DualLoopController(TABLE_III)
    fp, fa = TABLE_III.packed()
    sp, sa = np.zeros(PI_STATE_SIZE), np.zeros(PI_STATE_SIZE)
    sc = np.zeros(COMP_STATE_SIZE)
    for t in range(100):
        meas = 10 + 0.01 * t
        args = dict(pitch_ref_deg=10.5, azimuth_ref_deg=-5.0, pitch_rate_ref_deg_s=1.0,
                    azimuth_rate_ref_deg_s=-2.0, pitch_deg=meas, azimuth_deg=-5.1,
                    dtheta_dpitch=0.49, dt_s=DT)
        got = ctrl.step(**args)
        want = dual_loop_step(OUTER_FPI, sp, sa, fp, fa, TABLE_III.pitch.params(),
                              TABLE_III.azimuth.params(), NO_COMP, sc, *args.values())
        assert got == want


def test_filtered_error_rate_is_a_first_order_low_pass_and_zero_tau_is_raw() -> None:
    fis = TABLE_III.fis_pitch.pack()
    rng = np.random.default_rng(4)
    errors = np.cumsum(rng.normal(0, 0.01, 300))
    raw, off, filt = (np.zeros(PI_STATE_SIZE) for _ in range(3))
    ec_f = 0.0
    tau = 0.05
    for j, e in enumerate(errors):
        u_raw = fpi_step(raw, e, fis, 10.0, 20.0, 1.0, 0.5, 5.0, 5.0, DT, 20.0)
        assert fpi_step(off, e, fis, 10.0, 20.0, 1.0, 0.5, 5.0, 5.0, DT, 20.0, 0.0) == u_raw
        ec = (e - errors[j - 1]) / DT if j else 0.0
        ec_f = (tau * ec_f + DT * ec) / (tau + DT)
        fpi_step(filt, e, fis, 10.0, 20.0, 1.0, 0.5, 5.0, 5.0, DT, 20.0, tau)
        assert filt[3] == pytest.approx(ec_f, rel=1e-12, abs=1e-15)
    assert raw[3] == 0.0  # tau 0: the paper's raw differencing, no filter state


def test_backlash_compensation_closes_the_loop_on_the_slider_estimate() -> None:
    fis = TABLE_III.fis_pitch.pack()
    pp, pa = TABLE_III_PI.pitch.params(), TABLE_III_PI.azimuth.params()
    comp = BacklashCompensation(0.4, 0.2, 0.5).params()
    k = 0.6
    # both sliders were driven forward on the last tick: each trails its pinion by tanh * gap/2
    sc = np.array([30.0, 30.0])
    sp, sa = np.zeros(PI_STATE_SIZE), np.zeros(PI_STATE_SIZE)
    s1, s2 = dual_loop_step(OUTER_PI, sp, sa, fis, fis, pp, pa, comp, sc,
                            10.0, 20.0, 0.0, 0.0, 10.0, 20.0, k, DT)
    d1, d2 = -0.2 * np.tanh(60.0), -0.1 * np.tanh(60.0)
    e_pitch, e_az = -(d1 - d2) / (2 * k), -(d1 + d2) / 2  # the estimate lags: positive error
    want_p = outer_step(OUTER_PI, np.zeros(PI_STATE_SIZE), e_pitch, fis, pp, DT)
    want_a = outer_step(OUTER_PI, np.zeros(PI_STATE_SIZE), e_az, fis, pa, DT)
    assert (s1, s2) == pytest.approx((k * want_p + want_a, -k * want_p + want_a), rel=1e-12)
    assert (sc[0], sc[1]) == (s1, s2)  # remembered for the next tick's side
    # zero gaps: bit-identical to no compensation
    a = dual_loop_step(OUTER_PI, np.zeros(PI_STATE_SIZE), np.zeros(PI_STATE_SIZE), fis, fis,
                       pp, pa, NO_COMP, np.array([30.0, -30.0]), 10.1, 20.0, 0.0, 0.0, 10.0,
                       20.0, k, DT)  # fmt: skip
    b = dual_loop_step(OUTER_PI, np.zeros(PI_STATE_SIZE), np.zeros(PI_STATE_SIZE), fis, fis,
                       pp, pa, NO_COMP, np.zeros(2), 10.1, 20.0, 0.0, 0.0, 10.0, 20.0, k, DT)
    assert a == b
    with pytest.raises(ValueError, match="speed_scale_deg_s = 0.0 must be > 0"):
        BacklashCompensation(0.2, 0.2, 0.0)
    cfg = replace(TABLE_III, backlash=BacklashCompensation(0.3, 0.25, 1.0))
    assert OuterLoopConfig.from_dict(cfg.to_dict()).backlash == cfg.backlash


def test_table_iii_preset_holds_the_papers_values() -> None:
    p, a = TABLE_III.pitch, TABLE_III.azimuth
    assert (p.kp0, p.ki0, p.k_e, p.k_ec, p.ku1, p.ku2) == (35.516, 87.139, 1.0579, 0.001,
                                                          11.49, 11.4649)
    assert (a.kp0, a.ki0, a.k_e, a.k_ec, a.ku1, a.ku2) == (31.204, 97.585, 3.0, 1.1911,
                                                          3.627, 6.6885)
    assert TABLE_III.mode == "fpi" and PRESETS["table-iii-pi"].mode == "pi"


def test_outer_config_json_round_trip() -> None:
    back = OuterLoopConfig.from_dict(json.loads(json.dumps(TABLE_III.to_dict())))
    assert back.to_dict() == TABLE_III.to_dict()


def test_bad_gain_is_refused_naming_it() -> None:
    with pytest.raises(ValueError, match="ki0 = nan"):
        AxisGains(kp0=1.0, ki0=float("nan"))
    with pytest.raises(ValueError, match="mode = 'pid'"):
        OuterLoopConfig(mode="pid", pitch=TABLE_III.pitch, azimuth=TABLE_III.azimuth)


def test_lut_inference_config_tracks_exact_closely() -> None:
    from dataclasses import replace

    lut = DualLoopController(replace(TABLE_III, inference="lut"))
    exact = DualLoopController(TABLE_III)
    for t in range(50):
        args = dict(pitch_ref_deg=10 + 0.02 * t, azimuth_ref_deg=0.0, pitch_rate_ref_deg_s=0.0,
                    azimuth_rate_ref_deg_s=0.0, pitch_deg=10.0, azimuth_deg=0.05,
                    dtheta_dpitch=0.5, dt_s=DT)
        assert lut.step(**args) == pytest.approx(exact.step(**args), abs=0.05)


def test_the_wrappers_take_ints_without_compiling_another_kernel() -> None:
    """An int where a float is meant gives the float's result and no new compiled copy of
    the kernel (a copy takes seconds to compile, inside a control tick)."""
    ctrl_f, ctrl_i = DualLoopController(TABLE_III), DualLoopController(TABLE_III)
    floats = dict(pitch_ref_deg=10.0, azimuth_ref_deg=20.0, pitch_rate_ref_deg_s=0.0,
                  azimuth_rate_ref_deg_s=0.0, pitch_deg=9.0, azimuth_deg=20.0,
                  dtheta_dpitch=0.5, dt_s=DT)  # fmt: skip
    want = ctrl_f.step(**floats)
    compiled = len(dual_loop_step.signatures)
    ints = {k: int(v) if k != "dt_s" else v for k, v in floats.items() if k != "dtheta_dpitch"}
    assert ctrl_i.step(**ints, dtheta_dpitch=0.5) == want
    assert len(dual_loop_step.signatures) == compiled
    assert PDSpeedController(kp=2.0, kd=0.0).step(1.0, DT) == 2.0
    compiled = len(pd_speed_step.signatures)
    assert PDSpeedController(kp=2, kd=0).step(1, DT) == 2.0
    assert len(pd_speed_step.signatures) == compiled

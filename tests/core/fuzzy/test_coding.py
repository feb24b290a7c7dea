"""Feature coding (Eqs. 18-21) and full coding of the fuzzy system (section 4.2)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pedestal_core.fuzzy import TABLE_II_RULES, FuzzyError, table_ii_system
from pedestal_core.fuzzy.coding import (
    feature_rules,
    feature_system,
    feature_vertices,
    full_bounds,
    full_integrality,
    full_size,
    full_system,
    full_vector,
)


def test_p_equal_one_gives_evenly_spaced_vertices() -> None:
    np.testing.assert_allclose(feature_vertices(1.0, 1), [-3, -2, -1, 0, 1, 2, 3], atol=1e-15)
    np.testing.assert_allclose(feature_vertices(1.0, -1), [-3, -2, -1, 0, 1, 2, 3], atol=1e-15)


def test_l_chooses_concentration_towards_zero_or_the_boundary() -> None:
    towards_zero = feature_vertices(0.5, -1)  # P = 2
    towards_edge = feature_vertices(0.5, 1)  # P = 0.5
    assert towards_zero[4] == pytest.approx(3 * (1 / 3) ** 2)
    assert towards_edge[4] == pytest.approx(3 * (1 / 3) ** 0.5)
    assert towards_zero[3] == towards_edge[3] == 0.0  # Z stays put


@settings(max_examples=30, deadline=None)
@given(st.floats(0.1, 1.0), st.sampled_from([-1, 1]))
def test_vertices_are_symmetric_ordered_and_span_the_universe(m: float, l: int) -> None:
    v = feature_vertices(m, l)
    np.testing.assert_allclose(v, -v[::-1], atol=1e-12)
    assert np.all(np.diff(v) > 0) and v[0] == -3 and v[-1] == 3


def test_feature_system_with_p_one_has_the_default_sets() -> None:
    fs = feature_system(((1, 1), (1, 1)), (1, 1), ((45, 1), (45, -1)))
    ref = table_ii_system()
    np.testing.assert_allclose(fs.input_sets, ref.input_sets, atol=1e-15)
    np.testing.assert_allclose(fs.output_sets, ref.output_sets, atol=1e-15)


def test_theta_45_fills_a_table_ii_like_rule_base() -> None:
    dkp = feature_rules(1.0, 1, 45.0, 1)
    assert dkp[0, 0] == 6 and dkp[6, 6] == 0 and dkp[3, 3] == 3  # PB at NB/NB, NB at PB/PB
    assert (dkp == TABLE_II_RULES[0]).sum() >= 40  # 41 of Table II's 49 dKp rules
    assert (feature_rules(1.0, 1, 45.0, -1) == TABLE_II_RULES[1]).sum() >= 38


def test_j_minus_one_reverses_the_fill() -> None:
    for theta in (0.0, 30.0, 45.0, 100.0, 170.0):
        up = feature_rules(0.7, -1, theta, 1)
        np.testing.assert_array_equal(feature_rules(0.7, -1, theta, -1), 6 - up)


def test_theta_90_fills_by_rows_top_to_bottom() -> None:
    rules = feature_rules(1.0, 1, 90.0, 1)
    # ec is the vertical axis: the top row (ec = PB) is NB, the bottom (ec = NB) is PB
    assert (rules[6] == 0).all() and (rules[0] == 6).all() and (rules[3] == 3).all()


def test_theta_0_fills_by_columns() -> None:
    rules = feature_rules(1.0, 1, 0.0, 1)
    assert (rules[:, 6] == 0).all() and (rules[:, 0] == 6).all()


def test_feature_parameters_out_of_range_are_refused() -> None:
    with pytest.raises(FuzzyError, match="l = 0.5"):
        feature_vertices(0.5, 0.5)
    with pytest.raises(FuzzyError, match="theta_deg = 200"):
        feature_rules(0.5, 1, 200.0, 1)
    with pytest.raises(FuzzyError, match="j = 0"):
        feature_rules(0.5, 1, 20.0, 0)


def test_full_coding_round_trips_the_default_system() -> None:
    fs = table_ii_system()
    back = full_system(full_vector(fs))
    np.testing.assert_allclose(back.input_sets, fs.input_sets)
    np.testing.assert_allclose(back.output_sets, fs.output_sets)
    np.testing.assert_array_equal(back.rules, fs.rules)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_any_point_in_the_full_coding_bounds_decodes_to_a_valid_ordered_system(seed: int) -> None:
    rng = np.random.default_rng(seed)
    b = np.array(full_bounds())
    x = rng.uniform(b[:, 0], b[:, 1])
    fs = full_system(x)  # FuzzySystem validates a <= b <= c, sigma > 0, rule indices
    assert np.all(np.diff(fs.input_sets[:, :, 0], axis=1) >= 0)
    assert np.all(np.diff(fs.output_sets[:, :, 1], axis=1) >= 0)
    assert fs.input_sets[:, :, 0].min() >= -3 and fs.input_sets[:, :, 0].max() <= 3
    assert -3 <= fs.evaluate(*rng.uniform(-3, 3, 2))[0] <= 3


def test_full_coding_size_and_integrality_mask_agree() -> None:
    assert full_size() == len(full_bounds()) == len(full_integrality()) == 160
    assert full_integrality().sum() == 98  # 2 x 49 rules

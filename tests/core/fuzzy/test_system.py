"""The fuzzy system of section 4.2: exact centroid, sampled mode, lookup table, Table II, I/O."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pedestal_core.fuzzy import (
    DEFAULT_LUT_SIZE,
    SET_NAMES_7,
    TABLE_II_DKI,
    TABLE_II_DKP,
    FuzzyError,
    FuzzySystem,
    even_input_sets,
    even_output_sets,
    feature_system,
    system_from_dict,
    system_from_fis,
    system_to_dict,
    system_to_fis,
    table_ii_system,
)
from pedestal_core.fuzzy.kernels import STACK_K_MAX

SYSTEM = table_ii_system()
inputs = st.floats(-3.0, 3.0, allow_nan=False)


def dense_centroid(fs: FuzzySystem, e: float, ec: float, out: int, n: int = 120_001) -> float:
    """The Mamdani centroid by brute force: the aggregated output on a dense grid, trapezoids.

    Rules that conclude the same output set are taken together, at the strongest one's
    firing strength: max over rules of min(w, tri) is min(max w, tri) for one triangle, so
    the grid is the same, with one pass over it per output set instead of per rule."""
    e, ec = np.clip([e, ec], *fs.universe)
    y = np.linspace(*fs.universe, n)
    mu = np.zeros_like(y)
    ins = fs.input_sets
    m_e = [float(np.exp(-0.5 * ((e - ins[0, i, 0]) / ins[0, i, 1]) ** 2)) for i in range(fs.k)]
    strength: dict[int, float] = {}
    for i_ec in range(fs.k):
        m_ec = float(np.exp(-0.5 * ((ec - ins[1, i_ec, 0]) / ins[1, i_ec, 1]) ** 2))
        for i_e in range(fs.k):
            s = int(fs.rules[out, i_ec, i_e])
            if s >= 0:
                strength[s] = max(strength.get(s, 0.0), min(m_e[i_e], m_ec))
    for s, w in strength.items():
        a, b, c = fs.output_sets[out, s]
        rise = (y - a) / (b - a) if b > a else np.where(y >= a, 1.0, 0.0)
        fall = (c - y) / (c - b) if c > b else np.where(y <= c, 1.0, 0.0)
        tri = np.clip(np.minimum(rise, fall), 0.0, 1.0)
        mu = np.maximum(mu, np.minimum(w, tri))
    return float(np.trapezoid(mu * y, y) / np.trapezoid(mu, y))


@settings(max_examples=25, deadline=None)
@given(inputs, inputs)
def test_exact_centroid_matches_dense_integration_to_1e_6(e: float, ec: float) -> None:
    dkp, dki = SYSTEM.evaluate(e, ec)
    assert dkp == pytest.approx(dense_centroid(SYSTEM, e, ec, 0), abs=1e-6)
    assert dki == pytest.approx(dense_centroid(SYSTEM, e, ec, 1), abs=1e-6)


@settings(max_examples=15, deadline=None)
@given(inputs, inputs)
def test_exact_centroid_equals_a_600001_point_integration_to_1e_9(e: float, ec: float) -> None:
    dkp, dki = SYSTEM.evaluate(e, ec)
    assert dkp == pytest.approx(dense_centroid(SYSTEM, e, ec, 0, 600_001), abs=1e-9)
    assert dki == pytest.approx(dense_centroid(SYSTEM, e, ec, 1, 600_001), abs=1e-9)


triangles = st.lists(
    st.tuples(st.floats(-3.5, 2.5), st.floats(0.4, 2.0), st.floats(0.4, 2.0)),
    min_size=7, max_size=7,
)


@settings(max_examples=15, deadline=None)
@given(triangles, triangles, inputs, inputs)
def test_exact_centroid_of_overlapping_unordered_triangles_equals_dense_integration(
    tri_p: list, tri_i: list, e: float, ec: float
) -> None:
    # sets that are no partition: up to 7 lines per interval, the general path of the kernel
    outs = np.array([[(a, a + w1, a + w1 + w2) for a, w1, w2 in t] for t in (tri_p, tri_i)])
    fs = FuzzySystem(SYSTEM.input_sets, outs, SYSTEM.rules)
    dkp, dki = fs.evaluate(e, ec)
    assert dkp == pytest.approx(dense_centroid(fs, e, ec, 0, 600_001), abs=1e-9)
    assert dki == pytest.approx(dense_centroid(fs, e, ec, 1, 600_001), abs=1e-9)


@settings(max_examples=10, deadline=None)
@given(st.permutations(range(7)), inputs, inputs)
def test_exact_centroid_of_a_partition_listed_out_of_order_equals_dense_integration(
    order: list[int], e: float, ec: float
) -> None:
    # the same partition with its sets stored in another order (rules renumbered): every
    # interval is still a pair, but its sets are not neighbours in the list
    order_a = np.array(order)
    inverse = np.argsort(order_a)
    outs = SYSTEM.output_sets[:, order_a]
    fs = FuzzySystem(SYSTEM.input_sets, outs, inverse[SYSTEM.rules])
    dkp, dki = fs.evaluate(e, ec)
    assert (dkp, dki) == pytest.approx(SYSTEM.evaluate(e, ec), abs=1e-12)
    assert dkp == pytest.approx(dense_centroid(fs, e, ec, 0, 600_001), abs=1e-9)


@settings(max_examples=5, deadline=None)
@given(inputs, inputs)
def test_exact_centroid_with_many_sets_equals_dense_integration(e: float, ec: float) -> None:
    # 17 sets a variable (the paper's have 7), in the kernel's stack buffer as any system
    k = 17
    rules = np.clip(
        np.add.outer(np.arange(k), np.arange(k)) - (k - 1) // 2, 0, k - 1
    ).astype(np.int64)
    fs = FuzzySystem(even_input_sets(k), even_output_sets(k), np.stack([rules, rules[::-1]]))
    dkp, dki = fs.evaluate(e, ec)
    assert dkp == pytest.approx(dense_centroid(fs, e, ec, 0, 600_001), abs=1e-9)
    assert dki == pytest.approx(dense_centroid(fs, e, ec, 1, 600_001), abs=1e-9)


def test_more_sets_than_the_kernels_stack_buffer_holds_are_refused_by_name() -> None:
    k = STACK_K_MAX + 1
    rules = np.zeros((2, k, k), dtype=np.int64)
    with pytest.raises(FuzzyError, match=f"k = {k} sets; at most {STACK_K_MAX} per variable"):
        FuzzySystem(even_input_sets(k), even_output_sets(k), rules)
    k = STACK_K_MAX
    rules = np.zeros((2, k, k), dtype=np.int64)
    dkp, dki = FuzzySystem(even_input_sets(k), even_output_sets(k), rules).evaluate(0.1, 0.2)
    assert np.isfinite([dkp, dki]).all()


@settings(max_examples=15, deadline=None)
@given(
    st.floats(0.1, 1.0), st.sampled_from([-1, 1]), st.floats(0.1, 1.0), st.sampled_from([-1, 1]),
    st.floats(0.0, 179.0), inputs, inputs,
)
def test_exact_centroid_holds_for_feature_coded_systems(
    m_in: float, l_in: int, m_out: float, l_out: int, theta: float, e: float, ec: float
) -> None:
    fs = feature_system(((m_in, l_in), (m_in, l_in)), (m_out, l_out), ((theta, 1), (theta, -1)))
    dkp, dki = fs.evaluate(e, ec)
    # Narrow output sets (m_out near 0.1) need a finer reference grid than the paper's, and
    # where it misses, a finer one still: in the worst case found (m_in 0.5, l_in 1, m_out
    # 0.1016, l_out -1, theta 2, e 0, ec 0.5) the trapezoids miss the exact centroid by
    # 7.0e-6 at 120,001 points, 1.9e-6 at 600,001 and 2.0e-9 at 12,000,001.
    for out, exact in enumerate((dkp, dki)):
        reference = dense_centroid(fs, e, ec, out, 600_001)
        if abs(exact - reference) > 1e-6:
            reference = dense_centroid(fs, e, ec, out, 12_000_001)
        assert exact == pytest.approx(reference, abs=1e-6)


def test_sampled_centroid_with_101_points_differs_from_exact_by_less_than_4e_2() -> None:
    grid = np.linspace(-3, 3, 41)
    worst = max(
        abs(a - b)
        for e in grid
        for ec in grid
        for a, b in zip(SYSTEM.evaluate(e, ec), SYSTEM.evaluate(e, ec, "sampled"), strict=True)
    )
    print(f"largest sampled(101) - exact difference on a 41 x 41 grid: {worst:.3e}")
    assert 1e-4 < worst < 4e-2  # a real, small sampling error (MATLAB evalfis's 101 points)


def test_sampled_centroid_converges_to_exact_with_more_points() -> None:
    exact = np.array(SYSTEM.evaluate(-1.3, 0.7))
    coarse = np.abs(np.array(SYSTEM.evaluate(-1.3, 0.7, "sampled", 101)) - exact).max()
    fine = np.abs(np.array(SYSTEM.evaluate(-1.3, 0.7, "sampled", 4001)) - exact).max()
    assert fine < coarse / 10


def test_lookup_table_error_against_exact_inference_is_below_1e_2() -> None:
    # Between grid nodes (step 0.025) the surface is smooth; the largest error over a grid that
    # falls between the nodes is reported here and must stay small.
    rng = np.random.default_rng(3)
    pts = rng.uniform(-3, 3, (400, 2))
    err = max(
        abs(a - b)
        for e, ec in pts
        for a, b in zip(SYSTEM.evaluate(e, ec), SYSTEM.evaluate(e, ec, "lut"), strict=True)
    )
    print(f"largest LUT error ({DEFAULT_LUT_SIZE}^2 grid, 400 random points): {err:.2e}")
    assert err < 1e-2


def test_lookup_table_is_exact_on_its_nodes() -> None:
    node = -3.0 + 6.0 * 37 / (DEFAULT_LUT_SIZE - 1)
    assert SYSTEM.evaluate(node, 1.5, "lut") == pytest.approx(SYSTEM.evaluate(node, 1.5), abs=1e-12)


def test_table_ii_is_stored_exactly_as_printed() -> None:
    assert TABLE_II_DKP[0] == ("PB", "PB", "PM", "PM", "PS", "Z", "Z")  # ec = NB row
    assert TABLE_II_DKI[6] == ("Z", "Z", "PS", "PM", "PM", "PB", "PB")  # ec = PB row
    names = SET_NAMES_7
    # the paper's example: e = NB and ec = NM gives dKp = PB, dKi = NB
    assert names[SYSTEM.rules[0, 1, 0]] == "PB" and names[SYSTEM.rules[1, 1, 0]] == "NB"
    assert names[SYSTEM.rules[0, 1, 6]] == "NS" and names[SYSTEM.rules[1, 1, 6]] == "Z"


def test_table_ii_surface_raises_kp_and_lowers_ki_for_large_negative_error() -> None:
    dkp, dki = SYSTEM.evaluate(-3, -3)
    assert dkp > 2.5 and dki < -2.5
    dkp, dki = SYSTEM.evaluate(3, 3)
    assert dkp < -2.5 and dki > 2.5
    assert abs(SYSTEM.evaluate(0, 0)[0]) < 0.5


def test_inputs_outside_the_universe_are_clipped() -> None:
    assert SYSTEM.evaluate(-50, 7) == SYSTEM.evaluate(-3, 3)


def test_nan_input_is_refused_naming_it() -> None:
    with pytest.raises(FuzzyError, match="ec"):
        SYSTEM.evaluate(0.0, float("nan"))


def test_unordered_triangle_is_refused_naming_set_and_values() -> None:
    outs = SYSTEM.output_sets.copy()
    outs[1, 2] = (1.0, 0.0, 2.0)
    with pytest.raises(FuzzyError, match=r"output_sets\[dki\]\[2\]"):
        FuzzySystem(SYSTEM.input_sets, outs, SYSTEM.rules)


def test_rule_index_out_of_range_is_refused() -> None:
    rules = SYSTEM.rules.copy()
    rules[0, 3, 4] = 7
    with pytest.raises(FuzzyError, match=r"rules\[dkp\]\[ec=3\]\[e=4\] = 7"):
        FuzzySystem(SYSTEM.input_sets, SYSTEM.output_sets, rules)


def test_json_round_trip_reproduces_every_output() -> None:
    fs = feature_system(((0.6, 1), (0.4, -1)), (0.8, -1), ((30.0, 1), (120.0, -1)))
    back = system_from_dict(json.loads(json.dumps(system_to_dict(fs))))
    np.testing.assert_array_equal(back.input_sets, fs.input_sets)
    np.testing.assert_array_equal(back.output_sets, fs.output_sets)
    np.testing.assert_array_equal(back.rules, fs.rules)
    assert back.evaluate(0.3, -1.1) == fs.evaluate(0.3, -1.1)


def test_json_names_rules_by_set_rows_ec_columns_e() -> None:
    data = system_to_dict(SYSTEM)
    assert data["rules"]["dkp"][1][0] == "PB"
    assert data["inputs"]["e"][3] == {"name": "Z", "type": "gaussmf", "centre": 0.0,
                                      "sigma": pytest.approx(0.4247, abs=1e-4)}


def test_json_with_unknown_rule_name_is_refused_naming_the_cell() -> None:
    data = system_to_dict(SYSTEM)
    data["rules"]["dki"][2][5] = "XL"
    with pytest.raises(FuzzyError, match=r"rules.dki\[2\]\[5\] = 'XL'"):
        system_from_dict(data)


def test_fis_round_trip_is_exact_and_holds_matlab_fields() -> None:
    fs = feature_system(((0.5, -1), (0.9, 1)), (0.7, 1), ((60.0, 1), (45.0, -1)))
    text = system_to_fis(fs)
    assert "DefuzzMethod='centroid'" in text and "NumRules=49" in text
    assert "MF1='NB':'gaussmf',[" in text and "MF7='PB':'trimf',[" in text
    back = system_from_fis(text)
    np.testing.assert_array_equal(back.input_sets, fs.input_sets)
    np.testing.assert_array_equal(back.output_sets, fs.output_sets)
    np.testing.assert_array_equal(back.rules, fs.rules)


def test_fis_with_another_defuzzifier_is_refused() -> None:
    text = system_to_fis(SYSTEM).replace("DefuzzMethod='centroid'", "DefuzzMethod='mom'")
    with pytest.raises(FuzzyError, match="DefuzzMethod = 'mom'"):
        system_from_fis(text)


def test_fis_rule_lines_are_matlab_one_based_e_then_ec() -> None:
    # e = NB (1), ec = NM (2) -> dKp = PB (7), dKi = NB (1): the paper's example rule
    assert "1 2, 7 1 (1) : 1" in system_to_fis(SYSTEM).splitlines()


def test_a_system_sent_to_another_process_keeps_its_arrays_read_only() -> None:
    """Pickled to a worker (the tuner's, the motion process), the arrays stay read-only, as
    the kernels get them in the process that built them (a writable copy would be a second
    compiled variant of every kernel, and mutable)."""
    import pickle

    fs = table_ii_system()
    fs.pack()
    fs.pack("lut", 11)
    copy = pickle.loads(pickle.dumps(fs))
    for arr in (copy.input_sets, copy.output_sets, copy.rules, copy.pack(), copy.pack("lut", 11)):
        assert not arr.flags.writeable
    assert copy.evaluate(0.3, -0.2) == fs.evaluate(0.3, -0.2)

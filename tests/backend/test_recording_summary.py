"""Session summaries: ITAE (paper Eq. 23) and error bands per axis, batch by batch."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backend.recording.columns import COLUMN_NAMES, INDEX
from backend.recording.summary import SummaryAccumulator
from pedestal_core.itae import itae


def row(
    t_s: float,
    e_pitch: float | None,
    e_az: float | None = None,
    mode: str = "trajectory",
    faults: str = "",
    e_true: tuple[float | None, float | None] = (None, None),
) -> tuple:
    values: list = [0.0] * len(COLUMN_NAMES)
    values[INDEX["t_s"]] = t_s
    values[INDEX["pitch_error_deg"]] = e_pitch
    values[INDEX["azimuth_error_deg"]] = e_az
    values[INDEX["pitch_error_true_deg"]] = e_true[0]
    values[INDEX["azimuth_error_true_deg"]] = e_true[1]
    values[INDEX["mode"]] = mode
    values[INDEX["faults"]] = faults
    values[INDEX["phase"]] = mode
    return tuple(values)


def test_constant_error_gives_the_rectangle_sum_of_e_t():
    # sum_k t_k |e| dt for t_k = k dt, k = 0..N: |e| dt^2 N (N + 1) / 2 = |e| T (T + dt) / 2,
    # the integral |e| T^2 / 2 plus the rectangle rule's half step. Loop clock starts at 50 s.
    rows = [row(50.0 + i / 200, -0.2, 0.1) for i in range(2001)]
    s = SummaryAccumulator().add_all([rows]).result()
    assert s["duration_s"] == pytest.approx(10.0)
    assert s["axes"]["pitch"]["itae"] == pytest.approx(0.2 * 10.0 * 10.005 / 2)
    assert s["axes"]["azimuth"]["itae"] == pytest.approx(0.1 * 10.0 * 10.005 / 2)
    assert s["axes"]["pitch"]["error_band_deg"] == [-0.2, -0.2]
    assert s["axes"]["pitch"]["rms_error_deg"] == pytest.approx(0.2)


def test_a_simulated_boards_recording_also_has_the_true_score_of_its_true_columns():
    rows = [row(i / 200, 0.05, -0.02, e_true=(0.05 + 0.1, -0.02 - 0.3)) for i in range(801)]
    s = SummaryAccumulator().add_all([rows]).result()
    assert set(s["scores"]) == {"measured", "true"}
    t = np.arange(801) / 200
    for axis, e_m, e_t in (("pitch", 0.05, 0.15), ("azimuth", -0.02, -0.32)):
        assert s["scores"]["measured"][axis]["itae"] == pytest.approx(itae(t, e_m + 0 * t))
        assert s["scores"]["true"][axis]["itae"] == pytest.approx(itae(t, e_t + 0 * t))
        assert s["scores"]["true"][axis]["error_band_deg"] == pytest.approx([e_t, e_t])
    assert s["axes"] == s["scores"]["measured"]


def test_a_real_boards_recording_is_scored_as_the_simulators_measured_pose_and_has_no_true():
    rows = [row(i / 200, 0.05 * math.sin(i / 30), -0.02) for i in range(801)]
    s = SummaryAccumulator().add_all([rows]).result()
    assert set(s["scores"]) == {"measured"}  # a board cannot see behind the tooth gap
    assert s["scores"]["measured"] == s["axes"]
    t = np.arange(801) / 200
    e = 0.05 * np.sin(np.arange(801) / 30)
    assert s["scores"]["measured"]["pitch"]["itae"] == pytest.approx(itae(t, e), rel=1e-12)


@settings(max_examples=40, deadline=None)
@given(
    errors=st.lists(st.one_of(st.none(), st.floats(-5, 5)), min_size=2, max_size=120),
    cuts=st.lists(st.integers(0, 120), max_size=6),
)
def test_batches_add_up_to_the_whole(errors, cuts):
    rows = [row(i * 0.005, e, None if e is None else 2 * e) for i, e in enumerate(errors)]
    whole = SummaryAccumulator().add_all([rows]).result()
    edges = sorted({0, len(rows), *[min(c, len(rows)) for c in cuts]})
    pieces = [rows[a:b] for a, b in zip(edges, edges[1:], strict=False)]
    parts = SummaryAccumulator().add_all(pieces).result()
    for axis in ("pitch", "azimuth"):
        w, p = whole["axes"][axis], parts["axes"][axis]
        assert p["samples_with_target"] == w["samples_with_target"]
        assert p["error_band_deg"] == w["error_band_deg"]
        if w["itae"] is None:
            assert p["itae"] is None
        else:
            assert p["itae"] == pytest.approx(w["itae"], rel=1e-9, abs=1e-12)


def test_samples_without_a_target_do_not_count_and_break_the_integral():
    on = [row(i * 0.01, 1.0) for i in range(101)]  # t 0..1 s
    off = [row(1.0 + i * 0.01, None, mode="idle") for i in range(1, 100)]
    on2 = [row(2.0 + i * 0.01, 1.0) for i in range(101)]  # t 2..3 s
    s = SummaryAccumulator().add_all([on + off + on2]).result()
    pitch = s["axes"]["pitch"]
    assert pitch["samples_with_target"] == 202
    # each run on its own, the idle second in between is not bridged
    t1, t2 = np.arange(101) * 0.01, 2.0 + np.arange(101) * 0.01
    assert pitch["itae"] == pytest.approx(itae(t1, np.ones(101)) + itae(t2, np.ones(101)))
    assert s["axes"]["azimuth"]["itae"] is None
    assert s["modes"] == ["trajectory", "idle"]


def test_itae_in_batches_equals_pedestal_core_itae_over_the_whole_run():
    t = np.arange(0, 5.0001, 0.005)
    e = 0.3 * np.sin(2 * math.pi * t)
    rows = [row(float(a), float(b), float(b)) for a, b in zip(t, e, strict=True)]
    s = SummaryAccumulator().add_all([rows[i : i + 333] for i in range(0, len(rows), 333)])
    expected = itae(t, e)
    assert s.result()["axes"]["pitch"]["itae"] == pytest.approx(expected, rel=1e-12)
    band = s.result()["axes"]["pitch"]["error_band_deg"]
    assert band[0] == pytest.approx(-0.3, abs=1e-6) and band[1] == pytest.approx(0.3, abs=1e-6)


def test_faults_are_listed_once_with_the_time_they_first_appeared():
    rows = [
        row(0.0, 0.0),
        row(0.005, 0.0, faults="board link lost"),
        row(0.01, 0.0, faults="board link lost; recording write failed"),
        row(0.015, 0.0, faults="board link lost"),
    ]
    faults = SummaryAccumulator().add_all([rows]).result()["faults"]
    assert faults == [
        {"fault": "board link lost", "first_t_s": 0.005},
        {"fault": "recording write failed", "first_t_s": 0.01},
    ]


def test_an_empty_session_has_zero_duration_and_no_itae():
    s = SummaryAccumulator().result()
    assert s["duration_s"] == 0.0 and s["samples"] == 0
    assert s["axes"]["pitch"]["itae"] is None

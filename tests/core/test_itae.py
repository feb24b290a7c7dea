"""ITAE (Eq. 23) and error bands on sampled signals."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pedestal_core.itae import ItaeError, error_band, itae, score


def test_constant_error_gives_e_t_squared_over_two():
    t = np.linspace(0.0, 10.0, 100_001)
    assert itae(t, np.full_like(t, 0.5)) == pytest.approx(0.5 * 100 / 2, rel=1e-4)


def test_sign_of_the_error_does_not_matter():
    t = np.linspace(0, 5, 501)
    e = np.sin(t)
    assert itae(t, e) == itae(t, -e)


@given(st.floats(0.01, 100.0))
@settings(max_examples=30, deadline=None)
def test_itae_scales_linearly_with_the_error(scale):
    t = np.linspace(0, 3, 301)
    e = np.cos(2 * t)
    assert itae(t, scale * e) == pytest.approx(scale * itae(t, e), rel=1e-12)


def test_uneven_samples_are_accepted():
    t = np.array([0.0, 1.0, 1.5, 4.0])
    e = np.array([1.0, 1.0, 1.0, 1.0])
    assert itae(t, e) == pytest.approx(0 * 1 + 1 * 0.5 + 1.5 * 2.5 + 4.0 * 2.5)


def test_error_band_and_score():
    t = np.linspace(0, 1, 11)
    s = score(t, np.linspace(-1.5, 1.3, 11), np.zeros(11))
    assert s["pitch"].band_deg == (-1.5, 1.3)
    assert s["azimuth"].itae == 0.0
    assert error_band([0.2, -0.7, 0.8]) == (-0.7, 0.8)


@pytest.mark.parametrize(
    ("t", "e", "words"),
    [
        ([0.0], [1.0], "at least 2"),
        ([0.0, 1.0], [1.0], "one length"),
        ([0.0, 0.0], [1.0, 1.0], "t_s[1] = 0.0 is not after"),
        ([0.0, 1.0], [1.0, float("nan")], "finite"),
    ],
)
def test_bad_input_is_refused(t, e, words):
    with pytest.raises(ItaeError) as exc:
        itae(t, e)
    assert words in str(exc.value)

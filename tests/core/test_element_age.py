"""pedestal_core.element_age: the age limits follow from the stated error model and beam."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from pedestal_core.element_age import (
    ElementAge,
    ElementAgeLimits,
    worst_pointing_error_deg,
)

DAY_S = 86400.0


def test_the_default_limits_are_the_documented_ones() -> None:
    limits = ElementAgeLimits.for_beamwidth(10.0)
    assert limits.warn_days == pytest.approx(1.994, abs=1e-3)
    assert limits.refuse_days == pytest.approx(11.33, abs=1e-2)


@given(st.floats(0.5, 60.0))
def test_at_each_limit_the_worst_error_is_its_fraction_of_the_beam(beam_deg: float) -> None:
    limits = ElementAgeLimits.for_beamwidth(beam_deg)
    if limits.warn_days > 0:
        assert worst_pointing_error_deg(limits.warn_days) == pytest.approx(0.1 * beam_deg)
    assert worst_pointing_error_deg(limits.refuse_days) == pytest.approx(0.5 * beam_deg)
    assert limits.warn_days <= limits.refuse_days


@given(st.floats(-400.0, 400.0), st.floats(1.0, 30.0))
def test_status_is_set_by_the_absolute_age(age_days: float, beam_deg: float) -> None:
    limits = ElementAgeLimits.for_beamwidth(beam_deg)
    age = ElementAge(0.0, age_days * DAY_S, limits)
    expected = ("too_stale" if abs(age_days) > limits.refuse_days
                else "stale" if abs(age_days) > limits.warn_days else "fresh")
    assert age.status == expected
    assert (age.message() == "") == (expected == "fresh")


def test_the_message_names_epoch_age_and_limit() -> None:
    age = ElementAge(1796990400.0, 1796990400.0 + 14.25 * DAY_S, ElementAgeLimits.for_beamwidth())
    text = age.message("--accept-stale")
    for part in ("2026-12-11T12:00:00Z", "14.2 days old", "11.3-day limit", "10 deg beam",
                 "--accept-stale"):
        assert part in text


@pytest.mark.parametrize("beam", [0.0, -1.0, 91.0, math.nan, math.inf])
def test_a_beamwidth_outside_its_range_is_refused(beam: float) -> None:
    with pytest.raises(ValueError, match="beamwidth_deg"):
        ElementAgeLimits.for_beamwidth(beam)

"""pedestal_core.jit: how every kernel is built (numpy error model, no runtime)."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from pedestal_core.jit import KERNEL_OPTIONS, kernel


@kernel()
def _doubled_in_place(a: np.ndarray) -> None:
    for i in range(a.shape[0]):
        a[i] *= 2.0


@kernel()
def _quotient(a: float, b: float) -> float:
    return a / b


@kernel()
def _new_array(n: int) -> np.ndarray:
    return np.zeros(n)


@kernel(allocates=True)
def _new_array_with_the_runtime(n: int) -> np.ndarray:
    return np.zeros(n)


def test_the_options_are_the_ones_the_module_documents() -> None:
    assert KERNEL_OPTIONS == {"cache": True, "error_model": "numpy", "_nrt": False}


def test_a_kernel_works_on_the_arrays_it_is_given_without_the_runtime() -> None:
    a = np.arange(3.0)
    _doubled_in_place(a)
    assert a.tolist() == [0.0, 2.0, 4.0]


def test_a_float_division_by_zero_gives_what_ieee_754_says_instead_of_raising() -> None:
    assert _quotient(1.0, 0.0) == math.inf
    assert math.isnan(_quotient(0.0, 0.0))


def test_only_a_kernel_that_says_it_allocates_may_make_an_array() -> None:
    with pytest.raises(numba.core.errors.TypingError):
        _new_array(3)
    assert _new_array_with_the_runtime(3).tolist() == [0.0, 0.0, 0.0]

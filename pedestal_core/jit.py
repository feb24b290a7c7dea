"""How every compiled kernel of ``pedestal_core`` is built: one decorator, :func:`kernel`.

``@kernel`` is ``numba.njit`` with these options, the same for every kernel so that the
simulator's loop, the simulated board and the live console compute identically:

* ``cache=True``: compiled once, kept on disk beside the module.
* ``error_model="numpy"``: a float division by zero gives inf or nan, as IEEE 754 says,
  instead of raising ``ZeroDivisionError``; that spares a test and a branch at every division.
  No divisor in the kernels can be zero: each is a validated positive parameter or guarded
  where it is computed.
* ``_nrt=False``: without numba's runtime, for every kernel that allocates no array (the two
  that do, run once per table or system, say ``allocates=True`` and keep it); with the runtime,
  numba counts references to every array a kernel is handed, with an atomic increment and
  decrement around each inlined call, and the pruning pass leaves most of them in the
  branchy loops of the plant: about 20 calls into the runtime per plant step, which cost
  more than the plant's arithmetic. The option is numba's own (``numba.core.options``), if
  underscored; a numba without it refuses it by name at import.

Both options change no result: the closed loop gives the same numbers to the bit
(bench_simulate compares the kernels as built against numba's defaults in one process).
``inline=True`` inlines the kernel into compiled callers (``inline="always"``), ``nogil=True``
releases the GIL while it runs, ``allocates=True`` keeps numba's runtime (``np.empty`` and
the like need it).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numba

F = TypeVar("F", bound=Callable[..., Any])

KERNEL_OPTIONS: dict[str, Any] = {"cache": True, "error_model": "numpy", "_nrt": False}
"""The options of :func:`kernel` (module docstring)."""


def kernel(
    *, inline: bool = False, nogil: bool = False, allocates: bool = False
) -> Callable[[F], F]:
    """``numba.njit`` with :data:`KERNEL_OPTIONS` (and ``inline="always"``, ``nogil``, the
    runtime)."""
    options = dict(KERNEL_OPTIONS)
    if allocates:
        del options["_nrt"]
    if inline:
        options["inline"] = "always"
    if nogil:
        options["nogil"] = True

    def decorate(fn: F) -> F:
        return numba.njit(**options)(fn)

    return decorate

"""Pickling of the small dataclasses the motion process sends every control period.

A slotted dataclass pickles by default through ``dataclasses``' own ``__getstate__`` and
``__setstate__``, Python functions that walk ``fields()`` for every object, at both ends. The
motion process pickles a :class:`~backend.motion.messages.Tick` (a tick sample, the loop's
status, its period summary and link status) 200 times a second, and the service unpickles it:
:func:`pickled_by_fields` makes such a class pickle as its constructor and its field values
in order (one C call to read them). On the 2-core machine (2026-12-24) that took a control
loop's CPU per idle tick from 596 to 479 us (the whole tick with the Tick pickled; without
sending anything it costs 353 us), and an idle `pedestal serve` from 8.4-9.5 % of a core in
the motion process and 5.2-6.1 % in the service to 6.6-8.1 % and 4.3-5.0 % (20 s, two runs
of each).
"""

from __future__ import annotations

import dataclasses
import operator
from collections.abc import Callable
from typing import Any, TypeVar

T = TypeVar("T")


def pickled_by_fields(cls: type[T]) -> type[T]:
    """Class decorator (below ``@dataclass``): pickle ``cls`` as ``cls(*field values)``.
    Every field must be an ``__init__`` parameter (checked here, at import)."""
    fields = dataclasses.fields(cls)  # type: ignore[arg-type]
    not_init = [f.name for f in fields if not f.init]
    if not_init:
        raise TypeError(f"{cls.__name__}: fields {not_init} are not __init__ parameters")
    names = [f.name for f in fields]
    get = operator.attrgetter(*names)
    values: Callable[[Any], tuple[Any, ...]] = (
        get if len(names) > 1 else lambda obj: (get(obj),)  # one name gives no tuple
    )

    def __reduce__(self: Any) -> tuple[type[T], tuple[Any, ...]]:
        return cls, values(self)

    cls.__reduce__ = __reduce__  # type: ignore[method-assign]
    return cls

"""Strict number fields for every request model at the API boundary.

A number is a JSON number: not a string (``"45"``), not a boolean (``true``), finite, and
inside stated limits that the OpenAPI schema shows (``minimum``/``maximum``). Every rate and
duration has a lower bound as well as an upper one, so that no value makes a motion endless
(``max_rate_deg_s: 1e-300``) or removes a limit (``rate_limit_deg_s: 1e308``). The service
checks the limits that depend on the configuration (envelope, motor speed) on top.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, Strict

SQLITE_MAX_INT = 2**63 - 1
"""Largest integer SQLite stores: ids and offsets above it are refused with a 422."""


StrictNumber = Annotated[float, Strict()]
"""A JSON number (an int is a number too), not a string or a boolean."""
StrictInteger = Annotated[int, Strict()]


def number_field(description: str, *, ge: float, le: float, **field: Any) -> Any:
    """The limits of a finite number in [ge, le]:
    ``x: Annotated[StrictNumber, number_field("what, unit", ge=..., le=...)]``."""
    return Field(ge=ge, le=le, allow_inf_nan=False, description=description, **field)


def _whole(value: Any) -> Any:
    """JSON Schema counts ``94.0`` as an integer; a string or a boolean is not one."""
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return value


WHOLE_NUMBER = BeforeValidator(_whole)
"""Takes ``3.0`` as the integer 3 (after :func:`integer_field`'s limits in the annotation)."""


def integer_field(description: str, *, ge: int, le: int, **field: Any) -> Any:
    """The limits of a JSON integer in [ge, le] (``3`` or ``3.0``; not ``3.5``, ``"3"`` or
    ``true``): ``n: Annotated[StrictInteger, integer_field("what", ge=..., le=...),
    WHOLE_NUMBER]``."""
    return Field(ge=ge, le=le, description=description, **field)


class StrictBody(BaseModel):
    """Base of the request bodies: unknown fields are refused, numbers are strict."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)

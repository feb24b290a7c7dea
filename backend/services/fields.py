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


def number(description: str, *, ge: float, le: float, **field: Any) -> Any:
    """A strict finite JSON number in [ge, le] (an int is a number too)."""
    return Annotated[
        float,
        Strict(),
        Field(ge=ge, le=le, allow_inf_nan=False, description=description, **field),
    ]


def _whole(value: Any) -> Any:
    """JSON Schema counts ``94.0`` as an integer; a string or a boolean is not one."""
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return value


def integer(description: str, *, ge: int, le: int, **field: Any) -> Any:
    """A JSON integer in [ge, le] (``3`` or ``3.0``; not ``3.5``, ``"3"`` or ``true``)."""
    return Annotated[
        int, Strict(), Field(ge=ge, le=le, description=description, **field),
        BeforeValidator(_whole),
    ]


class StrictBody(BaseModel):
    """Base of the request bodies: unknown fields are refused, numbers are strict."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)

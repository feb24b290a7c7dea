"""Geometry files: the mechanism's dimensions and envelope read from TOML or a mapping and
checked against the kinematics (paper section 2, Table IV for the defaults).

The shape::

    [geometry]   # R_mm, Rp_mm, d_mm, H0_mm, L_mm, d1_mm (Table IV where omitted)
    [limits]     # pitch_min_deg, pitch_max_deg, azimuth_min_deg, azimuth_max_deg

Every loader refuses unknown keys by name and checks the result with
:func:`pedestal_core.kinematics.check_geometry`.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from pedestal_core.geometry import (
    DIMENSION_NAMES,
    ENVELOPE_NAMES,
    Envelope,
    Geometry,
    GeometryError,
)
from pedestal_core.kinematics import check_geometry


def geometry_from_mapping(data: dict[str, Any]) -> Geometry:
    """Build and check a geometry from ``{"geometry": {...}, "limits": {...}}``.

    Unknown keys are refused by name (a typo must not silently fall back to a default). The
    result is checked with :func:`pedestal_core.kinematics.check_geometry`: a mechanism that
    cannot reach the whole pitch range on the paper's assembly branch is refused here.
    """
    if not isinstance(data, dict):
        raise GeometryError("geometry file must be a table with [geometry] and [limits]")
    unknown_sections = set(data) - {"geometry", "limits"}
    if unknown_sections:
        raise GeometryError(
            f"unknown section(s) {sorted(unknown_sections)}; expected [geometry] and [limits]"
        )
    dims = _numbers(data.get("geometry", {}), DIMENSION_NAMES, "geometry")
    env = _numbers(data.get("limits", {}), ENVELOPE_NAMES, "limits")
    geometry = Geometry(**dims, envelope=Envelope(**env))
    check_geometry(geometry)
    return geometry


def _numbers(table: Any, allowed: tuple[str, ...], section: str) -> dict[str, float]:
    if not isinstance(table, dict):
        raise GeometryError(f"[{section}] must be a table")
    unknown = set(table) - set(allowed)
    if unknown:
        raise GeometryError(
            f"unknown key(s) {sorted(unknown)} in [{section}]; allowed: {', '.join(allowed)}"
        )
    out: dict[str, float] = {}
    for key, value in table.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise GeometryError(f"{section}.{key} = {value!r} must be a number")
        out[key] = float(value)
    return out


def geometry_from_toml(text: str) -> Geometry:
    """Parse TOML text (see :func:`geometry_from_mapping` for the shape)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise GeometryError(f"geometry TOML does not parse: {exc}") from exc
    return geometry_from_mapping(data)


def load_geometry(path: str | Path) -> Geometry:
    """Read and check a geometry TOML file."""
    return geometry_from_toml(Path(path).read_text(encoding="utf-8"))

"""Geometry dataclass, geometry files (geometry_loader) and refusal of geometries the
kinematics cannot serve."""

import dataclasses

import pytest

from pedestal_core.geometry import (
    TABLE_IV,
    Envelope,
    Geometry,
    GeometryError,
)
from pedestal_core.geometry_loader import geometry_from_mapping, geometry_from_toml, load_geometry

GOOD = """
[geometry]
R_mm = 124.24
Rp_mm = 42.31
d_mm = 9.4
H0_mm = 124.8
L_mm = 147.72
d1_mm = 127

[limits]
pitch_min_deg = 0
pitch_max_deg = 80
"""


def test_table_iv_is_the_default():
    g = Geometry()
    assert (g.R_mm, g.Rp_mm, g.d_mm, g.H0_mm, g.L_mm, g.d1_mm) == (
        124.24,
        42.31,
        9.4,
        124.8,
        147.72,
        127.0,
    )
    assert g.envelope == Envelope(0.0, 90.0, -180.0, 180.0)


def test_geometry_is_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        TABLE_IV.L_mm = 1.0  # type: ignore[misc]


def test_load_from_toml_file(tmp_path):
    path = tmp_path / "g.toml"
    path.write_text(GOOD)
    g = load_geometry(path)
    assert g.envelope.pitch_max_deg == 80.0
    assert g.L_mm == 147.72


def test_short_rods_are_refused_naming_the_unreachable_pitch():
    text = GOOD.replace("L_mm = 147.72", "L_mm = 120")
    with pytest.raises(GeometryError, match=r"pitch .* deg is unreachable"):
        geometry_from_toml(text)


def test_a_pitch_range_beyond_the_branch_is_refused():
    text = GOOD.replace("pitch_max_deg = 80", "pitch_max_deg = 170")
    with pytest.raises(GeometryError, match=r"pitch|monotonic"):
        geometry_from_toml(text)


@pytest.mark.parametrize(
    ("replace_from", "replace_to", "words"),
    [
        ("d_mm = 9.4", "d_mm = 50", "d_mm"),
        ("R_mm = 124.24", "R_mm = -3", "R_mm"),
        ("L_mm = 147.72", 'L_mm = "long"', "L_mm"),
        ("d1_mm = 127", "d1_mm = 127\nbogus = 1", "bogus"),
        ("pitch_max_deg = 80", "pitch_max_deg = -5", "pitch_min_deg"),
        ("[limits]", "[limitz]", "limitz"),
        ("[limits]", "[limits", "parse"),
    ],
)
def test_bad_files_name_the_field(replace_from, replace_to, words):
    with pytest.raises(GeometryError, match=words):
        geometry_from_toml(GOOD.replace(replace_from, replace_to))


def test_as_dict_round_trips():
    data = TABLE_IV.as_dict()
    data.pop("alpha_deg")
    assert geometry_from_mapping(data) == TABLE_IV

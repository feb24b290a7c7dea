"""Plant calibration against the prototype (sec. 5.2, Table VI): knobs, figures, plant file."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from pedestal_core.calibration import (
    KNOBS,
    PAPER_RATIO_NONE_PI,
    TARGETS,
    CalibrationError,
    PlantSetup,
    calibrate,
    figures,
    residuals,
    result_to_toml,
    setup_from_mapping,
    setup_from_vector,
)

PRESET = Path(__file__).resolve().parents[2] / "backend" / "plants" / "prototype.toml"


def test_a_knob_vector_sets_encoder_rate_speed_loop_friction_and_gap() -> None:
    s = setup_from_vector([2, 0, 0.05, 1.5, 2.0, 0.8])
    assert s.plant.motor.encoder_on_output_shaft and s.plant.motor.encoder_quadrature == 1.0
    assert s.controller_rate_hz == 20.0 and s.sim_config().controller_rate_hz == 20.0
    assert s.speed_gains.speed_window_s == 0.05 and s.speed_gains.kp_v_per_deg_s == 1.5
    assert s.plant.disturbances.friction_scale == 2.0
    assert s.plant.drive_train.backlash_rail_deg == 0.8
    with pytest.raises(CalibrationError, match=r"speed_kp = 9.0 must lie in \[0.05, 3.0\]"):
        setup_from_vector([0, 0, 0.05, 9.0, 1.0, 0.2])
    with pytest.raises(CalibrationError, match="the knobs are 6"):
        setup_from_vector([0, 0])


def test_residuals_are_zero_on_the_papers_own_figures() -> None:
    paper = {"pi_pitch_min_deg": -1.5, "pi_pitch_max_deg": 1.3, "pi_azimuth_min_deg": -0.7,
             "pi_azimuth_max_deg": 0.8, "ratio_none_pi": PAPER_RATIO_NONE_PI}
    r = residuals(paper)
    assert set(r) == set(TARGETS) and max(abs(v) for v in r.values()) < 1e-12
    r = residuals({**paper, "pi_pitch_min_deg": -3.0, "ratio_none_pi": 2 * PAPER_RATIO_NONE_PI})
    assert r["pi_pitch_min_deg"] == pytest.approx(-1.0) and r["ln_ratio_none_pi"] == (
        pytest.approx(np.log(2.0)))


OPEN_LOOP_REL = 0.03
"""How far the nPCtrl figures of the calibration file may move between library releases."""


def test_default_plant_is_far_from_the_prototype_and_the_preset_is_close() -> None:
    default = figures(PlantSetup(), (0,), 20.0)
    assert default["ratio_none_pi"] > 100  # our board is far better than the prototype's
    assert default["pi_pitch_max_deg"] - default["pi_pitch_min_deg"] < 0.2
    data = tomllib.loads(PRESET.read_text(encoding="utf-8"))
    setup = setup_from_mapping(data)
    cal = data["calibration"]
    fig = figures(setup, tuple(cal["seeds"]), cal["duration_s"])
    for key, value in data["calibration"]["fitted"].items():  # the file is reproducible
        # the closed-loop figures to 1e-9; the open outer loop (nPCtrl) integrates rounding
        # differences between library releases: numba 0.68 / numpy 2.4 moved it by 1.1 %
        # from the release the file was fitted with (the PI figures stayed bit-identical)
        rel = OPEN_LOOP_REL if "none" in key else 1e-9
        assert fig[key] == pytest.approx(value, rel=rel), key
    for key, value in residuals(fig).items():
        assert abs(value) < 0.25, key
        tolerance = 2 * OPEN_LOOP_REL if "none" in key else 1e-9  # ln of the ratio
        assert value == pytest.approx(data["calibration"]["residuals"][key], abs=tolerance)


def test_a_small_calibration_writes_a_plant_file_that_reads_back_as_its_setup() -> None:
    result = calibrate(seeds=(0,), duration_s=6.0, generations=1, popsize=5, seed=3,
                       validation_seeds=(7,))
    text = result_to_toml(result, "pedestal calibrate --test")
    data = tomllib.loads(text)
    assert setup_from_mapping(data) == result.setup
    assert set(data["calibration"]["residuals"]) == set(TARGETS)
    assert "itae_fpi_measured" in data["calibration"]["validation"]  # FPI: held out, scored
    for knob in KNOBS:
        assert knob.why in text  # every fitted value says its range and why it is unknown
    with pytest.raises(CalibrationError, match="unknown key"):
        setup_from_mapping({**data, "board": {"rate": 5}})

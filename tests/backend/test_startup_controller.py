"""The `controller` setting: the service starts on a preset or on a `pedestal tune` file."""

from __future__ import annotations

import json

import httpx
import pytest

from backend.app import check_settings
from backend.settings import SettingsError, load_settings
from tests.backend.conftest import run_console


def test_service_starts_on_a_named_preset(tmp_path):
    with run_console(tmp_path / "data", controller="table-iii-pi") as console:
        shown = httpx.get(console.api + "/controller", timeout=10).json()
    assert shown["mode"] == "pi"


def test_service_starts_on_a_tuning_file_as_pedestal_tune_writes_it(tmp_path):
    with run_console(tmp_path / "a") as console:
        current = httpx.get(console.api + "/controller", timeout=10).json()
    current["pitch"]["kp0"] = 12.5
    tuned = tmp_path / "tuned.json"
    tuned.write_text(json.dumps({"coding": "feature", "controller": current}))
    with run_console(tmp_path / "b", controller=str(tuned)) as console:
        shown = httpx.get(console.api + "/controller", timeout=10).json()
    assert shown["pitch"]["kp0"] == 12.5
    assert shown["mode"] == current["mode"]


@pytest.mark.parametrize(
    ("content", "words"),
    [(None, "neither a preset"), ("{not json", "not JSON"), ('{"mode": "pid"}', "mode")],
)
def test_a_bad_controller_setting_is_refused_before_start(tmp_path, content, words):
    path = tmp_path / "ctl.json"
    if content is not None:
        path.write_text(content)
    settings = load_settings({"controller": str(path), "data_dir": tmp_path}, env={})
    with pytest.raises(SettingsError, match=words):
        check_settings(settings)

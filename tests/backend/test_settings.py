"""Settings layers (defaults < TOML file < PEDESTAL_* environment < flags) and their sources."""

from __future__ import annotations

import pytest

from backend.settings import SettingsError, check_exposure, is_loopback, load_settings


def test_defaults_are_the_documented_ones():
    s = load_settings({}, env={})
    assert (s.host, s.port, s.board, s.rate_hz, s.token) == ("127.0.0.1", 8000, "sim", 200, None)
    assert set(s.sources.values()) == {"default"}


def test_file_then_environment_then_flags_win_and_each_source_is_remembered(tmp_path):
    config = tmp_path / "pedestal.toml"
    config.write_text('port = 8100\nrate_hz = 100\nhost = "127.0.0.2"\n')
    s = load_settings(
        {"config": str(config), "port": 8300},
        env={"PEDESTAL_PORT": "8200", "PEDESTAL_RATE_HZ": "150"},
    )
    assert (s.port, s.rate_hz, s.host) == (8300, 150, "127.0.0.2")
    src = s.sources
    assert (src["port"], src["rate_hz"], src["host"], src["board"]) == (
        "flag", "env", "file", "default"
    )
    assert ("port", 8300, "flag") in s.describe()


def test_the_config_file_can_come_from_the_environment(tmp_path):
    config = tmp_path / "p.toml"
    config.write_text("port = 8123\n")
    s = load_settings({}, env={"PEDESTAL_CONFIG": str(config)})
    assert s.port == 8123 and s.sources["port"] == "file"


def test_an_unknown_key_in_the_file_is_refused_by_name(tmp_path):
    config = tmp_path / "p.toml"
    config.write_text("prot = 8000\n")
    with pytest.raises(SettingsError, match=r"unknown setting\(s\) \['prot'\]"):
        load_settings({"config": str(config)}, env={})


def test_a_bad_value_names_the_setting_the_value_and_where_it_came_from():
    with pytest.raises(SettingsError) as bad:
        load_settings({}, env={"PEDESTAL_RATE_HZ": "fast"})
    assert "rate_hz = 'fast' (environment PEDESTAL_RATE_HZ)" in str(bad.value)
    with pytest.raises(SettingsError, match=r"port = 70000 \(command line\).*65535"):
        load_settings({"port": 70000}, env={})


def test_an_empty_optional_environment_variable_means_unset():
    assert load_settings({}, env={"PEDESTAL_TOKEN": ""}).token is None


def test_a_short_token_is_refused():
    with pytest.raises(SettingsError, match="token"):
        load_settings({"token": "abc"}, env={})


@pytest.mark.parametrize("host", ["127.0.0.1", "127.0.0.5", "::1", "localhost"])
def test_loopback_hosts_need_no_token(host):
    assert is_loopback(host)
    check_exposure(load_settings({"host": host}, env={}))


def test_other_hosts_need_a_token():
    with pytest.raises(SettingsError, match="PEDESTAL_TOKEN"):
        check_exposure(load_settings({"host": "0.0.0.0"}, env={}))
    check_exposure(load_settings({"host": "0.0.0.0", "token": "long-enough-token"}, env={}))

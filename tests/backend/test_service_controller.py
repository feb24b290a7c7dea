"""GET/PUT /controller (the outer loop: none | pi | fpi), GET /config and GET /health."""

from __future__ import annotations

from tests.backend.conftest import wait_for


def test_the_service_starts_on_table_iii_fpi(shared_console):
    with shared_console.client() as http:
        config = http.get("/controller").json()
    assert config["mode"] == "fpi"
    assert config["pitch"]["kp0"] == 35.516 and config["azimuth"]["ki0"] == 97.585


def test_put_controller_switches_mode_and_the_state_shows_it(console):
    with console.client() as http:
        current = http.get("/controller").json()
        reply = http.put("/controller", json={**current, "mode": "pi"})
        assert reply.status_code == 200 and reply.json()["mode"] == "pi"
        assert http.get("/state").json()["controller"] == {"mode": "pi"}
        assert http.put("/controller", json={"preset": "none"}).json()["mode"] == "none"


def test_a_step4_tuning_file_is_accepted_as_is(console):
    with console.client() as http:
        current = http.get("/controller").json()
        tuned = {"coding": "feature", "seed": 1, "controller": {**current, "mode": "fpi"}}
        tuned["controller"]["pitch"]["kp0"] = 30.0
        reply = http.put("/controller", json=tuned)
        assert reply.status_code == 200 and reply.json()["pitch"]["kp0"] == 30.0


def test_a_tuned_controller_with_backlash_compensation_and_ec_filter_is_taken(console):
    with console.client() as http:
        current = http.get("/controller").json()
        assert current["backlash"]["gap1_deg"] == 0.0  # off by default
        tuned = {**current, "backlash": {"gap1_deg": 0.21, "gap2_deg": 0.19,
                                         "speed_scale_deg_s": 1.5},
                 "pitch": {**current["pitch"], "tau_ec_s": 0.02}}
        reply = http.put("/controller", json={"controller": tuned})
        assert reply.status_code == 200, reply.text
        got = http.get("/controller").json()
        assert got["backlash"] == tuned["backlash"] and got["pitch"]["tau_ec_s"] == 0.02


def test_bad_gains_are_refused_with_422_naming_the_field(shared_console):
    with shared_console.client() as http:
        current = http.get("/controller").json()
        bad = {**current, "pitch": {**current["pitch"], "rate_limit_deg_s": -1}}
        reply = http.put("/controller", json=bad)
        assert reply.status_code == 422
        assert reply.json()["detail"][0]["loc"] == ["body", "pitch", "rate_limit_deg_s"]
        bad_gap = http.put("/controller", json={**current, "backlash": {"gap1_deg": -0.1}})
        assert bad_gap.status_code == 422
        assert bad_gap.json()["detail"][0]["loc"] == ["body", "backlash", "gap1_deg"]
        unknown = http.put("/controller", json={"preset": "magic"})
        assert unknown.status_code == 422 and "table-iii" in unknown.json()["detail"][0]["msg"]
        assert http.get("/controller").json()["mode"] == "fpi"


def test_changing_the_controller_while_moving_is_refused_with_409(console):
    with console.client() as http:
        http.post("/goto", json={"pitch_deg": 80, "azimuth_deg": 0, "max_rate_deg_s": 2})
        reply = http.put("/controller", json={"preset": "table-iii-pi"})
        assert reply.status_code == 409 and "mode is goto" in reply.json()["detail"]


def test_config_reports_geometry_limits_rates_and_versions(shared_console):
    with shared_console.client() as http:
        config = http.get("/config").json()
    assert config["geometry"]["R_mm"] == 124.24
    assert config["limits"]["pitch_max_deg"] == 90
    assert 19 < config["limits"]["max_rate_deg_s"] < 21
    assert config["rates"]["loop_rate_hz"] == 200
    assert config["versions"]["pedestal"]


def test_health_is_ok_while_the_loop_runs(shared_console):
    with shared_console.client() as http:
        health = http.get("/health").json()
        assert health["status"] == "ok" and health["control_loop_running"]
        wait_for(lambda: http.get("/state").json()["loop"]["ticks"] > 10)


def test_the_dashboard_is_served_at_the_root(shared_console):
    with shared_console.client() as http:
        page = http.get(shared_console.base_url + "/")
    assert page.status_code == 200 and "<html" in page.text.lower()


def test_openapi_docs_list_the_api(shared_console):
    with shared_console.client() as http:
        spec = http.get(shared_console.base_url + "/openapi.json").json()
    for path in ("/api/v1/state", "/api/v1/goto", "/api/v1/trajectories", "/api/v1/controller"):
        assert path in spec["paths"]


def test_the_openapi_document_types_every_figure_of_the_config(shared_console):
    """A client finds each figure of GET /config in one named field (the rate limit the
    dashboard checks its go-to and jog against is limits.max_rate_deg_s)."""
    with shared_console.client() as http:
        spec = http.get(shared_console.base_url + "/openapi.json").json()
        config = http.get("/config").json()
    schemas = spec["components"]["schemas"]
    for model, section in (("GeometryPublic", "geometry"), ("LimitsPublic", "limits"),
                           ("RatesPublic", "rates")):  # fmt: skip
        properties = schemas[model]["properties"]
        assert set(properties) == set(config[section]), model
        assert all(p["type"] == "number" for p in properties.values()), model
    assert "max_rate_deg_s" in schemas["LimitsPublic"]["required"]

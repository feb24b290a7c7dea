"""The fault mode: a pose beyond the envelope's margin latches a fault with motors off, which
/state, /health and the refusals report (the simulated pedestal started outside a narrowed
envelope; a lost serial link is tested with the board emulator)."""

from __future__ import annotations

from tests.backend.conftest import wait_for

NARROW = """
[geometry]
R_mm = 124.24
Rp_mm = 42.31
d_mm = 9.4
H0_mm = 124.8
L_mm = 147.72
d1_mm = 127

[limits]
pitch_min_deg = 0
pitch_max_deg = 40
azimuth_min_deg = -180
azimuth_max_deg = 180
"""


def test_a_pose_beyond_the_envelope_margin_faults_with_motors_off_until_it_is_fixed(
    console_factory, tmp_path
):
    geometry = tmp_path / "narrow.toml"
    geometry.write_text(NARROW)
    # the simulated pedestal rests at pitch 45, 5 deg above this envelope's 40
    c = console_factory(geometry_file=str(geometry))
    with c.client() as http:
        state = wait_for(lambda: (s := http.get("/state").json())["mode"] == "fault" and s)
        assert any("pitch_deg = 45.00" in f and "[0, 40]" in f for f in state["faults"])
        assert state["motors"]["speed1_ref_deg_s"] == 0.0
        health = http.get("/health").json()
        assert health["status"] == "degraded" and health["problems"]
        refused = http.post("/goto", json={"pitch_deg": 30, "azimuth_deg": 0})
        assert refused.status_code == 409 and "fault" in refused.json()["detail"]
        # reset clears the latch, but the pose is still outside: the next tick faults again
        http.post("/reset")
        wait_for(lambda: http.get("/state").json()["mode"] == "fault")


def test_after_an_envelope_fault_the_operator_recovers_with_a_slow_move_back_inside(
    console_factory, tmp_path
):
    """POST /recover clears an envelope fault and moves slowly back to the
    nearest pose 0.5 deg inside; nothing else is taken until then; then it holds."""
    geometry = tmp_path / "narrow.toml"
    geometry.write_text(NARROW)
    c = console_factory(geometry_file=str(geometry))
    with c.client() as http:
        wait_for(lambda: http.get("/state").json()["mode"] == "fault")
        assert http.post("/recover").status_code == 202
        state = http.get("/state").json()
        assert state["mode"] == "recover" and state["faults"] == []
        assert state["goal"]["pitch_deg"] == 39.5  # the nearest pose 0.5 deg inside
        for refused in (
            http.post("/goto", json={"pitch_deg": 30, "azimuth_deg": 0}),
            http.post("/jog", json={"pitch_rate_deg_s": 1, "azimuth_rate_deg_s": 0}),
            http.post("/trajectories/t-0/start"),
            http.put("/controller", json={"preset": "table-iii"}),
        ):
            assert refused.status_code in (404, 409)
            if refused.status_code == 409:
                assert "recover" in refused.json()["detail"]
        again = http.post("/recover")
        assert again.status_code == 409 and "only after an envelope fault" in again.json()["detail"]
        rates = []

        def inside_and_holding() -> bool:
            s = http.get("/state").json()
            assert s["mode"] in ("recover", "hold"), s["faults"]
            rates.append(abs(s["motors"]["speed1_ref_deg_s"]))
            return s["mode"] == "hold" and s["pitch_deg"] <= 40.0

        wait_for(inside_and_holding, timeout_s=60)
        # a slow move: 2 deg/s of pitch asks a slider for at most k * 2 + correction
        assert max(rates) < 10.0
        moved = http.post("/goto", json={"pitch_deg": 30, "azimuth_deg": 0})
        assert moved.status_code == 202


def test_recover_is_refused_outside_an_envelope_fault(console):
    with console.client() as http:
        idle = http.post("/recover")
        assert idle.status_code == 409 and "mode idle" in idle.json()["detail"]
        http.post("/estop")
        estop = http.post("/recover")
        assert estop.status_code == 409 and http.get("/state").json()["mode"] == "estop"

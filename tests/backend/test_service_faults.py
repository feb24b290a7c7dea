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

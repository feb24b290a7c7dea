"""CommandService's read-outs for the doors and routes (mode, goal, envelope, rate_hz, health),
on the real console wiring before the motion process is started."""

from __future__ import annotations

from backend.app import build_console
from backend.settings import load_settings
from pedestal_core.modes import Mode


def test_before_the_motion_process_runs_health_says_why_it_is_degraded():
    console = build_console(load_settings({"rate_hz": 100}, env={}))
    commands = console.commands
    health = commands.health()
    assert health.running is False and health.mode == Mode.IDLE
    assert health.problems[0] == "control loop not running (motion process: starting)"
    assert health.board_connected is False
    assert any(p.startswith("board link down") for p in health.problems)
    assert health.motion.running is False and health.motion.restarts == 0
    assert commands.mode == Mode.IDLE and commands.goal is None
    assert commands.rate_hz == 100
    assert commands.envelope == console.geometry.envelope

"""``GET /health``: is the service up, is the control loop running, what is wrong."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, Field


class HealthPublic(BaseModel):
    status: str
    control_loop_running: bool
    board_connected: bool
    mode: str
    problems: list[str]
    motion: dict[str, Any] = Field(
        description="the motion process: running, pid, scheduling (SCHED_FIFO or the nice "
        "level it got), restarts, dropped_ticks (tick samples the service was too slow to "
        "read), last_exit (how the last one ended), last_estop (written_tick, applied_tick: "
        "the tick that sent it to the board, applied_at_s: that tick's start on "
        "CLOCK_MONOTONIC), null before the first estop; commands_sent (commands the service "
        "sent it)",
    )
    recording: dict[str, Any] | None = Field(
        None,
        description="the session recorder: ok, error (read-only or full data directory), "
        "data_dir, active_session_id, queue_depth, dropped_samples, committed_samples",
    )

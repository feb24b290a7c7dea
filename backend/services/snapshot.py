"""Builds the state snapshot (:class:`~backend.services.state.StatePublic`) from the control
loop's latest tick, outside the tick, and caches it (and its JSON) until the next tick, so 20
WebSocket clients and a REST poller cost one build and one encode per tick at most.

What other components add to it (the running trajectory's name, a forced unwind, the session
being recorded, their own problems) they add as a :class:`SnapshotContributor`, registered with
:meth:`SnapshotCache.register`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from backend.control_loop import TickSample
from backend.motion import MotionClient
from backend.services.state import (
    AttitudePublic,
    ControllerSummary,
    LinkPublic,
    LoopStats,
    MotorsPublic,
    RecordingPublic,
    StatePublic,
    TrajectoryProgress,
    UnwindPublic,
)
from pedestal_core.modes import Mode


def _finite_or_zero(x: float) -> float:
    return x if math.isfinite(x) else 0.0


@dataclass(frozen=True)
class SnapshotContext:
    """What a contributor is told at each build: the loop's time, mode and goal."""

    t_s: float
    mode: Mode
    goal: tuple[float, float] | None
    """(pitch_deg, azimuth_deg) the loop moves to or holds, None without one."""


@dataclass(frozen=True)
class SnapshotPart:
    """One component's part of a snapshot. Faults of all contributors are listed after the
    loop's, in the order they registered; of the other fields the first one given counts."""

    faults: tuple[str, ...] = ()
    """Problems that do not stop the loop (the recorder: a read-only or full data directory)."""
    trajectory: TrajectoryProgress | None = None
    recording: RecordingPublic | None = None
    unwind: UnwindPublic | None = None
    """A forced unwind in progress (rotctld)."""


class SnapshotContributor(Protocol):
    """A component that adds to the state snapshot (:meth:`SnapshotCache.register`); asked
    once per build, outside the tick, so it must answer from what it holds (no I/O)."""

    def snapshot_part(self, context: SnapshotContext) -> SnapshotPart: ...


class SnapshotCache:
    """The latest :class:`StatePublic`, rebuilt lazily when the loop has ticked since."""

    def __init__(self, loop: MotionClient) -> None:
        self._loop = loop
        self._key: tuple[int, int] | None = None
        self._state: StatePublic | None = None
        self._json: bytes = b""
        self._json_key: tuple[int, int] | None = None
        self._contributors: list[SnapshotContributor] = []
        self._generation = 0

    def register(self, contributor: SnapshotContributor) -> Callable[[], None]:
        """Add ``contributor``'s part to every snapshot from the next one on; returns the
        function that removes it again (at the component's shutdown)."""
        self._contributors.append(contributor)
        self.invalidate()

        def unregister() -> None:
            if contributor in self._contributors:
                self._contributors.remove(contributor)
                self.invalidate()

        return unregister

    def invalidate(self) -> None:
        """Force a rebuild on the next read (after a command changed the mode between ticks)."""
        self._generation += 1

    def state(self) -> StatePublic:
        # keyed by the tick of the sample it shows (the loop's own count runs ahead of the
        # samples that reached the service), so that a state's figures are of one tick
        latest = self._loop.latest
        key = (latest.tick if latest is not None else -1, self._generation)
        if self._state is None or key != self._key:
            self._state = self._build(self._loop.latest)
            self._key = key
        return self._state

    def state_json(self) -> bytes:
        """``{"type": "state", ...}`` as bytes, encoded once per tick."""
        state = self.state()
        if self._json_key != self._key:
            body = state.model_dump_json().encode()
            self._json = b'{"type":"state",' + body[1:]
            self._json_key = self._key
        return self._json

    def _build(self, s: TickSample | None) -> StatePublic:
        loop = self._loop
        stats = loop.stats.summary()
        link = loop.board.link
        nan = math.nan
        pitch, azimuth = (s.pitch_deg, s.azimuth_deg) if s else (nan, nan)
        has_ref = s is not None and math.isfinite(s.pitch_ref_deg)
        context = SnapshotContext(t_s=s.t_s if s else 0.0, mode=loop.mode, goal=loop.goal)
        parts = [contributor.snapshot_part(context) for contributor in self._contributors]
        return StatePublic(
            t_s=s.t_s if s else 0.0,
            mode=context.mode,
            pitch_deg=pitch,
            azimuth_deg=azimuth,
            theta1_deg=s.theta1_deg if s else nan,
            theta2_deg=s.theta2_deg if s else nan,
            target=AttitudePublic(pitch_deg=s.pitch_ref_deg, azimuth_deg=s.azimuth_ref_deg)
            if has_ref and s is not None
            else None,
            goal=AttitudePublic(pitch_deg=context.goal[0], azimuth_deg=context.goal[1])
            if context.goal is not None
            else None,
            error=AttitudePublic(pitch_deg=s.pitch_error_deg, azimuth_deg=s.azimuth_error_deg)
            if has_ref and s is not None
            else None,
            motors=MotorsPublic(
                speed1_deg_s=_finite_or_zero(s.speed1_deg_s) if s else 0.0,
                speed2_deg_s=_finite_or_zero(s.speed2_deg_s) if s else 0.0,
                speed1_ref_deg_s=s.speed1_ref_deg_s if s else 0.0,
                speed2_ref_deg_s=s.speed2_ref_deg_s if s else 0.0,
                voltage1_v=_finite_or_zero(s.voltage1_v) if s else 0.0,
                voltage2_v=_finite_or_zero(s.voltage2_v) if s else 0.0,
                current1_a=_finite_or_zero(s.current1_a) if s else 0.0,
                current2_a=_finite_or_zero(s.current2_a) if s else 0.0,
            ),
            faults=list(loop.faults) + [f for part in parts for f in part.faults],
            controller=ControllerSummary(mode=loop.controller_mode),
            loop=LoopStats(
                rate_hz=loop.rate_hz,
                ticks=s.tick if s else 0,
                overruns=loop.overruns,
                period_p50_ms=stats.p50_s * 1e3,
                period_p99_ms=stats.p99_s * 1e3,
                period_max_ms=stats.max_s * 1e3,
                period_error_p99_ms=stats.error_p99_s * 1e3,
            ),
            link=LinkPublic(
                board=link.board,
                connected=link.connected,
                frames=link.frames,
                errors=link.errors,
                rtt_ms=link.rtt_ms,
                last_error=link.last_error,
                details=dict(link.details),
            ),
            trajectory=next((p.trajectory for p in parts if p.trajectory is not None), None),
            recording=next((p.recording for p in parts if p.recording is not None), None),
            unwind=next((p.unwind for p in parts if p.unwind is not None), None),
        )

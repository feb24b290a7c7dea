"""CommandService: the one path to the motors (docs/architecture.md, "Command service").

REST routes, the WebSocket, rotctld and the viser panel call these methods and nothing else
touches the control loop. Each method checks its values (``CommandInvalid`` -> 422 naming the
field, the value and the limit) and the mode (``CommandRejected`` -> 409 saying why), then
hands the command to the loop (in the motion process), which applies it between two ticks;
each returns the mode right after it was applied (what the routes answer).

Threading: the coroutines must run on the service's event loop (the control loop's thread);
from another thread (viser's callbacks) use ``asyncio.run_coroutine_threadsafe(svc.goto(...),
loop)``. :meth:`CommandService.state` only reads an immutable snapshot and is safe anywhere.

What each command does to a motion in progress:

=================== ========================================================================
goto                preempts jog, goto, hold and a trajectory; refused in estop and fault
jog                 preempts goto and hold, refreshes a jog; refused during a trajectory
                    (stop it first), in estop and fault; stops by itself after the dead-man
stop                decelerates jog, goto or a trajectory within the limits, then holds;
                    does nothing in idle, hold, estop or fault (an estop stays latched)
estop               always accepted: motors cut on the next tick, latched until reset
reset               clears estop or fault (motors off, idle); does nothing otherwise
start_trajectory    preempts jog, goto and hold (approaches the first pose first); refused
                    during another trajectory, in estop and fault
set_controller      refused while moving (jog, goto, trajectory); takes effect next tick
=================== ========================================================================
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from collections.abc import Callable, Coroutine
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel, Field

from backend.background import BACKGROUND
from backend.logs import event
from backend.motion import MotionClient, MotionHealth, MotionRefused, MotionUnavailable
from backend.services.controller import ControllerConfig, ControllerService
from backend.services.excerpt import excerpt
from backend.services.limits import MotionLimits
from backend.services.snapshot import SnapshotCache, SnapshotContext, SnapshotPart
from backend.services.state import StatePublic, TrajectoryProgress
from backend.services.telemetry import TelemetryHub
from backend.services.trajectories import (
    InvalidTrajectory,
    TrajectoryInfo,
    TrajectoryStore,
)
from pedestal_core.geometry import Envelope
from pedestal_core.kinematics import inverse
from pedestal_core.modes import MOVING, Mode

log = logging.getLogger(__name__)


class CommandRejected(Exception):
    """The current mode forbids the command (HTTP 409); ``detail`` says why and what to do."""

    def __init__(self, detail: str) -> None:
        super().__init__(detail)
        self.detail = detail


class MotionDown(CommandRejected):
    """The motion process is not running or does not answer (HTTP 503); it is restarted by
    the service (see :mod:`backend.motion.client`)."""


OPERATOR_SOURCES = frozenset({"rest"})
"""Doors that may clear an estop or a fault (:meth:`CommandService.reset`)."""
MIN_GOTO_RATE_DEG_S = 0.1
"""A goto slower than this would take hours (360 deg at 0.1 deg/s is an hour): refused."""


class CommandInvalid(ValueError):
    """A value outside its limit (HTTP 422); names the field, the value and the limit."""

    def __init__(self, field: str, value: Any, limit: str, *, message: str | None = None) -> None:
        self.field = field
        self.value = value if isinstance(value, float | bool | None) else excerpt(value)
        self.limit = limit
        self.msg = message or f"{field} = {excerpt(value)} {limit}"
        super().__init__(self.msg)


class CommandsAccepted(BaseModel):
    """The answer to an accepted motion command."""

    command: str
    mode: str = Field(description="the mode after the command")


@dataclass(frozen=True)
class ServiceHealth:
    """What ``GET /health`` reports of the control loop and the board."""

    running: bool
    """The control loop (in the motion process) is running."""
    board_connected: bool
    mode: Mode
    problems: list[str]
    """Why the loop is degraded: not running, the board link down, the loop's faults."""
    motion: MotionHealth


class TrajectoryNotFound(LookupError):
    """No stored trajectory has this id (HTTP 404)."""


def _finite(field: str, value: float) -> float:
    """A JSON number (not a string, not a boolean) that is finite as a float."""
    if not isinstance(value, int | float) or isinstance(value, bool):
        raise CommandInvalid(field, value, "must be a number (not a string or a boolean)")
    try:
        number = float(value)
    except OverflowError:
        raise CommandInvalid(field, value, "must be a finite number") from None
    if not math.isfinite(number):
        raise CommandInvalid(field, value, "must be a finite number")
    return number


def _within(field: str, value: float, low: float, high: float, unit: str) -> float:
    value = _finite(field, value)
    if not low <= value <= high:
        raise CommandInvalid(field, value, f"is outside the limit [{low:g}, {high:g}] {unit}")
    return value


JOG_COALESCE_S = 0.05
"""A jog with the rates of the jog in force, within this long of the last one forwarded, is
answered here without a round trip to the motion process: it would only refresh a dead-man
(0.5 s by default) that the forwarded one refreshed at most 50 ms before. A flood of identical
jogs (five WebSocket clients at their 50 commands/s each) then costs the loop 20 commands/s,
not 250; a jog with other rates is forwarded at once."""


class CommandService:
    """Checks and forwards every command to the control loop (in the motion process, through
    :class:`MotionClient`); see the module table. ``clock`` (seconds, monotonic) times the
    jog coalescing (:data:`JOG_COALESCE_S`); tests set it."""

    def __init__(
        self,
        loop: MotionClient,
        *,
        controller: ControllerService,
        goto_rate_deg_s: float,
        limits: MotionLimits,
        on_command: Callable[[str, str, dict[str, Any]], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._loop = loop
        self._clock = clock
        self._jog_forwarded: tuple[float, float, float] | None = None
        """(pitch_rate, azimuth_rate, clock time) of the last jog sent to the loop."""
        self.commands_logged = 0
        """Commands accepted and logged since the start: every command but the refresh of a
        jog in force (a follower such as rotctld's smoothing tells by it whether anybody else
        acted since its own last jog)."""
        self._controller = controller
        self.snapshots = SnapshotCache(loop)
        self._snapshots = self.snapshots
        self.limits = limits
        self.goto_rate_deg_s = goto_rate_deg_s
        self.max_rate_deg_s = limits.max_rate_deg_s
        self._on_command = on_command
        self._controller_lock = asyncio.Lock()
        self.trajectories = TrajectoryStore(loop.geometry, limits.max_slider_speed_deg_s)
        self.telemetry = TelemetryHub(loop)
        self.snapshots.register(self)
        loop.add_trajectory_listener(self.trajectories.observe)

    def snapshot_part(self, context: SnapshotContext) -> SnapshotPart:
        """The running trajectory (by its stored name) for the state snapshot."""
        progress = self._loop.trajectory_progress()
        if progress is None:
            return SnapshotPart()
        tid, phase, elapsed, duration = progress
        return SnapshotPart(trajectory=TrajectoryProgress(
            id=tid,
            name=self.trajectories.name_of(tid),
            phase=phase,
            elapsed_s=elapsed,
            duration_s=duration,
            progress=min(1.0, elapsed / duration) if duration > 0 else 1.0,
        ))  # fmt: skip

    @staticmethod
    async def _send(command: Coroutine[Any, Any, Mode]) -> Mode:
        """Await a command in the motion process: the mode right after it was applied; its
        refusals as :class:`CommandRejected`."""
        try:
            return await command
        except MotionRefused as exc:
            raise CommandRejected(str(exc)) from exc
        except MotionUnavailable as exc:
            raise MotionDown(str(exc)) from exc

    @property
    def control_loop(self) -> MotionClient:
        """The loop's mirror, for components that attach tick listeners (the recorder);
        doors and routes read :attr:`mode`, :attr:`goal`, :attr:`envelope`, :attr:`rate_hz`
        and :meth:`health` instead."""
        return self._loop

    @property
    def mode(self) -> Mode:
        """The loop's mode now."""
        return self._loop.mode

    @property
    def goal(self) -> tuple[float, float] | None:
        """The (pitch_deg, azimuth_deg) the loop moves to or holds, None without one."""
        return self._loop.goal

    @property
    def envelope(self) -> Envelope:
        """The motion envelope every commanded pose is checked against."""
        return self._loop.geometry.envelope

    @property
    def rate_hz(self) -> float:
        """The control loop's tick rate (the highest telemetry rate there is)."""
        return self._loop.rate_hz

    def health(self) -> ServiceHealth:
        """The loop, the board link and the motion process, for ``GET /health``."""
        loop = self._loop
        link = loop.board.link
        problems = []
        if not loop.running:
            how = loop.last_exit or "starting"
            problems.append(f"control loop not running (motion process: {how})")
        if not link.connected:
            problems.append(f"board link down: {link.last_error}")
        problems += loop.faults
        return ServiceHealth(running=loop.running, board_connected=link.connected,
                             mode=loop.mode, problems=problems, motion=loop.health())  # fmt: skip

    def _log(self, command: str, source: str, **values: Any) -> None:
        self.commands_logged += 1
        log.info("%s from %s %s", command, source, values or "",
                 extra=event("command", command=command, source=source, **values))  # fmt: skip
        if self._on_command is not None:
            self._on_command(command, source, values)

    def _refuse_in(self, command: str, *modes: Mode) -> None:
        mode = self._loop.mode
        if mode not in modes:
            return
        if mode == Mode.ESTOP:
            raise CommandRejected(f"{command} refused: estop is latched; POST /api/v1/reset")
        if mode == Mode.FAULT:
            faults = "; ".join(self._loop.faults) or "unknown"
            raise CommandRejected(
                f"{command} refused: the loop is in fault ({faults}); POST /api/v1/reset"
            )
        if mode == Mode.RECOVER:
            raise CommandRejected(
                f"{command} refused: recovering into the envelope; wait until the mode is hold"
            )
        raise CommandRejected(f"{command} refused: mode is {mode}; POST /api/v1/stop first")

    def _within_envelope(self, pitch_deg: float, azimuth_deg: float) -> tuple[float, float]:
        """The pose, checked against the envelope (``CommandInvalid`` names field and limit)."""
        env = self.envelope
        pitch = _within("pitch_deg", pitch_deg, env.pitch_min_deg, env.pitch_max_deg, "deg")
        azimuth = _within(
            "azimuth_deg", azimuth_deg, env.azimuth_min_deg, env.azimuth_max_deg, "deg"
        )
        return pitch, azimuth

    async def goto(
        self,
        pitch_deg: float,
        azimuth_deg: float,
        max_rate_deg_s: float | None = None,
        *,
        source: str,
    ) -> Mode:
        """Move to (pitch, azimuth); preempts any motion (see the module table)."""
        pitch, azimuth = self._within_envelope(pitch_deg, azimuth_deg)
        rate = self.goto_rate_deg_s
        if max_rate_deg_s is not None:
            rate = _finite("max_rate_deg_s", max_rate_deg_s)
            if not MIN_GOTO_RATE_DEG_S <= rate <= self.max_rate_deg_s:
                raise CommandInvalid(
                    "max_rate_deg_s",
                    rate,
                    f"must be in [{MIN_GOTO_RATE_DEG_S:g}, {self.max_rate_deg_s:g}] deg/s",
                )
        self._refuse_in("goto", Mode.ESTOP, Mode.FAULT, Mode.RECOVER)
        self._log("goto", source, pitch_deg=pitch, azimuth_deg=azimuth, max_rate_deg_s=rate)
        mode = await self._send(self._loop.goto(pitch, azimuth, rate))
        self._snapshots.invalidate()
        return mode

    async def jog(self, pitch_rate_deg_s: float, azimuth_rate_deg_s: float, *, source: str) -> Mode:
        """Move at these attitude rates until refreshed no more (dead-man, 0.5 s default)."""
        limit = self.max_rate_deg_s
        pr = _within("pitch_rate_deg_s", pitch_rate_deg_s, -limit, limit, "deg/s")
        ar = _within("azimuth_rate_deg_s", azimuth_rate_deg_s, -limit, limit, "deg/s")
        self._refuse_in("jog", Mode.ESTOP, Mode.FAULT, Mode.TRAJECTORY, Mode.RECOVER)
        now, last = self._clock(), self._jog_forwarded
        if (self._loop.mode == Mode.JOG and last is not None and last[:2] == (pr, ar)
                and now - last[2] < JOG_COALESCE_S):  # fmt: skip
            return Mode.JOG
        if self._loop.mode != Mode.JOG:
            self._log("jog", source, pitch_rate_deg_s=pr, azimuth_rate_deg_s=ar)
        mode = await self._send(self._loop.jog(pr, ar))
        self._jog_forwarded = (pr, ar, now)
        self._snapshots.invalidate()
        return mode

    async def stop(self, *, source: str) -> Mode:
        """Decelerate within limits, then hold."""
        self._log("stop", source)
        mode = await self._send(self._loop.stop())
        self._snapshots.invalidate()
        return mode

    async def estop(self, *, source: str) -> Mode:
        """Motors cut on the next tick; latched until :meth:`reset`."""
        self._log("estop", source)
        mode = await self._send(self._loop.estop())
        self._snapshots.invalidate()
        return mode

    async def reset(self, *, source: str) -> Mode:
        """Clear a latched estop or fault; motors stay off (idle). Only the operator's doors
        (:data:`OPERATOR_SOURCES`: REST and the dashboard, authenticated when a token is set)
        may: never rotctld or viser, which have no authentication."""
        if source not in OPERATOR_SOURCES:
            raise CommandRejected(
                f"reset refused from {source}: clearing an estop or a fault is the operator's "
                "act; POST /api/v1/reset"
            )
        self._log("reset", source)
        mode = await self._send(self._loop.reset())
        self._snapshots.invalidate()
        return mode

    async def recover(self, *, source: str) -> Mode:
        """After an envelope fault (the pose beyond the envelope margin, nothing else): clear
        it and move slowly back inside (mode ``recover``, then ``hold``); nothing but stop and
        estop is taken until then. The operator's act, like :meth:`reset`."""
        if source not in OPERATOR_SOURCES:
            raise CommandRejected(f"recover refused from {source}: the operator's act")
        if not self._loop.envelope_fault_only():
            faults = "; ".join(self._loop.faults) or "none"
            raise CommandRejected(
                f"recover refused: only after an envelope fault (mode {self._loop.mode}, "
                f"faults: {faults}); POST /api/v1/reset for the others"
            )
        self._log("recover", source, outside_deg=self._loop.outside_envelope_deg())
        mode = await self._send(self._loop.recover())
        self._snapshots.invalidate()
        return mode

    async def zero(self, pitch_deg: float, azimuth_deg: float, *, source: str) -> Mode:
        """Commissioning: the pedestal stands at this known pose; set the board's encoder
        counters to the slider angles of that pose (inverse kinematics). Only with the motors
        off (mode idle: after start-up, or estop then reset)."""
        pitch, azimuth = self._within_envelope(pitch_deg, azimuth_deg)
        if self._loop.mode != Mode.IDLE:
            raise CommandRejected(
                f"zero refused: the motors must be off (mode idle), mode is {self._loop.mode};"
                " estop then reset first"
            )
        if not self._loop.board.supports_zero:
            raise CommandRejected("zero refused: this board cannot set its encoder counters")
        theta1, theta2 = inverse(math.radians(pitch), math.radians(azimuth), self._loop.geometry)
        self._log("zero", source, pitch_deg=pitch, azimuth_deg=azimuth)
        mode = await self._send(
            self._loop.zero_encoders(math.degrees(theta1), math.degrees(theta2)))
        self._snapshots.invalidate()
        return mode

    async def create_trajectory(self, spec: dict[str, Any]) -> TrajectoryInfo:
        """Build and check a trajectory (in a worker thread); 422 names time, axis, value and
        limit of the first violation. Does not touch a motion in progress."""
        try:
            return await self.trajectories.create(spec)
        except InvalidTrajectory as exc:
            raise CommandInvalid(exc.field, exc.value, "", message=exc.message) from exc

    async def start_trajectory(self, trajectory_id: str, *, source: str) -> Mode:
        """Run a stored trajectory: approach its first pose, then follow its clock."""
        item = self.trajectories.get(trajectory_id)
        if item is None:
            raise TrajectoryNotFound(trajectory_id)
        self._refuse_in(
            "start_trajectory", Mode.ESTOP, Mode.FAULT, Mode.TRAJECTORY, Mode.RECOVER
        )
        self._log("start_trajectory", source, id=trajectory_id, trajectory_name=item.info.name)
        mode = await self._send(self._loop.start_trajectory(item.trajectory, trajectory_id))
        self._snapshots.invalidate()
        return mode

    def trajectory_info(self, trajectory_id: str) -> TrajectoryInfo:
        """A stored trajectory with its live progress when it is the one running."""
        info = self.trajectories.info(trajectory_id)
        if info is None:
            raise TrajectoryNotFound(trajectory_id)
        return info

    def get_controller(self) -> ControllerConfig:
        """The outer loop's configuration in force."""
        return self._controller.config

    async def set_controller(
        self, config: ControllerConfig, *, source: str, preset: str | None = None
    ) -> Mode:
        """Replace the outer loop; refused while moving (a gain change mid-motion bumps)."""
        self._refuse_in("set_controller", *MOVING)
        async with self._controller_lock:
            try:
                # a lookup table takes up to ~1 s to build: in a low-priority worker thread
                # (the kernel releases the GIL), never on the event loop an estop needs
                controller = await BACKGROUND.run(self._controller.prepare, config)
            except ValueError as exc:
                raise CommandInvalid("controller", config.mode, f"is refused: {exc}") from exc
            # moved meanwhile?
            self._refuse_in("set_controller", *MOVING)
            self._controller.adopt(controller, preset)
            self._log("set_controller", source, mode=config.mode, preset=preset)
            mode = await self._send(self._loop.set_controller(controller))
            self._snapshots.invalidate()
            return mode

    async def reset_loop_stats(self, *, source: str) -> Mode:
        """Restart the period statistics and the overrun count (nothing moves)."""
        self._log("reset_loop_stats", source)
        mode = await self._send(self._loop.reset_stats())
        self._snapshots.invalidate()
        return mode

    def state(self) -> StatePublic:
        """The latest snapshot (built at most once per tick), no waiting."""
        return self._snapshots.state()

    def state_json(self) -> bytes:
        """The latest snapshot as JSON bytes (encoded at most once per tick, for the WebSocket)."""
        return self._snapshots.state_json()

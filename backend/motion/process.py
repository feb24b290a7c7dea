"""The motion process: the control loop, the board and the modes, and nothing else.

Started by the service (:class:`backend.motion.client.MotionClient`) as
``python -m backend.motion CHANNEL_FD SHARED_FD PRIORITY``. It reads its
:class:`~backend.motion.messages.MotionConfig` from the channel, asks for real-time
scheduling (:func:`backend.motion.scheduling.request_realtime`), builds the board and the
:class:`~backend.control_loop.ControlLoop`, and runs it on absolute deadlines on an event
loop that holds nothing else: no HTTP, no JSON, no viser, no disk writes (logs go to stderr
through a queue). Between ticks it applies the service's commands, one at a time and none in
the last ``motion_command_guard_ms`` before a tick (what arrives then is read once that tick
has run: receiving and swapping in a lookup-table controller takes about 1 ms, and one that
arrived just before a deadline made that tick 0.6-1.3 ms late; an estop written to the shared
counter still goes to the board at once when it wakes the reader then); every tick it sends
the tick sample out (dropped, and counted, when the service is slow to read).

At the start of every tick, before the board exchange:

- a new value of the shared estop counter is applied at once (so the board gets the estop in
  that same tick: at most one period after the service wrote it, whatever is queued), unless
  the estop command the service sends after writing it arrived first and applied it (each
  value is applied once: a reset right after the estop stays in force). That command, arriving
  between ticks, takes the estop to the board at once in an exchange of its own
  (:meth:`ControlLoop.send_estop`), up to a period before the next tick would;
- if the service's heartbeat is older than ``service_timeout_s`` (the service hangs) or the
  channel is closed (the service died, e.g. ``kill -9``), the loop stops the motion: a
  decelerating stop within the acceleration limit (at most
  ``max_rate / accel`` seconds), a wait of at most :data:`SETTLE_S` for the sliders' measured
  speeds to follow, then a fault that switches the motors off. An orphaned motion
  process then closes the board (motors off) and exits. The bound from the service's last
  sign of life to motors off follows from :func:`deceleration_bound_s`.
"""

from __future__ import annotations

import asyncio
import gc
import logging
import os
import select
import signal
import socket
import sys
import time
from collections import deque
from typing import Any

from backend.boards import make_board
from backend.control_loop import ControlLoop, TickSample
from backend.logs import EVENT_FIELDS, configure_logging, event
from backend.motion.channel import Channel, ChannelClosed, SharedBlock
from backend.motion.messages import (
    Command,
    Hello,
    LogEntry,
    MotionConfig,
    MotionStatus,
    Reply,
    Tick,
)
from backend.motion.scheduling import request_realtime
from backend.timer_selector import PreciseEpollSelector
from pedestal_core.modes import MOVING, Mode

log = logging.getLogger("backend.motion")

COMMANDS_PER_WAKEUP = 32
"""Commands applied per read of the channel before the loop yields to its next tick."""
CONFIG_TIMEOUT_S = 60.0
SERVICE_LOST = "service process gone"
SERVICE_SILENT = "service silent"

COMMAND_NAMES = frozenset({
    "goto", "jog", "stop", "estop", "reset", "recover", "zero_encoders", "start_trajectory",
    "set_controller", "reset_stats", "shutdown",
})  # fmt: skip


REST_SPEED_DEG_S = 0.5
"""A slider whose measured speed is below this counts as stopped: just above one encoder count
per speed window of the simulated and emulated boards (0.41 deg/s), whose reading at rest
dithers between 0 and that."""
SETTLE_S = 0.25
"""How long a controlled stop waits, once the reference is at rest, for the sliders' measured
speeds to fall below :data:`REST_SPEED_DEG_S` before the motors are switched off anyway (the
speed loop's lag; on a loaded machine a slider was still at 0.83 deg/s when the reference
came to rest)."""


def deceleration_bound_s(config: MotionConfig) -> float:
    """Longest controlled stop: from the fastest attitude rate at the acceleration limit, then
    :data:`SETTLE_S` for the sliders to follow, plus two periods. From the service's last sign
    of life to motors off it is this (service gone), or ``service_timeout_s`` plus this
    (service silent)."""
    s = config.settings
    return config.max_rate_deg_s / s.accel_deg_s2 + SETTLE_S + 2.0 / s.rate_hz


LOG_ATTRIBUTES = ("name", "levelno", "levelname", "pathname", "lineno", "funcName",
                  "created", "msecs", "process", EVENT_FIELDS)  # fmt: skip


class ChannelLogHandler(logging.Handler):
    """Sends this process's log records to the service, which logs them in its own stream
    (and so its JSON lines, its tests' ``caplog``); once the service is gone or silent (or
    while the channel is full) they go to ``fallback``, stderr through a queue."""

    def __init__(self, fallback: logging.Handler) -> None:
        super().__init__()
        self.fallback = fallback
        self.process: MotionProcess | None = None

    def emit(self, record: logging.LogRecord) -> None:
        process = self.process
        if process is None or process.orphaned or process.service_silent:
            self.fallback.handle(record)
            return
        data = {k: getattr(record, k) for k in LOG_ATTRIBUTES if hasattr(record, k)}
        data["msg"] = record.getMessage()
        data["args"] = None
        if record.exc_info:
            data["exc_text"] = logging.Formatter().formatException(record.exc_info)
        try:
            sent = process.channel.send(LogEntry(data))
        except (ChannelClosed, OSError):
            sent = False
        if not sent:
            self.fallback.handle(record)


class MotionProcess:
    """The shell around the :class:`ControlLoop` in this process (see the module docstring)."""

    def __init__(self, config: MotionConfig, channel: Channel, shared: SharedBlock) -> None:
        self.config = config
        self.channel = channel
        self.shared = shared
        settings = config.settings
        self.loop = ControlLoop(
            make_board(settings, config.geometry),
            config.geometry,
            rate_hz=settings.rate_hz,
            controller=config.controller,
            accel_deg_s2=settings.accel_deg_s2,
            jog_deadman_s=settings.jog_deadman_s,
            max_slider_speed_deg_s=config.max_slider_speed_deg_s,
            approach_rate_deg_s=settings.goto_rate_deg_s,
            wake_lead_s=settings.motion_wake_lead_ms / 1000.0,
        )
        self.command_guard_s = min(settings.motion_command_guard_ms / 1000.0,
                                   self.loop.period_s / 2)
        """No command is read when the next tick is due sooner than this (module docstring)."""
        self._reading_held = False
        self.loop.pre_tick = self._pre_tick
        self.loop.add_tick_listener(self._on_tick)
        self._estop_seen = shared.get(SharedBlock.ESTOP_SEQ)
        self._estop_unrecorded: int | None = None  # applied, not yet sent to the board
        self._estop_sends: set[asyncio.Task[None]] = set()
        self._pending: deque[Any] = deque()
        self._dropped = 0
        self._stopping: str | None = None
        self._stopping_since_s = 0.0
        self._orphaned = False
        self._silent = False
        self._beat = shared.get(SharedBlock.HEARTBEAT)
        self._beat_at_s = time.monotonic()
        self._done = asyncio.Event()
        self.scheduling = ""

    # ---- status ------------------------------------------------------------------------

    def status(self) -> MotionStatus:
        loop = self.loop
        return MotionStatus(
            ticks=loop.ticks,
            overruns=loop.overruns,
            mode=loop.mode,
            faults=tuple(loop.faults),
            goal=loop.goal,
            progress=loop.trajectory_progress(),
            ended=loop.trajectory_ended(),
            controller_mode=loop.controller_mode,
            envelope_fault_only=loop.envelope_fault_only(),
            outside_envelope_deg=loop.outside_envelope_deg(),
            period=loop.stats.summary(),
            link=loop.board.link,
            dropped_ticks=self._dropped,
        )

    def _send_reliably(self, message: Any) -> None:
        """A reply or an event: sent now, or kept (in order) for the next tick."""
        self._pending.append(message)
        self._flush()

    def _flush(self) -> bool:
        try:
            while self._pending:
                if not self.channel.send(self._pending[0]):
                    return False
                self._pending.popleft()
        except ChannelClosed:
            self._service_lost()
            return False
        return True

    # ---- per tick ----------------------------------------------------------------------

    def _pre_tick(self) -> None:
        loop, shared = self.loop, self.shared
        shared.put(SharedBlock.TICKS, loop.ticks)
        self._take_estop()
        if self._estop_unrecorded is not None:  # this tick's exchange is the first after it
            self._record_estop_sent()
        if not self._orphaned:
            beat, now = shared.get(SharedBlock.HEARTBEAT), time.monotonic()
            if beat != self._beat:
                self._beat, self._beat_at_s = beat, now
            silent_s = now - self._beat_at_s
            if silent_s <= self.config.service_timeout_s:
                self._silent = False
            elif not self._silent:
                self._silent = True
                self._begin_stop(f"{SERVICE_SILENT} for {silent_s:.2f} s "
                                 f"(limit {self.config.service_timeout_s:g} s)")  # fmt: skip
        if self._stopping is not None:
            self._continue_stop()

    def _record_estop_sent(self) -> None:
        """Note, just before the board exchange that sends the estop taken last, the tick
        count (the last tick begun) and the clock, for ``/health``'s ``last_estop``."""
        shared = self.shared
        shared.put(SharedBlock.ESTOP_TICK, self.loop.ticks)
        shared.put(SharedBlock.ESTOP_TICK_AT, time.perf_counter())
        shared.put(SharedBlock.ESTOP_SEEN, self._estop_unrecorded)  # last: read after both
        self._estop_unrecorded = None

    def _estop_now(self) -> bool:
        """Apply a new value of the shared estop counter and send it to the board now, not
        at the next tick (the task runs before any timer of this turn of the event loop: a
        tick due now comes after it); True if there was one."""
        if not self._take_estop():
            return False
        task = asyncio.get_running_loop().create_task(self._send_estop_now())
        self._estop_sends.add(task)
        task.add_done_callback(self._estop_sends.discard)
        return True

    async def _send_estop_now(self) -> None:
        """The estop the service's command brought, to the board in an exchange of its own
        (:meth:`ControlLoop.send_estop`), unless a tick that began meanwhile sent it."""
        if self._estop_unrecorded is None:
            return
        self._record_estop_sent()
        await self.loop.send_estop()

    def _take_estop(self) -> bool:
        """Apply a new value of the shared estop counter, once; True if there was one. Called
        at the start of every tick and by the estop command that the service sends after
        writing the counter: a reset that followed that command within the same period
        (an operator's estop then reset) would otherwise be undone at the next tick."""
        seq = self.shared.get(SharedBlock.ESTOP_SEQ)
        if seq == self._estop_seen:
            return False
        self._estop_seen = self._estop_unrecorded = seq
        self.loop.estop()
        log.warning("estop (shared counter %d) at tick %d", seq, self.loop.ticks,
                    extra=event("estop", source="shared", tick=self.loop.ticks))  # fmt: skip
        return True

    def _begin_stop(self, reason: str) -> None:
        self._stopping = reason
        self._stopping_since_s = self.loop.now_s()
        log.error("motion: %s; stopping the motion", reason,
                  extra=event("motion_stop", reason=reason, mode=self.loop.mode.value))

    def _continue_stop(self) -> None:
        """Decelerate (the mode machine's stop, within the acceleration limit), then latch a
        fault: motors off. An orphaned process then exits."""
        loop, machine, reason = self.loop, self.loop.machine, self._stopping
        assert reason is not None
        if loop.mode in MOVING:
            loop.stop()
        if loop.mode == Mode.HOLD:
            bound_s = deceleration_bound_s(self.config)
            # the reference at rest, and the sliders too by the newest sample (none yet, or
            # NaN speeds: not at rest)
            fb = loop.latest
            at_rest = (machine.pitch.vel == 0.0 and machine.azimuth.vel == 0.0
                       and fb is not None and abs(fb.speed1_deg_s) < REST_SPEED_DEG_S
                       and abs(fb.speed2_deg_s) < REST_SPEED_DEG_S)
            if not at_rest and loop.now_s() - self._stopping_since_s < bound_s:
                return
            loop.fault(f"{reason}: motion stopped and motors switched off")
        after_s = loop.now_s() - self._stopping_since_s
        log.error("motion: motors off (mode %s) %.3f s after %s, tick %d", loop.mode.value,
                  after_s, reason, loop.ticks, extra=event(
                      "motors_off", reason=reason, tick=loop.ticks, after_s=after_s,
                      mode=loop.mode.value))  # fmt: skip
        self._stopping = None
        if self._orphaned:
            self._done.set()

    def _on_tick(self, sample: TickSample) -> None:
        if self._orphaned:
            return
        if self._reading_held:  # commands held back for this tick: read them now
            self._reading_held = False
            asyncio.get_running_loop().add_reader(self.channel.fileno(), self._on_readable)
        if not self._flush():
            self._dropped += 1
            return
        try:
            if not self.channel.send(Tick(sample, self.status())):
                self._dropped += 1
        except ChannelClosed:
            self._service_lost()

    @property
    def orphaned(self) -> bool:
        return self._orphaned

    @property
    def service_silent(self) -> bool:
        """No heartbeat for ``service_timeout_s``: the service would not read a log record."""
        return self._silent

    def _service_lost(self) -> None:
        if self._orphaned:
            return
        self._orphaned = True
        self._pending.clear()
        asyncio.get_running_loop().remove_reader(self.channel.fileno())
        self._begin_stop(SERVICE_LOST)

    # ---- commands ----------------------------------------------------------------------

    def _on_readable(self) -> None:
        """Up to :data:`COMMANDS_PER_WAKEUP` commands, one at a time, while the next tick is
        at least ``command_guard_s`` away; closer to it, stop watching the channel until
        that tick has run (:meth:`_on_tick` watches it again). An estop the service wrote to
        the shared counter goes to the board at once all the same."""
        for _ in range(COMMANDS_PER_WAKEUP):
            if self.loop.time_to_next_tick_s() < self.command_guard_s:
                asyncio.get_running_loop().remove_reader(self.channel.fileno())
                self._reading_held = True
                self._estop_now()
                return
            try:
                messages = self.channel.receive(1)
            except ChannelClosed:
                self._service_lost()
                return
            if not messages:
                return
            if isinstance(messages[0], Command):
                self._apply(messages[0])

    def _apply(self, command: Command) -> None:
        error = None
        if command.name not in COMMAND_NAMES:
            error = f"unknown command {command.name!r}"
        elif command.name == "shutdown":
            self._done.set()
        elif self._stopping is not None and command.name not in ("estop", "stop"):
            error = f"refused: {self._stopping}; the motion is being stopped"
        else:
            try:
                if not (command.name == "estop" and self._estop_now()):
                    getattr(self.loop, command.name)(*command.args)
            except Exception as exc:  # report it; the loop goes on
                log.exception("command %s failed", command.name)
                error = f"{command.name} failed in the motion process: {exc}"
        self._send_reliably(Reply(command.request_id, self.status(), error))

    def request_exit(self) -> None:
        self._done.set()

    # ---- run ---------------------------------------------------------------------------

    async def run(self) -> None:
        await self.loop.start(before_first_tick=_freeze_heap)
        aio = asyncio.get_running_loop()
        aio.add_reader(self.channel.fileno(), self._on_readable)
        self._send_reliably(Hello(
            pid=os.getpid(), t0_perf_s=self.loop.t0_perf_s,
            supports_zero=self.loop.board.supports_zero, scheduling=self.scheduling,
            status=self.status()))  # fmt: skip
        log.info("motion process %d running at %g Hz (%s)", os.getpid(),
                 self.config.settings.rate_hz, self.scheduling,
                 extra=event("motion_start", pid=os.getpid(), scheduling=self.scheduling))
        try:
            await self._done.wait()
        finally:
            if not self._orphaned:
                aio.remove_reader(self.channel.fileno())
            await self.loop.close()
            log.info("motion process %d stopped (motors off)", os.getpid(),
                     extra=event("motion_exit", pid=os.getpid(), orphaned=self._orphaned))


def _freeze_heap() -> None:
    """Everything built so far (the imports, the loaded numba kernels, the board, the
    controller) lives as long as the process: out of the cyclic collector's sight, so that a
    full collection between ticks walks only what was allocated since. Frozen after the
    kernels are loaded: loading them allocates many objects, and a full collection over those
    took tens of milliseconds, a few times a minute (idle: 4-6 overruns, 25-35 ms periods in
    10 s)."""
    gc.collect()
    gc.freeze()


def _read_config(channel: Channel) -> MotionConfig:
    deadline = time.monotonic() + CONFIG_TIMEOUT_S
    while time.monotonic() < deadline:
        select.select([channel.fileno()], [], [], max(0.0, deadline - time.monotonic()))
        for message in channel.receive(1):
            if isinstance(message, MotionConfig):
                return message
    raise SystemExit("motion process: no configuration from the service")


def main(args: list[str], *, priority: int) -> int:
    """Run the motion process on the inherited channel and shared block (``args``: their
    descriptors) at ``SCHED_FIFO`` ``priority`` where allowed (0: a raised nice level)."""
    channel = Channel(socket.socket(fileno=int(args[0])))
    shared = SharedBlock(int(args[1]))
    config = _read_config(channel)
    configure_logging(config.log_level, json_lines=config.log_json)
    root = logging.getLogger()
    handler = ChannelLogHandler(fallback=root.handlers[0])
    root.handlers[:] = [handler]
    # the logger's thread (started above) stays at normal priority: it writes to stderr
    scheduling = request_realtime(priority)
    sys.setswitchinterval(0.0005)
    # Ctrl-C in a terminal reaches the whole process group: the service answers it (and
    # sends shutdown); SIGTERM is a graceful stop (motors off)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    process = MotionProcess(config, channel, shared)
    process.scheduling = scheduling
    handler.process = process
    loop = asyncio.SelectorEventLoop(PreciseEpollSelector())
    loop.add_signal_handler(signal.SIGTERM, process.request_exit)
    try:
        loop.run_until_complete(process.run())
    except KeyboardInterrupt:
        pass
    finally:
        loop.close()
    return 0

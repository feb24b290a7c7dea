"""The service's side of the motion process: starts it, supervises it, mirrors its state and
forwards commands to it (:class:`MotionClient`).

The :class:`~backend.services.commands.CommandService` talks to this object only, as it
talked to the in-process control loop before: the same commands (now coroutines that return
once the motion process has applied the command, between two ticks) and the same read-outs
(``mode``, ``faults``, ``latest``, ``add_tick_listener``, ...), mirrored from the tick stream.

- **estop** writes the shared estop counter first (the loop applies it at the start of its
  next tick, whatever is queued on the channel), then sends the command for its reply.
- **heartbeat**: every read of the channel and a timer every :data:`HEARTBEAT_PERIOD_S` write
  the service's monotonic clock to the shared block; when the service hangs longer than
  ``service_timeout_s`` the motion process stops the motion by itself (see
  :mod:`backend.motion.process`).
- **supervision**: when the motion process dies (its channel closes or its pidfd becomes
  readable), the mirror goes to ``fault`` at once with the reason (``/health`` degraded, the
  dashboard shows it), tick listeners get one last fault sample, pending commands fail with
  :class:`MotionUnavailable` (HTTP 503), and after :data:`RESTART_DELAY_S` a new motion
  process is started: it comes up in ``idle`` with the motors off (a simulated pedestal where
  the last one stood), and the death stays listed in ``faults`` until the operator's reset.
"""

from __future__ import annotations

import asyncio
import itertools
import logging
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

from backend.boards.base import LinkStatus
from backend.control_loop import PeriodSummary, TickListener, TickSample
from backend.logs import event
from backend.motion.channel import Channel, ChannelClosed, SharedBlock, socket_pair
from backend.motion.forker import FORKER, ForkedProcess, ForkerUnavailable, ForkUncertain
from backend.motion.messages import (
    Command,
    Hello,
    LogEntry,
    MotionConfig,
    MotionStatus,
    Reply,
    Tick,
)
from backend.settings import Settings
from pedestal_core.control import DualLoopController
from pedestal_core.geometry import Geometry
from pedestal_core.modes import Mode, ReferencePath

log = logging.getLogger(__name__)

TrajectoryListener = Callable[
    [tuple[str, str, float, float] | None, tuple[str, str, float] | None], None
]
"""``listener(progress, ended)``: see :meth:`MotionClient.add_trajectory_listener`."""

START_TIMEOUT_S = 180.0
"""The first start on a fresh clone compiles the numba kernels."""
REPLY_TIMEOUT_S = 2.0
"""A command is applied between two ticks; no reply in this long means the loop is stuck."""
RESTART_DELAY_S = 0.5
HEARTBEAT_PERIOD_S = 0.1
MESSAGES_PER_WAKEUP = 256


MotionHandle = subprocess.Popen[bytes] | ForkedProcess
"""The motion process as the client supervises it: forked by the zygote, or spawned."""


class MotionUnavailable(RuntimeError):
    """The motion process is not running or does not answer (HTTP 503)."""


class MotionRefused(RuntimeError):
    """The motion process refused a command (it is stopping the motion by itself; HTTP 409)."""


@dataclass
class BoardMirror:
    """What the service knows of the board in the motion process."""

    link: LinkStatus
    supports_zero: bool = False


class StatsMirror:
    def __init__(self) -> None:
        self.period = PeriodSummary(0, 0.0, 0.0, 0.0, 0.0)

    def summary(self) -> PeriodSummary:
        return self.period


@dataclass(frozen=True)
class MotionHealth:
    """The motion process as ``/health`` reports it."""

    running: bool
    pid: int | None
    scheduling: str
    restarts: int
    dropped_ticks: int
    last_exit: str | None
    last_estop: dict[str, float] | None = None
    commands_sent: int = 0
    """Commands the service sent to the motion process since it started."""
    """The last estop the loop applied: ``written_tick`` (the loop's count when the service
    wrote it), ``applied_tick`` (the tick that sent it to the board) and ``applied_at_s``
    (that tick's start on CLOCK_MONOTONIC, ``time.perf_counter`` in Python)."""


class MotionClient:
    """See the module docstring. Runs on the service's event loop."""

    def __init__(
        self,
        settings: Settings,
        geometry: Geometry,
        controller: DualLoopController,
        *,
        max_slider_speed_deg_s: float,
        max_rate_deg_s: float,
    ) -> None:
        self.settings = settings
        self.geometry = geometry
        self.rate_hz = settings.rate_hz
        self.period_s = 1.0 / settings.rate_hz
        self._controller = controller
        self._max_slider_speed_deg_s = max_slider_speed_deg_s
        self._max_rate_deg_s = max_rate_deg_s
        self.board = BoardMirror(LinkStatus(board=settings.board))
        self.stats = StatsMirror()
        self.latest: TickSample | None = None
        self._trajectory_listeners: list[TrajectoryListener] = []
        self.commands_sent = 0
        """Commands sent to the motion process (every command but the estop's shared-memory
        write, which is followed by one)."""
        self._status: MotionStatus | None = None
        self._listeners: list[TickListener] = []
        self._notes: list[str] = []
        self._mode_override: Mode | None = None
        self._ids = itertools.count(1)
        self._replies: dict[int, asyncio.Future[Reply]] = {}
        self._hello: asyncio.Future[Hello] | None = None
        self._proc: MotionHandle | None = None
        self._channel: Channel | None = None
        self._shared: SharedBlock | None = None
        self._pidfd: int | None = None
        self._t0_perf_s = time.perf_counter()
        self._closing = False
        self._running = False
        self._restart: asyncio.TimerHandle | None = None
        self._beat: asyncio.TimerHandle | None = None
        self._aio: asyncio.AbstractEventLoop | None = None
        self._reaping: asyncio.Future[None] | None = None
        self._restarting: asyncio.Future[None] | None = None
        self.pid: int | None = None
        self.fork = True
        """Start motion processes from the zygote (:mod:`backend.motion.forker`); False:
        as ``python -m backend.motion`` each time (what happens anyway when the zygote
        cannot be used; bench_motion_start's baseline)."""
        self.scheduling = ""
        self.restarts = 0
        self.last_exit: str | None = None

    # ---- mirrored read-outs (the ControlLoop's surface) --------------------------------

    @property
    def mode(self) -> Mode:
        if self._mode_override is not None:
            return self._mode_override
        return self._status.mode if self._status else Mode.IDLE

    @property
    def faults(self) -> list[str]:
        own = list(self._status.faults) if self._status and self._running else []
        return own + [n for n in self._notes if n not in own]

    @property
    def goal(self) -> tuple[float, float] | None:
        return self._status.goal if self._status and self._running else None

    @property
    def controller_mode(self) -> str:
        return self._controller.config.mode

    @property
    def ticks(self) -> int:
        """The loop's tick count, read from shared memory (current even when the service is
        behind on the tick stream)."""
        if self._shared is None:
            return self._status.ticks if self._status else 0
        return int(self._shared.get(SharedBlock.TICKS))

    @property
    def overruns(self) -> int:
        return self._status.overruns if self._status else 0

    @property
    def running(self) -> bool:
        return self._running

    def now_s(self) -> float:
        """The loop's clock (``time.perf_counter`` from the loop's origin, as in the motion
        process)."""
        return time.perf_counter() - self._t0_perf_s

    def trajectory_progress(self) -> tuple[str, str, float, float] | None:
        if self._status is None or not self._running or self._status.progress is None:
            return None
        tid, phase, elapsed, duration = self._status.progress
        if phase == "running" and self.latest is not None:
            # the sample is up to a tick old: advance it on the loop's clock
            elapsed = min(elapsed + max(0.0, self.now_s() - self.latest.t_s), duration)
        return tid, phase, elapsed, duration

    def envelope_fault_only(self) -> bool:
        return bool(self._status and self._running and self._status.envelope_fault_only)

    def outside_envelope_deg(self) -> float:
        return self._status.outside_envelope_deg if self._status else 0.0

    def health(self) -> MotionHealth:
        ticks = self.estop_ticks()
        last_estop = None
        if ticks is not None and self._shared is not None:
            last_estop = {"written_tick": ticks[0], "applied_tick": ticks[1],
                          "applied_at_s": self._shared.get(SharedBlock.ESTOP_TICK_AT)}  # fmt: skip
        return MotionHealth(self._running, self.pid, self.scheduling, self.restarts,
                            self._status.dropped_ticks if self._status else 0,
                            self.last_exit, last_estop, self.commands_sent)  # fmt: skip

    def add_tick_listener(self, listener: TickListener) -> Callable[[], None]:
        """As :meth:`backend.control_loop.ControlLoop.add_tick_listener`, on the service's
        event loop for every tick sample that reached the service."""
        self._listeners.append(listener)

        def remove() -> None:
            if listener in self._listeners:
                self._listeners.remove(listener)

        return remove

    def add_trajectory_listener(self, listener: TrajectoryListener) -> Callable[[], None]:
        """Call ``listener(progress, ended)`` with every status the loop sends (each tick and
        each reply) and when the motion process dies: ``progress`` as
        :meth:`trajectory_progress` (None without a trajectory in the loop, or with the
        process down), ``ended`` the newest trajectory's end, ``(id, "completed" |
        "stopped", elapsed_s)`` or None. Returns a function that removes the listener."""
        self._trajectory_listeners.append(listener)

        def remove() -> None:
            if listener in self._trajectory_listeners:
                self._trajectory_listeners.remove(listener)

        return remove

    # ---- commands ----------------------------------------------------------------------

    async def _call(self, name: str, *args: Any) -> Mode:
        channel = self._channel
        if channel is None or not self._running:
            raise MotionUnavailable(f"{name} refused: the motion process is not running "
                                    f"({self.last_exit or 'starting'})")  # fmt: skip
        request_id = next(self._ids)
        self.commands_sent += 1
        future: asyncio.Future[Reply] = asyncio.get_running_loop().create_future()
        self._replies[request_id] = future
        try:
            try:
                sent = channel.send(Command(request_id, name, args))
            except ChannelClosed as exc:
                raise MotionUnavailable(f"{name} refused: the motion process is gone") from exc
            if not sent:
                raise MotionUnavailable(f"{name} refused: the motion process is not reading "
                                        "its commands")  # fmt: skip
            try:
                # asyncio.timeout, not wait_for: on Python 3.11 wait_for returns the result
                # and swallows a cancellation that comes as the reply arrives, so a caller
                # that cancelled this call (rotctld's smoothing task) would run on
                async with asyncio.timeout(REPLY_TIMEOUT_S):
                    reply = await asyncio.shield(future)
            except TimeoutError:
                # a starved service may wake to its timer before reading: read first
                self._on_readable()
                if not future.done():
                    raise MotionUnavailable(f"{name}: no reply from the motion process in "
                                            f"{REPLY_TIMEOUT_S:g} s") from None  # fmt: skip
                reply = future.result()
        finally:
            self._replies.pop(request_id, None)
        if reply.error is not None:
            raise MotionRefused(reply.error)
        return reply.status.mode

    async def goto(self, pitch_deg: float, azimuth_deg: float, rate_deg_s: float) -> Mode:
        return await self._call("goto", pitch_deg, azimuth_deg, rate_deg_s)

    async def jog(self, pitch_rate_deg_s: float, azimuth_rate_deg_s: float) -> Mode:
        return await self._call("jog", pitch_rate_deg_s, azimuth_rate_deg_s)

    async def stop(self) -> Mode:
        return await self._call("stop")

    async def estop(self) -> Mode:
        """The shared counter first (see the module docstring), then the command's reply; an
        estop with no motion process running is accepted (its motors are off)."""
        shared = self._shared
        if shared is not None:
            shared.put(SharedBlock.ESTOP_WRITTEN_TICK, shared.get(SharedBlock.TICKS))
            shared.put(SharedBlock.ESTOP_SEQ, shared.get(SharedBlock.ESTOP_SEQ) + 1)
        try:
            return await self._call("estop")
        except MotionUnavailable:
            if self._running:
                raise
            return self.mode

    def estop_ticks(self) -> tuple[int, int] | None:
        """(tick count when the service wrote the last estop, tick that sent it to the board)
        once the loop has applied it, else None."""
        shared = self._shared
        if shared is None or shared.get(SharedBlock.ESTOP_SEEN) != shared.get(
                SharedBlock.ESTOP_SEQ) or not shared.get(SharedBlock.ESTOP_SEQ):  # fmt: skip
            return None
        return shared.get(SharedBlock.ESTOP_WRITTEN_TICK), shared.get(SharedBlock.ESTOP_TICK)

    async def reset(self) -> Mode:
        mode = await self._call("reset") if self._running else self.mode
        self._notes.clear()
        return mode

    async def recover(self) -> Mode:
        return await self._call("recover")

    async def zero_encoders(self, theta1_deg: float, theta2_deg: float) -> Mode:
        return await self._call("zero_encoders", theta1_deg, theta2_deg)

    async def start_trajectory(self, trajectory: ReferencePath, trajectory_id: str) -> Mode:
        return await self._call("start_trajectory", trajectory, trajectory_id)

    async def set_controller(self, controller: DualLoopController) -> Mode:
        mode = await self._call("set_controller", controller)
        self._controller = controller
        return mode

    async def reset_stats(self) -> Mode:
        return await self._call("reset_stats")

    # ---- lifecycle ---------------------------------------------------------------------

    async def start(self) -> None:
        """Start the motion process and wait until its loop runs."""
        self._aio = asyncio.get_running_loop()
        self._beat_now()
        await self._spawn(self.settings)

    async def close(self) -> None:
        """Ask the motion process to stop (motors off) and wait for it; kill it if it does
        not exit."""
        self._closing = True
        for handle in (self._restart, self._beat):
            if handle is not None:
                handle.cancel()
        if self._restarting is not None and not self._restarting.done():
            # a restart under way: one that is forking sees the close and kills its process;
            # one that has a process waits for its first message (bounded), and is then shut
            # down below like any other, or, still silent, killed (its loop never ran: the
            # motors are off); then the restart ends
            await asyncio.wait({self._restarting}, timeout=REPLY_TIMEOUT_S)
            if not self._restarting.done():
                if self._proc is not None and not self._running:
                    self._proc.kill()
                await asyncio.wait({self._restarting})
        proc = self._proc
        if proc is not None and self._running:
            try:
                await self._call("shutdown")
            except (MotionUnavailable, MotionRefused) as exc:
                log.warning("motion process did not take shutdown: %s", exc)
        if proc is not None:
            try:
                await asyncio.to_thread(proc.wait, 10.0)
            except subprocess.TimeoutExpired:
                log.error("motion process %d did not exit; killing it", proc.pid)
                proc.kill()
                await asyncio.to_thread(proc.wait)
        if self._reaping is not None:
            await asyncio.wait({self._reaping})  # its exit code, taken or in a moment
        self._detach()

    def _motion_settings(self, settings: Settings) -> MotionConfig:
        return MotionConfig(
            settings=settings,
            geometry=self.geometry,
            controller=self._controller,
            max_slider_speed_deg_s=self._max_slider_speed_deg_s,
            max_rate_deg_s=self._max_rate_deg_s,
            service_timeout_s=settings.motion_service_timeout_s,
            log_level=settings.log_level,
            log_json=settings.log_json,
        )

    async def _spawn(self, settings: Settings) -> None:
        aio = asyncio.get_running_loop()
        service_end, motion_end = socket_pair()
        shared = SharedBlock.create()
        try:
            proc = await _launch(motion_end.fileno(), shared.fd,
                                 settings.motion_realtime_priority, fork=self.fork)
            if self._closing:  # closed while the zygote forked: this one never runs
                proc.kill()
                await asyncio.to_thread(proc.wait)
                raise MotionUnavailable("the console closed while the motion process started")
        except BaseException:
            service_end.close()
            shared.close()
            raise
        finally:
            motion_end.close()
        self._proc, self._channel, self._shared = proc, Channel(service_end), shared
        self.pid = proc.pid
        self._hello = aio.create_future()
        self._channel.send(self._motion_settings(settings))
        aio.add_reader(self._channel.fileno(), self._on_readable)
        # a forked process's pidfd comes from the zygote (opened before it could be reaped)
        self._pidfd = (os.dup(proc.pidfd) if isinstance(proc, ForkedProcess)
                       else os.pidfd_open(proc.pid))  # fmt: skip
        aio.add_reader(self._pidfd, self._on_exit)
        try:
            async with asyncio.timeout(START_TIMEOUT_S):  # see _call
                hello = await asyncio.shield(self._hello)
        except TimeoutError:
            proc.kill()
            raise MotionUnavailable("the motion process did not start in "
                                    f"{START_TIMEOUT_S:g} s") from None  # fmt: skip
        self._t0_perf_s = hello.t0_perf_s
        self.board.supports_zero = hello.supports_zero
        self.scheduling = hello.scheduling
        self._mode_override = None
        self._apply_status(hello.status)
        self._running = True
        log.info("motion process %d started (%s)", proc.pid, hello.scheduling,
                 extra=event("motion_started", pid=proc.pid, scheduling=hello.scheduling))

    def _detach(self) -> None:
        aio = self._aio
        if self._channel is not None:
            if aio is not None:
                aio.remove_reader(self._channel.fileno())
            self._channel.sock.close()
            self._channel = None
        if self._pidfd is not None:
            if aio is not None:
                aio.remove_reader(self._pidfd)
            os.close(self._pidfd)
            self._pidfd = None
        if self._shared is not None:
            self._shared.close()
            self._shared = None

    def _heartbeat(self) -> None:
        if self._shared is not None:
            self._shared.put(SharedBlock.HEARTBEAT, self._shared.get(SharedBlock.HEARTBEAT) + 1)

    def _beat_now(self) -> None:
        """The heartbeat timer (see the module docstring)."""
        self._heartbeat()
        if not self._closing and self._aio is not None:
            self._beat = self._aio.call_later(HEARTBEAT_PERIOD_S, self._beat_now)

    # ---- the channel -------------------------------------------------------------------

    def _on_readable(self) -> None:
        channel = self._channel
        if channel is None:
            return
        self._heartbeat()
        try:
            messages = channel.receive(MESSAGES_PER_WAKEUP)
        except ChannelClosed:
            self._channel_closed()
            return
        for message in messages:
            if isinstance(message, Tick):
                self._apply_status(message.status)
                self.latest = message.sample
                self._notify(message.sample)
            elif isinstance(message, Reply):
                self._apply_status(message.status)
                future = self._replies.get(message.request_id)
                if future is not None and not future.done():
                    future.set_result(message)
            elif isinstance(message, LogEntry):
                record = logging.makeLogRecord(message.record)
                logging.getLogger(record.name).handle(record)
            elif isinstance(message, Hello):
                if self._hello is not None and not self._hello.done():
                    self._hello.set_result(message)

    def _apply_status(self, status: MotionStatus) -> None:
        self._status = status
        self.board.link = status.link
        self.stats.period = status.period
        self._notify_trajectories()

    def _notify_trajectories(self) -> None:
        progress = self.trajectory_progress()
        ended = self._status.ended if self._status is not None else None
        for listener in tuple(self._trajectory_listeners):
            listener(progress, ended)

    def _notify(self, sample: TickSample) -> None:
        for listener in tuple(self._listeners):
            try:
                listener(sample)
            except Exception:  # a broken listener must never stop the others
                log.exception("tick listener %r raised; removed", listener)
                self._listeners.remove(listener)

    # ---- supervision -------------------------------------------------------------------

    def _channel_closed(self) -> None:
        """The channel closed: the process is exiting (its pidfd says when); one that lives
        on without its channel is killed after a second."""
        if self._channel is not None and self._aio is not None:
            self._aio.remove_reader(self._channel.fileno())
            self._aio.call_later(1.0, self._kill_if_alive, self._proc)

    @staticmethod
    def _kill_if_alive(proc: MotionHandle | None) -> None:
        if proc is not None and proc.poll() is None:
            proc.kill()

    def _on_exit(self) -> None:
        """The pidfd is readable: the motion process has exited. Its exit code is taken in
        a thread (a forked process's comes from the zygote, a few milliseconds later)."""
        proc = self._proc
        if proc is None or self._aio is None or self._pidfd is None:
            return
        self._aio.remove_reader(self._pidfd)
        self._reaping = asyncio.ensure_future(self._reap(proc))

    async def _reap(self, proc: MotionHandle) -> None:
        try:
            code = await asyncio.to_thread(proc.wait)
            if proc is self._proc:
                self._lost(proc, code)
        except Exception:  # the supervision must go on (close() waits for this task)
            log.exception("taking the motion process's exit failed")

    def _lost(self, proc: MotionHandle, code: int) -> None:
        """The motion process died: see the module docstring."""
        unknown = isinstance(proc, ForkedProcess) and proc.status_unknown
        if self._closing and (code == 0 or unknown):  # asked to shut down (or so it seems)
            self._running = False
            return
        if unknown:
            how = "exit status unknown: its zygote died too"
        elif code < 0:
            how = f"killed by {signal.Signals(-code).name}"
        else:
            how = f"exit code {code}"
        self.last_exit = how
        was_running = self._running
        self._running = False
        self._detach()
        self._proc = None
        if self._hello is not None and not self._hello.done():
            self._hello.set_exception(MotionUnavailable(
                f"the motion process exited before its loop ran ({how}); see its log above"))
            return
        if not was_running:
            return
        reason = (f"motion process {proc.pid} died ({how}); the board's watchdog stops the "
                  "motors; restarting it with the motors off")
        log.error("%s", reason, extra=event("motion_died", pid=proc.pid, how=how))
        self._notes.append(reason)
        self._mode_override = Mode.FAULT
        self.board.link = LinkStatus(board=self.board.link.board, connected=False,
                                     last_error=f"motion process died ({how})")  # fmt: skip
        for future in self._replies.values():
            if not future.done():
                future.set_exception(MotionUnavailable(reason))
        if self.latest is not None:
            nan = math.nan
            last = replace(
                self.latest, tick=self.latest.tick + 1, t_s=self.now_s(), mode=Mode.FAULT.value,
                pitch_ref_deg=nan, azimuth_ref_deg=nan, pitch_rate_ref_deg_s=nan,
                azimuth_rate_ref_deg_s=nan, pitch_error_deg=nan, azimuth_error_deg=nan,
                speed1_ref_deg_s=0.0, speed2_ref_deg_s=0.0, faults=(reason,),
                # the dead process's last readings are not the board's now (until a new
                # process reads the board, they are unknown)
                speed1_deg_s=nan, speed2_deg_s=nan, voltage1_v=nan, voltage2_v=nan,
                current1_a=nan, current2_a=nan,
                trajectory_id=None, trajectory_elapsed_s=nan)  # fmt: skip
            self.latest = last
            self._notify(last)
        self._notify_trajectories()  # the run in the dead loop is over: stopped
        if not self._closing and self._aio is not None:
            self._restart = self._aio.call_later(RESTART_DELAY_S, self._begin_restart)

    def _begin_restart(self) -> None:
        self._restarting = asyncio.ensure_future(self._restart_now())

    async def _restart_now(self) -> None:
        settings = self.settings
        last = self.latest
        if settings.board == "sim" and last is not None and \
                math.isfinite(last.pitch_deg) and math.isfinite(last.azimuth_deg):
            # the simulated plant died with its process: the new one stands where it stood
            settings = settings.model_copy(update={
                "sim_start_pitch_deg": last.pitch_deg, "sim_start_azimuth_deg": last.azimuth_deg})
        try:
            await self._spawn(settings)
        except Exception as exc:  # keep trying: the service stays up and says why
            if self._closing:
                return
            log.error("motion process restart failed: %s", exc)
            self.last_exit = f"restart failed: {exc}"
            if self._aio is not None:
                self._restart = self._aio.call_later(RESTART_DELAY_S * 4, self._begin_restart)
            return
        self.restarts += 1


async def _launch(channel_fd: int, shared_fd: int, priority: int, *, fork: bool) -> MotionHandle:
    """A motion process on these descriptors: forked by the zygote (:mod:`backend.motion.
    forker`: no interpreter start, no imports, no kernel loads), or, without ``fork`` or
    when the zygote cannot be used, started as ``python -m backend.motion``."""
    if fork:
        try:
            return await asyncio.to_thread(FORKER.fork, channel_fd, shared_fd, priority)
        except ForkerUnavailable as exc:
            log.warning("motion process started on its own, not forked: %s", exc)
        except ForkUncertain as exc:  # a child may hold these descriptors: none other
            raise MotionUnavailable(f"the motion process did not start: {exc}") from exc
    return subprocess.Popen(
        [sys.executable, "-m", "backend.motion", str(channel_fd), str(shared_fd),
         str(priority)],
        pass_fds=(channel_fd, shared_fd),
        stdin=subprocess.DEVNULL,
    )  # fmt: skip

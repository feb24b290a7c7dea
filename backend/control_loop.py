"""The console's control loop: an asyncio task at a fixed rate with absolute deadlines.

Per tick (paper Fig. 6, the dual loop, with the board closing the inner speed loops):

1. ``board.exchange`` sends the previous tick's speed references and reads the sliders,
2. forward kinematics (Eq. 10, ``check_limits=False`` so an overshoot is reported, not raised;
   through :class:`pedestal_core.kinematics_table.KinematicsTable` inside its range),
3. the reference moves one period (:meth:`pedestal_core.modes.ModeMachine.step`: goto/jog/stop
   ramps from :mod:`pedestal_core.setpoint`, or a trajectory's ``sample``),
4. the outer attitude controller (none | PI | FPI, Eqs. 16-17) per axis on the error, added to
   the reference rate,
5. the inverse Jacobian (Eq. 14) maps the attitude rates to slider speed references.

Deadlines are ``t0 + k * period`` (no drift); a tick that ends after the next deadline counts
as an overrun and the missed deadlines are skipped. The loop sleeps until ``wake_lead_s``
before each deadline and waits out the rest on the CPU: on this 2-core VM a wake-up from the
event loop's timer came 0.4 ms or more late on 2-10 % of the ticks (40-211 of 2,000 in 10 s
windows; the kernel's wake-up and asyncio's dispatch about half each, measured in the motion
process), which alone put the period error p99 at 0.4-0.8 ms. A tick never starts before its
deadline. The wait lets go of the GIL every turn (``time.sleep(0)``): a serial board's reader
and writer threads, which need it to take the board's reply in, are not held off by the wait
(the interpreter would hand it over only after its 0.5 ms switch interval, at the tick).

Nothing slow happens inside a tick: no disk, no JSON, no network; tick listeners
(:meth:`ControlLoop.add_tick_listener`) must only hand the sample on (e.g.
``queue.put_nowait``).

Everything here runs on the motion process's event loop thread (backend/motion/); commands
arrive from :class:`backend.services.commands.CommandService` only, between ticks, so no
locks are needed.

The modes (idle, jog, goto, trajectory, hold, estop, fault) and the reference generation
are the pure, clock-free :class:`pedestal_core.modes.ModeMachine` (its docstring has the
table of what each command does); :class:`ControlLoop` is the shell around it: the clock,
the board, the kinematics (a lost link, an unreachable slider pair or a pose beyond the
envelope margin latch ``fault``), the outer controller and the tick listeners.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from backend.boards.base import DISABLED, Board, BoardCommand, BoardFeedback, BoardLinkError
from backend.compact_pickle import pickled_by_fields
from backend.logs import event
from pedestal_core.control import DualLoopController
from pedestal_core.geometry import Geometry
from pedestal_core.kinematics import KinematicsError
from pedestal_core.kinematics_table import table_for
from pedestal_core.modes import (
    Envelope,
    MachineLimits,
    Mode,
    ModeChanged,
    ModeMachine,
    ReferencePath,
)

log = logging.getLogger(__name__)

ENVELOPE_MARGIN_DEG = 3.0
"""How far the measured pose may leave the envelope (overshoot, a shove) before the loop
faults. 3 deg is a few times the error bands the paper reports (about +-0.5 deg)."""

RECOVER_RATE_DEG_S = 2.0
"""Attitude rate of the move back into the envelope after an envelope fault."""
RECOVER_INSET_DEG = 0.5
"""The recovery move ends this far inside the envelope's edge."""
RECOVER_SLACK_DEG = 0.5
"""During recovery the pose may stray this much further out than where it started."""
ENVELOPE_FAULT_PREFIX = "envelope: "

ESTOP = BoardCommand(False, 0.0, 0.0, estop=True)


@pickled_by_fields
@dataclass(frozen=True, slots=True)
class TickSample:
    """One tick, as tick listeners and the state snapshot see it. NaN where there is no
    reference (idle, estop, fault). Errors are reference minus measured. ``*_true_deg``: the
    pose behind the tooth gap where the board is simulated (NaN from a real board)."""

    tick: int
    t_s: float
    period_s: float
    mode: str
    pitch_deg: float
    azimuth_deg: float
    theta1_deg: float
    theta2_deg: float
    pitch_ref_deg: float
    azimuth_ref_deg: float
    pitch_rate_ref_deg_s: float
    azimuth_rate_ref_deg_s: float
    pitch_error_deg: float
    azimuth_error_deg: float
    speed1_deg_s: float
    speed2_deg_s: float
    speed1_ref_deg_s: float
    speed2_ref_deg_s: float
    voltage1_v: float
    voltage2_v: float
    current1_a: float
    current2_a: float
    faults: tuple[str, ...]
    trajectory_id: str | None
    trajectory_elapsed_s: float
    pitch_true_deg: float = math.nan
    azimuth_true_deg: float = math.nan


TickListener = Callable[[TickSample], None]


@pickled_by_fields
@dataclass(frozen=True, slots=True)
class PeriodSummary:
    ticks: int
    p50_s: float
    p99_s: float
    max_s: float
    error_p99_s: float


CLOSE_CONFIRM_CYCLES = 40
"""Motors-off cycles :meth:`ControlLoop.close` sends at most while the board still reports
its motors enabled: 0.2 s at 200 Hz, by when the board's own 200 ms watchdog would have
stopped them anyway."""


class PeriodStats:
    """Tick period statistics in O(1) per tick: a 10 us histogram up to 200 ms (longer periods
    land in the last bin, so quantiles saturate there) plus the exact maximum.
    :meth:`summary` is cached for :data:`SUMMARY_REFRESH_S` so that many readers cost one
    computation."""

    BIN_S = 10e-6
    BINS = 20_000
    SUMMARY_REFRESH_S = 0.2

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.counts = np.zeros(self.BINS + 1, dtype=np.int64)
        self.n = 0
        self.max_s = 0.0
        centres = (np.arange(self.BINS + 1) + 0.5) * self.BIN_S
        errors = np.abs(centres - period_s)
        self._by_error = np.argsort(errors, kind="stable")
        self._errors = errors[self._by_error]
        self._summary = PeriodSummary(0, 0.0, 0.0, 0.0, 0.0)
        self._summary_at = -math.inf

    def add(self, period_s: float) -> None:
        self.counts[min(int(period_s / self.BIN_S), self.BINS)] += 1
        self.n += 1
        if period_s > self.max_s:
            self.max_s = period_s

    def reset(self) -> None:
        self.counts[:] = 0
        self.n = 0
        self.max_s = 0.0
        self._summary = PeriodSummary(0, 0.0, 0.0, 0.0, 0.0)
        self._summary_at = -math.inf

    def summary(self) -> PeriodSummary:
        """p50, p99 and max of the period and p99 of |period - nominal| (10 us resolution)."""
        now = time.perf_counter()
        if now - self._summary_at < self.SUMMARY_REFRESH_S or self.n == 0:
            return self._summary
        n = self.n
        cum = np.cumsum(self.counts)
        p50 = (int(np.searchsorted(cum, 0.5 * n)) + 0.5) * self.BIN_S
        p99 = (int(np.searchsorted(cum, 0.99 * n)) + 0.5) * self.BIN_S
        cum_err = np.cumsum(self.counts[self._by_error])
        j = min(int(np.searchsorted(cum_err, 0.99 * n)), len(self._errors) - 1)
        err = float(self._errors[j]) + 0.5 * self.BIN_S
        self._summary = PeriodSummary(n, p50, p99, self.max_s, err)
        self._summary_at = now
        return self._summary


def release_in_a_thread(box: list[object]) -> None:
    """Drop what ``box`` holds (its only reference) in a short-lived thread, not in the
    caller's: a lookup-table controller that came from the service is some 12 MB of arrays
    mapped from the memfd it travelled in (601 x 601 tables), and unmapping them took 0.6-2 ms,
    which made the tick after a swap late (``bench_doors`` "lookup-table builds": period
    error p99 1.4 ms). The unmapping runs without the GIL (CPython's mmap releases it)."""
    threading.Thread(target=box.clear, name="release", daemon=True).start()


def warm_up(controller: DualLoopController) -> None:
    """Run one step of a copy of ``controller`` so that loading its compiled kernels (numba)
    happens now, not inside the first tick that uses it."""
    DualLoopController(controller.config).step(
        pitch_ref_deg=45.0,
        azimuth_ref_deg=0.0,
        pitch_rate_ref_deg_s=0.0,
        azimuth_rate_ref_deg_s=0.0,
        pitch_deg=45.0,
        azimuth_deg=0.0,
        dtheta_dpitch=0.5,
        dt_s=0.005,
    )


class ControlLoop:
    """Runs the dual loop on a board at ``rate_hz``: a thin shell around the board and the
    pure :class:`pedestal_core.modes.ModeMachine` (modes and reference generation, see the
    module docstring); the shell owns the clock, the kinematics, the outer controller, the
    board command and the tick listeners."""

    def __init__(
        self,
        board: Board,
        geometry: Geometry,
        *,
        rate_hz: float,
        controller: DualLoopController,
        accel_deg_s2: float,
        jog_deadman_s: float,
        max_slider_speed_deg_s: float,
        approach_rate_deg_s: float = 10.0,
        wake_lead_s: float = 0.0,
    ) -> None:
        self.board = board
        self.geometry = geometry
        self.rate_hz = rate_hz
        self.period_s = 1.0 / rate_hz
        self.accel_deg_s2 = accel_deg_s2
        self.jog_deadman_s = jog_deadman_s
        self.max_slider_speed_deg_s = max_slider_speed_deg_s
        self.approach_rate_deg_s = approach_rate_deg_s
        """Attitude rate of a trajectory's approach to its first pose (the goto rate)."""
        self.wake_lead_s = min(wake_lead_s, self.period_s / 4)
        """How long before each deadline the loop wakes to wait out the rest on the CPU (see
        the module docstring); at most a quarter of the period."""
        self._deadline = math.inf
        env = geometry.envelope
        self.machine = ModeMachine(MachineLimits(
            Envelope(env.pitch_min_deg, env.pitch_max_deg, env.azimuth_min_deg,
                     env.azimuth_max_deg),
            accel_deg_s2=accel_deg_s2, jog_deadman_s=jog_deadman_s,
            approach_rate_deg_s=approach_rate_deg_s))  # fmt: skip
        self.stats = PeriodStats(self.period_s)
        self.ticks = 0
        self.overruns = 0
        self._zero_request: tuple[float, float] | None = None
        self.latest: TickSample | None = None
        self._controller = controller
        self._listeners: list[TickListener] = []
        self._task: asyncio.Task[None] | None = None
        self._t0 = 0.0
        self._last_start = 0.0
        self._command: BoardCommand = DISABLED
        self._k = 0.5
        self._kin = table_for(geometry)
        self.pre_tick: Callable[[], None] | None = None
        """Called at the start of every tick, before the board exchange (the motion
        process checks the shared estop counter and the service's heartbeat there)."""

    # ---- lifecycle -------------------------------------------------------------------

    @property
    def mode(self) -> Mode:
        """idle, jog, goto, trajectory, hold, estop or fault (:class:`Mode`, a str)."""
        return self.machine.mode

    @property
    def faults(self) -> list[str]:
        return self.machine.faults

    @property
    def _measured(self) -> tuple[float, float]:
        return self.machine.measured

    async def start(self, *, before_first_tick: Callable[[], None] | None = None) -> None:
        """Compile-warm the controller, open the board, read the pose, call
        ``before_first_tick`` (the motion process freezes its heap there), start the task."""
        warm_up(self._controller)
        await self.board.open()
        fb = await self.board.exchange(DISABLED)
        if before_first_tick is not None:
            before_first_tick()
        self._t0 = time.perf_counter()
        self._last_start = self._t0
        self._update_measured(fb)
        self._task = asyncio.create_task(self._run(), name="control-loop")

    async def close(self) -> None:
        """Stop the task, send the board motors-off until its feedback shows the motors
        disabled (at most :data:`CLOSE_CONFIRM_CYCLES` periods), then close it.

        One motors-off is not enough on a pipelined link: the serial board answers a request
        with the reply to the previous one, so the feedback that says "disabled" comes a
        cycle or more after the request that disabled it, and a port closed at once may
        drop the request itself."""
        if self._task is not None:
            self._task.cancel()
            try:
                await self._task
            except asyncio.CancelledError:
                pass
            self._task = None
        try:
            for cycle in range(CLOSE_CONFIRM_CYCLES):
                fb = await self.board.exchange(DISABLED)
                if cycle and "enabled" not in fb.status:
                    break
                await asyncio.sleep(self.period_s)
            else:
                log.warning("the board still reports its motors enabled after %d motors-off "
                            "cycles on shutdown", CLOSE_CONFIRM_CYCLES)  # fmt: skip
        except BoardLinkError as exc:
            log.warning("could not send motors-off on shutdown: %s", exc)
        await self.board.close()

    @property
    def running(self) -> bool:
        return self._task is not None and not self._task.done()

    def add_tick_listener(self, listener: TickListener) -> Callable[[], None]:
        """Call ``listener(sample)`` at the end of every tick; it must not block (hand the
        sample to a queue). Returns a function that removes the listener. A listener that
        raises is removed and logged; it never stops the loop."""
        self._listeners.append(listener)

        def remove() -> None:
            if listener in self._listeners:
                self._listeners.remove(listener)

        return remove

    # ---- commands (called by CommandService only, on the loop's thread) --------------

    def now_s(self) -> float:
        return time.perf_counter() - self._t0

    @property
    def t0_perf_s(self) -> float:
        """The loop's time origin on ``time.perf_counter`` (``now_s`` counts from it)."""
        return self._t0

    def fault(self, reason: str) -> None:
        """Latch a fault (motors off from the next exchange on) for ``reason``."""
        self._fault(reason)
        self._command = DISABLED

    def _settle(self) -> None:
        """After a command or a tick: reset the outer loop when a new reference was taken
        from the measured pose, log mode changes and trajectory ends."""
        machine = self.machine
        if machine.reference_taken:
            machine.reference_taken = False
            self._controller.reset()
        for ev in machine.take_events():
            if isinstance(ev, ModeChanged):
                mode, previous = ev.mode.value, ev.previous.value
                log.info("mode %s -> %s", previous, mode,
                         extra=event("mode", mode=mode, previous=previous))  # fmt: skip
            else:
                log.info("trajectory %s %s after %.3f s", ev.trajectory_id, ev.how,
                         ev.elapsed_s, extra=event("trajectory_end", trajectory_id=ev.trajectory_id,
                                                   how=ev.how, elapsed_s=ev.elapsed_s))  # fmt: skip

    @property
    def controller_mode(self) -> str:
        return self._controller.config.mode

    def goto(self, pitch_deg: float, azimuth_deg: float, rate_deg_s: float) -> None:
        self.machine.goto(pitch_deg, azimuth_deg, rate_deg_s, self.now_s())
        self._settle()

    def jog(self, pitch_rate_deg_s: float, azimuth_rate_deg_s: float) -> None:
        self.machine.jog(pitch_rate_deg_s, azimuth_rate_deg_s, self.now_s())
        self._settle()

    def stop(self) -> None:
        """Decelerate within limits and hold (only from a motion: jog, goto, trajectory)."""
        self.machine.stop(self.now_s())
        self._settle()

    def estop(self) -> None:
        """Latch the estop: the board gets it with the next exchange (:meth:`send_estop`
        makes that one now)."""
        self.machine.estop(self.now_s())
        self._command = ESTOP
        self._settle()

    async def send_estop(self) -> None:
        """One board exchange with the latched estop now, between ticks, rather than at the
        next tick: up to one period sooner at the motors. Not a tick (no sample, no period,
        the tick count unchanged); its feedback is left to the next tick. A simulated board
        advances its plant to now under the previous command first, as at a tick; a serial
        board sends its ESTOP frame at once. A lost link faults here as in a tick."""
        if self.mode != Mode.ESTOP:
            return
        try:
            await self.board.exchange(ESTOP)
        except BoardLinkError as exc:
            self._fault(f"board link lost: {exc}")
            self._command = DISABLED

    def zero_encoders(self, theta1_deg: float, theta2_deg: float) -> None:
        """Have the board's encoder counters read these rail angles from the next tick on
        (the caller checks that the motors are off)."""
        self._zero_request = (theta1_deg, theta2_deg)

    def reset(self) -> None:
        """Clear a latched estop or fault: motors off, idle."""
        if self.mode in (Mode.ESTOP, Mode.FAULT):
            self.machine.reset()
            self._command = DISABLED
            self._settle()

    def outside_envelope_deg(self) -> float:
        """How far the measured pose is outside the envelope (0 inside), the larger axis."""
        return self.machine.outside_envelope_deg()

    def envelope_fault_only(self) -> bool:
        """In fault, for the pose beyond the envelope margin only (not a link or kinematics
        fault), with a measured pose to start from."""
        return (self.mode == Mode.FAULT and bool(self.faults)
                and all(f.startswith(ENVELOPE_FAULT_PREFIX) for f in self.faults)
                and all(math.isfinite(x) for x in self._measured))  # fmt: skip

    def recover(self) -> None:
        """After an envelope fault: clear it and move slowly back to the nearest pose
        :data:`RECOVER_INSET_DEG` inside the envelope (the caller checks
        :meth:`envelope_fault_only`)."""
        self.machine.recover(self.now_s(), inset_deg=RECOVER_INSET_DEG,
                             rate_deg_s=RECOVER_RATE_DEG_S, slack_deg=RECOVER_SLACK_DEG)
        self._settle()

    def start_trajectory(self, trajectory: ReferencePath, trajectory_id: str) -> None:
        self.machine.start_trajectory(trajectory, trajectory_id, self.now_s())
        self._settle()

    def set_controller(self, controller: DualLoopController) -> None:
        """Swap the outer loop (takes effect on the next tick, integrators at zero). The old
        one is released in a thread of its own (:func:`release_in_a_thread`)."""
        controller.reset()
        retired: list[object] = [self._controller]
        self._controller = controller
        release_in_a_thread(retired)

    def trajectory_progress(self) -> tuple[str, str, float, float] | None:
        """(id, phase, elapsed_s, duration_s) of the running trajectory, or None."""
        p = self.machine.progress(self.now_s())
        return None if p is None else (p.trajectory_id, p.phase, p.elapsed_s, p.duration_s)

    def trajectory_ended(self) -> tuple[str, str, float] | None:
        """(id, "completed" | "stopped", elapsed_s) of the newest trajectory that ended."""
        e = self.machine.ended
        return None if e is None else (e.trajectory_id, e.how, e.elapsed_s)

    def time_to_next_tick_s(self) -> float:
        """Seconds until the next tick is due (on the event loop's clock), negative when it
        is late; during a tick (its listeners), until the deadline of that tick: not
        positive. Infinite before the loop has started."""
        return self._deadline - asyncio.get_running_loop().time()

    def reset_stats(self) -> None:
        """Restart the period statistics and the overrun count."""
        self.stats.reset()
        self.overruns = 0

    @property
    def goal(self) -> tuple[float, float] | None:
        return self.machine.goal

    # ---- the periodic task -----------------------------------------------------------

    async def _run(self) -> None:
        loop = asyncio.get_running_loop()
        deadline = loop.time() + self.period_s
        while True:
            self._deadline = deadline
            delay = deadline - loop.time() - self.wake_lead_s
            if delay > 0:
                await asyncio.sleep(delay)
            while loop.time() < deadline:  # the lead: the rest on the CPU, with the GIL
                time.sleep(0)  # let go each turn (a serial board's reader thread takes it)
            start = time.perf_counter()
            period = start - self._last_start
            self._last_start = start
            self.stats.add(period)
            try:
                await self._tick(start - self._t0, period)
            except Exception as exc:  # a bug must not leave the motors running: fault, off
                log.exception("control loop tick failed")
                self._fault(f"internal error in the control loop: {exc!r}")
                self._command = DISABLED
            deadline += self.period_s
            now = loop.time()
            if now > deadline:
                missed = math.floor((now - deadline) / self.period_s) + 1
                self.overruns += missed
                deadline += missed * self.period_s

    async def _tick(self, t_s: float, period_s: float) -> None:
        self.ticks += 1
        if self.pre_tick is not None:
            self.pre_tick()
        try:
            fb = await self.board.exchange(self._command)
        except BoardLinkError as exc:
            self._fault(f"board link lost: {exc}")
            self._command = DISABLED
            self._publish(t_s, period_s, None)
            return
        self._update_measured(fb)
        self._command = self._control(t_s, fb)
        if self._zero_request is not None and not self._command.enabled:
            self._command = replace(self._command, zero_theta_deg=self._zero_request)
            self._zero_request = None
        self._publish(t_s, period_s, fb)

    def _forward(self, theta1_deg: float, theta2_deg: float) -> tuple[float, float, float]:
        """(pitch_deg, azimuth_deg, dtheta/dpitch) at the sliders (Eqs. 10 and 12, see
        :meth:`~pedestal_core.kinematics_table.KinematicsTable.forward_deg`); raises
        :class:`KinematicsError` for a slider pair no pose reaches."""
        return self._kin.forward_deg(theta1_deg, theta2_deg)

    def _update_measured(self, fb: BoardFeedback) -> None:
        try:
            pitch, azimuth, self._k = self._forward(fb.theta1_deg, fb.theta2_deg)
        except KinematicsError as exc:
            self.machine.observe(math.nan, math.nan)
            self._fault(f"kinematics: {exc}")
            return
        self.machine.observe(pitch, azimuth)
        env = self.geometry.envelope
        p, a = pitch, azimuth
        m = ENVELOPE_MARGIN_DEG
        if self.mode == Mode.RECOVER:
            if self.machine.outside_envelope_deg() > self.machine.recover_limit_deg:
                self._fault(f"{ENVELOPE_FAULT_PREFIX}the pose moved further out during the "
                            f"recovery (pitch {p:.2f}, azimuth {a:.2f} deg)")  # fmt: skip
        elif not env.pitch_min_deg - m <= p <= env.pitch_max_deg + m:
            self._fault(
                f"{ENVELOPE_FAULT_PREFIX}pitch_deg = {p:.2f} is outside the envelope "
                f"[{env.pitch_min_deg:g}, {env.pitch_max_deg:g}] deg by more than {m:g} deg"
            )
        elif not env.azimuth_min_deg - m <= a <= env.azimuth_max_deg + m:
            self._fault(
                f"{ENVELOPE_FAULT_PREFIX}azimuth_deg = {a:.2f} is outside the envelope "
                f"[{env.azimuth_min_deg:g}, {env.azimuth_max_deg:g}] deg by more than {m:g} deg"
            )

    def _fault(self, reason: str) -> None:
        if self.machine.fault(reason, self.now_s()):
            log.error("control loop fault: %s", reason, extra=event("fault", reason=reason))
        self._settle()

    def _control(self, t_s: float, fb: BoardFeedback) -> BoardCommand:
        if self.mode == Mode.ESTOP:
            return ESTOP
        ref = self.machine.step(t_s, self.period_s)
        self._settle()
        if ref is None:
            return DISABLED
        pitch, azimuth = self._measured
        # Fig. 6 outer loop + Eq. 14 (inverse Jacobian) -> slider speed references
        s1, s2 = self._controller.step(
            pitch_ref_deg=ref.pitch_deg,
            azimuth_ref_deg=ref.azimuth_deg,
            pitch_rate_ref_deg_s=ref.pitch_rate_deg_s,
            azimuth_rate_ref_deg_s=ref.azimuth_rate_deg_s,
            pitch_deg=pitch,
            azimuth_deg=azimuth,
            dtheta_dpitch=self._k,
            dt_s=self.period_s,
        )
        limit = self.max_slider_speed_deg_s
        return BoardCommand(True, min(max(s1, -limit), limit), min(max(s2, -limit), limit))

    def _publish(self, t_s: float, period_s: float, fb: BoardFeedback | None) -> None:
        machine = self.machine
        pitch, azimuth = machine.measured
        has_ref = machine.motors_on
        nan = math.nan
        rp = machine.pitch.pos if has_ref else nan
        ra = machine.azimuth.pos if has_ref else nan
        progress = self.trajectory_progress()
        cmd = self._command
        true_p = true_a = nan
        if fb is not None and fb.theta1_true_deg is not None and fb.theta2_true_deg is not None:
            with contextlib.suppress(KinematicsError):
                true_p, true_a, _ = self._forward(fb.theta1_true_deg, fb.theta2_true_deg)
        sample = TickSample(
            tick=self.ticks,
            t_s=t_s,
            period_s=period_s,
            mode=self.mode.value,
            pitch_deg=pitch,
            azimuth_deg=azimuth,
            theta1_deg=fb.theta1_deg if fb else nan,
            theta2_deg=fb.theta2_deg if fb else nan,
            pitch_ref_deg=rp,
            azimuth_ref_deg=ra,
            pitch_rate_ref_deg_s=machine.pitch.vel if has_ref else nan,
            azimuth_rate_ref_deg_s=machine.azimuth.vel if has_ref else nan,
            pitch_error_deg=rp - pitch,
            azimuth_error_deg=ra - azimuth,
            speed1_deg_s=fb.speed1_deg_s if fb else nan,
            speed2_deg_s=fb.speed2_deg_s if fb else nan,
            speed1_ref_deg_s=cmd.speed1_ref_deg_s,
            speed2_ref_deg_s=cmd.speed2_ref_deg_s,
            voltage1_v=fb.voltage1_v if fb else nan,
            voltage2_v=fb.voltage2_v if fb else nan,
            current1_a=fb.current1_a if fb else nan,
            current2_a=fb.current2_a if fb else nan,
            faults=tuple(machine.faults),
            trajectory_id=progress[0] if progress else None,
            trajectory_elapsed_s=progress[2] if progress else nan,
            pitch_true_deg=true_p,
            azimuth_true_deg=true_a,
        )
        self.latest = sample
        for listener in tuple(self._listeners):
            try:
                listener(sample)
            except Exception:  # a broken listener must never stop the loop
                log.exception("tick listener %r raised; removed", listener)
                self._listeners.remove(listener)

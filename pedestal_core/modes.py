"""The pedestal's modes and its reference generation: a pure, clock-free state machine.

:class:`ModeMachine` holds the mode (:class:`Mode`), the attitude reference (position and
rate per axis, :class:`pedestal_core.setpoint.AxisSetpoint`) and what each mode needs (goal,
jog rates and dead-man, trajectory and its phase, faults). Commands change it between ticks;
:meth:`ModeMachine.step` advances it by one control period and returns the reference the
outer loop (Fig. 6; Eqs. 16-17) tracks in that tick, or None when the motors must be off.
Time is whatever the caller passes (``t_s``, ``dt_s``): the console's control loop passes its
own clock, tests pass simulated time. Nothing here reads a clock, logs or does I/O;
:meth:`ModeMachine.take_events` hands the caller what happened (mode changes, trajectory ends).

========== ================================================================================
idle       motors off, no reference. Start-up, and after ``reset``.
jog        reference rates ramp (at ``accel_deg_s2``) to the jog rates; braking before the
           envelope; the dead-man (``jog_deadman_s``) turns an unrefreshed jog into a hold.
goto       reference heads for the goal at its rate / ``accel_deg_s2``; preempts jog, goto,
           hold and a trajectory without a step in reference position or rate.
trajectory approach (a goto to the first pose at ``approach_rate_deg_s``) then the trajectory's
           own clock; at its end the reference holds its last pose.
hold       reference rates ramp to zero (a ``stop`` decelerates within limits), then stay.
estop      motors cut (``estop`` to the board), latched until ``reset``.
fault      motors off, latched until ``reset``; ``faults`` says why.
recover    the way out of an envelope fault (:meth:`ModeMachine.recover`): a slow goto to the
           nearest pose inside the envelope, ending in hold only once the measured pose is in.
========== ================================================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Protocol

from pedestal_core.setpoint import AxisSetpoint, toward_position, toward_rate

APPROACH_TOLERANCE_DEG = 0.1
"""A trajectory's clock starts once the measured pose is this close to its first pose..."""
APPROACH_SETTLE_LIMIT_S = 2.0
"""...or this long after the approach ramp arrived, whichever comes first."""


class Mode(StrEnum):
    """The pedestal's modes (string-valued: ``Mode.ESTOP == "estop"``, JSON as the string)."""

    IDLE = "idle"
    JOG = "jog"
    GOTO = "goto"
    TRAJECTORY = "trajectory"
    HOLD = "hold"
    RECOVER = "recover"
    ESTOP = "estop"
    FAULT = "fault"


MOVING = frozenset({Mode.JOG, Mode.GOTO, Mode.TRAJECTORY, Mode.RECOVER})
"""Modes in which the reference moves by command (``stop`` decelerates these)."""
REFERENCED = MOVING | {Mode.HOLD}
"""Modes in which the outer loop runs on a reference (motors on)."""


class ReferencePath(Protocol):
    """What the machine follows in mode ``trajectory``: a duration and, at each time ``t_s``
    from its start, the reference (pitch_deg, azimuth_deg, pitch_rate_deg_s,
    azimuth_rate_deg_s). A :class:`pedestal_core.trajectory.Trajectory` is one."""

    @property
    def duration_s(self) -> float: ...

    def sample(self, t_s: float) -> tuple[float, float, float, float]: ...


@dataclass(frozen=True, slots=True)
class Envelope:
    """The attitude limits the jog and hold ramps brake before (deg)."""

    pitch_min_deg: float
    pitch_max_deg: float
    azimuth_min_deg: float
    azimuth_max_deg: float


@dataclass(frozen=True, slots=True)
class MachineLimits:
    envelope: Envelope
    accel_deg_s2: float
    jog_deadman_s: float
    approach_rate_deg_s: float = 10.0


@dataclass(frozen=True, slots=True)
class Reference:
    """The reference for one tick: attitude (deg) and its rate (deg/s) per axis."""

    pitch_deg: float
    azimuth_deg: float
    pitch_rate_deg_s: float
    azimuth_rate_deg_s: float


@dataclass(frozen=True, slots=True)
class ModeChanged:
    mode: Mode
    previous: Mode


@dataclass(frozen=True, slots=True)
class TrajectoryEnded:
    trajectory_id: str
    how: str  # "completed" | "stopped"
    elapsed_s: float


@dataclass(frozen=True, slots=True)
class Progress:
    """The running trajectory: id, phase (approach | running | done), elapsed and total."""

    trajectory_id: str
    phase: str
    elapsed_s: float
    duration_s: float


@dataclass
class ModeMachine:
    """Modes and reference generation (see the module table). ``observe`` the measured pose
    every tick before ``step``; commands may come at any time between ticks."""

    limits: MachineLimits
    mode: Mode = Mode.IDLE
    faults: list[str] = field(default_factory=list)
    measured: tuple[float, float] = (math.nan, math.nan)
    pitch: AxisSetpoint = field(default_factory=lambda: AxisSetpoint(0.0))
    azimuth: AxisSetpoint = field(default_factory=lambda: AxisSetpoint(0.0))
    has_reference: bool = False
    goal: tuple[float, float] | None = None
    goal_rate_deg_s: float = 0.0
    jog_rates: tuple[float, float] = (0.0, 0.0)
    jog_refreshed_s: float = 0.0
    trajectory: ReferencePath | None = None
    trajectory_id: str | None = None
    trajectory_phase: str = "running"
    trajectory_t0_s: float = 0.0
    approach_arrived_s: float | None = None
    recover_limit_deg: float = 0.0
    """In recover: how far outside the envelope the pose may be before it faults again."""
    reference_taken: bool = False
    """Set when a command took the reference from the measured pose (the caller then resets
    the outer loop's integrators); cleared by :meth:`take_events`."""
    ended: TrajectoryEnded | None = None
    """How the newest trajectory that ended did ("completed" or "stopped"), kept until the
    next one ends: a reader that missed the event still sees it."""
    _events: list[ModeChanged | TrajectoryEnded] = field(default_factory=list)

    # ---- what happened ---------------------------------------------------------------

    def take_events(self) -> list[ModeChanged | TrajectoryEnded]:
        events, self._events = self._events, []
        return events

    def _end(self, ended: TrajectoryEnded) -> None:
        self.ended = ended
        self._events.append(ended)

    def _set_mode(self, mode: Mode) -> None:
        if mode != self.mode:
            self._events.append(ModeChanged(mode, self.mode))
            self.mode = mode

    @property
    def motors_on(self) -> bool:
        return self.has_reference and self.mode in REFERENCED

    # ---- commands --------------------------------------------------------------------

    def observe(self, pitch_deg: float, azimuth_deg: float) -> None:
        """The measured attitude this tick (NaN when the kinematics had none)."""
        self.measured = (pitch_deg, azimuth_deg)

    def _take_reference_from_measured(self) -> None:
        if not self.has_reference:
            pitch, azimuth = self.measured
            self.pitch = AxisSetpoint(pitch)
            self.azimuth = AxisSetpoint(azimuth)
            self.has_reference = True
            self.reference_taken = True

    def _clear_trajectory(self, t_s: float) -> None:
        """Forget the trajectory; one still running is reported as stopped (preempted)."""
        progress = self.progress(t_s)
        if progress is not None and progress.phase != "done":
            self._end(TrajectoryEnded(progress.trajectory_id, "stopped", progress.elapsed_s))
        self.trajectory = None
        self.trajectory_id = None
        self.approach_arrived_s = None

    @property
    def latched(self) -> bool:
        """An estop or a fault holds the motors off until :meth:`reset`."""
        return self.mode in (Mode.ESTOP, Mode.FAULT)

    def goto(self, pitch_deg: float, azimuth_deg: float, rate_deg_s: float, t_s: float) -> None:
        """Head for the goal (ignored while :attr:`latched`: only ``reset`` clears that)."""
        if self.latched:
            return
        self._take_reference_from_measured()
        self._clear_trajectory(t_s)
        self.goal = (pitch_deg, azimuth_deg)
        self.goal_rate_deg_s = rate_deg_s
        self._set_mode(Mode.GOTO)

    def jog(self, pitch_rate_deg_s: float, azimuth_rate_deg_s: float, t_s: float) -> None:
        """Jog at these rates; refreshed by calling again before the dead-man runs out
        (ignored while :attr:`latched`)."""
        if self.latched:
            return
        self._take_reference_from_measured()
        self.goal = None
        self.jog_rates = (pitch_rate_deg_s, azimuth_rate_deg_s)
        self.jog_refreshed_s = t_s
        self._set_mode(Mode.JOG)

    def stop(self, t_s: float) -> None:
        """Decelerate within limits and hold (only from a motion: jog, goto, trajectory)."""
        if self.mode in MOVING:
            self.goal = None
            self._clear_trajectory(t_s)
            self._set_mode(Mode.HOLD)

    def estop(self, t_s: float) -> None:
        self._set_mode(Mode.ESTOP)
        self.has_reference = False
        self.goal = None
        self._clear_trajectory(t_s)

    def reset(self) -> None:
        """Clear a latched estop or fault: motors off, idle."""
        if self.mode in (Mode.ESTOP, Mode.FAULT):
            self.faults = []
            self._set_mode(Mode.IDLE)
            self.has_reference = False

    def fault(self, reason: str, t_s: float) -> bool:
        """Latch a fault (motors off); in estop the reason is only noted. True when this
        call entered the fault mode (the caller logs it)."""
        entered = False
        if self.mode != Mode.ESTOP:
            entered = self.mode != Mode.FAULT
            self._set_mode(Mode.FAULT)
            self.has_reference = False
            self.goal = None
            self._clear_trajectory(t_s)
        if reason not in self.faults:
            self.faults.append(reason)
        return entered

    def outside_envelope_deg(self) -> float:
        """How far the measured pose is outside the envelope (0 inside), the larger axis."""
        env = self.limits.envelope
        p, a = self.measured
        return max(env.pitch_min_deg - p, p - env.pitch_max_deg,
                   env.azimuth_min_deg - a, a - env.azimuth_max_deg, 0.0)  # fmt: skip

    def recover(self, t_s: float, *, inset_deg: float, rate_deg_s: float,
                slack_deg: float) -> None:  # fmt: skip
        """Clear a fault and move at ``rate_deg_s`` to the nearest pose ``inset_deg`` inside
        the envelope; the pose may stray ``slack_deg`` further out than now (the caller
        checks that the fault was the envelope's only)."""
        env = self.limits.envelope
        p, a = self.measured
        self.faults = []
        self._take_reference_from_measured()
        self._clear_trajectory(t_s)
        self.goal = (min(max(p, env.pitch_min_deg + inset_deg), env.pitch_max_deg - inset_deg),
                     min(max(a, env.azimuth_min_deg + inset_deg),
                         env.azimuth_max_deg - inset_deg))  # fmt: skip
        self.goal_rate_deg_s = rate_deg_s
        self.recover_limit_deg = self.outside_envelope_deg() + slack_deg
        self._set_mode(Mode.RECOVER)

    def start_trajectory(self, trajectory: ReferencePath, trajectory_id: str, t_s: float) -> None:
        """Approach the first pose, then follow the trajectory (ignored while latched)."""
        if self.latched:
            return
        self._take_reference_from_measured()
        self.goal = None
        self._clear_trajectory(t_s)
        self.trajectory = trajectory
        self.trajectory_id = trajectory_id
        self.trajectory_phase = "approach"
        self.approach_arrived_s = None
        self._set_mode(Mode.TRAJECTORY)

    def progress(self, t_s: float) -> Progress | None:
        """The running trajectory's progress at ``t_s``, or None."""
        if self.trajectory is None or self.trajectory_id is None:
            return None
        elapsed = 0.0
        if self.trajectory_phase == "running":
            elapsed = min(t_s - self.trajectory_t0_s, self.trajectory.duration_s)
        elif self.trajectory_phase == "done":
            elapsed = self.trajectory.duration_s
        return Progress(
            self.trajectory_id, self.trajectory_phase, elapsed, self.trajectory.duration_s
        )

    # ---- one tick --------------------------------------------------------------------

    def step(self, t_s: float, dt_s: float) -> Reference | None:
        """Advance the reference by one period ending at ``t_s``; the reference to track, or
        None when the motors must be off (idle, estop, fault)."""
        if not self.motors_on:
            return None
        self._advance(t_s, dt_s)
        if self.mode not in REFERENCED:
            return None
        return Reference(self.pitch.pos, self.azimuth.pos, self.pitch.vel, self.azimuth.vel)

    def _advance(self, t_s: float, dt: float) -> None:
        env = self.limits.envelope
        a_max = self.limits.accel_deg_s2
        if self.mode in (Mode.GOTO, Mode.RECOVER) and self.goal is not None:
            v = self.goal_rate_deg_s
            done_p = toward_position(self.pitch, self.goal[0], v, a_max, dt)
            done_a = toward_position(self.azimuth, self.goal[1], v, a_max, dt)
            inside = self.mode == Mode.GOTO or self.outside_envelope_deg() == 0
            if done_p and done_a and inside:
                self._set_mode(Mode.HOLD)
                self.goal = None
        elif self.mode == Mode.JOG:
            if t_s - self.jog_refreshed_s > self.limits.jog_deadman_s:
                self._set_mode(Mode.HOLD)  # dead-man: an unrefreshed jog stops by itself
            else:
                pr, ar = self.jog_rates
                toward_rate(self.pitch, pr, a_max, dt, env.pitch_min_deg, env.pitch_max_deg)
                toward_rate(
                    self.azimuth, ar, a_max, dt, env.azimuth_min_deg, env.azimuth_max_deg
                )
        elif self.mode == Mode.TRAJECTORY and self.trajectory is not None:
            self._advance_trajectory(t_s, dt)
        if self.mode == Mode.HOLD:
            toward_rate(self.pitch, 0.0, a_max, dt, env.pitch_min_deg, env.pitch_max_deg)
            toward_rate(self.azimuth, 0.0, a_max, dt, env.azimuth_min_deg, env.azimuth_max_deg)

    def _advance_trajectory(self, t_s: float, dt: float) -> None:
        traj = self.trajectory
        assert traj is not None
        if self.trajectory_phase == "approach":
            p0, a0, _, _ = traj.sample(0.0)
            v = self.limits.approach_rate_deg_s
            a_max = self.limits.accel_deg_s2
            done_p = toward_position(self.pitch, p0, v, a_max, dt)
            done_a = toward_position(self.azimuth, a0, v, a_max, dt)
            if not (done_p and done_a):
                return
            if self.approach_arrived_s is None:
                self.approach_arrived_s = t_s
            mp, ma = self.measured
            close = max(abs(mp - p0), abs(ma - a0)) <= APPROACH_TOLERANCE_DEG
            if close or t_s - self.approach_arrived_s >= APPROACH_SETTLE_LIMIT_S:
                self.trajectory_phase = "running"
                self.trajectory_t0_s = t_s
            return
        elapsed = t_s - self.trajectory_t0_s
        if elapsed >= traj.duration_s:
            p, a, _, _ = traj.sample(traj.duration_s)
            self.pitch.pos, self.pitch.vel = p, 0.0
            self.azimuth.pos, self.azimuth.vel = a, 0.0
            self.trajectory_phase = "done"
            self._set_mode(Mode.HOLD)
            if self.trajectory_id is not None:
                self._end(TrajectoryEnded(self.trajectory_id, "completed", traj.duration_s))
            return
        p, a, pr, ar = traj.sample(elapsed)
        self.pitch.pos, self.pitch.vel = p, pr
        self.azimuth.pos, self.azimuth.vel = a, ar

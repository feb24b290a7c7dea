"""The mode state machine (pedestal_core.modes) in simulated time: no clock, no board; the
measured pose is the reference of the tick before (ideal tracking) unless a test says so."""

from __future__ import annotations

import math
from dataclasses import dataclass

from hypothesis import given, settings
from hypothesis import strategies as st

from pedestal_core.modes import (
    Envelope,
    MachineLimits,
    Mode,
    ModeChanged,
    ModeMachine,
    Reference,
    TrajectoryEnded,
)

DT = 0.005
ENV = Envelope(10.0, 90.0, -180.0, 180.0)
LIMITS = MachineLimits(ENV, accel_deg_s2=20.0, jog_deadman_s=0.5, approach_rate_deg_s=10.0)


@dataclass
class Ramp:
    """A straight line from (p0, a0) at 1 deg/s in pitch for ``duration_s``."""

    p0: float = 40.0
    a0: float = 5.0
    duration_s: float = 2.0

    def sample(self, t_s: float) -> tuple[float, float, float, float]:
        return self.p0 + t_s, self.a0, 1.0, 0.0


class Sim:
    """The machine on simulated time, measured pose = last reference (ideal tracking)."""

    def __init__(self, pitch: float = 45.0, azimuth: float = 0.0) -> None:
        self.m = ModeMachine(LIMITS)
        self.m.observe(pitch, azimuth)
        self.t = 0.0
        self.refs: list[Reference | None] = []
        self.events: list[object] = []

    def tick(self, n: int = 1) -> Reference | None:
        ref = None
        for _ in range(n):
            self.t += DT
            ref = self.m.step(self.t, DT)
            self.refs.append(ref)
            self.events += self.m.take_events()
            if ref is not None:
                self.m.observe(ref.pitch_deg, ref.azimuth_deg)
        return ref

    def run_until(self, predicate, limit_s: float = 120.0) -> None:
        steps = 0
        while not predicate():
            self.tick()
            steps += 1
            assert steps * DT < limit_s, "simulated time ran out"


def test_a_goto_arrives_within_the_rate_and_acceleration_limits_then_holds():
    sim = Sim()
    sim.m.goto(70.0, 30.0, 5.0, sim.t)
    assert sim.m.mode == Mode.GOTO and sim.m.reference_taken
    sim.run_until(lambda: sim.m.mode == Mode.HOLD)
    refs = [r for r in sim.refs if r is not None]
    assert math.isclose(refs[-1].pitch_deg, 70.0, abs_tol=1e-9)
    assert math.isclose(refs[-1].azimuth_deg, 30.0, abs_tol=1e-9)
    assert max(abs(r.pitch_rate_deg_s) for r in refs) <= 5.0 + 1e-9
    # the arrival itself snaps the last fraction of a deg/s to rest (pedestal_core.setpoint)
    for a, b in zip(refs, refs[1:], strict=False):
        if b.pitch_deg != 70.0:
            assert abs(b.pitch_rate_deg_s - a.pitch_rate_deg_s) <= LIMITS.accel_deg_s2 * DT + 1e-9
        if b.azimuth_deg != 30.0:
            assert abs(b.azimuth_rate_deg_s - a.azimuth_rate_deg_s) <= 20.0 * DT + 1e-9
    assert ModeChanged(Mode.HOLD, Mode.GOTO) in sim.events
    # azimuth's 30 deg at 5 deg/s: 6 s plus v/a = 0.25 s of ramps, in simulated time
    assert 6.0 <= sim.t <= 6.5


def test_an_unrefreshed_jog_stops_by_its_dead_man_and_a_refreshed_one_does_not():
    sim = Sim()
    sim.m.jog(3.0, 0.0, sim.t)
    sim.tick(int(0.4 / DT))
    sim.m.jog(3.0, 0.0, sim.t)  # refreshed before 0.5 s
    sim.tick(int(0.4 / DT))
    assert sim.m.mode == Mode.JOG
    sim.tick(int(0.2 / DT))
    assert sim.m.mode == Mode.HOLD
    sim.run_until(lambda: sim.refs[-1].pitch_rate_deg_s == 0.0)
    assert sim.m.mode == Mode.HOLD


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.integers(1, 400)),
                min_size=1, max_size=6))  # fmt: skip
def test_jogging_never_takes_the_reference_beyond_the_envelope(jogs):
    sim = Sim()
    for pitch_rate, azimuth_rate, ticks in jogs:
        for _ in range(ticks):
            sim.m.jog(pitch_rate, azimuth_rate, sim.t)  # kept alive
            ref = sim.tick()
            assert ENV.pitch_min_deg - 1e-6 <= ref.pitch_deg <= ENV.pitch_max_deg + 1e-6
            assert ENV.azimuth_min_deg - 1e-6 <= ref.azimuth_deg <= ENV.azimuth_max_deg + 1e-6


COMMANDS = st.sampled_from(["goto", "jog", "stop", "trajectory", "estop", "fault", "tick"])


@settings(max_examples=200, deadline=None)
@given(st.lists(COMMANDS, max_size=30))
def test_after_an_estop_no_command_but_reset_turns_the_motors_back_on(commands):
    sim = Sim()
    sim.m.estop(sim.t)
    for command in commands:
        if command == "goto":
            sim.m.goto(60.0, 10.0, 5.0, sim.t)
        elif command == "jog":
            sim.m.jog(2.0, 2.0, sim.t)
        elif command == "stop":
            sim.m.stop(sim.t)
        elif command == "trajectory":
            sim.m.start_trajectory(Ramp(), "t1", sim.t)
        elif command == "fault":
            sim.m.fault("a reason", sim.t)
        assert sim.tick() is None
        assert sim.m.mode == Mode.ESTOP and not sim.m.motors_on
    sim.m.reset()
    assert sim.m.mode == Mode.IDLE and sim.m.faults == [] and sim.tick() is None
    sim.m.goto(60.0, 10.0, 5.0, sim.t)
    assert sim.tick() is not None


def test_a_fault_latches_until_reset_and_keeps_its_reasons():
    sim = Sim()
    sim.m.goto(60.0, 0.0, 5.0, sim.t)
    sim.tick(10)
    assert sim.m.fault("board link lost", sim.t) is True
    assert sim.m.fault("board link lost", sim.t) is False  # already in fault
    sim.m.fault("kinematics", sim.t)
    assert sim.m.faults == ["board link lost", "kinematics"]
    sim.m.jog(1.0, 0.0, sim.t)
    assert sim.tick() is None and sim.m.mode == Mode.FAULT
    sim.m.reset()
    assert sim.m.mode == Mode.IDLE and sim.m.faults == []


def test_a_trajectory_approaches_its_first_pose_runs_on_its_clock_and_completes():
    sim = Sim(45.0, 0.0)
    traj = Ramp(p0=40.0, a0=5.0, duration_s=2.0)
    sim.m.start_trajectory(traj, "t1", sim.t)
    assert sim.m.progress(sim.t).phase == "approach"
    sim.run_until(lambda: sim.m.trajectory_phase == "running")
    start = sim.t
    sim.tick(int(1.0 / DT))
    p = sim.m.progress(sim.t)
    assert p.phase == "running" and math.isclose(p.elapsed_s, sim.t - start)
    assert math.isclose(sim.refs[-1].pitch_deg, 40.0 + (sim.t - start), abs_tol=1e-9)
    sim.run_until(lambda: sim.m.mode == Mode.HOLD)
    assert TrajectoryEnded("t1", "completed", 2.0) in sim.events
    assert sim.m.progress(sim.t).phase == "done"
    assert math.isclose(sim.refs[-1].pitch_deg, 42.0) and sim.refs[-1].pitch_rate_deg_s == 0.0


def test_a_goto_preempting_a_running_trajectory_reports_it_stopped_without_a_step():
    sim = Sim(40.0, 5.0)
    sim.m.start_trajectory(Ramp(duration_s=10.0), "t1", sim.t)
    sim.run_until(lambda: sim.m.trajectory_phase == "running")
    sim.tick(100)
    before = sim.refs[-1]
    sim.m.goto(50.0, 5.0, 5.0, sim.t)
    assert any(isinstance(e, TrajectoryEnded) and e.how == "stopped"
               for e in sim.events + sim.m.take_events())  # fmt: skip
    after = sim.tick()
    step_bound = (abs(before.pitch_rate_deg_s) + LIMITS.accel_deg_s2 * DT) * DT
    assert abs(after.pitch_deg - before.pitch_deg) <= step_bound + 1e-9  # no step in position
    assert abs(after.pitch_rate_deg_s - before.pitch_rate_deg_s) <= LIMITS.accel_deg_s2 * DT + 1e-9


def test_stop_decelerates_a_motion_within_the_acceleration_limit_and_does_nothing_idle():
    sim = Sim()
    sim.m.stop(sim.t)
    assert sim.m.mode == Mode.IDLE
    sim.m.goto(80.0, 0.0, 10.0, sim.t)
    sim.tick(int(1.0 / DT))
    sim.m.stop(sim.t)
    assert sim.m.mode == Mode.HOLD
    rates = []
    sim.run_until(lambda: (r := sim.tick()) is not None and r.pitch_rate_deg_s == 0.0
                  and not rates.append(r.pitch_rate_deg_s))  # fmt: skip
    assert all(abs(b - a) <= LIMITS.accel_deg_s2 * DT + 1e-9
               for a, b in zip(rates, rates[1:], strict=False))  # fmt: skip

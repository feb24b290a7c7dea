"""The speed loop runs in a MicroPython hard interrupt, where the heap is locked: the code of
:meth:`SpeedLoops.tick` must build no object (no float, tuple, list, string, no true
division) and every integer it computes must stay below 2**30 (a larger one is a heap
object on the RP2040). Checked on the source and, for any encoder and reference input the
wire admits, on the values."""

from __future__ import annotations

import ast
import inspect
import textwrap

from hypothesis import given, settings
from hypothesis import strategies as st

from firmware.core import speed
from firmware.core.config import PROTOTYPE, BoardConfig
from firmware.core.speed import SMALL_INT, SpeedLoops

ISR_METHODS = ("tick", "_step")
ALLOCATING_NODES = (
    ast.List, ast.Tuple, ast.Dict, ast.Set, ast.ListComp, ast.SetComp, ast.DictComp,
    ast.GeneratorExp, ast.JoinedStr, ast.Lambda, ast.Starred, ast.Slice,
)  # fmt: skip


def _method(name: str) -> ast.FunctionDef:
    source = textwrap.dedent(inspect.getsource(getattr(SpeedLoops, name)))
    return ast.parse(source).body[0]


def test_the_interrupt_code_builds_no_object_and_calls_only_the_hal() -> None:
    for name in ISR_METHODS:
        fn = _method(name)
        body = fn.body[1:] if isinstance(fn.body[0].value, ast.Constant) else fn.body
        for node in (n for stmt in body for n in ast.walk(stmt)):
            assert not isinstance(node, ALLOCATING_NODES), (name, ast.dump(node))
            if isinstance(node, ast.Constant):
                assert type(node.value) in (int, bool) or node.value is None, (name, node.value)
            if isinstance(node, ast.BinOp):
                assert not isinstance(node.op, ast.Div | ast.Pow | ast.MatMult), name
            if isinstance(node, ast.Call):
                target = ast.unparse(node.func)
                assert target.startswith("self.hal.") or target == "self._step", target


class ScriptedHal:
    """The hardware as a script: encoder counts given per tick, duties and estop recorded."""

    def __init__(self) -> None:
        self.counts = [0, 0]
        self.duty = [0, 0]
        self.estop = False

    def read_counts(self, m: int) -> int:
        return self.counts[m]

    def set_duty(self, m: int, duty: int) -> None:
        assert isinstance(duty, int) and abs(duty) <= speed.DUTY_MAX
        self.duty[m] = duty

    def estop_input(self) -> bool:
        return self.estop


def _small_ints(obj: object) -> None:
    for key, value in vars(obj).items():
        if isinstance(value, list):
            for v in value:
                assert type(v) is int and abs(v) < SMALL_INT, key
        elif type(value) is int:
            assert abs(value) < SMALL_INT, (key, value)
        elif isinstance(value, float):
            raise AssertionError(f"{key} is a float in the interrupt's state")


gains = st.fixed_dictionaries({
    "kp_v_per_deg_s": st.floats(0.0, 5.0),
    "kd_v_s_per_deg_s": st.floats(0.0, 0.05),
    "feedforward_v_per_deg_s": st.floats(0.0, 5.0),
    "tau_d_s": st.floats(0.0, 0.05),
    "speed_window_ticks": st.integers(1, 64),
})  # fmt: skip


@settings(max_examples=60, deadline=None)
@given(
    gains,
    st.lists(st.tuples(st.integers(-3000, 3000), st.integers(-3000, 3000),
                       st.integers(-32767, 32767), st.integers(-32767, 32767)),
             min_size=1, max_size=60),
    st.integers(-(1 << 29) + 10**6, (1 << 29) - 10**6),
)  # fmt: skip
def test_every_value_of_the_interrupt_stays_a_small_int(g, steps, start) -> None:
    """Gains whose worst case could leave the small ints are refused at start-up; for all
    others no input can make a value leave them."""
    config = BoardConfig(counts_per_rev=PROTOTYPE.counts_per_rev, **g)
    hal = ScriptedHal()
    hal.counts = [start, -start]
    try:
        loops = SpeedLoops(config, hal)
    except ValueError as exc:
        assert "2**30" in str(exc)
        return
    loops.m1.preload(start)
    loops.m2.preload(-start)
    loops.enable()
    for d1, d2, r1, r2 in steps:
        hal.counts[0] += d1
        hal.counts[1] += d2
        loops.m1.ref, loops.m2.ref = r1, r2
        loops.feed()
        loops.tick()
        for obj in (loops, loops.m1, loops.m2):
            _small_ints(obj)
        assert abs(loops.m1.u_mv) <= loops.u_max_mv and abs(loops.m2.u_mv) <= loops.u_max_mv


def test_gains_too_large_for_the_integers_are_refused_at_start_up() -> None:
    config = BoardConfig(counts_per_rev=100.0, feedforward_v_per_deg_s=5.0, kp_v_per_deg_s=5.0,
                         speed_window_ticks=1, loop_rate_hz=5000)  # fmt: skip
    try:
        SpeedLoops(config, ScriptedHal())
    except ValueError as exc:
        assert "2**30" in str(exc)
    else:
        raise AssertionError("a gain set that can overflow a small int was accepted")


def test_a_step_reference_on_the_prototype_gives_eq_15_plus_feed_forward_both_ways() -> None:
    """Encoders standing still (motor unpowered), +10 deg/s on motor 1, -10 on motor 2: the
    first tick gives Kp e + Kff r = 0.7 x 10 + 0.2917 x 10 = 9.917 V, the same magnitude for
    both directions; at 15 deg/s the loop saturates at the supply and full duty."""
    hal = ScriptedHal()
    loops = SpeedLoops(PROTOTYPE, hal)
    assert (loops.kp_q, loops.kff_q, loops.kd_q) == (1792, 747, 256)
    loops.enable()
    loops.m1.ref, loops.m2.ref = 1000, -1000
    loops.tick()
    assert loops.m1.u_mv == 9918 and loops.m2.u_mv == -9918  # 1792 + 747 = 2539/256 mV per
    assert hal.duty[0] == -hal.duty[1] == 9918 * speed.DUTY_MAX // 12000
    loops.m1.ref, loops.m2.ref = 1500, -1500
    loops.tick()
    assert (hal.duty[0], hal.duty[1]) == (speed.DUTY_MAX, -speed.DUTY_MAX)

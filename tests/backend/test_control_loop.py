"""The control loop's tick-listener hook (what the session recorder builds on) and its
statistics, on the real simulated board in a real motion process, without a server."""

from __future__ import annotations

import asyncio
import threading
import weakref

from backend.app import build_console
from backend.boards import make_board
from backend.control_loop import ControlLoop, TickSample, release_in_a_thread
from backend.server import new_event_loop
from backend.settings import load_settings
from pedestal_core.control import PRESETS, DualLoopController
from pedestal_core.geometry import TABLE_IV


def _run(coro_fn) -> object:
    loop = new_event_loop()
    try:
        return loop.run_until_complete(coro_fn())
    finally:
        loop.close()


def _control_loop(controller: DualLoopController | None = None, *, rate_hz: float | None = None,
                  wake_lead_s: float = 0.0) -> ControlLoop:
    """A ControlLoop on the simulated board with the default settings (not started)."""
    settings = load_settings({}, env={})
    return ControlLoop(make_board(settings, TABLE_IV), TABLE_IV,
                       rate_hz=rate_hz or settings.rate_hz,
                       controller=controller or DualLoopController(PRESETS["table-iii"]),
                       accel_deg_s2=settings.accel_deg_s2,
                       jog_deadman_s=settings.jog_deadman_s, max_slider_speed_deg_s=30.0,
                       wake_lead_s=wake_lead_s)  # fmt: skip


def test_a_listener_gets_every_tick_in_order_and_a_raising_one_is_removed_not_fatal():
    console = build_console(load_settings({}, env={}))
    control = console.control_loop
    samples: list[TickSample] = []
    calls = {"bad": 0}

    def bad(sample: TickSample) -> None:
        calls["bad"] += 1
        raise RuntimeError("listener bug")

    async def main() -> None:
        await control.start()
        try:
            control.add_tick_listener(bad)
            remove = control.add_tick_listener(samples.append)
            await console.commands.goto(50.0, 5.0, source="test")
            while len(samples) < 100:
                await asyncio.sleep(0.05)
            remove()
            count = len(samples)
            await asyncio.sleep(0.1)
            assert len(samples) == count  # removed: no more samples
            assert control.running
        finally:
            await control.close()

    _run(main)
    assert calls["bad"] == 1
    ticks = [s.tick for s in samples]
    assert ticks == list(range(ticks[0], ticks[0] + len(ticks)))
    # idle until the goto took effect (under load several ticks pass while it travels to the
    # motion process), then only the goto and the hold it ends in
    modes = [s.mode for s in samples]
    first_goto = modes.index("goto")
    assert set(modes[:first_goto]) <= {"idle"}
    assert set(modes[first_goto:]) <= {"goto", "hold"}
    assert samples[-1].pitch_ref_deg > samples[first_goto].pitch_ref_deg  # idle: NaN
    assert all(s.period_s > 0 for s in samples[1:])


def test_loop_statistics_count_ticks_and_can_be_restarted():
    console = build_console(load_settings({"rate_hz": 100}, env={}))
    control = console.control_loop

    async def main() -> tuple[int, int]:
        await control.start()
        try:
            while control.stats.summary().ticks < 40:
                await asyncio.sleep(0.05)
            await console.commands.reset_loop_stats(source="test")
            # counted afresh (a tick or two may have run since the reset on a loaded machine)
            after_reset = control.stats.summary().ticks
            while control.stats.summary().ticks < 10:
                await asyncio.sleep(0.05)
            return after_reset, control.stats.summary().ticks
        finally:
            await control.close()

    after_reset, later = _run(main)
    assert after_reset < 40 and later >= 10


def test_a_swapped_out_controller_is_released_in_another_thread_than_the_loops():
    """Its lookup tables' unmapping (0.6-2 ms) must not delay the next tick."""
    first = DualLoopController(PRESETS["table-iii"])
    control = _control_loop(first)
    released = threading.Event()
    where: list[str] = []

    def note() -> None:
        where.append(threading.current_thread().name)
        released.set()

    weakref.finalize(first, note)
    del first
    control.set_controller(DualLoopController(PRESETS["table-iii-pi"]))
    assert released.wait(10)
    assert where and where[0] != threading.current_thread().name


def test_release_in_a_thread_leaves_the_box_empty_and_drops_its_content_there():
    class Tracked:
        pass

    thing = Tracked()
    freed: list[str] = []
    done = threading.Event()
    weakref.finalize(thing, lambda: (freed.append(threading.current_thread().name), done.set()))
    box: list[object] = [thing]
    del thing
    release_in_a_thread(box)
    assert done.wait(10)
    assert box == [] and freed == ["release"]


def test_send_estop_is_one_board_exchange_between_ticks_and_nothing_without_an_estop():
    """ControlLoop.send_estop: the latched estop to the board at once (one frame), without a
    tick (no sample, the tick count unchanged); with no estop latched it sends nothing."""
    control = _control_loop()
    samples: list[TickSample] = []
    control.add_tick_listener(samples.append)

    async def main() -> list[tuple[int, ...]]:
        counts = []
        await control.start()
        try:
            while control.ticks < 3:
                await asyncio.sleep(0.01)
            for latch in (False, True):
                if latch:
                    control.estop()
                before = (control.ticks, control.board.link.frames, len(samples))
                await control.send_estop()  # no await inside can let a tick run
                after = (control.ticks, control.board.link.frames, len(samples))
                counts.append(tuple(b - a for a, b in zip(before, after, strict=True)))
        finally:
            await control.close()
        return counts

    assert _run(main) == [(0, 0, 0), (0, 1, 0)]


def test_with_a_wake_lead_no_tick_starts_before_its_deadline():
    """The loop wakes ``wake_lead_s`` early and waits out the rest: at the end of every tick
    (its listeners), the time to the deadline it ran for is not positive. Sleeping to the
    early wake-up without the wait would start every tick about 2 ms early at this lead."""
    control = _control_loop(rate_hz=100.0, wake_lead_s=0.002)
    to_deadline_s: list[float] = []
    control.add_tick_listener(lambda sample: to_deadline_s.append(control.time_to_next_tick_s()))

    async def main() -> None:
        await control.start()
        try:
            while len(to_deadline_s) < 30:
                await asyncio.sleep(0.02)
        finally:
            await control.close()

    _run(main)
    assert control.wake_lead_s == 0.002
    assert [t for t in to_deadline_s if t > 0] == []


def test_the_wake_lead_is_at_most_a_quarter_of_the_period():
    control = _control_loop(rate_hz=1000.0, wake_lead_s=0.002)
    assert control.wake_lead_s == 0.00025

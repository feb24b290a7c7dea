"""Bench of the reference firmware, run ON THE PICO (not on the host):

    mpremote run firmware/bench.py        (the board in safe mode: GP15 at GND, see below)

Measures, with the 12 V motor supply OFF and the estop switch CLOSED (the loops run and set
PWM duties, the motors cannot turn):

1. the speed-loop interrupt's period (mean, min, max, p99 of |period - nominal|: the jitter),
   from ``time.ticks_us()`` taken at each entry into a preallocated array;
2. the time one interrupt takes (mean and max) and so the CPU it uses;
3. the CPU the main loop keeps: a busy counter's rate with the interrupt running, against
   its rate with the timer stopped;
4. the main loop's cost per control cycle: one SPEED frame decoded, obeyed and answered
   with a FEEDBACK frame (the reply goes nowhere), and so the CPU a 200 Hz host takes.

Expected on a Raspberry Pi Pico at the default 125 MHz with MicroPython 1.2x. THESE ARE
EXPECTATIONS (estimated from MicroPython's usual speed on the RP2040: a few microseconds per
attribute access, call or PIO FIFO read), NOT MEASUREMENTS; nobody has run this file on a
board yet. Compare your output with them and report what you measure:

    period mean            1000 us   (the timer's; a hard interrupt does not drift)
    jitter p99             < 50 us   hard interrupt; a soft (scheduled) one: up to ~1.5 ms
    interrupt duration     150-300 us (two motors: 2 x 5 PIO FIFO reads, PD, PWM, pins)
    interrupt CPU          15-30 %
    cycle (SPEED+FEEDBACK) 1-2 ms    (per-byte reads, CRC and COBS in Python)
    main-loop CPU at 200 Hz 20-40 %
    CPU left               35-65 %   of the main loop's, with the interrupt running

If the interrupt duration exceeds about 700 us, lower ``loop_rate_hz`` to 500 in
firmware/core/config.py (and ``speed_window_ticks`` to 3 to keep about a 5 ms window).
"""

import time
from array import array

from firmware.core import wire
from firmware.core.board import Board
from firmware.core.config import PROTOTYPE
from firmware.hal_pico import PicoHal

SAMPLES = 2000


class _BenchHal(PicoHal):
    """The Pico's HAL with the serial line replaced: replies are counted, not sent."""

    def __init__(self) -> None:
        super().__init__()
        self.replies = 0

    def write(self, data) -> None:
        self.replies += 1


def _busy_rate(ms: int) -> float:
    n = 0
    end = time.ticks_add(time.ticks_ms(), ms)
    while time.ticks_diff(end, time.ticks_ms()) > 0:
        n += 1
    return n / ms


def _speed_frame(seq: int) -> bytes:
    body = bytearray(wire.MAX_BODY_BYTES)
    body[0] = wire.SPEED
    body[1] = seq
    body[2] = 0xE8  # 1000 = 10.00 deg/s, little-endian int16, both motors
    body[3] = 0x03
    body[4] = 0xE8
    body[5] = 0x03
    out = bytearray(wire.MAX_FRAME_BYTES + 2)
    n = wire.encode_into(body, 4, out)
    return bytes(out[:n])


def main() -> None:
    config = PROTOTYPE
    hal = _BenchHal()
    board = Board(config, hal)
    loops = board.loops
    loops.m1.preload(hal.read_counts(0))
    loops.m2.preload(hal.read_counts(1))
    entry = array("i", [0] * SAMPLES)
    duration = array("i", [0] * SAMPLES)
    state = array("i", [0])  # samples taken
    tick = loops.tick
    ticks_us = time.ticks_us
    ticks_diff = time.ticks_diff

    def isr(_timer):
        t0 = ticks_us()
        tick()
        i = state[0]
        if i < SAMPLES:
            entry[i] = t0
            duration[i] = ticks_diff(ticks_us(), t0)
            state[0] = i + 1

    base_rate = _busy_rate(1000)
    loops.enable()
    loops.m1.ref = 1000
    loops.m2.ref = -1000
    hal.start_timer(config.loop_rate_hz, isr)
    loaded_rate = 0.0
    while state[0] < SAMPLES:
        loops.feed()
        loaded_rate = _busy_rate(100)
    frames = [_speed_frame(k) for k in range(100)]
    t0 = time.ticks_us()
    for frame in frames:
        board.receive(frame)
        loops.feed()
    cycle_us = time.ticks_diff(time.ticks_us(), t0) / len(frames)
    hal.stop()
    loops.disable()

    nominal = 1000000 // config.loop_rate_hz
    periods = [ticks_diff(entry[i + 1], entry[i]) for i in range(SAMPLES - 1)]
    errors = sorted(abs(p - nominal) for p in periods)
    mean_duration = sum(duration) / SAMPLES
    mean_period = sum(periods) / len(periods)
    jitter = errors[int(0.99 * (len(errors) - 1))]
    timer = "hard interrupt" if hal.hard_timer else "soft (scheduled)"
    print("pedestal firmware bench (measured on this board)")
    print(f"  timer           {timer}")
    print(f"  period mean     {mean_period:8.1f} us (nominal {nominal})")
    print(f"  period min/max  {min(periods):8d} / {max(periods)} us")
    print(f"  jitter p99      {jitter:8d} us")
    print(f"  interrupt mean  {mean_duration:8.1f} us, max {max(duration)} us")
    print(f"  interrupt CPU   {100.0 * mean_duration / nominal:8.1f} %")
    print(f"  cycle           {cycle_us:8.1f} us (SPEED in, FEEDBACK out; {hal.replies} replies)")
    print(f"  main CPU @200Hz {100.0 * cycle_us * 200 / 1e6:8.1f} %")
    print(f"  CPU left        {100.0 * loaded_rate / base_rate:8.1f} % of the main loop's")

main()

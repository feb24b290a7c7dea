"""The firmware's main loop on the Pico: serial bytes in, replies out, the speed loops in a
timer interrupt, the interrupt and the main loop watched.

Known traps, handled here:

* The Pico's USB serial is also MicroPython's REPL: a 0x03 byte (Ctrl-C) anywhere in a frame
  would raise KeyboardInterrupt and kill the firmware. ``micropython.kbd_intr(-1)`` turns that
  off for as long as the firmware runs (and is restored if it ever exits). To get the REPL back
  for a reflash, power the Pico with GP15 tied to GND (safe mode, :func:`run` returns at once),
  or hold BOOTSEL while plugging it in and flash MicroPython's UF2 again.
* ``sys.stdout.buffer`` writes bytes unchanged (``print`` and ``sys.stdout`` would turn
  ``\\n`` into ``\\r\\n``); nothing else may print while the firmware runs.
* If the speed-loop interrupt stops (an exception in it disables it) the main loop sees the
  tick counter stand still for 20 ms (``Board.watch_interrupt``), cuts both motors and
  latches DRIVER_FAULT.
  If the main loop itself hangs, the interrupt's own watchdog still stops the motors after
  ``watchdog_ms``, and the RP2040's hardware watchdog resets the board after ``WDT_MS``.
"""

import select
import sys
import time

import machine
import micropython

from firmware.core.board import Board
from firmware.core.config import PROTOTYPE
from firmware.hal_pico import PicoHal, safe_mode_requested

WDT_MS = 2000
MAX_BYTES_PER_PASS = 64


def start(config=PROTOTYPE):
    """Hardware, board and the speed-loop interrupt, running (motors disabled)."""
    micropython.alloc_emergency_exception_buf(128)
    hal = PicoHal()
    board = Board(config, hal)
    board.loops.m1.preload(hal.read_counts(0))
    board.loops.m2.preload(hal.read_counts(1))
    tick = board.loops.tick

    def isr(_timer):
        tick()

    hal.start_timer(config.loop_rate_hz, isr)
    return hal, board


def run() -> None:
    if safe_mode_requested():
        print("pedestal firmware: safe mode (GP15 at GND), REPL kept, nothing started")
        return
    hal, board = start()
    rx = sys.stdin.buffer
    poller = select.poll()
    poller.register(sys.stdin, select.POLLIN)
    last_ms = time.ticks_ms()
    micropython.kbd_intr(-1)
    wdt = machine.WDT(timeout=WDT_MS)
    try:
        while True:
            wdt.feed()
            if poller.poll(1):
                board.receive(rx.read(1))
                budget = MAX_BYTES_PER_PASS
                while budget and poller.poll(0):  # bounded: the watchdogs run between passes
                    board.receive(rx.read(1))
                    budget -= 1
            now_ms = time.ticks_ms()
            board.watch_interrupt(time.ticks_diff(now_ms, last_ms))
            last_ms = now_ms
    finally:
        hal.stop()
        micropython.kbd_intr(3)

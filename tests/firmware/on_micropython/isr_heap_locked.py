# Runs under MicroPython's unix port and under CPython (tests/firmware/test_on_micropython.py):
# the speed-loop interrupt's work with the heap locked, as in a hard interrupt on the Pico.
# argv: repo path. Prints the loop's state after 300 ticks; both interpreters must agree.
import sys

sys.path.insert(0, sys.argv[1])

try:
    import micropython
except ImportError:  # CPython: no heap lock to take
    micropython = None

from firmware.core.config import PROTOTYPE
from firmware.core.speed import SpeedLoops


class Encoders:
    def __init__(self):
        self.counts = [0, 0]
        self.duty = [0, 0]

    def read_counts(self, m):
        return self.counts[m]

    def set_duty(self, m, duty):
        self.duty[m] = duty

    def estop_input(self):
        return False


def main():
    hal = Encoders()
    loops = SpeedLoops(PROTOTYPE, hal)
    loops.enable()
    loops.m1.ref = 1000
    loops.m2.ref = -1500
    if micropython:
        micropython.heap_lock()
    for k in range(300):
        hal.counts[0] += 1 + (k & 3)
        hal.counts[1] -= 2
        loops.feed()
        loops.tick()
    if micropython:
        micropython.heap_unlock()
    m1 = loops.m1
    m2 = loops.m2
    print("state", loops.ticks, m1.speed, m2.speed, m1.u_mv, m2.u_mv, m1.d_mv, m2.d_mv,
          hal.duty[0], hal.duty[1])


main()

# Runs under MicroPython's unix port and under CPython (tests/firmware/test_on_micropython.py):
# the board's main-loop side answering a byte stream. argv: repo path, the stream in hex.
# Prints every reply frame in hex, one a line; both interpreters must print the same.
import sys

sys.path.insert(0, sys.argv[1])

from firmware.core.board import Board
from firmware.core.config import PROTOTYPE


class Hal:
    def __init__(self):
        self.counts = [1000, -2000]
        self.duty = [0, 0]
        self.sent = []

    def read_counts(self, m):
        return self.counts[m]

    def set_duty(self, m, duty):
        self.duty[m] = duty

    def estop_input(self):
        return False

    def current_ma(self, m):
        return 0

    def write(self, data):
        self.sent.append(bytes(data))


def main():
    hal = Hal()
    board = Board(PROTOTYPE, hal)
    stream = bytes.fromhex(sys.argv[2])
    for k in range(len(stream)):
        board.receive(stream[k:k + 1])
        if stream[k] == 0:  # after each frame the speed loops run 5 periods
            for _ in range(5):
                hal.counts[0] += 3
                board.loops.tick()
    for frame in hal.sent:
        print(frame.hex())


main()

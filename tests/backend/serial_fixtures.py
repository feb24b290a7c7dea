"""Helpers of the serial board tests: the board emulator as a real subprocess on a real pty,
and a minimal protocol client over pyserial (the same codec the console uses)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import serial

from backend.boards.protocol import Frame, FrameDecoder, Malformed, Message, encode_frame
from backend.motion.scheduling import raise_nice

REPO = Path(__file__).resolve().parents[2]


EMULATOR_PRIORITY = 10
"""The emulator stands in for a microcontroller, whose timing no host load disturbs: once it
is ready (its imports done at nice -10) all its threads run at ``SCHED_FIFO`` where the
system allows, below the motion process's 20 (at 30 it preempted the console's serial reader
on a shared core: a goto over serial tracked 40 times worse than on the simulated board)."""


def _hardware_like_priority(pid: int) -> None:
    for task in os.listdir(f"/proc/{pid}/task"):
        try:
            os.sched_setscheduler(int(task), os.SCHED_FIFO, os.sched_param(EMULATOR_PRIORITY))
        except OSError:
            return  # not allowed here: the nice level it has


class Emulator:
    """``pedestal board-emulator`` in a subprocess; ``device`` is its pty path."""

    def __init__(self, *args: str, link: Path | None = None) -> None:
        cmd = [sys.executable, "-m", "backend.cli", "board-emulator", *args]
        if link is not None:
            cmd += ["--link", str(link)]
        self.link = link
        self.proc = subprocess.Popen(
            cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            preexec_fn=raise_nice,
        )
        line = self.proc.stdout.readline()  # the plant is ready once the path is printed
        if not line:
            raise RuntimeError(f"emulator did not start: {self.proc.stderr.read()}")
        self.device = line.strip()
        _hardware_like_priority(self.proc.pid)
        self._stderr: str | None = None

    @property
    def path(self) -> str:
        return str(self.link) if self.link is not None else self.device

    def terminate(self) -> str:
        """SIGTERM, wait, and return what it logged on stderr."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        return self.wait()

    def kill(self) -> None:
        """SIGKILL: the board vanishes as with a pulled cable (no clean-up)."""
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGKILL)
        self.wait()

    def wait(self, timeout: float = 20.0) -> str:
        """Wait for the exit and return stderr; one that does not exit in time is killed (so
        no test leaves an emulator behind) and the test fails."""
        if self._stderr is None:
            try:
                _, self._stderr = self.proc.communicate(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.communicate(timeout=10)
                raise
        return self._stderr


class Client:
    """Send one request, read its reply (a frame with the same seq), over a real pyserial port."""

    def __init__(self, path: str, baud: int = 115200) -> None:
        self.port = serial.Serial(path, baud, timeout=0.05, write_timeout=1.0)
        self.decoder = FrameDecoder()
        self.seq = 0

    def send(self, message: Message) -> int:
        self.seq = (self.seq + 1) % 256
        self.port.write(encode_frame(self.seq, message))
        return self.seq

    def send_raw(self, data: bytes) -> None:
        self.port.write(data)

    def reply(self, seq: int, timeout_s: float = 1.0) -> Frame | Malformed | None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            for frame in self.decoder.feed(self.port.read(self.port.in_waiting or 1)):
                if frame.seq == seq:
                    return frame
        return None

    def request(self, message: Message, timeout_s: float = 1.0) -> Message | None:
        frame = self.reply(self.send(message), timeout_s)
        return frame.message if isinstance(frame, Frame) else None

    def close(self) -> None:
        self.port.close()

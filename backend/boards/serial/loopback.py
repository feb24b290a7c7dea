"""An in-process serial line: two connected port ends, like pymodbus's null modem.

:func:`null_modem` returns ``(host, board)``; bytes written to one end are read at the other,
at once (pacing at a baud rate is the emulator's business: :class:`backend.emulator.line.Wire`).
Either end behaves as an open pyserial port does for
:class:`~backend.boards.serial.transport.SerialTransport` (``read`` waits at most its timeout,
``in_waiting``, ``write``, ``reset_input_buffer``, ``close``). Closing either end hangs up the
line: the other end's next read or write raises :class:`LineClosed` (an ``OSError``, as a pty
whose other side is gone raises EIO), which the transport treats as a lost port.
"""

from __future__ import annotations

import threading

from backend.boards.serial.transport import READ_TIMEOUT_S


class LineClosed(OSError):
    """The line was hung up (either end closed)."""


class _Line:
    def __init__(self) -> None:
        self.cond = threading.Condition()
        self.closed = False


class LoopbackPort:
    """One end of a :func:`null_modem` pair."""

    def __init__(self, line: _Line, name: str, timeout_s: float) -> None:
        self._line = line
        self._inbox = bytearray()
        self.peer: LoopbackPort | None = None
        self.name = name
        self.timeout_s = timeout_s

    @property
    def closed(self) -> bool:
        return self._line.closed

    @property
    def in_waiting(self) -> int:
        with self._line.cond:
            self._check()
            return len(self._inbox)

    def _check(self) -> None:
        if self._line.closed:
            raise LineClosed(f"{self.name}: the line was hung up")

    def wait_readable(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for bytes to read; True when some are there."""
        with self._line.cond:
            self._line.cond.wait_for(lambda: self._inbox or self._line.closed, timeout_s)
            self._check()
            return bool(self._inbox)

    def read(self, size: int | None = None) -> bytes:
        """Up to ``size`` bytes, waiting at most ``timeout_s`` for the first (b"" if none
        came); without ``size``, whatever is there now, without waiting (as the emulator's
        :meth:`~backend.emulator.pty_port.PtyPort.read`)."""
        with self._line.cond:
            if size is None:
                self._check()
                size = len(self._inbox)
            else:
                self._line.cond.wait_for(lambda: self._inbox or self._line.closed,
                                         self.timeout_s)  # fmt: skip
                self._check()
            data = bytes(self._inbox[:size])
            del self._inbox[:size]
            return data

    def write(self, data: bytes, /) -> int:
        with self._line.cond:
            self._check()
            assert self.peer is not None
            self.peer._inbox += data
            self._line.cond.notify_all()
        return len(data)

    def reset_input_buffer(self) -> None:
        with self._line.cond:
            self._inbox.clear()

    def close(self) -> None:
        """Hang up: both ends' next read or write raises :class:`LineClosed`."""
        with self._line.cond:
            self._line.closed = True
            self._line.cond.notify_all()


def null_modem(timeout_s: float = READ_TIMEOUT_S) -> tuple[LoopbackPort, LoopbackPort]:
    """A fresh line: ``(host end, board end)``, each reading with ``timeout_s``."""
    line = _Line()
    host = LoopbackPort(line, "loopback host end", timeout_s)
    board = LoopbackPort(line, "loopback board end", timeout_s)
    host.peer, board.peer = board, host
    return host, board

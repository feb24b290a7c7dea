"""The one narrow channel between the service process and the motion process.

Two parts, both set up by the service before it starts the motion process and inherited by
it as file descriptors:

- :class:`Channel`: one ``AF_UNIX``/``SOCK_SEQPACKET`` socket pair (message boundaries kept,
  ordered, reliable). Commands go in, replies, tick samples and events come out. Every message
  is one pickled object (only our own two processes ever write to it). Large objects (a lookup
  table controller, a long trajectory) travel with their arrays out of band in an anonymous
  ``memfd`` passed along with the message (``SCM_RIGHTS``), so the socket's buffer stays small
  and the receiver maps the arrays without copying them. A send never blocks:
  :meth:`Channel.send` returns False when the peer's buffer is full (the caller drops a tick
  sample and counts it, or keeps a reply for the next try).
- :class:`SharedBlock`: a few 8-byte words in shared memory (an anonymous ``memfd`` mapped by
  both). The estop counter is here: the service increments it and the motion process reads it
  at the start of every tick, so no queue of other commands can delay an estop. The service's
  heartbeat and the loop's tick count live here too.
"""

from __future__ import annotations

import array
import mmap
import os
import pickle
import socket
import struct
from dataclasses import dataclass
from typing import Any

SOCKET_BUFFER_BYTES = 1 << 20
"""Send buffer of each end: about 1,000 tick messages (5 s at 200 Hz) before samples drop."""
OUT_OF_BAND_MIN_BYTES = 32 * 1024
"""Objects whose arrays add up to this much travel with them in a memfd (else in-band)."""
MAX_MESSAGE_BYTES = 256 * 1024
"""The largest in-band message accepted (pickles of ticks and commands are ~1 kB)."""
_ALIGN = 64


def socket_pair() -> tuple[socket.socket, socket.socket]:
    """The two ends (service, motion), non-blocking, with :data:`SOCKET_BUFFER_BYTES`."""
    a, b = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    for end in (a, b):
        end.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SOCKET_BUFFER_BYTES)
        end.setblocking(False)
    return a, b


class ChannelClosed(ConnectionError):
    """The other process closed its end or died."""


class Channel:
    """One end of the socket pair: pickled messages, never a blocking send."""

    def __init__(self, sock: socket.socket) -> None:
        sock.setblocking(False)
        self.sock = sock

    def fileno(self) -> int:
        return self.sock.fileno()

    def send(self, obj: Any) -> bool:
        """Send one message; False if the peer's buffer is full (nothing was sent). Raises
        :class:`ChannelClosed` if the peer has gone."""
        buffers: list[pickle.PickleBuffer] = []
        data = pickle.dumps(obj, protocol=5, buffer_callback=buffers.append)
        fds: list[int] = []
        layout: list[tuple[int, int]] = []
        if buffers and sum(b.raw().nbytes for b in buffers) >= OUT_OF_BAND_MIN_BYTES:
            fd, layout = _write_memfd(buffers)
            fds = [fd]
        elif buffers:
            data = pickle.dumps(obj, protocol=5)
        frame = struct.pack("<I", len(layout)) + b"".join(
            struct.pack("<QQ", off, n) for off, n in layout) + data  # fmt: skip
        try:
            if fds:
                socket.send_fds(self.sock, [frame], fds)
            else:
                self.sock.send(frame)
        except BlockingIOError:
            return False
        except (BrokenPipeError, ConnectionResetError) as exc:
            raise ChannelClosed(str(exc)) from exc
        finally:
            for fd in fds:
                os.close(fd)
        return True

    def receive(self, limit: int) -> list[Any]:
        """Up to ``limit`` messages that are waiting (never waits). Raises
        :class:`ChannelClosed` when the peer has gone and nothing is left to read."""
        out: list[Any] = []
        while len(out) < limit:
            try:
                frame, ancdata, _flags, _addr = self.sock.recvmsg(
                    MAX_MESSAGE_BYTES, socket.CMSG_SPACE(array.array("i").itemsize))
            except BlockingIOError:
                break
            except ConnectionResetError as exc:
                raise ChannelClosed(str(exc)) from exc
            if not frame:
                if out:
                    break
                raise ChannelClosed("the other process closed the channel")
            out.append(_decode(frame, ancdata))
        return out


def _write_memfd(buffers: list[pickle.PickleBuffer]) -> tuple[int, list[tuple[int, int]]]:
    layout = []
    offset = 0
    for b in buffers:
        n = b.raw().nbytes
        layout.append((offset, n))
        offset += (n + _ALIGN - 1) // _ALIGN * _ALIGN
    fd = os.memfd_create("pedestal-message", os.MFD_CLOEXEC)
    try:
        os.ftruncate(fd, max(offset, 1))
        with mmap.mmap(fd, max(offset, 1)) as mm:
            for (off, n), b in zip(layout, buffers, strict=True):
                mm[off:off + n] = b.raw()
    except BaseException:
        os.close(fd)
        raise
    return fd, layout


def _decode(frame: bytes, ancdata: list[tuple[int, int, bytes]]) -> Any:
    (count,) = struct.unpack_from("<I", frame)
    layout = [struct.unpack_from("<QQ", frame, 4 + 16 * i) for i in range(count)]
    data = memoryview(frame)[4 + 16 * count:]
    fds = [fd for level, kind, raw in ancdata
           if level == socket.SOL_SOCKET and kind == socket.SCM_RIGHTS
           for fd in array.array("i", raw[: len(raw) - len(raw) % 4])]  # fmt: skip
    if not count:
        for fd in fds:
            os.close(fd)
        return pickle.loads(data)
    if len(fds) != 1:
        raise ValueError(f"a message with {count} out-of-band buffers came with {len(fds)} fds")
    try:
        size = os.fstat(fds[0]).st_size
        # a private copy-on-write mapping: the arrays are writable (a controller's state) and
        # nothing is copied until written
        mm = mmap.mmap(fds[0], size, access=mmap.ACCESS_COPY)
    finally:
        os.close(fds[0])
    view = memoryview(mm)
    return pickle.loads(data, buffers=[view[off:off + n] for off, n in layout])


@dataclass(frozen=True)
class _Slot:
    offset: int
    fmt: str


class SharedBlock:
    """A few words in shared memory (see the module docstring); aligned 8-byte words, each
    written by one side only, so no lock is needed."""

    SIZE = 4096
    ESTOP_SEQ = _Slot(0, "<Q")
    """Incremented by the service for every estop; the motion process applies a new value at
    the start of its next tick."""
    ESTOP_SEEN = _Slot(8, "<Q")
    """The last estop counter value the motion process applied."""
    HEARTBEAT = _Slot(16, "<Q")
    """Incremented by the service whenever its event loop runs a heartbeat (a timer, and
    every read of the channel); the motion process times its changes on its own clock."""
    TICKS = _Slot(24, "<Q")
    """The control loop's tick count (written at the start of every tick)."""
    ESTOP_TICK = _Slot(32, "<Q")
    """The tick that sent the last estop to the board."""
    ESTOP_WRITTEN_TICK = _Slot(40, "<Q")
    """The loop's tick count when the service wrote the last estop."""
    ESTOP_TICK_AT = _Slot(48, "<d")
    """``time.perf_counter()`` (CLOCK_MONOTONIC, the same in every process on the machine)
    at the start of the tick that sent the last estop to the board, just before the board
    exchange: what a client that noted the clock when it sent the estop measures against."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self._mm = mmap.mmap(fd, self.SIZE)

    @classmethod
    def create(cls) -> SharedBlock:
        fd = os.memfd_create("pedestal-shared", 0)  # inherited by the motion process
        os.ftruncate(fd, cls.SIZE)
        return cls(fd)

    def get(self, slot: _Slot) -> Any:
        return struct.unpack_from(slot.fmt, self._mm, slot.offset)[0]

    def put(self, slot: _Slot, value: Any) -> None:
        struct.pack_into(slot.fmt, self._mm, slot.offset, value)

    def close(self) -> None:
        self._mm.close()
        os.close(self.fd)

"""The serial link's transport: the port, the two threads that block on it, and reconnection.

Port calls block, so none of them runs on the event loop. A *reader* thread owns the port: it
connects (opens the port, then HELLO and QUERY), reads with a timeout on every call and hands
the bytes to the session, and on a port error closes the port and reconnects with back-off
(0.1 s doubling to 2 s). A *writer* thread writes the frames :meth:`SerialTransport.write`
queues, so a control cycle never waits for the wire.

The port is anything with pyserial's ``read``/``write``/``in_waiting``/``reset_input_buffer``
/``close`` (:class:`Port`): :func:`pyserial_opener` opens a device, and
:func:`backend.boards.serial.loopback.null_modem` gives an in-process pair. Everything the
transport learns goes to a :class:`LinkEvents` (the board), called with :attr:`lock` held.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from typing import Protocol

import serial

from backend.boards.base import BoardLinkError
from backend.boards.protocol import (
    PROTOCOL_VERSION,
    ErrorReply,
    Feedback,
    Frame,
    FrameDecoder,
    Hello,
    HelloInfo,
    Message,
    Query,
    ResultCode,
    encode_frame,
)
from backend.logs import event

log = logging.getLogger(__name__)

HANDSHAKE_TIMEOUT_S = 0.5
RECONNECT_MIN_S = 0.1
RECONNECT_MAX_S = 2.0
READ_TIMEOUT_S = 0.02
WRITE_TIMEOUT_S = 0.5
PORT_ERRORS = (serial.SerialException, OSError, TypeError, AttributeError)
"""What a vanished port raises (pyserial on a closed descriptor raises the last three)."""


class Port(Protocol):
    """The part of :class:`serial.Serial` the transport uses; ``read`` returns after at most
    its read timeout."""

    @property
    def in_waiting(self) -> int: ...

    def read(self, size: int = 1) -> bytes: ...

    def write(self, data: bytes, /) -> int | None: ...

    def reset_input_buffer(self) -> None: ...

    def close(self) -> None: ...


PortOpener = Callable[[], Port]
"""Opens the port anew at every (re)connection; raises OSError or SerialException when it
cannot (ValueError for a bad setting)."""


def pyserial_opener(path: str, baud: int) -> PortOpener:
    """Opens ``path`` at ``baud`` with the transport's read and write timeouts."""

    def open_port() -> Port:
        return serial.Serial(path, baud, timeout=READ_TIMEOUT_S, write_timeout=WRITE_TIMEOUT_S)

    return open_port


class LinkEvents(Protocol):
    """What the transport tells its owner, always with the transport's lock held."""

    def link_connecting(self) -> None: ...

    def link_connected(self, info: HelloInfo, feedback: Feedback) -> None: ...

    def link_received(self, data: bytes, now: float) -> None: ...

    def link_failed(self, reason: str) -> None: ...

    def link_error(self, reason: str) -> None: ...


class SerialTransport:
    """Port, reader and writer threads, reconnection (see the module docstring).

    ``name`` names the port in messages (its path)."""

    def __init__(self, opener: PortOpener, name: str, events: LinkEvents) -> None:
        self.opener = opener
        self.name = name
        self.events = events
        self.lock = threading.Lock()
        """Guards the transport's state and every call into ``events``."""
        self.connected = False
        self.listened_at = 0.0
        """When the reader's last read returned (the reader thread writes it)."""
        self._port: Port | None = None
        self._loss: str | None = None  # why the link went down, reported once by take_loss
        self._writes: queue.SimpleQueue[bytes | None] = queue.SimpleQueue()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []

    # ---- owner side -------------------------------------------------------------------

    def start(self) -> None:
        self._stop.clear()
        self._threads = [
            threading.Thread(target=self._reader, name="serial-board-reader", daemon=True),
            threading.Thread(target=self._writer, name="serial-board-writer", daemon=True),
        ]
        for t in self._threads:
            t.start()

    def stop(self, join_timeout_s: float = 2.0) -> None:
        """Stop both threads (blocks up to ``join_timeout_s`` each) and close the port."""
        self._stop.set()
        self._writes.put(None)
        for t in self._threads:
            t.join(join_timeout_s)
        self._threads = []
        with self.lock:
            self._drop_port()
            self.connected = False

    def take_loss(self) -> str | None:
        """(lock held) Why the link went down since the last call, else None."""
        loss, self._loss = self._loss, None
        return loss

    def disconnect(self) -> None:
        """(lock held) Close the port on purpose (the link was declared lost); the reader
        reconnects."""
        self._drop_port()
        self.connected = False

    def write(self, data: bytes) -> None:
        """Queue ``data`` for the writer thread; lost if the link is down when it gets there
        (and counted by its missing reply)."""
        self._writes.put(data)

    # ---- threads ----------------------------------------------------------------------

    def _drop_port(self) -> None:
        """(lock held) Close the port; the reader reconnects."""
        if self._port is not None:
            try:
                self._port.close()
            except Exception:  # closing a vanished device may fail; it is gone either way
                pass
            self._port = None

    def _fail(self, reason: str) -> None:
        with self.lock:
            was_connected = self.connected
            if was_connected:  # else the port was closed on purpose (declared lost, closing)
                self._loss = reason
                self.events.link_failed(reason)
            self.connected = False
            self._drop_port()
        if was_connected:
            log.warning("serial board: %s", reason,
                        extra=event("link_lost", board="serial", reason=reason))  # fmt: skip

    def _writer(self) -> None:
        """Write queued frames in order until :meth:`stop`'s sentinel: everything queued
        before it goes out first (the last motors-off included), while the port is up."""
        while True:
            data = self._writes.get()
            if data is None:
                break
            with self.lock:
                port = self._port if self.connected else None
            if port is None:
                continue  # link down: the request is lost (and counted by its missing reply)
            try:
                port.write(data)
            except PORT_ERRORS as exc:
                self._fail(f"serial write failed: {exc}")

    def _reader(self) -> None:
        backoff = RECONNECT_MIN_S
        while not self._stop.is_set():
            with self.lock:
                port = self._port if self.connected else None
            if port is None:
                if self._connect():
                    backoff = RECONNECT_MIN_S
                else:
                    self._stop.wait(backoff)
                    backoff = min(backoff * 2.0, RECONNECT_MAX_S)
                continue
            try:
                data = port.read(port.in_waiting or 1)
            except PORT_ERRORS as exc:
                if not self._stop.is_set():
                    self._fail(f"serial port {self.name}: {exc}")
                continue
            self.listened_at = time.monotonic()  # read returns at least every READ_TIMEOUT_S
            if data:
                now = time.monotonic()
                with self.lock:
                    self.events.link_received(data, now)

    def _connect(self) -> bool:
        """Open the port, HELLO and QUERY; True when connected. Runs on the reader thread."""
        with self.lock:
            self.events.link_connecting()
        try:
            port = self.opener()
        except (serial.SerialException, OSError, ValueError) as exc:
            with self.lock:
                self.events.link_error(f"cannot open {self.name}: {exc}")
            return False
        try:
            port.reset_input_buffer()
            decoder = FrameDecoder()
            info = self._handshake(port, decoder, 250, Hello(PROTOCOL_VERSION))
            if isinstance(info, ErrorReply) and info.code is ResultCode.VERSION:
                raise BoardLinkError(
                    f"the board on {self.name} does not speak protocol version "
                    f"{PROTOCOL_VERSION}"
                )
            if not isinstance(info, HelloInfo):
                raise BoardLinkError(f"no HELLO_INFO from {self.name}")
            fb = self._handshake(port, decoder, 251, Query())
            if not isinstance(fb, Feedback):
                raise BoardLinkError(f"no FEEDBACK from {self.name}")
        except (BoardLinkError, serial.SerialException, OSError) as exc:
            port.close()
            with self.lock:
                self.events.link_error(str(exc))
            return False
        with self.lock:
            self._port = port
            self.connected = True
            self.events.link_connected(info, fb)
        return True

    def _handshake(
        self, port: Port, decoder: FrameDecoder, seq: int, message: Message
    ) -> Message | None:
        port.write(b"\x00" + encode_frame(seq, message))
        deadline = time.monotonic() + HANDSHAKE_TIMEOUT_S
        while time.monotonic() < deadline and not self._stop.is_set():
            for frame in decoder.feed(port.read(port.in_waiting or 1)):
                if isinstance(frame, Frame) and frame.seq == seq:
                    return frame.message
        return None

"""The emulator's pseudo-terminal: the master end is the board's UART, the slave end's device
path (``/dev/pts/N``) is what the console opens as its serial port.

The emulator keeps one descriptor of the slave end open itself, so that reading the master
does not fail with EIO while no console is connected (Linux reports EIO on the master when
every slave descriptor is closed); a console may then come and go. The slave is put in raw
mode (no echo, no line editing, no CR/LF translation) so every byte passes unchanged.

``--link PATH`` makes a symbolic link to the slave's path (replaced atomically, so a console
reconnecting to PATH finds the new device after an emulator restart) and removes it on close.
"""

from __future__ import annotations

import os
import select
import tty
from pathlib import Path


class PtyPort:
    """An open pseudo-terminal pair; ``master_fd`` is non-blocking."""

    def __init__(self, link: Path | None = None) -> None:
        self.master_fd, self._slave_fd = os.openpty()
        tty.setraw(self._slave_fd)
        os.set_blocking(self.master_fd, False)
        self.device_path = os.ttyname(self._slave_fd)
        self.link = link
        if link is not None:
            tmp = link.with_name(f".{link.name}.{os.getpid()}.tmp")
            tmp.unlink(missing_ok=True)
            tmp.symlink_to(self.device_path)
            os.replace(tmp, link)

    def wait_readable(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for the console's bytes; True when some are there."""
        readable, _, _ = select.select([self.master_fd], [], [], timeout_s)
        return bool(readable)

    def read(self) -> bytes:
        """Whatever the console has written (b"" if nothing)."""
        try:
            return os.read(self.master_fd, 4096)
        except BlockingIOError:
            return b""

    def write(self, data: bytes) -> None:
        """Write everything (the slave's input buffer is 4 KiB and our frames are tiny; if a
        console stopped reading and the buffer is full, the bytes are lost as on a UART)."""
        view = memoryview(data)
        while view:
            try:
                n = os.write(self.master_fd, view)
            except BlockingIOError:
                return
            view = view[n:]

    def discard_input(self) -> None:
        while self.read():
            pass

    def close(self) -> None:
        if self.link is not None:
            try:
                if self.link.is_symlink() and os.readlink(self.link) == self.device_path:
                    self.link.unlink()
            except OSError:
                pass
        for fd in (self.master_fd, self._slave_fd):
            try:
                os.close(fd)
            except OSError:
                pass

"""The service's side of the zygote (:mod:`backend.motion.zygote`): motion processes forked
from a process that has already imported and loaded everything a motion process needs.

One :class:`MotionForker` serves every :class:`~backend.motion.client.MotionClient` of the
process (:data:`FORKER`; a test process starts many consoles): it starts the zygote on first
use and again if the zygote has died. A start or restart of the motion process then costs a
fork (tens of milliseconds) instead of an interpreter start and 1.2 s of CPU. When the zygote
cannot be used, :meth:`MotionForker.fork` raises :class:`ForkerUnavailable` and the client
starts ``python -m backend.motion`` as before.

:class:`ForkedProcess` is what the client supervises, with the part of
:class:`subprocess.Popen` it uses (``pid``, ``poll``, ``wait``, ``kill``): the motion process
is the zygote's child, not the service's, so its exit status comes through a pipe from the
zygote, and it is signalled through a pidfd (no pid reuse can redirect a kill).
"""

from __future__ import annotations

import logging
import os
import select
import signal
import socket
import struct
import subprocess
import sys
import threading

log = logging.getLogger(__name__)

READY = b"ready"
INT = struct.Struct("<i")
START_TIMEOUT_S = 180.0
"""The zygote's first start on a fresh clone compiles the numba kernels."""
FORK_TIMEOUT_S = 10.0
STATUS_TIMEOUT_S = 5.0
"""How long :meth:`ForkedProcess.wait` waits for the zygote's report once the process has
exited (the zygote reaps it within milliseconds)."""
UNKNOWN_EXIT = 255
"""The exit code given when the zygote died before it could report the real one
(:attr:`ForkedProcess.status_unknown` then says so)."""


class ForkerUnavailable(RuntimeError):
    """The zygote cannot be started or did not fork."""


class ForkedProcess:
    """A motion process forked by the zygote (module docstring)."""

    def __init__(self, pid: int, status_fd: int) -> None:
        self.pid = pid
        self.returncode: int | None = None
        self.status_unknown = False
        """The zygote did not report the exit status (``returncode`` is :data:`UNKNOWN_EXIT`)."""
        self._status_fd = status_fd
        self._pidfd = os.pidfd_open(pid)
        self._lock = threading.Lock()
        """Held by a wait (the client's close waits in a thread while its event loop may
        take the exit too): the descriptors are read and closed by one of them only."""
        self._fds_lock = threading.Lock()
        self._closed = False
        """The descriptors are closed (under ``_fds_lock``, which a kill takes too: a closed
        pidfd's number may be another's by then)."""

    def _close(self) -> None:
        with self._fds_lock:
            os.close(self._status_fd)
            os.close(self._pidfd)
            self._closed = True

    def _read_status(self) -> int:
        try:
            data = os.read(self._status_fd, INT.size)
        except OSError:
            data = b""
        self._close()
        if len(data) != INT.size:
            self._unknown()
            return UNKNOWN_EXIT
        code = os.waitstatus_to_exitcode(INT.unpack(data)[0])
        self.returncode = code
        return code

    def _unknown(self) -> None:
        log.warning("motion process %d: the zygote did not report its exit status", self.pid)
        self.returncode = UNKNOWN_EXIT
        self.status_unknown = True

    def poll(self) -> int | None:
        """The exit code once the zygote has reported it, else None (never waits)."""
        if not self._lock.acquire(blocking=False):
            return self.returncode  # a wait is reading it
        try:
            if self.returncode is None and select.select([self._status_fd], [], [], 0)[0]:
                self._read_status()
            return self.returncode
        finally:
            self._lock.release()

    def wait(self, timeout: float | None = None) -> int:
        """The exit code once the process has exited (:class:`subprocess.TimeoutExpired`
        after ``timeout``); :data:`UNKNOWN_EXIT` if the zygote does not report it within
        :data:`STATUS_TIMEOUT_S` of the exit."""
        with self._lock:
            if self.returncode is not None:
                return self.returncode
            if not select.select([self._pidfd], [], [], timeout)[0]:
                raise subprocess.TimeoutExpired(f"motion process {self.pid}", timeout or 0.0)
            if not select.select([self._status_fd], [], [], STATUS_TIMEOUT_S)[0]:
                self._close()
                self._unknown()
                return UNKNOWN_EXIT
            return self._read_status()

    def kill(self) -> None:
        """SIGKILL, through the pidfd; nothing once it has been reaped."""
        with self._fds_lock:
            if self._closed:
                return
            try:
                signal.pidfd_send_signal(self._pidfd, signal.SIGKILL)
            except ProcessLookupError:
                pass  # it has exited


class MotionForker:
    """Starts the zygote on first use and asks it for motion processes (module docstring).
    Its calls block (a fork takes milliseconds; the zygote's start about a second): call
    them from a worker thread (``asyncio.to_thread``)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._zygote: subprocess.Popen[bytes] | None = None
        self._control: socket.socket | None = None

    def _start(self) -> socket.socket:
        service_end, zygote_end = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        try:
            zygote = subprocess.Popen(
                [sys.executable, "-m", "backend.motion.zygote", str(zygote_end.fileno())],
                pass_fds=(zygote_end.fileno(),), stdin=subprocess.DEVNULL)  # fmt: skip
        finally:
            zygote_end.close()
        service_end.settimeout(START_TIMEOUT_S)
        try:
            ready = service_end.recv(16)
        except OSError as exc:
            zygote.kill()
            zygote.wait()
            service_end.close()
            raise ForkerUnavailable(f"the zygote did not start: {exc}") from exc
        if ready != READY:
            zygote.kill()
            zygote.wait()
            service_end.close()
            raise ForkerUnavailable(f"the zygote exited at its start (status {zygote.wait()})")
        self._zygote, self._control = zygote, service_end
        log.info("motion zygote %d ready", zygote.pid)
        return service_end

    @property
    def zygote_pid(self) -> int | None:
        """The zygote's pid once started (None before the first fork)."""
        return None if self._zygote is None else self._zygote.pid

    def _drop(self) -> None:
        if self._control is not None:
            self._control.close()
        self._control = None
        self._zygote = None

    def fork(self, channel_fd: int, shared_fd: int, priority: int) -> ForkedProcess:
        """A motion process on these descriptors (they stay open here: the caller closes
        its copies) asking for ``SCHED_FIFO`` ``priority``."""
        with self._lock:
            if self._zygote is not None and self._zygote.poll() is not None:
                log.warning("motion zygote %d exited (%s); starting another",
                            self._zygote.pid, self._zygote.returncode)
                self._drop()
            control = self._control or self._start()
            status_r, status_w = os.pipe()
            try:
                control.settimeout(FORK_TIMEOUT_S)
                socket.send_fds(control, [str(priority).encode()],
                                [channel_fd, shared_fd, status_w])
                answer = control.recv(INT.size)
            except OSError as exc:
                os.close(status_r)
                self._drop()
                raise ForkerUnavailable(f"the zygote did not fork: {exc}") from exc
            finally:
                os.close(status_w)
            pid = INT.unpack(answer)[0] if len(answer) == INT.size else 0
            if pid <= 0:
                os.close(status_r)
                if not answer:
                    self._drop()
                raise ForkerUnavailable("the zygote refused to fork")
            return ForkedProcess(pid, status_r)


FORKER = MotionForker()
"""The process's one zygote (module docstring)."""


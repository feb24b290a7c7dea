"""The service's side of the zygote (:mod:`backend.motion.zygote`): motion processes forked
from a process that has already imported and loaded everything a motion process needs.

One :class:`MotionForker` serves every :class:`~backend.motion.client.MotionClient` of the
process (:data:`FORKER`; a test process starts many consoles): it starts the zygote on first
use and again if the zygote has died. A start or restart of the motion process then costs a
fork (tens of milliseconds) instead of an interpreter start and 1.2 s of CPU. When the zygote
cannot be used, :meth:`MotionForker.fork` raises :class:`ForkerUnavailable` and the client
starts ``python -m backend.motion`` as before; when the zygote took a request and did not
answer it raises :class:`ForkUncertain` (a child may be running on the descriptors, so none
other is started on them) and the start fails, to be tried again on new ones.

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
STATUS_TIMEOUT_S = 0.5
"""How long :meth:`ForkedProcess.wait` waits for the zygote's report once the process has
exited (the zygote reaps it within milliseconds): the bound on how late a death is reported
when the zygote is stopped or starved."""
UNKNOWN_EXIT = 255
"""The exit code given when the zygote died before it could report the real one
(:attr:`ForkedProcess.status_unknown` then says so)."""


class ForkerUnavailable(RuntimeError):
    """The zygote cannot be started or refused to fork: nothing was forked (the caller may
    start the motion process another way on the same descriptors)."""


class ForkUncertain(RuntimeError):
    """The zygote took the request but did not answer: a child may be running on the
    descriptors, so no other process may be started on them (the zygote has been killed)."""


def _ready(fd: int, timeout_s: float | None) -> bool:
    """``fd`` readable (or at its end) within ``timeout_s`` (None: no limit). ``poll``, not
    ``select``: the service raises its descriptor limit, and select refuses numbers of 1024
    and above."""
    poller = select.poll()
    poller.register(fd, select.POLLIN)
    return bool(poller.poll(None if timeout_s is None else max(0, int(timeout_s * 1000))))


def _stdio() -> tuple[list[int], list[int]]:
    """This process's stdout and stderr for a child (/dev/null for one that is closed), and
    the descriptors opened for that."""
    fds, opened = [], []
    for fd in (1, 2):
        try:
            os.fstat(fd)
            fds.append(fd)
        except OSError:
            null = os.open(os.devnull, os.O_WRONLY)
            fds.append(null)
            opened.append(null)
    return fds, opened


class ForkedProcess:
    """A motion process forked by the zygote (module docstring)."""

    def __init__(self, pid: int, pidfd: int, status_fd: int) -> None:
        self.pid = pid
        self.pidfd = pidfd
        """The zygote's pidfd of this very process (sent with the pid: opened before the
        zygote could reap it, so it cannot name another process)."""
        self.returncode: int | None = None
        self.status_unknown = False
        """The zygote did not report the exit status (``returncode`` is :data:`UNKNOWN_EXIT`)."""
        self._status_fd = status_fd
        self._lock = threading.Lock()
        """Held by a wait (the client's close waits in a thread while its exit watcher may
        too): the descriptors are read and closed by one of them only."""
        self._fds_lock = threading.Lock()
        self._closed = False
        """The descriptors are closed (under ``_fds_lock``, which a kill takes too: a closed
        pidfd's number may be another's by then)."""

    def _close(self) -> None:
        with self._fds_lock:
            os.close(self._status_fd)
            os.close(self.pidfd)
            self._closed = True

    def _read_status(self) -> int:
        """Once the process has exited: its exit code from the zygote's report."""
        try:
            data = os.read(self._status_fd, INT.size)
        except OSError:
            data = b""
        self._close()
        if len(data) != INT.size:
            return self._unknown()
        code = os.waitstatus_to_exitcode(INT.unpack(data)[0])
        self.returncode = code
        return code

    def _unknown(self) -> int:
        log.warning("motion process %d: the zygote did not report its exit status", self.pid)
        self.returncode = UNKNOWN_EXIT
        self.status_unknown = True
        return UNKNOWN_EXIT

    def poll(self) -> int | None:
        """The exit code once the process has exited and its status is in, else None
        (never waits; a live process is None even when its zygote has gone)."""
        if not self._lock.acquire(blocking=False):
            return self.returncode  # a wait is reading it
        try:
            if self.returncode is None and _ready(self.pidfd, 0) and _ready(self._status_fd, 0):
                self._read_status()
            return self.returncode
        finally:
            self._lock.release()

    def wait(self, timeout: float | None = None) -> int:
        """The exit code once the process has exited (:class:`subprocess.TimeoutExpired`
        after ``timeout``); :data:`UNKNOWN_EXIT` if the zygote does not report it within
        :data:`STATUS_TIMEOUT_S` of the exit. Blocks: not on an event loop."""
        with self._lock:
            if self.returncode is not None:
                return self.returncode
            if not _ready(self.pidfd, timeout):
                raise subprocess.TimeoutExpired(f"motion process {self.pid}", timeout or 0.0)
            if not _ready(self._status_fd, STATUS_TIMEOUT_S):
                self._close()
                return self._unknown()
            return self._read_status()

    def kill(self) -> None:
        """SIGKILL, through the pidfd; nothing once it has been reaped."""
        with self._fds_lock:
            if self._closed:
                return
            try:
                signal.pidfd_send_signal(self.pidfd, signal.SIGKILL)
            except ProcessLookupError:
                pass  # it has exited


class MotionForker:
    """Starts the zygote on first use and asks it for motion processes (module docstring).
    Its calls block (a fork takes milliseconds; the zygote's start 1.3-1.6 s): call them
    from a worker thread (``asyncio.to_thread``)."""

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
            ready = f"{exc}".encode()
        if ready != READY:
            zygote.kill()
            code = zygote.wait()
            service_end.close()
            raise ForkerUnavailable(f"the zygote did not start (status {code}, {ready!r})")
        self._zygote, self._control = zygote, service_end
        log.info("motion zygote %d ready", zygote.pid)
        return service_end

    @property
    def zygote_pid(self) -> int | None:
        """The zygote's pid once started (None before the first fork)."""
        return None if self._zygote is None else self._zygote.pid

    def _drop(self, *, kill: bool = False) -> None:
        if kill and self._zygote is not None:
            self._zygote.kill()
            self._zygote.wait()
        if self._control is not None:
            self._control.close()
        self._control = None
        self._zygote = None

    def fork(self, channel_fd: int, shared_fd: int, priority: int) -> ForkedProcess:
        """A motion process on these descriptors (they stay open here: the caller closes
        its copies) asking for ``SCHED_FIFO`` ``priority``, with this process's stdout and
        stderr as they are now. Raises :class:`ForkerUnavailable` (nothing forked) or
        :class:`ForkUncertain`."""
        with self._lock:
            if self._zygote is not None and self._zygote.poll() is not None:
                log.warning("motion zygote %d exited (%s); starting another",
                            self._zygote.pid, self._zygote.returncode)
                self._drop()
            control = self._control or self._start()
            status_r, status_w = os.pipe()
            stdio, opened = _stdio()
            try:
                control.settimeout(FORK_TIMEOUT_S)
                try:
                    socket.send_fds(control, [str(priority).encode()],
                                    [channel_fd, shared_fd, status_w, *stdio])
                except OSError as exc:  # not taken: nothing forked
                    self._drop()
                    raise ForkerUnavailable(f"the zygote took no request: {exc}") from exc
                try:
                    answer, fds, _flags, _addr = socket.recv_fds(control, INT.size, 1)
                except OSError as exc:
                    answer, fds = b"", []
                    reason = f"{exc}"
                else:
                    reason = "it closed its socket"
            except BaseException:
                os.close(status_r)
                raise
            finally:
                os.close(status_w)
                for fd in opened:
                    os.close(fd)
            pid = INT.unpack(answer)[0] if len(answer) == INT.size else 0
            if pid > 0 and len(fds) == 1:
                return ForkedProcess(pid, fds[0], status_r)
            for fd in (*fds, status_r):
                os.close(fd)
            if len(answer) == INT.size and pid == 0:
                raise ForkerUnavailable("the zygote refused to fork")
            self._drop(kill=True)
            raise ForkUncertain(f"the zygote did not answer a fork request ({reason})")


FORKER = MotionForker()
"""The process's one zygote (module docstring)."""

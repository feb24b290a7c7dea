"""An epoll selector whose timeouts are precise to microseconds (a Linux ``timerfd``).

asyncio's :class:`selectors.EpollSelector` rounds every timeout up to a whole millisecond
(``epoll_wait`` takes milliseconds), so a 5 ms control period would wake up to 1 ms late at
random. ``select()`` takes microseconds but cannot watch a descriptor numbered 1024 or more
(about 1,020 open sockets crashed the service with ``ValueError: filedescriptor out of range
in select()``). :class:`PreciseEpollSelector` keeps epoll (no descriptor limit) and, for each
wait with a timeout, arms a ``timerfd`` (``CLOCK_MONOTONIC``, nanoseconds) registered in the
same epoll set: the wait ends when the timer fires, not at the next whole millisecond.

The timerfd is reached through ``ctypes`` (``os.timerfd_*`` arrive only in Python 3.13);
where it is missing (not Linux) the selector is the plain epoll one and says so in the log.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
import os
import select
import selectors

log = logging.getLogger(__name__)

_CLOCK_MONOTONIC = 1
_TFD_NONBLOCK = os.O_NONBLOCK
_TFD_CLOEXEC = 0o2000000


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


class _Itimerspec(ctypes.Structure):
    _fields_ = [("it_interval", _Timespec), ("it_value", _Timespec)]


class TimerFd:
    """A one-shot monotonic ``timerfd``: :meth:`arm` ``(delay_s)``, :meth:`clear` after it
    fired. :meth:`create` returns None where the system has none."""

    def __init__(self, libc: ctypes.CDLL, fd: int) -> None:
        self._settime = libc.timerfd_settime
        self.fd = fd
        self._spec = _Itimerspec()

    @classmethod
    def create(cls) -> TimerFd | None:
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
            create = libc.timerfd_create
        except (OSError, AttributeError):
            return None
        fd = create(_CLOCK_MONOTONIC, _TFD_NONBLOCK | _TFD_CLOEXEC)
        if fd < 0:
            return None
        return cls(libc, fd)

    def arm(self, delay_s: float) -> None:
        """Fire once, ``delay_s`` from now (at least 1 ns: zero would disarm it)."""
        ns = max(int(delay_s * 1e9), 1)
        value = self._spec.it_value
        value.tv_sec, value.tv_nsec = divmod(ns, 1_000_000_000)
        self._settime(self.fd, 0, ctypes.byref(self._spec), None)

    def clear(self) -> None:
        """Consume an expiry so that the descriptor is no longer readable."""
        try:
            os.read(self.fd, 8)
        except BlockingIOError:
            pass

    def close(self) -> None:
        os.close(self.fd)


class PreciseEpollSelector(selectors.EpollSelector):
    """:class:`selectors.EpollSelector` with timeouts ended by a ``timerfd`` (see module)."""

    def __init__(self) -> None:
        super().__init__()
        self._timer = TimerFd.create()
        if self._timer is None:
            log.warning("no timerfd on this system: event loop timers round up to 1 ms")
        else:
            # the epoll object of EpollSelector (CPython keeps it there; the stubs omit it)
            self._selector.register(self._timer.fd, select.EPOLLIN)  # type: ignore[attr-defined]

    @property
    def precise(self) -> bool:
        return self._timer is not None

    def select(self, timeout: float | None = None) -> list[tuple[selectors.SelectorKey, int]]:
        timer = self._timer
        if timer is None or timeout is None or timeout <= 0:
            return super().select(timeout)
        timer.arm(timeout)
        # epoll's own timeout (rounded up to 1 ms) only backs the timer up; the timer's event
        # has no key, so the base class leaves it out of the result
        ready = super().select(timeout)
        timer.clear()
        return ready

    def close(self) -> None:
        if self._timer is not None:
            self._timer.close()
            self._timer = None
        super().close()

"""Real-time scheduling for the motion process (standard library only: it runs before the
process's heavy imports)."""

from __future__ import annotations

import os

NICE_FALLBACK = -10


def request_realtime(priority: int) -> str:
    """Ask for ``SCHED_FIFO`` at ``priority`` (0: do not), else a raised nice level
    (:data:`NICE_FALLBACK`); return what was obtained, for the log and ``/health``. Threads
    started afterwards (the logger's, the serial board's) inherit it."""
    refused = ""
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            return f"SCHED_FIFO priority {priority}"
        except OSError as exc:
            refused = f" (SCHED_FIFO refused: {exc.strerror or exc})"
    return f"nice {raise_nice()}{refused}"


def raise_nice(nice: int = NICE_FALLBACK) -> int:
    """Lower this process's nice level to ``nice`` where allowed; the level it now has."""
    try:
        if os.getpriority(os.PRIO_PROCESS, 0) > nice:
            os.setpriority(os.PRIO_PROCESS, 0, nice)
    except OSError:
        pass
    return os.getpriority(os.PRIO_PROCESS, 0)

"""The service's low-priority worker threads (backend/background.py): the work runs off the
calling thread, at the worker's nice level and never above the caller's, and its exception
reaches the caller."""

from __future__ import annotations

import asyncio
import os
import threading

import pytest

from backend.background import WORKER_NICE, BackgroundThreads, thread_nice


def _where() -> tuple[int, int]:
    return threading.get_native_id(), thread_nice()


def test_work_runs_in_a_thread_at_the_workers_nice_level() -> None:
    pool = BackgroundThreads()
    try:
        tid, nice = asyncio.run(pool.run(_where))
    finally:
        pool.close()
    assert tid != threading.get_native_id()
    assert nice == max(WORKER_NICE, thread_nice())


def test_a_worker_never_gets_more_priority_than_its_caller() -> None:
    """A caller at nice 5 (above the worker's 0) gets workers at nice 5, not 0."""

    def from_a_thread_at_nice_5() -> int:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 5)
        pool = BackgroundThreads()
        try:
            return asyncio.run(pool.run(thread_nice))
        finally:
            pool.close()

    result: list[int] = []
    caller = threading.Thread(target=lambda: result.append(from_a_thread_at_nice_5()))
    caller.start()
    caller.join()
    assert result == [5]


def test_keyword_arguments_and_exceptions_pass_through() -> None:
    def divide(a: float, *, by: float) -> float:
        return a / by

    pool = BackgroundThreads()
    try:
        assert asyncio.run(pool.run(divide, 6.0, by=3.0)) == 2.0
        with pytest.raises(ZeroDivisionError):
            asyncio.run(pool.run(divide, 1.0, by=0.0))
    finally:
        pool.close()

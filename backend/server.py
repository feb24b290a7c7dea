"""Runs the app under uvicorn on an event loop whose timers are precise to microseconds.

asyncio's default selector on Linux (epoll) rounds every timeout up to a whole millisecond,
so a 5 ms control period would wake up to 1 ms late at random, and ``select()`` (precise)
cannot watch descriptors beyond 1023 (about 1,020 open sockets crashed the service): so
:func:`new_event_loop` uses :class:`backend.timer_selector.PreciseEpollSelector` (epoll, its
timeouts ended by a ``timerfd``). Every door is bounded (:mod:`backend.doors`): connections
per door with idle timeouts, request head and body sizes, WebSocket message size. See
benchmarks/bench_service.py for the measured period error.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import gc
import logging
import os
import sys
import time
from collections.abc import Callable

import uvicorn

from backend.app import create_app
from backend.doors import (
    HTTP_IDLE_TIMEOUT_S,
    WS_MAX_MESSAGE_BYTES,
    DoorStats,
    bounded_http_protocol,
    raise_open_file_limit,
)
from backend.logs import event
from backend.settings import Settings
from backend.timer_selector import PreciseEpollSelector

log = logging.getLogger(__name__)


GIL_SWITCH_INTERVAL_S = 0.0005
"""How long another Python thread (the session writer, viser) may hold the GIL before the
event loop's thread gets it back; CPython's default, 5 ms, is a whole control period."""


SERVICE_NICE = -10
"""The nice level the service asks for (``CAP_SYS_NICE``, granted in docker/compose.yaml)."""


def raise_priority(nice: int = SERVICE_NICE) -> str:
    """Ask for a raised scheduling priority where the system allows it; say which we got.

    The service's one process holds the control loop beside its HTTP, WebSocket and rotctld
    work, so it does not take ``SCHED_FIFO`` by itself (a flood of requests would then hold a
    core at real-time priority): ``chrt -f 20 pedestal serve`` gives that when wanted (the
    README's timing section measures both)."""
    policy = os.sched_getscheduler(0)
    if policy in (os.SCHED_FIFO, os.SCHED_RR):
        got = f"real-time ({'SCHED_FIFO' if policy == os.SCHED_FIFO else 'SCHED_RR'}, "
        got += f"priority {os.sched_getparam(0).sched_priority})"
    else:
        current = os.getpriority(os.PRIO_PROCESS, 0)
        if current > nice:
            try:
                os.setpriority(os.PRIO_PROCESS, 0, nice)
            except OSError as exc:
                log.info("could not raise the priority to nice %d (%s)", nice, exc.strerror)
        got = f"nice {os.getpriority(os.PRIO_PROCESS, 0)}"
    log.info("scheduling: %s", got, extra=event("scheduling", scheduling=got))
    return got


def _normal_priority() -> None:
    """Worker threads of a real-time event loop (pass prediction, lookup tables, exports) run
    at normal priority: they must never compete with the loop's own thread."""
    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except OSError:
        pass


def realtime_event_loop_thread(priority: int) -> str:
    """Put the calling thread (the service's event loop) at ``SCHED_FIFO`` ``priority`` (only
    this thread: Linux schedules threads, and threads created afterwards by the loop's default
    executor are set back to normal priority); say what was obtained."""
    loop = asyncio.get_running_loop()
    loop.set_default_executor(
        concurrent.futures.ThreadPoolExecutor(thread_name_prefix="service-worker",
                                              initializer=_normal_priority))  # fmt: skip
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as exc:
        got = f"normal (SCHED_FIFO {priority} refused: {exc.strerror or exc})"
    else:
        got = f"SCHED_FIFO priority {priority}"
    log.info("service event loop scheduling: %s", got,
             extra=event("service_scheduling", scheduling=got))  # fmt: skip
    return got


def new_event_loop() -> asyncio.AbstractEventLoop:
    """An asyncio loop with microsecond timer resolution and no descriptor limit (see the
    module docstring); also shortens the GIL switch interval (:data:`GIL_SWITCH_INTERVAL_S`)
    and raises the open-file limit for the process."""
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    raise_open_file_limit()
    return asyncio.SelectorEventLoop(PreciseEpollSelector())


class ConsoleServer(uvicorn.Server):
    """uvicorn's server that reports its bound address once it listens."""

    def __init__(
        self,
        config: uvicorn.Config,
        on_started: Callable[[str], None] | None = None,
        *,
        realtime_priority: int = 0,
    ) -> None:
        super().__init__(config)
        self._on_started = on_started
        self.base_url = ""
        self.http_door: DoorStats = config.http.stats  # type: ignore[union-attr]
        self.realtime_priority = realtime_priority
        """SCHED_FIFO priority of the event loop thread once serving (0: none)."""

    async def startup(self, sockets: list | None = None) -> None:
        await super().startup(sockets)
        # Everything built at start-up (app, numba dispatchers, pydantic schemas) lives as long
        # as the service: move it out of the cyclic collector's sight, so that a full
        # collection during a tick walks only what was allocated since.
        gc.collect()
        gc.freeze()
        if self.realtime_priority > 0:
            realtime_event_loop_thread(self.realtime_priority)
        if self.servers and self.servers[0].sockets:
            host, port = self.servers[0].sockets[0].getsockname()[:2]
            self.base_url = f"http://{host}:{port}"
            if self._on_started is not None:
                self._on_started(self.base_url)


def make_server(
    settings: Settings,
    *,
    on_started: Callable[[str], None] | None = None,
    log_level: str | None = None,
    clock: Callable[[], float] = time.time,
) -> ConsoleServer:
    """The app for ``settings`` under uvicorn (not started). Raises ``SettingsError`` if the
    host is not loopback and no token is set. ``clock``: the UTC clock of passes (tests)."""
    app = create_app(settings, clock=clock)
    config = uvicorn.Config(
        app,
        host=settings.host,
        port=settings.port,
        log_level=log_level or settings.log_level,
        access_log=False,
        log_config=None,  # logging is configured by backend.logs (text or --log-json)
        ws_ping_interval=20.0,
        # telemetry frames are ~1 kB of JSON on loopback or a LAN: compressing each one for
        # each of 20 clients cost more CPU than the rest of the service (measured, bench_service)
        ws_per_message_deflate=False,
        ws_max_size=WS_MAX_MESSAGE_BYTES,
        http=bounded_http_protocol(),
        timeout_keep_alive=int(HTTP_IDLE_TIMEOUT_S),
        lifespan="on",
    )
    return ConsoleServer(config, on_started,
                         realtime_priority=settings.service_realtime_priority)


def serve(settings: Settings, *, on_started: Callable[[str], None] | None = None) -> int:
    """Serve until interrupted (Ctrl-C / SIGTERM stop the loop and switch the motors off)."""
    server = make_server(settings, on_started=on_started)
    raise_priority()
    loop = new_event_loop()
    asyncio.set_event_loop(loop)
    try:
        loop.run_until_complete(server.serve())
    except KeyboardInterrupt:
        pass  # uvicorn re-raises Ctrl-C after its graceful shutdown: the service has stopped
    finally:
        loop.run_until_complete(loop.shutdown_asyncgens())
        loop.run_until_complete(loop.shutdown_default_executor())
        loop.close()
    if not server.started:
        sys.stderr.write("pedestal serve: the service did not start (see the log above)\n")
        return 1
    return 0

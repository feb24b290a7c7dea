"""The control loop and the estop under each attack on the doors (backend/doors.py), against
the same service idle in the same run (the baseline): loop period p50/p99/max and error p99,
overruns, and the estop's latency; beside them the CPU time the hypervisor took from the virtual
machine during the window (:func:`benchmarks.timing.steal_s`), which no priority inside it can
prevent.

The service runs as its own process (``pedestal serve``, simulated board, rotctld on, no viser);
every attack that costs CPU runs in a process of its own (tests/backend/attackers.py, or a
spawned worker, at nice 19: :data:`ATTACKER_NICE`), so that the estop probe in this process
shares no GIL with it (this process only holds the 1,100 idle connections). Each scenario is a
window of ``BENCH_DOORS_S`` seconds (default 10) in which the loop statistics are restarted, the
attack runs, and ``ESTOP_PROBES`` times a goto is started and then stopped by ``POST /estop`` on
a fresh connection. The estop's latency, in control periods, runs from the moment this process
asks for the connection to the start of the tick that sends the estop to the board (the motion
process notes that tick's ``time.perf_counter()``, CLOCK_MONOTONIC, which ``/health`` gives as
``motion.last_estop.applied_at_s``); the REST round trip is given beside it.
``BENCH_SERVICE_PREFIX="chrt -f 20"`` runs the service at a real-time priority, as for
bench_service. ``BENCH_DOORS_SKIP="1 GB,lookup"`` leaves out the scenarios
whose names contain these words (for a run against an older service that reads a 1 GB body
into memory).
"""

from __future__ import annotations

import asyncio
import multiprocessing
import os
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from contextlib import AbstractContextManager, contextmanager, nullcontext
from pathlib import Path
from typing import Any

import httpx
import numpy as np

from benchmarks.bench_service import REST_RATE_HZ, WS_CLIENTS, _rest_client, _ws_client
from benchmarks.console_process import console_process
from benchmarks.timing import row, steal_s
from pedestal_core.orbits import Observer, Satellite, parse_tle

WINDOW_S = float(os.environ.get("BENCH_DOORS_S", "10"))
ESTOP_PROBES = 8
REPO = Path(__file__).resolve().parents[1]
TLE = (REPO / "tests" / "data" / "iss.tle").read_text()
PREDICT_FROM_UNIX_S = Satellite(parse_tle(TLE), Observer(0.0, 0.0)).epoch_unix_s + 3600.0
"""The predictions start an hour after the element set's epoch: from the service's clock they
would be refused (422, within a millisecond) once the set is past its age limit."""


def _host_port(api: str) -> tuple[str, int]:
    host, port = api.removeprefix("http://").split("/")[0].rsplit(":", 1)
    return host, int(port)


def _raw_post(api: str, path: str) -> tuple[float, float]:
    """POST with an empty body on a fresh connection: (``time.perf_counter()`` when the
    connection was asked for, seconds to the reply's first byte)."""
    start = time.perf_counter()
    with socket.create_connection(_host_port(api), timeout=30) as sock:
        sock.sendall(f"POST /api/v1{path} HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 0\r\n"
                     "Connection: close\r\n\r\n".encode())  # fmt: skip
        sock.recv(1024)
    return start, time.perf_counter() - start


def _estop_probe(api: str, http: httpx.Client, k: int) -> tuple[float, float]:
    """A goto, then the estop on a fresh connection: (seconds from the connect to the start
    of the tick that sent the estop to the board, by ``/health``'s ``last_estop``; seconds
    to the reply)."""
    http.post("/reset")
    http.post("/goto", json={"pitch_deg": 60 + 10 * (k % 2), "azimuth_deg": 0,
                             "max_rate_deg_s": 5})  # fmt: skip
    time.sleep(0.3)
    sent, rtt = _raw_post(api, "/estop")
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:  # the reply can come before the tick that applies it
        applied = http.get("/health").json()["motion"]["last_estop"]
        if applied is not None and applied["applied_at_s"] > sent:
            return applied["applied_at_s"] - sent, rtt
        time.sleep(0.005)
    raise RuntimeError("the estop was not applied within 10 s")


# ---- the attacks: context managers that run while the window is measured --------------


ATTACKER_NICE = 19
"""The nice level of the attacking processes. A hostile client on the network spends its own
machine's CPU; here it shares the service's two cores, and at the probe's priority it would
also delay the probe's own connect and send (the probe would time the machine's CPU, not the
service). The scenario "two busy processes beside it" keeps its busy processes at nice 0:
that one measures a loaded machine."""


def _lower_priority(pid: int) -> None:
    os.setpriority(os.PRIO_PROCESS, pid, ATTACKER_NICE)


@contextmanager
def _attacker(*args: str):
    proc = subprocess.Popen([sys.executable, "-m", "tests.backend.attackers", *args], cwd=REPO,
                            stdout=subprocess.DEVNULL)  # fmt: skip
    _lower_priority(proc.pid)
    try:
        yield
    finally:
        proc.kill()
        proc.wait()


@contextmanager
def _idle_connections(api: str, rotctld_port: int):
    socks = [socket.create_connection(_host_port(api)) for _ in range(1100)]
    socks += [socket.create_connection(("127.0.0.1", rotctld_port)) for _ in range(1100)]
    try:
        yield
    finally:
        for s in socks:
            s.close()


def _repeat_until(stop: Any, target: Callable[[str], None], api: str) -> None:
    """The connections the attacks provoke the service to cut are expected; a refusal
    (``raise_for_status``) is not: it ends the worker with an error."""
    while not stop.is_set():
        try:
            target(api)
        except (OSError, httpx.TransportError):
            pass


@contextmanager
def _in_process(worker: Callable[..., None], *args: Any, settle_s: float = 0.0):
    """``worker(stop, *args)`` for the whole window, in a process of its own (``stop``: a
    multiprocessing Event). In a thread of this process an attack would share the estop
    probe's GIL (5 ms switch interval) and delay the probe's connect or its send, so the
    probe would time this process, not the service. It runs at :data:`ATTACKER_NICE`."""
    ctx = multiprocessing.get_context("spawn")
    stop = ctx.Event()
    proc = ctx.Process(target=worker, args=(stop, *args), daemon=True)
    proc.start()
    assert proc.pid is not None
    _lower_priority(proc.pid)
    time.sleep(settle_s)
    try:
        yield
    finally:
        stop.set()
        proc.join(30)
        if proc.is_alive():
            proc.kill()
            proc.join()
        elif proc.exitcode != 0:  # the window did not measure the attack it names
            raise RuntimeError(f"the attack's worker {worker.__name__} failed "
                               f"(exit code {proc.exitcode}; its traceback is above)")


def _repeat(target: Callable[[str], None], api: str) -> AbstractContextManager[None]:
    """``target(api)`` over and over, in a process of its own, for the whole window."""
    return _in_process(_repeat_until, target, api)


def _post_2mb(api: str) -> None:
    with socket.create_connection(_host_port(api), timeout=30) as sock:
        sock.sendall(b"POST /api/v1/goto HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                     b"Content-Type: application/json\r\nContent-Length: 2097152\r\n\r\n"
                     + b"[" + b"0," * 65536)  # fmt: skip
        sock.recv(4096)


def _post_1gb(api: str) -> None:
    with socket.create_connection(_host_port(api), timeout=30) as sock:
        sock.sendall(b"POST /api/v1/goto HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                     b"Transfer-Encoding: chunked\r\nContent-Type: application/json\r\n\r\n")
        chunk = b"%x\r\n%s\r\n" % (1 << 16, b" " * (1 << 16))
        try:
            for _ in range(1 << 14):  # 1 GB
                sock.sendall(chunk)
        except OSError:
            pass  # cut by the server's 413


def _lut_build(api: str) -> None:
    with httpx.Client(base_url=api, timeout=60) as http:
        body = {**http.get("/controller").json(), "inference": "lut", "lut_size": 601}
        http.put("/controller", json=body)
        http.put("/controller", json={"preset": "table-iii"})


def _prediction(api: str) -> None:
    reply = httpx.post(f"{api}/track", json={
        "tle": TLE, "hours": 240, "start": False, "from_unix_s": PREDICT_FROM_UNIX_S,
        "observer": {"latitude_deg": 51.5, "longitude_deg": 0.0}}, timeout=60)  # fmt: skip
    reply.raise_for_status()  # a refusal would measure nothing


@contextmanager
def _busy_processes():
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        yield
    finally:
        for p in procs:
            p.kill()
            p.wait()


def _scenarios(api: str, rotctld_port: int, http: httpx.Client
               ) -> list[tuple[str, Callable[[], AbstractContextManager[Any]]]]:  # fmt: skip
    ws = api.replace("http", "ws", 1) + "/ws"
    return [
        ("idle (baseline)", nullcontext),
        (f"{WS_CLIENTS} WS + {REST_RATE_HZ} req/s",
         lambda: _in_process(_load_until, api, settle_s=2.0)),
        ("rotctld pipeline, 200,000 lines x many",
         lambda: _attacker("rotctld-pipeline", "127.0.0.1", str(rotctld_port), "2000000")),
        ("WebSocket jog flood, 5 clients", lambda: _attacker("ws-flood", ws, "5", "10000000")),
        ("2 MB bodies, back to back", lambda: _repeat(_post_2mb, api)),
        ("1 GB streamed bodies, back to back", lambda: _repeat(_post_1gb, api)),
        ("lookup-table builds (601), back to back", lambda: _repeat(_lut_build, api)),
        ("240 h predictions, back to back", lambda: _repeat(_prediction, api)),
        ("two busy processes beside it", _busy_processes),
        # last: a service on select() died here (select()'s 1024 descriptors)
        ("1,100 idle connections per door", lambda: _idle_connections(api, rotctld_port)),
    ]


def _load_until(stop_flag: Any, api: str) -> None:
    """bench_service's load: 20 WebSocket clients at 50 Hz and 100 REST requests/s."""

    async def main() -> None:
        stop = asyncio.Event()
        counts = [0] * WS_CLIENTS
        async with httpx.AsyncClient(base_url=api, timeout=10.0) as client:
            tasks = [asyncio.create_task(_ws_client(api.replace("http", "ws", 1) + "/ws",
                                                    stop, counts, i))
                     for i in range(WS_CLIENTS)]  # fmt: skip
            tasks.append(asyncio.create_task(_rest_client(client, stop, [], ["/state", "/health"])))
            while not stop_flag.is_set():
                await asyncio.sleep(0.1)
            stop.set()
            await asyncio.gather(*tasks, return_exceptions=True)

    asyncio.run(main())


def _window(api: str, http: httpx.Client, attack) -> dict[str, Any]:
    with attack():
        time.sleep(0.5)
        http.post("/loop/stats/reset")
        steal0 = steal_s()
        probes = []
        t_end = time.monotonic() + WINDOW_S
        for k in range(ESTOP_PROBES):
            probes.append(_estop_probe(api, http, k))
            time.sleep(max(0.0, (t_end - time.monotonic()) / (ESTOP_PROBES - k) - 0.3))
        state = http.get("/state").json()
        steal = steal_s() - steal0
        http.post("/reset")
    return {"loop": state["loop"], "faults": state["faults"], "probes": probes, "steal_s": steal}


BOARDS = [b for b in os.environ.get("BENCH_DOORS_BOARDS",
                                    "sim,sim-rt-service,sim-no-rt,serial").split(",") if b]
"""Which services to measure: ``sim`` (the simulated board, the motion process at its default
SCHED_FIFO priority), ``sim-rt-service`` (the same with the service's event loop thread at
SCHED_FIFO 10 too: ``service_realtime_priority``), ``sim-no-rt`` (no real-time scheduling at
all: the figure for a system that refuses it) and ``serial`` (the serial board through the
board emulator on a pty, 115200 baud)."""


@contextmanager
def _board(kind: str):
    """(flags, environment) of ``pedestal serve`` for one kind of board (see BOARDS)."""
    if kind != "serial":
        env = {"sim-no-rt": {"PEDESTAL_MOTION_REALTIME_PRIORITY": "0"},
               "sim-rt-service": {"PEDESTAL_SERVICE_REALTIME_PRIORITY": "10"}}.get(kind, {})
        yield ["--board", "sim"], env
        return
    from tests.backend.serial_fixtures import Emulator

    with tempfile.TemporaryDirectory() as tmp:
        emu = Emulator("--baud", "115200", link=Path(tmp) / "board")
        try:
            yield ["--board", "serial", "--serial-port", emu.path], {}
        finally:
            emu.terminate()


def run() -> None:
    prefix = os.environ.get("BENCH_SERVICE_PREFIX", "").split()
    for kind in BOARDS:
        with _board(kind) as (flags, env):
            _run_service(kind, prefix, flags, env)


def _run_service(kind: str, prefix: list[str], flags: list[str], env: dict[str, str]) -> None:
    with console_process("--no-viser", "--rotctld-port", "0", *flags, prefix=prefix,
                         env=env) as (proc, api), \
            httpx.Client(base_url=api, timeout=30.0) as http:  # fmt: skip
        rotctld_port = http.get("/rotctld").json()["port"]
        motion = http.get("/health").json().get("motion", {})
        service = " ".join(prefix) or "as pedestal serve sets it (it asks for nice -10)"
        print(f"   == board {kind}: window {WINDOW_S:g} s per scenario, {ESTOP_PROBES} estops "
              f"in each; service {service}, motion process "
              f"{motion.get('scheduling', 'none (in the service)')}; targets: alive, estop "
              "p99 <= 2 periods, period error p99 < 0.5 ms, no fault (a board watchdog trip "
              "is one)", flush=True)
        base: dict[str, Any] | None = None
        skip = [w for w in os.environ.get("BENCH_DOORS_SKIP", "").split(",") if w]
        for name, attack in _scenarios(api, rotctld_port, http):
            if any(w in name for w in skip):
                print(f"   -- {name}: skipped (BENCH_DOORS_SKIP)")
                continue
            try:
                result = _window(api, http, attack)
            except (OSError, httpx.HTTPError) as exc:
                print(f"   -- {name}: the service stopped answering ({exc!r})")
                break
            alive = proc.poll() is None
            _report(name, result, base, alive)
            base = base or result
            if not alive:
                break


def _report(name: str, result: dict[str, Any], base: dict[str, Any] | None, alive: bool) -> None:
    loop = result["loop"]
    b = base["loop"] if base else None
    period_ms = 1e3 / loop["rate_hz"]
    latency = np.array([p[0] for p in result["probes"]]) * 1e3 / period_ms
    rtt = np.array([p[1] for p in result["probes"]]) * 1e3
    print(f"   -- {name}: {'alive' if alive else 'DIED'}, faults {result['faults'] or 'none'}")
    row("  period p50", loop["period_p50_ms"], "ms")
    row("  period p99", loop["period_p99_ms"], "ms")
    row("  period max", loop["period_max_ms"], "ms", b and b["period_max_ms"])
    row("  period error p99", loop["period_error_p99_ms"], "ms", b and b["period_error_p99_ms"])
    row("  overruns", loop["overruns"], "ticks")
    row("  estop latency (connect to the tick that sends it) p50",
        float(np.percentile(latency, 50)), "periods")
    row("  estop latency max", float(latency.max()), "periods")
    row("  estop round trip p50", float(np.percentile(rtt, 50)), "ms")
    row("  estop round trip max", float(rtt.max()), "ms")
    row("  hypervisor steal in the window (both processors)", result["steal_s"] * 1e3, "ms")


if __name__ == "__main__":
    run()

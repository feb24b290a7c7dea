"""The console service under load: control-loop period statistics at 200 Hz while 20
WebSocket clients take 50 Hz telemetry and another client sends 100 REST requests per second,
plus those requests' latency. Target: p99 period error under 1 ms, no overrun.

The service runs as its own process (``pedestal serve``, simulated board, a trajectory
running); the load comes from this process. The baseline is the same service measured in the
same run with no clients connected. ``BENCH_SERVICE_S`` shortens the loaded window (default
60 s); the baseline window is a sixth of it (at least 5 s).
``BENCH_SERVICE_PREFIX="nice -n -10"`` (or ``"chrt -f 20"``) runs the service at a raised
priority (needs the right to), as a lab machine shared with other work should.
"""

from __future__ import annotations

import asyncio
import os
import time

import httpx
import numpy as np
import websockets

from benchmarks.console_process import console_process, cpu_s
from benchmarks.timing import loop_period_rows, row

DURATION_S = float(os.environ.get("BENCH_SERVICE_S", "60"))
WS_CLIENTS = 20
WS_RATE_HZ = 50
REST_RATE_HZ = 100


async def _ws_client(url: str, stop: asyncio.Event, counts: list[int], i: int) -> None:
    async with websockets.connect(f"{url}?rate_hz={WS_RATE_HZ}", max_queue=None) as ws:
        while not stop.is_set():
            try:
                await asyncio.wait_for(ws.recv(), 1.0)
            except TimeoutError:
                continue
            counts[i] += 1


async def _rest_client(
    http: httpx.AsyncClient, stop: asyncio.Event, latencies: list[float], paths: list[str]
) -> None:
    loop = asyncio.get_running_loop()
    deadline = loop.time()
    k = 0
    while not stop.is_set():
        deadline += 1.0 / REST_RATE_HZ
        delay = deadline - loop.time()
        if delay > 0:
            await asyncio.sleep(delay)
        start = time.perf_counter()
        reply = await http.get(paths[k % len(paths)])
        latencies.append(time.perf_counter() - start)
        reply.raise_for_status()
        k += 1


async def _window(
    api: str, seconds: float, *, load: bool, pid: int
) -> tuple[dict, list[float], list[int], float]:
    async with httpx.AsyncClient(base_url=api, timeout=10.0) as http:
        (await http.post("/loop/stats/reset")).raise_for_status()
        stop = asyncio.Event()
        counts = [0] * WS_CLIENTS
        latencies: list[float] = []
        tasks = []
        if load:
            ws_url = api.replace("http", "ws", 1) + "/ws"
            tasks = [
                asyncio.create_task(_ws_client(ws_url, stop, counts, i))
                for i in range(WS_CLIENTS)
            ]
            tid = (await http.get("/state")).json()["trajectory"]["id"]
            paths = ["/state", "/state", "/health", f"/trajectories/{tid}"]
            tasks.append(asyncio.create_task(_rest_client(http, stop, latencies, paths)))
            await asyncio.sleep(1.0)  # clients connected before the window starts
            (await http.post("/loop/stats/reset")).raise_for_status()
        cpu0, wall0 = cpu_s(pid), time.perf_counter()
        await asyncio.sleep(seconds)
        loop_stats = (await http.get("/state")).json()["loop"]
        cpu = (cpu_s(pid) - cpu0) / (time.perf_counter() - wall0)
        stop.set()
        await asyncio.gather(*tasks, return_exceptions=True)
        return loop_stats, latencies, counts, cpu


async def _bench(api: str, pid: int) -> None:
    async with httpx.AsyncClient(base_url=api, timeout=30.0) as http:
        spec = {"kind": "paper-exp", "duration_s": DURATION_S * 1.5 + 60}
        tid = (await http.post("/trajectories", json=spec)).json()["id"]
        (await http.post(f"/trajectories/{tid}/start")).raise_for_status()
        while (await http.get(f"/trajectories/{tid}")).json()["status"] != "running":
            await asyncio.sleep(0.2)  # the approach move to Eq. 25's first pose
    base, _, _, cpu_idle = await _window(api, max(5.0, DURATION_S / 6), load=False, pid=pid)
    loaded, latencies, counts, cpu_load = await _window(api, DURATION_S, load=True, pid=pid)
    print(f"   loaded window {DURATION_S:g} s, baseline {max(5.0, DURATION_S / 6):g} s; "
          f"a paper-exp trajectory runs throughout; target: period error p99 < 1 ms",
          flush=True)
    loop_period_rows(base, loaded, "idle", f"{WS_CLIENTS} WS + {REST_RATE_HZ} req/s")
    row("service CPU, idle (baseline)", cpu_idle * 100, "% of a core")
    row("service CPU under load", cpu_load * 100, "% of a core")
    row("overruns, idle (baseline)", base["overruns"], "ticks")
    row("overruns under load (target 0)", loaded["overruns"], "ticks")
    row("ticks in the loaded window", loaded["ticks"], "ticks")
    lat = np.array(latencies) * 1e3
    row(f"REST latency p50 ({len(lat)} requests)", float(np.percentile(lat, 50)), "ms")
    row("REST latency p99", float(np.percentile(lat, 99)), "ms")
    rates = np.array(counts) / (DURATION_S + 1.0)
    row("WS frames per client per second, min", float(rates.min()), "Hz")
    row("WS frames per client per second, mean", float(rates.mean()), "Hz")


def run() -> None:
    # e.g. "nice -n -10" or "chrt -f 20": the service at a raised priority
    prefix = os.environ.get("BENCH_SERVICE_PREFIX", "").split()
    with console_process("--no-viser", "--no-rotctld", prefix=prefix) as (proc, api):
        asyncio.run(_bench(api, proc.pid))

if __name__ == "__main__":
    run()

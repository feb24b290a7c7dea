"""What the live 3D view costs the control loop: the loop's period p99 (200 Hz, a paper-exp
trajectory running) with the view refreshing at 30 Hz and two viser clients connected, against
the same service started with ``--no-viser`` (the baseline, measured in the same run).

The service runs as its own process (``pedestal serve``); the viser clients are WebSocket
connections from this process speaking viser's protocol (subprotocol ``viser-v<version>``) and
receiving every scene message a browser would, without rendering it, so that a browser's
WebGL work on this machine's two cores does not blur what the service itself pays.
``BENCH_VIEWER_S`` sets each measured window (default 20 s).
"""

from __future__ import annotations

import asyncio
import os

import httpx
import viser
import websockets

from benchmarks.console_process import console_process, cpu_s
from benchmarks.timing import loop_period_rows, row

WINDOW_S = float(os.environ.get("BENCH_VIEWER_S", "20"))
VISER_CLIENTS = 2


async def _viser_client(url: str, stop: asyncio.Event, received: list[int], i: int) -> None:
    protocol = websockets.Subprotocol(f"viser-v{viser.__version__}")
    async with websockets.connect(url, subprotocols=[protocol], max_size=None) as ws:
        while not stop.is_set():
            try:
                message = await asyncio.wait_for(ws.recv(), 0.5)
            except TimeoutError:
                continue
            received[i] += len(message)


async def _window(api: str, pid: int, *, viser_clients: int) -> tuple[dict, list[int], float]:
    async with httpx.AsyncClient(base_url=api, timeout=30.0) as http:
        spec = {"kind": "paper-exp", "duration_s": WINDOW_S + 60}
        tid = (await http.post("/trajectories", json=spec)).json()["id"]
        (await http.post(f"/trajectories/{tid}/start")).raise_for_status()
        while (await http.get(f"/trajectories/{tid}")).json()["status"] != "running":
            await asyncio.sleep(0.2)  # the approach move to Eq. 25's first pose
        stop = asyncio.Event()
        received = [0] * viser_clients
        tasks = []
        if viser_clients:
            port = (await http.get("/config")).json()["viser"]["port"]
            tasks = [
                asyncio.create_task(_viser_client(f"ws://127.0.0.1:{port}", stop, received, i))
                for i in range(viser_clients)
            ]
            await asyncio.sleep(2.0)  # clients connected and the scene replayed to them
        (await http.post("/loop/stats/reset")).raise_for_status()
        start, cpu_start = list(received), cpu_s(pid)
        await asyncio.sleep(WINDOW_S)
        loop_stats = (await http.get("/state")).json()["loop"]
        cpu = (cpu_s(pid) - cpu_start) / WINDOW_S
        stop.set()
        await asyncio.gather(*tasks, return_exceptions=True)
        return loop_stats, [r - s for r, s in zip(received, start, strict=True)], cpu


def _measure(view_flags: list[str], viser_clients: int) -> tuple[dict, list[int], float]:
    with console_process("--no-rotctld", *view_flags) as (proc, api):
        return asyncio.run(_window(api, proc.pid, viser_clients=viser_clients))


def run() -> None:
    base, _, base_cpu = _measure(["--no-viser"], 0)
    view, received, view_cpu = _measure(["--viser-port", "0"], VISER_CLIENTS)
    print(f"   {WINDOW_S:g} s windows at 200 Hz, a paper-exp trajectory running", flush=True)
    label = f"view at 30 Hz + {VISER_CLIENTS} viser clients"
    loop_period_rows(base, view, "--no-viser", label)
    row("overruns, --no-viser (baseline)", base["overruns"], "ticks")
    row(f"overruns, {label}", view["overruns"], "ticks")
    row("service CPU, --no-viser (baseline)", 100 * base_cpu, "% of a core")
    row(f"service CPU, {label}", 100 * view_cpu, "% of a core")
    row("viser traffic per client", min(received) / WINDOW_S / 1e3, "kB/s")


if __name__ == "__main__":
    run()

"""Hostile clients for the door tests and the benchmark, run as their own process so that
their CPU does not share the test process's GIL with the in-process console server.

``python -m tests.backend.attackers ws-flood WS_URL CLIENTS MESSAGES``: CLIENTS WebSockets
each send MESSAGES jog commands as fast as the socket takes them, reading whatever comes
back; prints one JSON line ``{"sent", "acks", "refused_429", "errors"}`` at the end.
``python -m tests.backend.attackers rotctld-pipeline HOST PORT LINES``: one write of LINES
``p`` lines, then reads every reply; prints ``{"lines", "replies"}``.
"""

from __future__ import annotations

import asyncio
import json
import socket
import sys

import websockets

JOG = json.dumps({"type": "jog", "pitch_rate_deg_s": 1.0, "azimuth_rate_deg_s": 0.0})


async def _flood_one(url: str, messages: int, counts: dict[str, int]) -> None:
    async with websockets.connect(url, max_size=None) as ws:
        async def read() -> None:
            async for text in ws:
                reply = json.loads(text)
                if reply.get("type") == "ack":
                    counts["acks"] += 1
                elif reply.get("type") == "error":
                    key = "refused_429" if reply.get("status") == 429 else "errors"
                    counts[key] += 1

        reader = asyncio.create_task(read())
        for _ in range(messages):
            await ws.send(JOG)
            counts["sent"] += 1
        await asyncio.sleep(0.5)  # let the last replies arrive
        reader.cancel()


async def ws_flood(url: str, clients: int, messages: int) -> dict[str, int]:
    counts = {"sent": 0, "acks": 0, "refused_429": 0, "errors": 0}
    await asyncio.gather(*(_flood_one(url, messages, counts) for _ in range(clients)))
    return counts


def rotctld_pipeline(host: str, port: int, lines: int) -> dict[str, int]:
    with socket.create_connection((host, port)) as sock:
        sock.sendall(b"p\n" * lines)
        sock.shutdown(socket.SHUT_WR)
        replies = 0
        while chunk := sock.recv(1 << 16):
            replies += chunk.count(b"\n")
    return {"lines": lines, "replies": replies // 2}  # p answers two lines


def main(argv: list[str]) -> int:
    kind = argv[0]
    if kind == "ws-flood":
        result = asyncio.run(ws_flood(argv[1], int(argv[2]), int(argv[3])))
    elif kind == "rotctld-pipeline":
        result = rotctld_pipeline(argv[1], int(argv[2]), int(argv[3]))
    else:
        raise SystemExit(f"unknown attack {kind!r}")
    print(json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))

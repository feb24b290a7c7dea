"""Recording: what the writer adds to the control loop's period at 200 Hz, and how fast a
one-hour session downloads.

1. The real control loop (simulated board, 200 Hz, ``backend.app.build_console``) for
   ``LOOP_S`` seconds idle with nothing recorded (the baseline), then the same time with a
   session open, every tick recorded and the writer thread committing four times a second to a
   real file. Reported: period p99 and p99 of |period - 5 ms|, overruns, and the tick
   listener's own cost per tick (``Recorder.on_tick``: ``sample_row`` + ``offer``).
2. A one-hour session at 200 Hz (720,000 rows) written to a real file, then exported as CSV and
   JSON through the same streaming generators the download route uses, and through the HTTP
   route of a real uvicorn server (``tests.backend.conftest.run_console``). Baseline: reading
   the rows with a plain ``SELECT``.
"""

from __future__ import annotations

import asyncio
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from backend.recording.columns import COLUMN_NAMES, INDEX, SAMPLE_COLUMNS
from backend.recording.export import iter_export
from backend.recording.store import SessionMeta, SessionStore
from benchmarks.timing import row

LOOP_S = 20.0
HOUR_ROWS = 3600 * 200


def _hour_of_rows(n: int) -> list[tuple]:
    """``n`` rows like a tracking run's on the simulated board: sines for the references, small
    noisy errors, the true pose on the measured one, every column of :data:`SAMPLE_COLUMNS`."""
    rng = np.random.default_rng(0)
    cols = rng.normal(0, 10, (len(COLUMN_NAMES), n))
    t = np.arange(n) / 200.0
    e = rng.normal(0, 0.05, (2, n))
    cols[INDEX["t_s"]] = cols[INDEX["loop_t_s"]] = t
    cols[INDEX["pitch_ref_deg"]] = 45 + 20 * np.sin(2 * math.pi * t / 60)
    cols[INDEX["azimuth_ref_deg"]] = 60 * np.sin(2 * math.pi * t / 90)
    cols[INDEX["pitch_error_deg"]], cols[INDEX["azimuth_error_deg"]] = e
    cols[INDEX["pitch_error_true_deg"]], cols[INDEX["azimuth_error_true_deg"]] = e
    cols[INDEX["pitch_deg"]] = cols[INDEX["pitch_true_deg"]] = cols[INDEX["pitch_ref_deg"]] - e[0]
    cols[INDEX["azimuth_deg"]] = cols[INDEX["azimuth_true_deg"]] = (
        cols[INDEX["azimuth_ref_deg"]] - e[1])
    text = {"mode": "trajectory", "faults": "", "phase": "running"}
    assert set(text) == {c.name for c in SAMPLE_COLUMNS if c.sql_type == "TEXT"}
    rows = cols.T.tolist()
    for i, r in enumerate(rows):
        r[INDEX["tick"]] = i
        for name, value in text.items():
            r[INDEX[name]] = value
    return [tuple(r) for r in rows]


def _download(tmp: Path) -> None:
    store = SessionStore.open(tmp)
    rows = _hour_of_rows(HOUR_ROWS)
    assert len(rows[0]) == len(COLUMN_NAMES)
    sid = store.create_session(SessionMeta(name="one hour", kind="manual"))
    start = time.perf_counter()
    for i in range(0, HOUR_ROWS, 50):  # the writer's batch at 200 Hz, 4 commits/s
        store.append_samples(sid, i, rows[i : i + 50])
    insert_s = time.perf_counter() - start
    del rows
    # closed, as a finished run is (an open one would be recovered when the server starts)
    store.finish_session(
        sid, state="completed", end_unix_s=time.time(), end_reason="bench", summary={}
    )
    record = store.get_session(sid)
    size_mb = store.used_bytes() / 1e6

    start = time.perf_counter()
    n = sum(len(b) for b in store.iter_sample_batches(sid))
    read_s = time.perf_counter() - start
    assert n == HOUR_ROWS
    base = HOUR_ROWS / read_s
    row(f"write 720,000 rows in 50-row commits ({size_mb:.0f} MB)", HOUR_ROWS / insert_s, "rows/s")
    row("read back, plain SELECT in 5000-row pages (baseline)", base, "rows/s")
    for fmt in ("csv", "json"):
        start = time.perf_counter()
        nbytes = sum(len(c) for c in iter_export(store, record, fmt))
        dt = time.perf_counter() - start
        rate = HOUR_ROWS / dt
        row(f"export {fmt} generator ({nbytes / 1e6:.0f} MB)", rate, "rows/s", None)
        print(f"      {fmt}: {dt:.1f} s for the hour, x{base / rate:.1f} the plain read time")
    _download_http(tmp, sid)
    store.close()


def _download_http(tmp: Path, sid: int) -> None:
    """The same hour through ``GET /sessions/{id}/download`` of a real uvicorn server."""
    import httpx

    from tests.backend.conftest import AS_SHIPPED, run_console  # the tests' server

    with run_console(tmp, **AS_SHIPPED) as console:
        for fmt in ("csv", "json"):
            start = time.perf_counter()
            nbytes = 0
            url = f"{console.api}/sessions/{sid}/download"
            with httpx.stream("GET", url, params={"format": fmt}, timeout=600) as resp:
                resp.raise_for_status()
                for chunk in resp.iter_raw():
                    nbytes += len(chunk)
            dt = time.perf_counter() - start
            row(f"HTTP download {fmt} ({nbytes / 1e6:.0f} MB)", HOUR_ROWS / dt, "rows/s")


def run() -> None:
    with tempfile.TemporaryDirectory(prefix="bench-recording-") as tmp:
        _loop_cost(Path(tmp) / "loop")
        _download(Path(tmp) / "hour")


def _loop_cost(tmp: Path) -> None:
    from backend.app import build_console
    from backend.server import new_event_loop  # the service's microsecond-resolution loop
    from backend.settings import load_settings

    event_loop = new_event_loop()
    try:
        event_loop.run_until_complete(_measure_loop(build_console, load_settings, tmp))
    finally:
        event_loop.close()


async def _measure_loop(build_console, load_settings, tmp: Path) -> None:
    from backend.recording.recorder import Recorder

    console = build_console(load_settings({"data_dir": str(tmp)}, env={}))
    loop = console.control_loop
    recorder = Recorder(loop=loop, data_dir=tmp, geometry=console.geometry)
    cost_s: list[float] = []

    def timed_listener(sample) -> None:  # the recorder's own tick listener, timed
        start = time.perf_counter()
        recorder.on_tick(sample)
        cost_s.append(time.perf_counter() - start)

    await loop.start()
    try:
        await asyncio.sleep(1.0)  # settle
        await loop.reset_stats()
        await asyncio.sleep(LOOP_S)
        base = _stats(loop)
        await asyncio.to_thread(recorder.writer.start)  # recorder.start() minus its listener
        remove = loop.add_tick_listener(timed_listener)
        session_id = await recorder.start_manual("bench")
        await loop.reset_stats()
        await asyncio.sleep(LOOP_S)
        rec = _stats(loop)
        remove()
        record = await recorder.stop_manual(session_id)
        await recorder.stop()
    finally:
        await loop.close()
    row("loop period p99, not recording (baseline)", base["p99_ms"], "ms")
    row("loop period p99, recording every tick", rec["p99_ms"], "ms")
    row("loop |period error| p99, not recording (baseline)", base["err_p99_ms"], "ms")
    row("loop |period error| p99, recording every tick", rec["err_p99_ms"], "ms")
    cost = np.array(cost_s) * 1e6
    row("tick listener cost p50 (Recorder.on_tick)", float(np.percentile(cost, 50)), "us")
    row("tick listener cost p99", float(np.percentile(cost, 99)), "us")
    print(
        f"      overruns {base['overruns']} -> {rec['overruns']}; session {session_id}: "
        f"{record.sample_count if record else '?'} samples committed, "
        f"{recorder.status.dropped_samples} dropped, of {len(cost_s)} ticks; "
        f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
    )


def _stats(loop) -> dict[str, float]:
    s = loop.stats.summary()
    return {"p99_ms": s.p99_s * 1e3, "err_p99_ms": s.error_p99_s * 1e3, "overruns": loop.overruns}

"""Gpredict-like and SatNOGS-like clients (tests/backend/hamlib_clients.py) replaying 35 s of
an ISS pass around a due-north and a due-south crossing against a console's rotctld, with the
smoothing mode off and on, under -180..180 and -270..270: the error of the position each
client reads against the satellite (max, RMS) and the seconds it is more than 6 deg off.

``BENCH_CLIENTS_ONLY="smoothing=on"`` (or a client, pass or envelope name) runs a subset.
Real-time runs: about 45 s each, 16 in all.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import httpx

from backend.clock import ClockFrom
from tests.backend.conftest import AS_SHIPPED, run_console
from tests.backend.hamlib_clients import CLIENTS, preposition, satellite_sky
from tests.backend.test_rotctld_clients import ENVELOPES, PASSES, _window

BEFORE_S, AFTER_S = 5.0, 30.0
"""The replay: 5 s before the crossing to 30 s after it (the suite's test replays 20 s)."""


def _runs() -> list[tuple[str, str, str, str]]:
    only = os.environ.get("BENCH_CLIENTS_ONLY", "")
    out = []
    for smoothing in ("off", "on"):
        for envelope in ENVELOPES:
            for crossing in PASSES:
                for client in CLIENTS:
                    key = (f"smoothing={smoothing}", envelope, crossing, client)
                    if not only or only in key:
                        out.append((smoothing, envelope, crossing, client))
    return out


def run() -> None:
    runs = _runs()
    print(f"{'smoothing':>9} {'envelope':>10} {'crossing':>8} {'client':>8} "
          f"{'max_deg':>8} {'rms_deg':>8} {'s>6deg':>7} {'sets':>5}")
    consoles: dict[tuple[str, str], object] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for smoothing, envelope, crossing, client in runs:
            key = (smoothing, envelope)
            if key not in consoles:
                for cm in consoles.values():
                    cm.__exit__(None, None, None)  # type: ignore[attr-defined]
                consoles.clear()
                limits = ENVELOPES[envelope]
                cm = run_console(Path(tmp) / f"{smoothing}{envelope}", viser=False, **AS_SHIPPED,
                                 rotctld_smoothing=smoothing == "on",
                                 **({} if limits is None else {"limits": limits}))
                console = cm.__enter__()
                consoles[key] = cm
                port = int(httpx.get(console.api + "/rotctld").json()["port"])
            sat, t_cross = _window(crossing)
            sky = satellite_sky(sat)
            start = t_cross - BEFORE_S
            preposition(console.api, sky(start))
            result = CLIENTS[client](port, sky, ClockFrom(start), BEFORE_S + AFTER_S)
            s = result.summary()
            print(f"{smoothing:>9} {envelope:>10} {crossing:>8} {client:>8} "
                  f"{s['max_error_deg']:8.2f} {s['rms_error_deg']:8.2f} "
                  f"{s['s_above_6_deg']:7.1f} {s['sets']:5d}", flush=True)
        for cm in consoles.values():
            cm.__exit__(None, None, None)  # type: ignore[attr-defined]


if __name__ == "__main__":
    run()

"""The events the logs carry for an operator, raised by the real parts: a fault of the control
loop, and the loss and recovery of the serial board's link."""

from __future__ import annotations

import asyncio
import logging
from pathlib import Path
from types import SimpleNamespace

from backend.boards.base import DISABLED, BoardCommand, BoardLinkError
from backend.boards.serial import SerialBoard
from pedestal_core.geometry import TABLE_IV
from tests.backend.conftest import wait_for
from tests.backend.serial_fixtures import Emulator
from tests.backend.test_service_faults import NARROW


def events(caplog, name: str) -> list[dict]:
    return [
        r.pedestal_event for r in caplog.records
        if getattr(r, "pedestal_event", {}).get("event") == name
    ]  # fmt: skip


def test_a_fault_is_logged_as_a_fault_event_with_its_reason(console_factory, tmp_path, caplog):
    caplog.set_level(logging.INFO)
    geometry = tmp_path / "narrow.toml"
    geometry.write_text(NARROW)  # the simulated pedestal rests 5 deg above this envelope
    console = console_factory(geometry_file=str(geometry))
    with console.client() as http:
        wait_for(lambda: http.get("/state").json()["mode"] == "fault")
    wait_for(lambda: events(caplog, "fault"))
    assert "pitch_deg" in events(caplog, "fault")[0]["reason"]
    assert any(e["mode"] == "fault" for e in events(caplog, "mode"))


def test_serial_link_loss_and_recovery_are_logged(tmp_path: Path, caplog) -> None:
    caplog.set_level(logging.INFO)
    link = tmp_path / "board"
    first = Emulator(link=link)
    settings = SimpleNamespace(serial_port=str(link), serial_baud=115200)

    async def main() -> None:
        async with SerialBoard(settings, TABLE_IV) as board:  # type: ignore[arg-type]
            await board.exchange(DISABLED)
            first.kill()
            for _ in range(200):
                try:
                    await board.exchange(BoardCommand(True, 1.0, 1.0))
                except BoardLinkError:
                    break
                await asyncio.sleep(0.005)
            second = Emulator(link=link)
            try:
                for _ in range(600):  # the reconnect backs off up to 2 s
                    try:
                        await board.exchange(DISABLED)
                        if events(caplog, "link_recovered"):
                            return
                    except BoardLinkError:
                        pass
                    await asyncio.sleep(0.01)
            finally:
                second.terminate()

    asyncio.run(main())
    assert events(caplog, "link_up")
    assert events(caplog, "link_lost") and events(caplog, "link_lost")[0]["board"] == "serial"
    assert events(caplog, "link_recovered")

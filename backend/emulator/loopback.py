"""The board emulator in this process, on an in-process line instead of a pty.

:class:`LoopbackEmulator` runs the same :class:`~backend.emulator.server.EmulatorServer`
(line timing, fault injection, the firmware's portable core on the plant) on a thread, on the
board end of a :func:`~backend.boards.serial.loopback.null_modem`; a
:class:`~backend.boards.serial.SerialBoard` built with ``opener=emulator.opener`` talks to it
through its usual transport, so a serial test needs neither a pty nor a subprocess.

The line is served once: when the host hangs up (it closes its port after declaring the link
lost) the server ends, and a later ``opener()`` fails as a device that vanished would. Tests
of reconnection use the pty emulator (``pedestal board-emulator``).
"""

from __future__ import annotations

import io
import threading

from backend.boards.serial.loopback import LineClosed, LoopbackPort, null_modem
from backend.emulator.host_hal import FirmwareHost, firmware_host_at
from backend.emulator.line import FaultConfig
from backend.emulator.server import EmulatorServer
from pedestal_core.geometry import TABLE_IV, Geometry

DEFAULT_BAUD = 115200


class LoopbackEmulator:
    """``with LoopbackEmulator(...) as emulator:`` serves until the block ends; ``log`` holds
    what the emulator reported (as ``pedestal board-emulator`` writes to stderr)."""

    def __init__(
        self,
        *,
        faults: FaultConfig | None = None,
        baud: int = DEFAULT_BAUD,
        geometry: Geometry = TABLE_IV,
        start_pitch_deg: float = 45.0,
        start_azimuth_deg: float = 0.0,
        seed: int = 0,
        watchdog_ms: int = 200,
    ) -> None:
        self.firmware: FirmwareHost = firmware_host_at(
            geometry, pitch_deg=start_pitch_deg, azimuth_deg=start_azimuth_deg, seed=seed,
            watchdog_ms=watchdog_ms,
        )  # fmt: skip
        self._host_end: LoopbackPort | None
        self._host_end, board_end = null_modem()
        self.log = io.StringIO()
        self.server = EmulatorServer(self.firmware, board_end, baud=baud,
                                     faults=faults or FaultConfig(), log=self.log)  # fmt: skip
        self.ended: str | None = None
        self._thread = threading.Thread(target=self._run, name="loopback-emulator", daemon=True)

    def _run(self) -> None:
        self.ended = self.server.run()

    def opener(self) -> LoopbackPort:
        """The host end of the line, once (a :data:`~backend.boards.serial.transport.
        PortOpener`); afterwards raises :class:`~backend.boards.serial.loopback.LineClosed`."""
        port, self._host_end = self._host_end, None
        if port is None:
            raise LineClosed("the in-process board's line was served once and hung up")
        return port

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> str:
        """Stop serving; returns the emulator's log."""
        self.server.stop()
        self._thread.join(5.0)
        return self.log.getvalue()

    def __enter__(self) -> LoopbackEmulator:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

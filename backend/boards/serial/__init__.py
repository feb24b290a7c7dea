"""The real motor board over a serial line (docs/serial-protocol.md).

* :class:`SerialBoard` (:mod:`.board`): the :class:`~backend.boards.base.Board` backend the
  control loop drives, constructed as every backend is (``SerialBoard(settings, geometry)``).
* :class:`LinkSession` (:mod:`.session`): the link without I/O: phase machine, requests
  awaiting a reply, statistics.
* :class:`SerialTransport` (:mod:`.transport`): the port, its reader and writer threads and
  reconnection; :class:`Port` is what it needs of a port.
* :func:`null_modem` (:mod:`.loopback`): an in-process line for tests and tools
  (:class:`backend.emulator.loopback.LoopbackEmulator` serves the firmware's core on it).
"""

from backend.boards.serial.board import LINK_TIMEOUT_S, SerialBoard
from backend.boards.serial.loopback import LineClosed, LoopbackPort, null_modem
from backend.boards.serial.session import LinkSession, LinkSilent
from backend.boards.serial.transport import Port, PortOpener, SerialTransport, pyserial_opener

__all__ = [
    "LINK_TIMEOUT_S",
    "LineClosed",
    "LinkSession",
    "LinkSilent",
    "LoopbackPort",
    "Port",
    "PortOpener",
    "SerialBoard",
    "SerialTransport",
    "null_modem",
    "pyserial_opener",
]

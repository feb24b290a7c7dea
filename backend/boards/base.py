"""The one small interface every motor board implements (docs/architecture.md, "Board").

Like python-can's ``BusABC``: a backend writes two coroutines, :meth:`Board.open` and
:meth:`Board.exchange`; the shared parts (async context manager, link statistics, the
round-trip timing, refusing to exchange on a closed board) live here once. The control loop
cannot tell the simulated board from the serial one.

One :meth:`Board.exchange` is one control cycle: the board applies ``command`` from now on and
returns its feedback sampled when the command arrived (so the effect of a command shows in the
next cycle's feedback, as on real hardware). A lost link raises :class:`BoardLinkError`; the
control loop then goes to ``fault``.
"""

from __future__ import annotations

import abc
import time
from dataclasses import dataclass, field
from types import TracebackType

from backend.compact_pickle import pickled_by_fields


class BoardLinkError(RuntimeError):
    """The board cannot be reached (cable out, board reset, timeout); the loop goes to fault."""


@dataclass(frozen=True, slots=True)
class BoardCommand:
    """What the control loop asks of the board for the next cycle.

    ``enabled=False`` or ``estop=True`` cuts both motors (zero volts); ``estop`` is also
    latched by a real board until re-enabled. Speed references are slider rail rates, deg/s.
    """

    enabled: bool
    speed1_ref_deg_s: float
    speed2_ref_deg_s: float
    estop: bool = False
    zero_theta_deg: tuple[float, float] | None = None
    """With ``enabled=False`` only: set the encoder counters so that the sliders read these
    rail angles (theta1, theta2) from now on (commissioning: the pedestal stands at a known
    pose). The motors stay off."""


DISABLED = BoardCommand(enabled=False, speed1_ref_deg_s=0.0, speed2_ref_deg_s=0.0)
"""Both motors off: what the loop sends when it has nothing to do, and on shutdown."""


@dataclass(frozen=True, slots=True)
class BoardFeedback:
    """One feedback sample: slider rail angles (encoder-quantised) and speeds in deg,
    deg/s, motor voltages in V, currents in A, ``t_s`` the board's own clock, and status flags
    (e.g. ``{"estop"}``, ``{"watchdog"}``). ``theta1_true_deg``, ``theta2_true_deg``: the
    sliders' actual rail angles behind the tooth gap, which only a simulated board knows
    (``None`` from a real one); they give a recorded session its ``true`` score."""

    t_s: float
    theta1_deg: float
    theta2_deg: float
    speed1_deg_s: float
    speed2_deg_s: float
    voltage1_v: float
    voltage2_v: float
    current1_a: float
    current2_a: float
    status: frozenset[str] = frozenset()
    theta1_true_deg: float | None = None
    theta2_true_deg: float | None = None


@pickled_by_fields
@dataclass(slots=True)
class LinkStatus:
    """Link statistics the state shows under ``link``."""

    board: str
    connected: bool = False
    frames: int = 0
    errors: int = 0
    rtt_ms: float = 0.0
    last_error: str | None = None
    details: dict[str, float | int | str] = field(default_factory=dict)

    def as_dict(self) -> dict[str, object]:
        return {
            "board": self.board,
            "connected": self.connected,
            "frames": self.frames,
            "errors": self.errors,
            "rtt_ms": self.rtt_ms,
            "last_error": self.last_error,
        }


class Board(abc.ABC):
    """A motor board: two sliders under their inner speed loops (paper Eq. 15)."""

    name: str = "board"

    def __init__(self) -> None:
        self.link = LinkStatus(board=self.name)
        self._opened = False

    @abc.abstractmethod
    async def _open(self) -> None:
        """Backend: connect and bring the board to a known state (motors off)."""

    @abc.abstractmethod
    async def _exchange(self, command: BoardCommand) -> BoardFeedback:
        """Backend: one command/feedback cycle; raise :class:`BoardLinkError` if lost."""

    @property
    def supports_zero(self) -> bool:
        """Whether ``BoardCommand.zero_theta_deg`` is honoured (the board can set its
        encoder counters)."""
        return False

    async def _close(self) -> None:  # noqa: B027 - optional hook, empty by design
        """Backend: release the link (default: nothing to release)."""

    async def open(self) -> None:
        await self._open()
        self._opened = True
        self.link.connected = True

    async def exchange(self, command: BoardCommand) -> BoardFeedback:
        """One cycle; keeps frames, errors and round-trip time in :attr:`link`."""
        if not self._opened:
            raise BoardLinkError(f"board {self.name!r} is not open")
        start = time.perf_counter()
        try:
            feedback = await self._exchange(command)
        except BoardLinkError as exc:
            self.link.errors += 1
            self.link.connected = False
            self.link.last_error = str(exc)
            raise
        self.link.rtt_ms = (time.perf_counter() - start) * 1e3
        self.link.frames += 1
        self.link.connected = True
        return feedback

    async def close(self) -> None:
        if self._opened:
            self._opened = False
            self.link.connected = False
            await self._close()

    async def __aenter__(self) -> Board:
        await self.open()
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.close()

"""The serial link's session without a port, a thread or the clock: a
:class:`~backend.boards.serial.session.LinkSession` in lockstep with the firmware's portable
core on the plant (:class:`~backend.emulator.host_hal.FirmwareHost`), on a time of the
test's own (each cycle is 5 ms of the board's time)."""

from __future__ import annotations

import pytest

from backend.boards.base import DISABLED, BoardCommand, BoardFeedback, BoardLinkError
from backend.boards.protocol import Frame, FrameDecoder, Hello, HelloInfo, Query, encode_frame
from backend.boards.serial.session import LinkSession, LinkSilent
from backend.emulator.host_hal import FirmwareHost, firmware_host_at
from pedestal_core.geometry import TABLE_IV

PERIOD_S = 0.005
TICKS = 5  # speed-loop periods of 1 ms per cycle


def _handshake(board: FirmwareHost) -> tuple[HelloInfo, object]:
    decoder = FrameDecoder()
    replies = []
    for seq, message in ((250, Hello(1)), (251, Query())):
        for wire in board.receive(b"\x00" + encode_frame(seq, message)):
            replies += [f.message for f in decoder.feed(wire) if isinstance(f, Frame)]
    info, fb = replies
    assert isinstance(info, HelloInfo)
    return info, fb


class Lockstep:
    """The session's outbox goes to the board at once; the board's replies come back within
    the same cycle (``deliver=False`` loses them, as a silent line)."""

    def __init__(self) -> None:
        self.board = firmware_host_at(TABLE_IV, pitch_deg=45.0, azimuth_deg=0.0,
                                      clock=lambda: 0.0)  # fmt: skip
        self.session = LinkSession()
        self.session.connected(*_handshake(self.board))  # type: ignore[arg-type]
        self.now = 0.0
        self.deliver = True

    def cycle(self, command: BoardCommand) -> BoardFeedback:
        try:
            return self.session.cycle(command, self.now, self.now, 0.25)
        finally:
            for wire in self.session.take_outbox():
                replies = self.board.receive(wire)
                self.board.run_ticks(TICKS)
                self.now += PERIOD_S
                if self.deliver:
                    for reply in replies:
                        self.session.receive(reply, self.now)
            self.session.expire_pending(self.now)


def test_motion_needs_a_motors_off_cycle_then_clear_enable_and_speed() -> None:
    link = Lockstep()
    with pytest.raises(BoardLinkError, match="only after the operator's reset"):
        link.cycle(BoardCommand(True, 5.0, 5.0))
    link.cycle(DISABLED)
    fbs = [link.cycle(BoardCommand(True, 5.0, 5.0)) for _ in range(60)]
    assert "enabled" in fbs[-1].status and fbs[-1].speed1_deg_s > 2.0
    assert link.session.counts["frames"] == 61 and link.session.counts["lost_replies"] == 0
    assert link.session.stale_cycles == 0  # in lockstep every feedback answers the last cycle


def test_an_estop_latches_and_the_next_enable_clears_it_first() -> None:
    link = Lockstep()
    link.cycle(DISABLED)
    for _ in range(10):
        link.cycle(BoardCommand(True, 5.0, 5.0))
    stopped = [link.cycle(BoardCommand(False, 0.0, 0.0, estop=True)) for _ in range(3)][-1]
    link.cycle(DISABLED)
    again = [link.cycle(BoardCommand(True, 5.0, 5.0)) for _ in range(20)][-1]
    assert "estop" in stopped.status
    assert "estop" not in again.status and "enabled" in again.status


def test_silence_is_a_lost_link_after_the_timeout_and_its_replies_count_as_lost() -> None:
    link = Lockstep()
    link.cycle(DISABLED)
    link.deliver = False
    with pytest.raises(LinkSilent, match="no reply from the board for 250 ms"):
        for _ in range(60):
            link.cycle(DISABLED)
    # 250 ms of silence is 50 cycles; the requests older than 100 ms (30) count as lost
    assert 29 <= link.session.counts["lost_replies"] <= 32
    assert link.session.counts["link_losses"] == 1


def test_a_speed_beyond_the_board_s_limit_disables_the_motors_and_raises() -> None:
    link = Lockstep()
    link.cycle(DISABLED)
    for _ in range(10):
        link.cycle(BoardCommand(True, 5.0, 5.0))
    with pytest.raises(BoardLinkError, match=r"speed2_ref_deg_s = nan refused"):
        link.cycle(BoardCommand(True, 5.0, float("nan")))
    fb = [link.cycle(DISABLED) for _ in range(3)][-1]
    assert "enabled" not in fb.status

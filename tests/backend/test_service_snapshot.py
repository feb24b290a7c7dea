"""What other components add to the state snapshot through SnapshotCache.register, on the real
console wiring (the motion process not started: the snapshot is built from the idle mirror)."""

from __future__ import annotations

from backend.app import build_console
from backend.services.snapshot import SnapshotContext, SnapshotPart
from backend.services.state import RecordingPublic, UnwindPublic
from backend.settings import load_settings
from pedestal_core.modes import Mode

UNWIND = UnwindPublic(source="rotctld", from_azimuth_deg=170.0, to_azimuth_deg=-170.0,
                      turn_deg=-340.0, short_way_deg=20.0, rate_deg_s=10.0,
                      expected_duration_s=34.0, elapsed_s=0.0, remaining_s=34.0)  # fmt: skip


class Contributor:
    def __init__(self, part: SnapshotPart) -> None:
        self.part = part
        self.contexts: list[SnapshotContext] = []

    def snapshot_part(self, context: SnapshotContext) -> SnapshotPart:
        self.contexts.append(context)
        return self.part


def test_registered_parts_appear_in_the_next_snapshot_and_go_when_unregistered():
    snapshots = build_console(load_settings({}, env={})).commands.snapshots
    before = snapshots.state()
    assert before.unwind is None and before.recording is None and before.faults == []

    first = Contributor(SnapshotPart(faults=("disk full",), unwind=UNWIND))
    second = Contributor(SnapshotPart(faults=("second",), recording=RecordingPublic(session_id=7)))
    remove_first = snapshots.register(first)
    remove_second = snapshots.register(second)
    state = snapshots.state()  # no tick since: registering alone forces the rebuild
    assert state.faults == ["disk full", "second"]
    assert state.unwind == UNWIND
    assert state.recording == RecordingPublic(session_id=7)
    assert first.contexts[-1] == SnapshotContext(t_s=0.0, mode=Mode.IDLE, goal=None)

    remove_first()
    remove_first()  # twice is harmless
    state = snapshots.state()
    assert state.faults == ["second"] and state.unwind is None
    remove_second()
    assert snapshots.state().faults == [] and snapshots.state().recording is None


def test_the_first_contributor_giving_a_field_wins():
    snapshots = build_console(load_settings({}, env={})).commands.snapshots
    other = UNWIND.model_copy(update={"turn_deg": 340.0})
    snapshots.register(Contributor(SnapshotPart()))
    snapshots.register(Contributor(SnapshotPart(unwind=UNWIND)))
    snapshots.register(Contributor(SnapshotPart(unwind=other)))
    assert snapshots.state().unwind == UNWIND

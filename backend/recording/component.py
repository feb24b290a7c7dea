"""The recorder as a lifespan component of the service (``backend/app.py`` COMPONENTS).

Builds the :class:`~backend.recording.recorder.Recorder` from the settings (``data_dir``,
``recording_*``), attaches it to the control loop's ticks, reports the open session in the
state (``recording.session_id``) and recording problems in the state's ``faults``, and closes
the open session at shutdown. A data directory that cannot be written never stops the start:
the recorder reports it and the control loop runs on.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from dataclasses import dataclass
from typing import Any

from backend.console import Console
from backend.recording.recorder import Recorder
from backend.recording.retention import RetentionPolicy
from backend.services.snapshot import SnapshotContext, SnapshotPart
from backend.services.state import RecordingPublic


def _trajectory_info(console: Console):
    def info(trajectory_id: str) -> Any:
        item = console.commands.trajectories.get(trajectory_id)
        if item is None:
            return {"id": trajectory_id}
        return item.info.model_dump(
            mode="json", exclude={"preview", "status", "elapsed_s", "progress"}
        )

    return info


@dataclass(frozen=True)
class RecorderPart:
    """The recorder's part of the state snapshot: the session being recorded and the
    recorder's problems (a read-only or full data directory), which do not stop the loop."""

    recorder: Recorder

    def snapshot_part(self, context: SnapshotContext) -> SnapshotPart:
        session = self.recorder.active_session_id()
        return SnapshotPart(
            faults=tuple(self.recorder.faults()),
            recording=RecordingPublic(session_id=session) if session is not None else None,
        )


@asynccontextmanager
async def run_recorder(console: Console) -> AsyncIterator[Recorder]:
    s = console.settings
    recorder = Recorder(
        loop=console.control_loop,
        data_dir=s.data_dir,
        geometry=console.geometry,
        controller_config=console.commands.get_controller,
        trajectory_info=_trajectory_info(console),
        decimation=s.recording_decimation,
        commit_interval_s=s.recording_commit_interval_s,
        retention=RetentionPolicy(
            max_age_days=s.recording_max_age_days, max_total_mb=s.recording_max_total_mb
        ),
    )
    await recorder.start()
    unregister = console.commands.snapshots.register(RecorderPart(recorder))
    try:
        yield recorder
    finally:
        unregister()
        await recorder.stop()

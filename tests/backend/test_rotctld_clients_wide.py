"""The client replays of test_rotctld_clients.py under the overlapping -270..270 envelope,
where no crossing forces an unwind (a file of its own, so that the suite's workers replay the
two envelopes at the same time)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.backend.conftest import RunningConsole
from tests.backend.test_rotctld_clients import (  # noqa: F401 (collected here, on this pedestal)
    open_pedestal,
    test_a_client_follows_a_pass_across_north_and_south,
)


@pytest.fixture(scope="module")
def pedestal(tmp_path_factory) -> Iterator[tuple[str, RunningConsole, int]]:
    yield from open_pedestal("-270..270", tmp_path_factory)

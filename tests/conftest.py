"""The order in which the suite's workers take its files.

With ``--dist loadfile`` (pyproject.toml) a file stays on one worker, so that its
module-scoped server starts once, and a free worker takes the next file in the queue. The
wall time is then bounded by the file that starts last plus its length: the files that take
longest are queued first and the many short ones fill in behind them, so that the four
workers finish together (longest first). xdist's own order, by the number of tests in a file
(``--no-loadscope-reorder`` turns it off), queued the two-test client replays last, when they
alone kept the run going for minutes.

:data:`LONGEST_FIRST` is measured (``pytest --durations=0``, summed per file), not
asserted: a file that is missing from it or out of place only makes the run less even.
Order only, never which tests run: every worker sorts the same collection the same way.
"""

from __future__ import annotations

import pytest

LONGEST_FIRST: tuple[str, ...] = (
    # real-time waits (browsers, replays against the 200 Hz loop) and CPU-bound subprocesses,
    # longest first as measured on the 2-core machine (``make test`` runs the browser files
    # on their own, after the rest: they keep this order among themselves)
    "tests/frontend/test_view3d.py",
    "tests/cli/test_tune_cli.py",
    "tests/cli/test_paper_cli.py",
    "tests/cli/test_track_cli.py",
    "tests/frontend/test_operator_session.py",
    "tests/backend/test_console_over_serial.py",
    "tests/cli/test_calibrate_cli.py",
    "tests/docs/test_readme_examples.py",
    "tests/cli/test_fuzzy_cli.py",
    "tests/backend/test_serial_board.py",
    "tests/frontend/test_dashboard.py",
    "tests/backend/test_rotctld_clients.py",
    "tests/backend/test_rotctld_clients_satnogs.py",
    "tests/backend/test_rotctld_clients_wide.py",
    "tests/backend/test_rotctld_clients_north.py",
    "tests/backend/test_rotctld_clients_wide_north.py",
    "tests/core/test_fuzzy.py",
    "tests/cli/test_simulate_cli.py",
    "tests/core/test_simulate.py",
    "tests/backend/test_track_live.py",
    "tests/backend/test_board_emulator.py",
    "tests/backend/test_rotctld_server.py",
    "tests/frontend/test_unwind_note.py",
    "tests/backend/test_doors.py",
    "tests/core/test_control.py",
    "tests/backend/test_hostile_inputs.py",
    "tests/backend/test_recording_crash.py",
    "tests/frontend/test_passes.py",
    "tests/backend/test_track_api.py",
    "tests/backend/test_api_schemathesis.py",
    "tests/cli/test_sessions_cli.py",
    "tests/frontend/test_phone.py",
    # last of the browser files, so that the two with software WebGL (1-1.5 cores each at
    # rest) do not run together: at three browser files at a time, this one's fields did not
    # answer a fill within 30 s beside test_view3d.py
    "tests/backend/test_viewer_browser.py",
)


@pytest.hookimpl(tryfirst=True, specname="pytest_collection_modifyitems")
def pytest_collection_modifyitems_mark_browser(items: list[pytest.Item]) -> None:
    """Every test that drives a real chromium (the ``browser`` fixtures) is marked
    ``browser``, before ``-m`` deselects by mark: ``make test`` runs them after the rest, two
    at a time (see the Makefile)."""
    for item in items:
        if "browser" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.browser)


@pytest.hookimpl(trylast=True)  # after pytest has grouped the items by their fixtures
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    rank = {path: i for i, path in enumerate(LONGEST_FIRST)}
    first: dict[str, int] = {}
    for i, item in enumerate(items):
        first.setdefault(item.nodeid.split("::", 1)[0], i)

    def key(item: pytest.Item) -> tuple[int, int]:
        path = item.nodeid.split("::", 1)[0]
        return rank.get(path, len(rank)), first[path]

    items.sort(key=key)  # stable: a file's tests keep their order, and stay together

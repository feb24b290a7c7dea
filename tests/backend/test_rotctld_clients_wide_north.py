"""The client replays of test_rotctld_clients.py under the overlapping -270..270
envelope, across north."""

from tests.backend.test_rotctld_clients import (  # noqa: F401 (collected here, on this pedestal)
    replay_fixtures,
    test_a_client_follows_a_pass_across_north_and_south,
)

pedestal, crossing = replay_fixtures("-270..270", "north")

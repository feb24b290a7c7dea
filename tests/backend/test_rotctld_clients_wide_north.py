"""The client replays of test_rotctld_clients.py under the overlapping -270..270
envelope, across north."""

from tests.backend.test_rotctld_clients import replay_tests

pedestal, crossing, test_a_client_follows_a_pass_across_north_and_south = replay_tests(
    "-270..270", "north")

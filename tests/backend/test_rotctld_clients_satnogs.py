"""The client replays of test_rotctld_clients.py under the default -180..180
envelope, across south (the forced unwind), for the SatNOGS client."""

from tests.backend.test_rotctld_clients import replay_tests

pedestal, crossing, test_a_client_follows_a_pass_across_north_and_south = replay_tests(
    "-180..180", "south", ("satnogs",))

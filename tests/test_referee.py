"""Game-controller referee messages (encoded with the project's .proto) to game state, keeper and side."""

from __future__ import annotations

import pytest

from team_planner import protocol
from world_model import ssl
from world_model.referee import RefereeError, decode_referee, game_state_of


def referee(command: str, blue_keeper=1, yellow_keeper=2, blue_positive=None, designated=None, counter=7) -> bytes:
    r = ssl.Referee(packet_timestamp=1_700_000_000_000_000, command=ssl.Referee.Command.Value(command),
                    command_counter=counter)  # fmt: skip
    r.blue.goalkeeper, r.yellow.goalkeeper = blue_keeper, yellow_keeper
    if blue_positive is not None:
        r.blue_team_on_positive_half = blue_positive
    if designated is not None:
        r.designated_position.x, r.designated_position.y = designated
    return r.SerializeToString()


@pytest.mark.parametrize(
    "command, state",
    [("HALT", "HALT"), ("STOP", "STOP"), ("NORMAL_START", "RUNNING"), ("FORCE_START", "RUNNING"),
     ("PREPARE_KICKOFF_BLUE", "STOP"), ("PREPARE_PENALTY_YELLOW", "STOP"), ("DIRECT_FREE_YELLOW", "RUNNING"),
     ("INDIRECT_FREE_BLUE", "RUNNING"), ("TIMEOUT_BLUE", "STOP"), ("GOAL_YELLOW", "STOP"),
     ("BALL_PLACEMENT_BLUE", "STOP")],
)  # fmt: skip
def test_every_command_maps_onto_a_wire_game_state(command, state):
    got = decode_referee(referee(command), "blue")
    assert got.command == command and got.game_state == state and state in protocol.GAME_STATES
    assert game_state_of(command) == state


def test_the_keeper_and_side_are_read_for_our_colour():
    blue = decode_referee(referee("STOP", blue_keeper=3, yellow_keeper=9, blue_positive=True), "blue")
    yellow = decode_referee(referee("STOP", blue_keeper=3, yellow_keeper=9, blue_positive=True), "yellow")
    assert (blue.keeper_id, blue.our_side) == (3, "positive")
    assert (yellow.keeper_id, yellow.our_side) == (9, "negative")
    assert decode_referee(referee("STOP"), "blue").our_side is None, "not said: left as it is"
    assert blue.command_counter == 7 and blue.packet_time_s == pytest.approx(1.7e9)


def test_the_designated_position_is_in_metres_in_the_planners_frame():
    ours_negative = decode_referee(referee("BALL_PLACEMENT_BLUE", blue_positive=False, designated=(1500, -300)), "blue")
    ours_positive = decode_referee(referee("BALL_PLACEMENT_BLUE", blue_positive=True, designated=(1500, -300)), "blue")
    assert ours_negative.designated_m == pytest.approx(1.5 - 0.3j)
    assert ours_positive.designated_m == pytest.approx(-1.5 + 0.3j)


@pytest.mark.parametrize(
    "payload, why",
    [(b"\x01\x02garbage", "not a Referee"), (referee("STOP")[:-4], "not a Referee"), (b"", "not a Referee"),
     (referee("STOP", designated=(float("nan"), 0)), "not finite"), (b"\x00" * 70_000, "at most")],
)  # fmt: skip
def test_a_bad_referee_datagram_is_rejected_with_why(payload, why):
    with pytest.raises(RefereeError, match=why):
        decode_referee(payload, "blue")

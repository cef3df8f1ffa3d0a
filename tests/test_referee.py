"""Game-controller referee messages (encoded with the project's .proto) to game state, keeper and side."""

from __future__ import annotations

import pytest

from team_planner.planning import protocol
from team_planner.world_model import ssl
from team_planner.world_model.referee import Game, RefereeError, ball_in_play, decode_referee, next_game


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
    "command, state, team",
    [("HALT", "HALT", None), ("STOP", "STOP", None), ("NORMAL_START", "RUNNING", None),
     ("FORCE_START", "RUNNING", None), ("PREPARE_KICKOFF_BLUE", "PREPARE_KICKOFF", "ours"),
     ("PREPARE_PENALTY_YELLOW", "PREPARE_PENALTY", "theirs"), ("DIRECT_FREE_YELLOW", "FREE_KICK", "theirs"),
     ("INDIRECT_FREE_BLUE", "FREE_KICK", "ours"), ("TIMEOUT_BLUE", "TIMEOUT", "ours"), ("GOAL_YELLOW", "STOP", None),
     ("BALL_PLACEMENT_YELLOW", "BALL_PLACEMENT", "theirs")],
)  # fmt: skip
def test_every_command_leads_to_a_wire_game_state_and_whose_it_is(command, state, team):
    got = decode_referee(referee(command, designated=(1000, 500)), "blue")
    assert got.command == command
    game = next_game(Game(), got, 0j)
    assert (game.state, game.team) == (state, team) and state in protocol.GAME_STATES
    assert protocol.game_problem(game.state, game.team, game.designated_m) is None, "the wire takes it"
    yellow = next_game(Game(), decode_referee(referee(command, designated=(1000, 500)), "yellow"), 0j)
    assert yellow.team == {"ours": "theirs", "theirs": "ours", None: None}[team], "read for our colour"


def test_normal_start_starts_what_was_prepared_and_the_ball_ends_it():
    prepared = next_game(Game(), decode_referee(referee("PREPARE_KICKOFF_BLUE", counter=1), "blue"), 0j)
    kickoff = next_game(prepared, decode_referee(referee("NORMAL_START", counter=2), "blue"), 0.01j)
    assert (kickoff.state, kickoff.team, kickoff.ball_m) == ("KICKOFF", "ours", 0.01j)
    assert next_game(kickoff, decode_referee(referee("NORMAL_START", counter=2), "blue"), 1j) is kickoff, "a repeat"
    assert ball_in_play(kickoff, 0.01j + 0.04) is kickoff, "moved less than 0.05 m: not yet in play"
    running = ball_in_play(kickoff, 0.01j + 0.06)
    assert (running.state, running.team) == ("RUNNING", None)
    penalty = next_game(Game("PREPARE_PENALTY", "theirs"), decode_referee(referee("NORMAL_START", counter=3), "blue"),
                        None)  # fmt: skip
    assert (penalty.state, penalty.ball_m) == ("PENALTY", None)
    assert ball_in_play(penalty, 2 + 0j) is penalty, "a penalty goes on while the kicker dribbles the ball"
    seen = ball_in_play(next_game(prepared, decode_referee(referee("NORMAL_START", counter=3), "blue"), None), 0.2)
    assert seen.ball_m == 0.2, "the ball unseen at the start: from where it is first seen"
    free = next_game(Game(), decode_referee(referee("DIRECT_FREE_BLUE", counter=4), "blue"), 1 + 1j)
    assert ball_in_play(free, 1.1 + 1j).state == "RUNNING"
    after_stop = next_game(Game("STOP"), decode_referee(referee("NORMAL_START", counter=5), "blue"), 0j)
    assert (after_stop.state, after_stop.team) == ("RUNNING", None)


def test_a_ball_placement_without_a_position_is_a_stop():
    game = next_game(Game(), decode_referee(referee("BALL_PLACEMENT_BLUE"), "blue"), 0j)
    assert (game.state, game.team, game.designated_m) == ("STOP", None, None)
    placed = next_game(Game(), decode_referee(referee("BALL_PLACEMENT_BLUE", designated=(-500, 250)), "blue"), 0j)
    assert (placed.state, placed.team, placed.designated_m) == ("BALL_PLACEMENT", "ours", pytest.approx(-0.5 + 0.25j))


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

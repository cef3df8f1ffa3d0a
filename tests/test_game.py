"""The built-in referee (world_model/game.py): goals, the ball out, restarts, and a game in the simulator."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from hypothesis import given
from hypothesis import strategies as st

from team_planner.planning.protocol import Field, caused_by_us
from team_planner.team.local import run_team
from team_planner.world_model.game import (
    NO_PROGRESS_S,
    PLACEMENT_CLEAR_M,
    PLACEMENT_INSET_M,
    PLACEMENT_S,
    PREPARE_MAX_S,
    PREPARE_S,
    SET_PIECE_S,
    STOP_S,
    Match,
    free_kick_spot,
    judge,
    penalty_mark_m,
)
from team_planner.world_model.referee import BALL_IN_PLAY_M, Game

FIELD = Field.division_a()
R_BALL = 0.0215
FAR = [complex(0, 3)]  # robots nowhere near the ball


def _at(match: Match, t_s: float, ball: complex, ours=FAR, theirs=FAR) -> Match:
    return judge(match, t_s, ball, ours, theirs, FIELD, R_BALL)


def test_a_ball_over_their_goal_line_between_the_posts_is_our_goal_and_a_kickoff_for_them_follows():
    m = _at(Match(), 1.0, complex(6.05, 0.3))
    assert (m.ours, m.theirs, m.game.state, m.call) == (1, 0, "STOP", "goal ours")
    m = _at(m, 1.0 + STOP_S - 0.01, complex(6.2, 0.3))
    assert m.game.state == "STOP" and m.place_m is None
    m = _at(m, 1.0 + STOP_S, complex(6.2, 0.3))
    assert m.place_m == 0j and (m.game.state, m.game.team) == ("PREPARE_KICKOFF", "theirs")
    apart = {"ours": [complex(-1, 3)], "theirs": [complex(1, 3)]}  # each team in its own half
    assert _at(m, 1.0 + STOP_S + PREPARE_S, 0j).game.state == "PREPARE_KICKOFF", "robots not in their halves"
    m = _at(m, 1.0 + STOP_S + PREPARE_S, 0j, **apart)
    assert (m.game.state, m.game.team) == ("KICKOFF", "theirs")
    m = _at(m, 5.5, complex(BALL_IN_PLAY_M + 0.01, 0))
    assert m.game.state == "RUNNING" and (m.ours, m.theirs) == (1, 0)


def test_a_kickoff_waits_for_the_robots_to_be_in_their_halves_at_most_prepare_max_s():
    m = Match(game=Game("PREPARE_KICKOFF", "ours"), since_s=0.0)
    across = [complex(0.05, 1.0)]  # one of ours over the halfway line
    assert _at(m, PREPARE_S + 1.0, 0j, ours=across, theirs=[complex(2, 0)]).game.state == "PREPARE_KICKOFF"
    assert _at(m, PREPARE_MAX_S, 0j, ours=across, theirs=[complex(2, 0)]).game.state == "KICKOFF"


def test_a_ball_over_our_goal_line_scores_for_them():
    m = _at(Match(), 0.0, complex(-6.03, -0.8))
    assert (m.ours, m.theirs, m.restart.team) == (0, 1, "ours")


def test_a_ball_at_the_line_but_not_wholly_over_it_is_in_play():
    m = _at(Match(), 0.0, complex(6.0 + R_BALL * 0.9, 0.0))
    assert m.game.state == "RUNNING" and m.ours == 0
    m = _at(Match(), 0.0, complex(1.0, 4.5 + R_BALL * 0.9))
    assert m.game.state == "RUNNING"


def test_out_over_the_touch_line_gives_the_other_team_a_free_kick_inside_the_line():
    touched = _at(Match(), 0.0, complex(2.0, 4.0), ours=[complex(2.0, 4.0 - 0.09 - R_BALL)])
    assert touched.touch == "ours"
    m = _at(touched, 0.5, complex(2.5, 4.53))
    assert m.game.state == "STOP" and m.restart == Game("FREE_KICK", "theirs")
    m = _at(m, 0.5 + STOP_S, complex(2.5, 4.6))
    assert m.place_m == complex(2.5, 4.3) and (m.game.state, m.game.team) == ("FREE_KICK", "theirs")


def test_out_over_the_goal_line_beside_the_posts_is_a_free_kick_from_the_corner():
    touched = _at(Match(), 0.0, complex(5.0, -3.0), theirs=[complex(5.0, -3.0 + 0.1)])
    m = _at(touched, 0.2, complex(6.05, -3.5))
    assert m.restart == Game("FREE_KICK", "ours") and m.restart_m == complex(5.0, -4.3)


def test_a_free_kick_not_taken_is_forced_and_a_taken_one_runs():
    kick = Match(game=Game("FREE_KICK", "ours", None, complex(1, 1)), since_s=0.0)
    assert _at(kick, SET_PIECE_S - 0.01, complex(1, 1)).game.state == "FREE_KICK"
    forced = _at(kick, SET_PIECE_S, complex(1, 1))
    assert (forced.game.state, forced.call) == ("RUNNING", "FORCE_START")
    assert _at(kick, 1.0, complex(1 + BALL_IN_PLAY_M, 1)).game.state == "RUNNING"


def test_a_penalty_starts_once_the_others_stand_behind_the_ball_and_goes_on_while_the_kicker_dribbles():
    mark = penalty_mark_m(FIELD, "ours")
    assert mark == complex(-2.0, 0.0), "the game controller's 8 m from their goal line on Division A"
    assert penalty_mark_m(Field(9.0, 6.0, 1.0, 2.0, 1.0, 0.09), "theirs") == complex(1.5, 0.0), "Division B: 6 m"
    m = Match(game=Game("PREPARE_PENALTY", "ours", None, mark), since_s=0.0)
    kicker, behind, keeper = mark - 0.3, mark - 1.2 + 2j, complex(5.9, 0.2)
    near = [complex(-1.5, -2.0)]  # one of theirs not 1 m behind the ball
    assert _at(m, PREPARE_S, mark, [kicker, behind], [keeper, *near]).game.state == "PREPARE_PENALTY"
    m = _at(m, PREPARE_S, mark, [kicker, behind], [keeper, mark - 1.1 - 2j])
    assert (m.game.state, m.game.team, m.call) == ("PENALTY", "ours", "PENALTY ours")
    rolling = _at(m, PREPARE_S + 3.0, mark + 2.0, [mark + 1.9], [keeper])
    assert rolling.game.state == "PENALTY", "the ball moving does not end it: the kicker may touch it again"
    scored = _at(rolling, PREPARE_S + 5.0, complex(6.05, 0.1), [complex(5.0, 0)], [keeper - 0.5j])
    assert (scored.ours, scored.game.state, scored.restart.state, scored.restart.team) == (1, "STOP", "PREPARE_KICKOFF",
                                                                                           "theirs")  # fmt: skip
    saved = _at(rolling, PREPARE_S + 4.0, complex(5.8, 0.2), [complex(4.0, 0)], [keeper])
    assert (saved.game.state, saved.restart.state, saved.restart.team) == ("STOP", "FREE_KICK", "theirs"), saved.call
    late = _at(rolling, PREPARE_S + SET_PIECE_S, complex(3.0, 0.1), [complex(2.0, 0)], [keeper])
    assert (late.game.state, late.restart.team, late.restart_m) == ("STOP", "theirs", complex(3.0, 0.1)), late.call


def test_a_ball_lying_ten_seconds_in_their_area_is_placed_out_of_it_and_forced_into_play():
    """No progress (the game controller's): our field players may not enter their area, their
    keeper never plays the ball there; after NO_PROGRESS_S the referee stops the game, places the
    ball out of the area and calls FORCE_START. A ball that moves keeps the clock from running."""
    lying = complex(4.7, 0.84)
    m = _at(Match(), 0.0, lying)
    m = _at(m, NO_PROGRESS_S - 0.1, lying + 0.03)
    assert m.game.state == "RUNNING", "not yet"
    rolled = _at(_at(m, 5.0, lying + 0.3), NO_PROGRESS_S + 1.0, lying + 0.3)
    assert rolled.game.state == "RUNNING", "it moved at 5 s: the clock started again"
    m = _at(m, NO_PROGRESS_S, lying)
    assert (m.game.state, m.call) == ("STOP", "no progress: FORCE_START")
    m = _at(m, NO_PROGRESS_S + STOP_S, lying)
    assert (m.game.state, m.call) == ("RUNNING", "FORCE_START")
    front = FIELD.length_m / 2 - FIELD.defense_depth_m - PLACEMENT_INSET_M
    assert m.place_m == complex(front, lying.imag), "out of the area by its front, 0.15 m clear"


def test_a_stop_without_a_restart_stays_a_stop():
    m = Match(game=Game("STOP"))
    assert _at(m, 100.0, complex(9, 9)).game.state == "STOP"


@given(st.floats(-8, 8), st.floats(-6, 6), st.booleans())
def test_every_free_kick_spot_is_inside_the_field_off_the_lines(x, y, goal_line):
    spot = free_kick_spot(complex(x, y), FIELD, goal_line)
    assert abs(spot.real) <= FIELD.length_m / 2 - 0.2 + 1e-9 and abs(spot.imag) <= FIELD.width_m / 2 - 0.2 + 1e-9
    if goal_line or abs(y) > FIELD.width_m / 2:
        assert (spot.imag > 0) == (y >= 0)  # on the side it left
    else:  # still in the field (a penalty over): where it lies, off the lines
        assert abs(spot.imag - y) <= max(abs(y) - (FIELD.width_m / 2 - 0.2), 0.0) + 1e-9


def test_a_game_in_the_simulator_restarts_after_every_stoppage_without_a_foul():
    """Seeded `play` with the built-in referee: the opponents kick the ball out, the referee
    places it, every restart is called and play resumes; the team fouls nothing."""
    matches, events = [], []
    run_team(6, 6, 3, 60.0, 40.0, "play", matches=matches, events=events)
    calls = [m.call for m in matches if m.call]
    assert any(c.startswith("ball out") or c.startswith("goal") for c in calls), calls
    stops = [k for k, m in enumerate(matches) if m.call.startswith(("ball out", "goal"))]
    for k in stops[:-1]:  # each stoppage is followed by a restart and then play
        later = [m.game.state for m in matches[k : k + 60 * int(STOP_S + PREPARE_S + SET_PIECE_S + 1)]]
        assert "RUNNING" in later[1:], calls
    placed = [m.place_m for m in matches if m.place_m is not None]
    assert placed and all(abs(z.real) < 6 and abs(z.imag) < 4.5 for z in placed)
    assert [e for e in events if caused_by_us(e)] == []


def test_sim_game_over_zenoh_shows_the_referees_calls_and_the_score():
    """The real processes: `sim --game` publishes the referee's calls as events, the progress line
    carries the game state and the score, the summary the score and the calls."""
    command = [sys.executable, "-m", "team_planner", "sim", "--game", "--json", "--prefix", f"g{os.getpid()}",
               "--duration", "10", "--speed", "2", "--seed", "0"]  # fmt: skip
    run = subprocess.run(command, capture_output=True, text=True, timeout=240, check=False)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    s = json.loads(run.stdout.splitlines()[-1])
    assert s["ok"] and set(s["score"]) == {"ours", "theirs"}, s
    assert any("ball out" in c or "scored" in c for c in s["referee_calls"]), s["referee_calls"]
    assert any(c.endswith(("FREE_KICK ours", "FREE_KICK theirs", "KICKOFF ours", "KICKOFF theirs"))
               for c in s["referee_calls"]), s["referee_calls"]  # fmt: skip
    assert "score: ours" in run.stdout.splitlines()[-2]
    progress = [line for line in run.stdout.splitlines() if line.startswith("t=")]
    assert progress and all(", score " in line for line in progress)


def test_sim_game_refuses_the_ssl_path_with_a_reason():
    command = [sys.executable, "-m", "team_planner", "sim", "--game", "--via", "ssl", "--duration", "1"]
    run = subprocess.run(command, capture_output=True, text=True, timeout=60, check=False)
    assert run.returncode == 2 and "--game" in run.stderr


def _our_placement(ball_out: complex) -> Match:
    """The match just after the referee called our placement for a ball that left at ``ball_out``
    (their robot touched it last)."""
    m = _at(Match(touch="theirs"), 1.0, ball_out)
    assert m.call == "ball out: FREE_KICK ours"
    return _at(m, 1.0 + STOP_S, ball_out)


def test_our_free_kick_is_placed_by_our_team_and_called_once_the_ball_lies_on_the_spot():
    m = _our_placement(complex(2.0, 4.6))
    spot = free_kick_spot(complex(2.0, 4.6), FIELD, False)
    assert (m.game.state, m.game.team, m.game.designated_m, m.call) == ("BALL_PLACEMENT", "ours", spot,
                                                                       "BALL_PLACEMENT ours")  # fmt: skip
    assert m.place_m == complex(2.0, FIELD.width_m / 2 - PLACEMENT_INSET_M), "put back inside, where robots go"
    on_spot = spot + 0.1
    touching = FIELD.robot_radius_m + R_BALL
    close = _at(m, 5.0, on_spot, ours=[on_spot - touching - PLACEMENT_CLEAR_M + 0.01])
    assert close.game.state == "BALL_PLACEMENT", "our placer still too near the ball"
    rolling = judge(m, 5.0, on_spot, FAR, FAR, FIELD, R_BALL, 0.5 + 0j)
    assert rolling.game.state == "BALL_PLACEMENT", "the ball still rolling"
    done = _at(m, 5.0, on_spot, ours=[on_spot - touching - PLACEMENT_CLEAR_M - 0.01])
    assert (done.game.state, done.game.team, done.game.ball_m, done.call) == ("FREE_KICK", "ours", on_spot,
                                                                             "FREE_KICK ours")  # fmt: skip


def test_a_placement_not_done_in_time_hands_the_free_kick_to_them():
    m = _our_placement(complex(-2.0, -4.6))
    t0 = m.since_s
    assert _at(m, t0 + PLACEMENT_S - 0.01, complex(-1.0, -4.35)).game.state == "BALL_PLACEMENT"
    failed = _at(m, t0 + PLACEMENT_S, complex(-1.0, -4.35))
    assert (failed.game.state, failed.game.team, failed.place_m) == ("FREE_KICK", "theirs", m.game.designated_m)


def test_a_ball_out_by_their_goal_is_put_back_outside_their_defense_area():
    m = _our_placement(complex(6.1, 1.2))  # over their goal line beside the posts, in their area
    front = FIELD.length_m / 2 - FIELD.defense_depth_m - PLACEMENT_INSET_M
    assert m.place_m is not None and (m.place_m.real <= front + 1e-9 or abs(m.place_m.imag) >= 1.8)

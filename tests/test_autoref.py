"""The game states' rules as an autoref checks them (team_planner.world_model.autoref), the opponents that obey
them (team_planner.world_model.sim) and bench fouls' count of them."""

from __future__ import annotations

import numpy as np
import pytest

from team_planner.benchmarks.fouls import fouls_of
from team_planner.planning.protocol import Ball, Field, Point, Robot, WorldState
from team_planner.world_model.autoref import GRACE_S, PLACEMENT_HOLD_S, Autoref, breaches
from team_planner.world_model.scenarios import make_sim

FIELD = Field.division_a()
R = FIELD.robot_radius_m


def world(robots, state="STOP", team=None, ball=0j, t=3.0, designated=None):
    """A frame of ours: ``robots`` as (id, z, velocity) with complex m and m/s."""
    ours = tuple(Robot(i, z.real, z.imag, 0.0, v.real, v.imag, 0.0) for i, z, v in robots)
    point = None if designated is None else Point(designated.real, designated.imag)
    return WorldState(1, t, 0.0, "blue", FIELD, Ball(ball.real, ball.imag, 0.0, 0.0), ours, (), state, 0, team, point)


def kinds(w):
    return sorted({kind for kind, _, _ in breaches(w)})


def test_stop_speed_and_ball_distance():
    assert kinds(world([(1, 2 + 0j, 1.5 + 0j)])) == []
    assert kinds(world([(1, 2 + 0j, 1.7 + 0j)])) == ["too_fast_in_stop"]
    assert kinds(world([(1, complex(0.5 + R - 0.01, 0), 0j)])) == ["too_close_to_ball"]
    assert kinds(world([(1, complex(0.5 + R + 0.01, 0), 0j)])) == []
    assert kinds(world([(1, complex(0.5, 0), 1.7 + 0j)], state="RUNNING")) == []  # running: no such rule


def test_their_set_pieces_keep_ours_off_the_ball_but_not_our_own():
    near = [(1, complex(0.3, 0), 0j)]
    assert kinds(world(near, "FREE_KICK", "theirs")) == ["too_close_to_ball"]
    assert kinds(world(near, "FREE_KICK", "ours")) == []
    assert kinds(world([(1, 2 + 0j, 2.5 + 0j)], "FREE_KICK", "theirs")) == []  # no speed limit there


def test_their_defense_area_in_stop_and_free_kicks():
    front = FIELD.length_m / 2 - FIELD.defense_depth_m
    close, clear = complex(front - R - 0.19, 0.0), complex(front - R - 0.21, 0.0)
    assert kinds(world([(1, close, 0j)], ball=-2 + 0j)) == ["too_close_to_their_defense_area"]
    assert kinds(world([(1, clear, 0j)], ball=-2 + 0j)) == []
    assert kinds(world([(1, close, 0j)], "FREE_KICK", "ours", ball=-2 + 0j)) == ["too_close_to_their_defense_area"]
    assert kinds(world([(1, close, 0j)], "RUNNING", ball=-2 + 0j)) == []


def test_kickoff_own_half_and_out_of_the_centre_circle_but_our_kicker():
    kicker, other = (1, complex(-0.2, 0), 0j), (2, complex(-0.4, 0.3), 0j)
    assert kinds(world([kicker, (2, complex(-1.0, 2.0), 0j)], "KICKOFF", "ours")) == []
    assert kinds(world([kicker, other], "KICKOFF", "ours")) == ["kickoff_position"]
    assert kinds(world([(1, complex(-0.05, 3.0), 0j)], "KICKOFF", "theirs")) == ["kickoff_position"]
    # while the teams prepare the game controller waits for them: no foul yet
    assert kinds(world([(1, complex(-0.05, 3.0), 0j)], "PREPARE_KICKOFF", "theirs")) == []
    assert kinds(world([(1, complex(-0.55, 0), 0j)], "KICKOFF", "theirs")) == ["kickoff_position", "too_close_to_ball"]


def test_their_ball_placement_line():
    ball, to = complex(-1, 0), complex(2, 0)
    assert kinds(world([(1, complex(0.5, 0.5 + R - 0.01), 0j)], "BALL_PLACEMENT", "theirs", ball, designated=to)) == [
        "placement_interference"
    ]
    assert kinds(world([(1, complex(0.5, 0.5 + R + 0.01), 0j)], "BALL_PLACEMENT", "theirs", ball, designated=to)) == []


def test_a_breach_counts_once_after_the_grace_and_again_once_kept():
    ref, fast, slow = Autoref(), [(1, 2 + 0j, 2.0 + 0j)], [(1, 2 + 0j, 0.5 + 0j)]
    assert ref.observe(world(fast, t=0.0)) == [] and ref.observe(world(fast, t=GRACE_S - 0.01)) == []
    (began,) = ref.observe(world(fast, t=GRACE_S))
    assert began.kind == "too_fast_in_stop" and began.text().startswith("B1 drove 2.00 m/s in STOP")
    assert ref.observe(world(fast, t=GRACE_S + 0.1)) == []  # still the same breach
    assert ref.observe(world(slow, t=GRACE_S + 0.2)) == []
    assert len(ref.observe(world(fast, t=GRACE_S + 0.3))) == 1  # a new one
    assert ref.observe(world(fast, "RUNNING", t=GRACE_S + 0.4)) == []  # a new state: a new grace


@pytest.mark.parametrize("state", ["STOP", "FREE_KICK", "BALL_PLACEMENT"])
def test_opponents_keep_off_the_ball_and_kick_not_unless_running(state):
    sim = make_sim("play", 6, 6, 3)
    ball = complex(sim.ball_position_m)
    for _ in range(240 * 6):
        sim.step(1 / 240, state)
    assert abs(complex(sim.ball_position_m) - ball) < 1e-9  # nobody kicked or pushed it
    assert np.abs(sim.opponent_positions_m - ball).min() > 0.6


def test_opponents_halt_in_halt():
    sim = make_sim("play", 6, 6, 3)
    for _ in range(240):
        sim.step(1 / 240)
    for _ in range(240):
        sim.step(1 / 240, "HALT")
    assert np.abs(sim.opponent_velocities_mps).max() < 1e-6


@pytest.mark.parametrize(("state", "team"), [("STOP", None), ("FREE_KICK", "theirs"), ("BALL_PLACEMENT", "theirs")])
def test_the_team_keeps_every_game_states_rules_and_plays_meanwhile(state, team):
    """A short slice of `bench fouls --game-state ...`: no breach of the state's rules (the whole
    benchmark runs 8 seeds x 30 s), while the robots still take their places."""
    row = fouls_of("play", 21, 6, 6, 6.0, state, team)
    assert row["fouls"] == 0, row["first"]
    assert row["target_m"] < 1.0 and row["ball_m"] > 0.5 + R


def test_placement_interference_counts_after_two_seconds_in_the_tube_at_a_stretch():
    """As the league's autorefs count it: the carrier comes at a robot, which needs time to step aside."""
    ball, to = complex(-1, 0), complex(2, 0)
    inside, outside = [(1, complex(0.5, 0.2), 0j)], [(1, complex(0.5, 1.5), 0j)]

    def at(robots, t):
        return ref.observe(world(robots, "BALL_PLACEMENT", "theirs", ball, t=t, designated=to))

    ref = Autoref()
    assert at(outside, 0.0) == [] and at(inside, GRACE_S) == []
    assert at(inside, GRACE_S + PLACEMENT_HOLD_S - 0.05) == []
    assert at(outside, GRACE_S + PLACEMENT_HOLD_S) == []  # out in time: nothing
    assert at(inside, GRACE_S + PLACEMENT_HOLD_S + 0.1) == []  # in again: the clock starts over
    (began,) = at(inside, GRACE_S + 2 * PLACEMENT_HOLD_S + 0.1)
    assert began.kind == "placement_interference"

"""Ball skills of the built-in strategy (team_planner/skills.py): where a kick goes, how the
kicker stands, who receives, what the keeper does; and the closed loop of a force start."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from hypothesis import given
from hypothesis import strategies as st

from team_planner.benchmarks.game import (
    KICKOFF_RUNNING_S,
    PLACEMENT_S,
    force_start,
    kickoff,
    penalty,
    placement,
    placement_cases,
)
from team_planner.planning import coordination, skills
from team_planner.planning.protocol import Ball, Field, Opponent, Point, Robot, Shape, WorldState
from team_planner.planning.scene import assign_team

FIELD = Field.division_a()
R = FIELD.robot_radius_m


def world(ours, ball=0j, ball_v=0j, opponents=(), state="RUNNING", team=None, keeper=0):
    """A frame: ``ours`` as (id, z, heading) with complex m, opponents as complex centres."""
    robots = tuple(Robot(i, z.real, z.imag, h, 0.0, 0.0, 0.0) for i, z, h in ours)
    theirs = tuple(Opponent(k, z.real, z.imag, 0.0, 0.0, 0.0, Shape(z.real, z.imag, R, R, 0.0))
                   for k, z in enumerate(opponents))  # fmt: skip
    b = Ball(ball.real, ball.imag, ball_v.real, ball_v.imag)
    return WorldState(1, 1.0, 0.0, "blue", FIELD, b, robots, theirs, state, keeper, team)


def assignment_of(w: WorldState) -> coordination.Assignment:
    return assign_team(w)


def test_an_open_lane_is_a_shot_at_the_middle_of_their_goal():
    w = world([(0, complex(-5.5, 0), 0.0), (1, complex(2.5, 1.0), 0.0)], ball=complex(3.0, 1.0))
    aim, speed = skills.kick_aim(w, 1, complex(3.0, 1.0))
    assert aim.real == FIELD.length_m / 2 and abs(aim.imag) < 0.2 and speed == skills.SHOT_MPS


def test_a_blocked_goal_mouth_makes_it_a_pass_to_the_open_team_mate():
    wall = [complex(5.0, -1.0 + 0.2 * k) for k in range(11)]  # every shot lane shut
    mate = complex(2.0, -2.5)
    w = world([(0, complex(-5.5, 0), 0.0), (1, complex(2.5, 1.0), 0.0), (2, mate, 0.0)], ball=complex(3.0, 1.0),
              opponents=wall)  # fmt: skip
    aim, speed = skills.kick_aim(w, 1, complex(3.0, 1.0))
    assert aim == mate
    assert speed == skills.pass_speed_mps(abs(mate - complex(3.0, 1.0)))


@given(st.floats(0.0, 12.0), st.floats(0.0, 12.0))
def test_a_pass_arrives_at_the_receiving_speed_within_the_kickers_limits(d1, d2):
    v1, v2 = skills.pass_speed_mps(d1), skills.pass_speed_mps(d2)
    assert skills.PASS_MIN_MPS <= v1 <= skills.PASS_MAX_MPS
    assert (v1 <= v2) == (d1 <= d2) or v1 == v2  # farther, no slower


def test_the_kicker_lines_up_behind_the_ball_first_and_arms_the_kick_only_then():
    ball = complex(2.0, 0.0)
    from_side = world([(0, complex(-5.5, 0), 0.0), (1, complex(2.1, 0.4), 0.0)], ball=ball)  # beside it, ahead
    goal = skills.goal_for(from_side, assignment_of(from_side), 1)
    assert goal is not None and not goal.kick_mps
    assert abs(complex(goal.x_m, goal.y_m) - ball) >= skills.ROUND_M - 1e-9, "round the ball, clear of it"
    behind = ball - (R + skills.BALL_RADIUS_M + skills.PRE_KICK_M)  # aim +x, at their goal
    lined = world([(0, complex(-5.5, 0), 0.0), (1, behind, 0.0)], ball=ball)
    goal = skills.goal_for(lined, assignment_of(lined), 1)
    assert goal.kick_mps == skills.SHOT_MPS and goal.heading_rad is None
    assert abs(complex(goal.x_m, goal.y_m) - (ball - (R + skills.BALL_RADIUS_M - skills.KICK_DEPTH_M))) < 0.02


@given(st.floats(-4.3, 4.3), st.floats(-3.0, 3.0))
def test_our_kickoff_kicker_stays_in_our_half_whatever_the_team_mates(y1, y2):
    """The kicker touches the ball (at the centre spot) from our half: its kick spot, body
    included, is on our side of the halfway line, whichever team-mate it passes to."""
    ours = [
        (0, complex(-5.5, 0), 0.0),
        (1, complex(-0.3, 0), 0.0),
        (2, complex(-1.5, y1), 0.0),
        (3, complex(-2.5, y2), 0.0),
    ]
    w = world(ours, state="KICKOFF", team="ours")
    goal = skills.goal_for(w, assignment_of(w), assignment_of(w).robot_of("attacker"))
    reach = R + skills.BALL_RADIUS_M + 0.005  # where the kicker fires (the simulator's reach)
    spot = complex(goal.x_m, goal.y_m)
    along = -spot / abs(spot)
    assert (-reach * along).real + R <= 0.0


@given(st.floats(-5.9, 5.9), st.sampled_from([-1.0, 1.0]))
def test_a_ball_by_the_touch_line_is_kicked_a_way_a_robot_can_stand_behind(x, side):
    ball = complex(x, side * (FIELD.width_m / 2 - 0.2))
    w = world([(0, complex(-5.5, 0), 0.0), (1, ball - 2.0 * side * 1j, 0.0)], ball=ball)
    goal = skills.goal_for(w, assignment_of(w), 1)
    if goal is None:  # the ball by an area: no field player plays it
        return
    z = complex(goal.x_m, goal.y_m)
    assert abs(z.imag) <= FIELD.width_m / 2 - R - 0.05 + 1e-9, "the robot's spot is inside the field"


def test_the_field_player_nearest_a_rolling_balls_line_receives_it():
    ours = [(0, complex(-5.5, 0), 0.0), (1, complex(0.0, 2.0), 0.0), (2, complex(2.0, 0.4), 0.0)]
    w = world(ours, ball=complex(-1.0, 0.0), ball_v=complex(2.0, 0.0))
    asg = assignment_of(w)
    goal = skills.goal_for(w, asg, 2)
    assert goal is not None and goal.dribbler and abs(goal.y_m) < 1e-9 and goal.heading_rad is None
    assert skills.goal_for(w, asg, 1) is None  # the other one keeps its slot


xy = st.tuples(st.floats(-6.0, 6.0), st.floats(-4.5, 4.5)).map(lambda p: complex(*p))


@given(robots=st.lists(xy, min_size=1, max_size=11), ball=xy, ball_v=st.tuples(st.floats(-6, 6), st.floats(-6, 6)))
def test_a_robot_meets_the_rolling_ball_at_the_first_step_of_its_way_it_can_reach(robots, ball, ball_v):
    """Each robot's meeting is the earliest step of the ball's way (inside the field, out of the
    areas) that it reaches at RECEIVE_MPS after RECEIVE_REACT_S; none where no step is."""
    import numpy as np

    v = complex(*ball_v)
    times_s, places = skills.intercepts(np.array(robots), ball, v, FIELD)
    steps = [k * skills.RECEIVE_STEP_S for k in range(1, int(skills.RECEIVE_HORIZON_S / skills.RECEIVE_STEP_S) + 1)]
    inset = R + skills.REGION_MARGIN_M
    way = []  # the steps a robot may meet the ball at, in order
    for t, p in zip(steps, skills.ball_path(ball, v, np.array(steps)), strict=True):
        if abs(p.real) > FIELD.length_m / 2 - inset or abs(p.imag) > FIELD.width_m / 2 - inset:
            break
        if not skills._in_an_area(p, FIELD, skills.AREA_REACH_M):
            way.append((t, p))
    for z, t_met, at in zip(robots, times_s, places, strict=True):
        pace, react = skills.RECEIVE_MPS, skills.RECEIVE_REACT_S
        reach = [(t, p) for t, p in way if abs(p - z) - R - skills.BALL_RADIUS_M <= pace * max(t - react, 0)]
        if not reach:
            assert t_met == math.inf and at == ball
        else:
            assert (t_met, at) == reach[0]


@pytest.mark.parametrize("state, team", [("RUNNING", None), ("PENALTY", "theirs")])
def test_the_keeper_blocks_a_ball_rolling_at_our_goal_mouth(state, team):
    w = world([(0, complex(-5.5, 0.5), 0.0)], ball=complex(-3.0, 0.0), ball_v=complex(-2.0, -0.2), state=state,
              team=team)  # fmt: skip
    goal = skills.goal_for(w, assignment_of(w), 0)
    z = complex(goal.x_m, goal.y_m)
    assert goal.keeper_in_area and goal.dribbler
    assert abs((z - w_ball(w)) / complex(-2.0, -0.2)).imag < 1e-9, "on the ball's way"
    assert -FIELD.length_m / 2 + skills.KEEPER_LINE_M <= z.real < -FIELD.length_m / 2 + FIELD.defense_depth_m
    assert abs(z - complex(-5.5, 0.5)) < 0.8, "the point of its way nearest the keeper"


def test_the_keeper_meets_a_cross_whose_way_ends_in_our_goal_in_front_of_the_line():
    """A ball from the corner, rolling across our area into the goal mouth (their free kick by
    our goal line scored this way): blocked, though it passes the keeper's line beside the goal."""
    w = world([(0, complex(-5.8, -0.5), 0.0)], ball=complex(-5.08, -4.01), ball_v=complex(-0.8, 2.7))
    goal = skills.goal_for(w, assignment_of(w), 0)
    assert goal is not None and goal.keeper_in_area
    assert goal.x_m >= -FIELD.length_m / 2 + skills.KEEPER_LINE_M and abs(goal.y_m) < FIELD.defense_width_m / 2


def test_a_ball_going_wide_or_stopping_short_is_not_blocked():
    wide = world([(0, complex(-5.5, 0.5), 0.0)], ball=complex(-3.0, 0.0), ball_v=complex(-2.0, -1.0))
    short = world([(0, complex(-5.5, 0.5), 0.0)], ball=complex(-2.0, 0.0), ball_v=complex(-1.0, 0.0))
    assert skills._block(wide, 0, -3.0 + 0j, -2.0 - 1.0j) is None
    assert skills._block(short, 0, -2.0 + 0j, -1.0 + 0j) is None


def w_ball(w) -> complex:
    return complex(w.ball.x_m, w.ball.y_m)


def test_their_set_piece_has_no_skills_and_the_kicker_of_ours_keeps_off_until_another_touches():
    w = world([(0, complex(-5.5, 0), 0.0), (1, complex(1.0, 0), 0.0)], ball=complex(2.0, 0.0), state="FREE_KICK",
              team="theirs")  # fmt: skip
    assert skills.goal_for(w, assignment_of(w), 1) is None
    assert skills.keep_off(w, 1, 1 + 0j).avoid_ball
    touching = world([(0, complex(-5.5, 0), 0.0), (1, complex(1.0, 0), 0.0)], ball=complex(1.0 + R + 0.02, 0.0))
    assert not skills.touched_by_another(touching, 1) and skills.touched_by_another(touching, 2)


def test_a_force_start_without_opponents_scores_within_ten_seconds():
    """The closed loop, a short slice of `bench game --force-start` (20 of 20 there): two seeded
    ball positions, our team alone."""
    for seed in (400, 401):
        t = force_start(seed)
        assert t is not None and t <= 10.0, seed


def test_our_kickoff_is_in_running_within_eleven_seconds_and_its_first_pass_reaches_a_team_mate():
    """The closed loop, a short slice of `bench game --kickoff kickoff` (10 of 10 there): the
    kickoff scenario's keeper and random walkers in their half, the built-in referee."""
    for seed in (400, 401):
        r = kickoff(seed)
        assert r["running_s"] is not None and r["running_s"] <= KICKOFF_RUNNING_S and r["pass"] == "ours", r


def test_our_penalty_is_dribbled_on_and_scored_within_ten_seconds_the_others_behind_the_ball():
    """The closed loop, a short slice of `bench game --penalty` (15 of 16 on seeds 1000-1015):
    the ball on the mark 8 m from their goal, their keeper patrolling its mouth, the built-in
    referee; the kicker alone plays the ball, the others keep a metre behind it all the way."""
    for seed in (400, 401):
        r = penalty(seed)
        assert r["penalty_s"] is not None and r["scored_s"] is not None and r["scored_s"] <= 10.0, r
        assert r["behind_m"] >= 0.0 and not r["fouls"], r


def test_our_penalty_kicker_dribbles_the_ball_on_to_shooting_range_then_shoots():
    mark = complex(-2.0, 0.0)
    keeper = [complex(5.1, 0.0)]
    aim, speed = skills.kick_aim(world([(1, mark - 0.2, 0.0)], ball=mark, opponents=keeper, state="PENALTY",
                                       team="ours"), 1, mark)  # fmt: skip
    assert aim.real < FIELD.length_m / 2 - FIELD.defense_depth_m, "the dribble's ball stops short of their area"
    rolled = speed**2 / (2 * skills.BALL_DECEL_MPS2)
    assert abs(rolled - abs(aim - mark)) < 0.05, "kicked to come to rest there"
    near = complex(2.2, 0.3)
    aim, speed = skills.kick_aim(world([(1, near - 0.2, 0.0)], ball=near, opponents=keeper, state="PENALTY",
                                       team="ours"), 1, near)  # fmt: skip
    assert aim.real == FIELD.length_m / 2 and speed == skills.SHOT_MPS, "in range: a shot past the keeper"
    assert abs(aim.imag) > 0.3, "through the open side of the mouth, not at the keeper"


def placing(ours, ball, spot, opponents=()):
    """A frame of our ball placement to ``spot``."""
    return replace(world(ours, ball=ball, opponents=opponents, state="BALL_PLACEMENT", team="ours"),
                   designated_position=Point(spot.real, spot.imag))  # fmt: skip


def test_our_placer_drives_at_the_ball_with_the_dribbler_on_and_slowly_at_the_last():
    ours = [(0, complex(-5.5, 0), 0.0), (1, complex(-1.0, 0.0), 0.0), (2, complex(-3.0, 2.0), 0.0)]
    w = placing(ours, complex(2.0, 0.0), 0j)
    asg = assignment_of(w)
    placer = asg.robot_of("attacker")
    goal = skills.goal_for(w, asg, placer)
    assert goal.dribbler and not goal.kick_mps and goal.max_speed_mps is None  # far: at its pace
    assert abs(complex(goal.x_m, goal.y_m) - complex(2.0 - R - skills.BALL_RADIUS_M + skills.KICK_DEPTH_M, 0)) < 0.05
    assert all(skills.goal_for(w, asg, i) is None for i in (0, 1, 2) if i != placer)  # the others keep their slots
    near = placing([(0, complex(-5.5, 0), 0.0), (placer, complex(1.6, 0.0), 0.0)], complex(2.0, 0.0), 0j)
    assert skills.goal_for(near, assignment_of(near), placer).max_speed_mps == skills.PLACE_CONTACT_MPS


@given(st.floats(-3.0, 3.0), st.floats(-math.pi, math.pi))
def test_a_held_ball_is_carried_so_that_it_stops_on_the_spot(y, heading):
    """Holding the ball at its front, the placer's point is the spot less its front's reach along
    the way there (far), or moved along its heading alone (near the spot)."""
    spot = complex(0.5, y)
    ahead = complex(math.cos(heading), math.sin(heading))
    me = complex(-2.0, 0.5)
    ball = me + (R + skills.BALL_RADIUS_M) * ahead
    w = placing([(0, complex(-5.5, 0), 0.0), (1, me, heading)], ball, spot)
    goal = skills._place(w, 1, ball)
    z = complex(goal.x_m, goal.y_m)
    assert goal.dribbler and abs(z + (R + skills.BALL_RADIUS_M) * (spot - ball) / abs(spot - ball) - spot) < 1e-9


def test_a_placed_ball_is_let_go_and_the_placer_backs_off_it():
    spot = complex(1.0, 1.0)
    ball = spot + 0.03
    w = placing([(0, complex(-5.5, 0), 0.0), (1, ball - (R + skills.BALL_RADIUS_M), 0.0)], ball, spot)
    goal = skills._place(w, 1, ball)
    assert goal.avoid_ball and not goal.dribbler and complex(goal.x_m, goal.y_m).real < ball.real - R


def test_a_ball_in_our_defense_area_is_placed_by_the_keeper():
    ball = complex(-5.5, 0.5)
    w = placing([(0, complex(-5.7, 0), 0.0), (1, complex(-2.0, 0.5), 0.0)], ball, complex(-5.0, 4.3))
    goal = skills.goal_for(w, assignment_of(w), 0)
    assert goal is not None and goal.keeper_in_area and goal.dribbler
    assert skills.goal_for(w, assignment_of(w), 1) is None


def test_a_carry_whose_way_crosses_a_defense_area_goes_round_its_front_corner():
    ball, spot = complex(-5.85, 2.0), complex(-5.0, -4.3)
    via = skills._round_the_areas(ball, spot, FIELD)
    corner = FIELD.length_m / 2 - FIELD.defense_depth_m - skills.PLACE_CORNER_M
    assert via == complex(-corner, FIELD.defense_width_m / 2 + skills.PLACE_CORNER_M)  # the ball's side first
    on = skills._round_the_areas(via, spot, FIELD)
    assert on == complex(-corner, -(FIELD.defense_width_m / 2 + skills.PLACE_CORNER_M))  # then the target's
    assert skills._round_the_areas(on, spot, FIELD) == spot
    assert skills._round_the_areas(complex(0, 1), complex(3, -2), FIELD) == complex(3, -2)  # clear: straight


def test_our_ball_placement_closed_loop_from_a_corner_and_beside_our_goal():
    """A short slice of `bench game --placement` (20 of 20 there on held-out seeds): two cases
    placed within 20 s, the ball within 0.10 m, our robots 0.05 m clear, no contact."""
    cases = placement_cases()
    for case in (cases.index((complex(5.85, 4.35), 0j)), cases.index((complex(-5.85, -2.0), complex(5.0, 4.3)))):
        row = placement(case, 900 + case)
        assert row["seconds"] is not None and row["seconds"] <= PLACEMENT_S and row["fouls"] == 0, row

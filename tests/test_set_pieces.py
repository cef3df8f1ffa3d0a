"""Set pieces (protocol version 2's game states): what the formation, the scene and the agents make of
them, from the targets' rules (property tests over the ball) to the team playing them in the simulator."""

from __future__ import annotations

import itertools
import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from team_planner.planning import coordination, protocol
from team_planner.planning.coordination import (
    ATTACKER_STANDOFF_M,
    FIELD_MARGIN_M,
    MIN_SPACING_M,
    STOP_DISTANCE_M,
    assign,
    formation,
    keeper_slot,
)
from team_planner.planning.scene import _frame_rows
from team_planner.team.local import run_team

DIV_A = protocol.Field.division_a()
R = DIV_A.robot_radius_m
TOL_M = 1e-6
STOP_CLEAR_M = STOP_DISTANCE_M + R
balls = st.builds(complex, st.floats(-5.8, 5.8), st.floats(-4.3, 4.3))


def targets_of(ball, n, state, team, designated=None):
    keeper = keeper_slot(ball, DIV_A, state, team, designated)
    return keeper, formation(ball, n, DIV_A, state, team, designated)


def assert_spaced_and_in_field(keeper, slots):
    points = [keeper.target] + [s.target for s in slots]
    for a, b in itertools.combinations(points, 2):
        assert abs(a - b) >= MIN_SPACING_M - TOL_M, (a, b)
    for z in points:
        assert abs(z.real) <= DIV_A.length_m / 2 - FIELD_MARGIN_M + TOL_M, z
        assert abs(z.imag) <= DIV_A.width_m / 2 - FIELD_MARGIN_M + TOL_M, z


@given(
    n=st.integers(1, 10),
    team=st.sampled_from(protocol.GAME_TEAMS),
    state=st.sampled_from(["PREPARE_KICKOFF", "KICKOFF"]),
)
def test_kickoff_targets_are_in_our_half_and_out_of_the_centre_circle(n, team, state):
    keeper, slots = targets_of(0j, n, state, team)
    assert_spaced_and_in_field(keeper, slots)
    kicker = slots[0] if team == "ours" else None
    for s in slots:
        assert s.target.real <= -R + TOL_M, s  # the whole robot in our half
        if s is not kicker:
            assert abs(s.target) >= STOP_CLEAR_M - TOL_M, s
    if kicker is not None:
        assert abs(kicker.target - (-ATTACKER_STANDOFF_M + 0j)) < 1e-9, "our kicker behind the ball, facing their goal"


@given(ball=balls, n=st.integers(1, 10), team=st.sampled_from(protocol.GAME_TEAMS))
def test_penalty_targets_keep_a_metre_behind_the_ball(ball, n, team):
    keeper, slots = targets_of(ball, n, "PENALTY", team)
    assert_spaced_and_in_field(keeper, slots)
    behind = coordination.PENALTY_BEHIND_M + R
    room = ball.real + behind <= DIV_A.length_m / 2 - FIELD_MARGIN_M if team == "theirs" else (
        ball.real - behind >= -DIV_A.length_m / 2 + FIELD_MARGIN_M)  # fmt: skip
    for k, s in enumerate(slots):
        if team == "ours" and k == 0:
            clear = abs(ball.imag) < 4.0 and abs(ball.real) < 5.5 and not in_grown_areas(ball, 0.5)
            assert abs(abs(s.target - ball) - ATTACKER_STANDOFF_M) < 1e-9 or not clear, s
        elif room:  # (a ball less than a metre from a goal line leaves no such place on the field)
            assert (
                (s.target.real >= ball.real + behind) if team == "theirs" else (s.target.real <= ball.real - behind)
            ), s


def in_grown_areas(z: complex, grow_m: float) -> bool:
    front = DIV_A.length_m / 2 - DIV_A.defense_depth_m - grow_m
    return abs(z.real) > front and abs(z.imag) < DIV_A.defense_width_m / 2 + grow_m


def distance_to_segment(z: complex, a: complex, b: complex) -> float:
    t = 0.0 if abs(b - a) < 1e-9 else min(1.0, max(0.0, ((z - a) * (b - a).conjugate()).real / abs(b - a) ** 2))
    return abs(z - (a + t * (b - a)))


@given(ball=balls, to=balls, n=st.integers(1, 10))
def test_their_ball_placement_keeps_the_line_clear(ball, to, n):
    keeper, slots = targets_of(ball, n, "BALL_PLACEMENT", "theirs", to)
    assert_spaced_and_in_field(keeper, slots)
    for s in (keeper, *slots):  # the keeper too: out of its area if the line crosses its goal mouth
        assert distance_to_segment(s.target, ball, to) >= STOP_CLEAR_M - TOL_M, (s, ball, to)


@given(ball=balls, n=st.integers(1, 10))
def test_free_kicks_their_ball_is_kept_off_ours_is_played(ball, n):
    _keeper, slots = targets_of(ball, n, "FREE_KICK", "theirs")
    assert all(abs(s.target - ball) >= STOP_CLEAR_M - TOL_M for s in slots)
    ours, running = formation(ball, n, DIV_A, "FREE_KICK", "ours"), formation(ball, n, DIV_A)
    for mine, played in zip(ours, running, strict=True):  # ours: as running, but off their area by 0.2 m more
        assert mine == played or their_area_gap_m(played.target) < 0.2 + R + 0.1 - TOL_M, (mine, played)
    for slot in (*slots, *ours):  # in either free kick every field target keeps the rule's 0.2 m (and then some)
        assert their_area_gap_m(slot.target) >= 0.2 + R + 0.1 - TOL_M, slot


def their_area_gap_m(z: complex) -> float:
    """Distance from ``z`` to the other team's defense area, m (0 inside)."""
    dx = max(DIV_A.length_m / 2 - DIV_A.defense_depth_m - z.real, 0.0)
    return math.hypot(dx, max(abs(z.imag) - DIV_A.defense_width_m / 2, 0.0))


def test_an_inconsistent_game_is_a_value_error():
    for state, team, designated, words in [
        ("KICKOFF", None, None, "set piece"), ("STOP", "ours", None, "belongs to no team"),
        ("BALL_PLACEMENT", "theirs", None, "placement position"), ("PLAY", None, None, "game_state must be"),
    ]:  # fmt: skip
        try:
            formation(0j, 3, DIV_A, state, team, designated)
        except ValueError as exc:
            assert words in str(exc)
        else:
            raise AssertionError(f"{state} {team} accepted")


def test_assign_plays_the_set_piece_too():
    rng = np.random.default_rng(5)
    where = rng.uniform(-5, 5, 6) + 1j * rng.uniform(-4, 4, 6)
    a = assign(list(range(6)), where, 0j, DIV_A, 0, game_state="KICKOFF", game_team="theirs")
    assert all(s.target.real <= -R + TOL_M for s in a.slots)
    assert sorted(s.name for s in a.slots) == sorted(["keeper", *coordination.FIELD_SLOTS[:5]])


def world(state, team=None, designated=None) -> protocol.WorldState:
    from team_planner.world_model.frames import world_state
    from team_planner.world_model.referee import Game
    from team_planner.world_model.scenarios import make_sim

    return world_state(make_sim("kickoff", 3, 2, 0), 1, "blue", 0.0, game=Game(state, team, designated))


def test_the_scene_keeps_off_the_ball_when_we_must_and_off_their_placement_line():
    plain = len(_frame_rows(world("RUNNING"))[0])
    assert len(_frame_rows(world("STOP"))[0]) == plain + 1
    assert len(_frame_rows(world("KICKOFF", "theirs"))[0]) == plain + 1, "the centre circle"
    assert len(_frame_rows(world("KICKOFF", "ours"))[0]) == plain, "our kicker must reach the ball"
    rows = _frame_rows(world("BALL_PLACEMENT", "theirs", 2 + 1j))[0]
    ball = complex(*rows[plain][:2])
    lane = rows[plain + 1 :]  # discs along the line hold every point within 0.5 m of it
    assert len(lane) == len(coordination.corridor_discs(ball, 2 + 1j, 0.5))
    for t in np.linspace(0, 1, 41):
        for side in np.linspace(-1, 1, 9):
            z = ball + t * (2 + 1j - ball) + side * 0.5j * (2 + 1j - ball) / abs(2 + 1j - ball)
            inside = any(abs(z - complex(x, y)) <= a + 1e-9 for x, y, a, _, _ in lane)
            assert inside or abs(z - ball) <= 0.5 + 1e-9, z
    assert all(a == b and a <= math.hypot(0.5, 0.125) + 1e-9 for _, _, a, b, _ in lane)  # 1.5 cm beyond the band


def test_the_team_plays_their_kickoff_and_their_ball_placement_by_the_rules():
    """The simulator's kickoff layout, then 5 s: our robots in our half, out of the circle; and with
    their ball placement from the centre spot to (2, 1), all off the line."""
    _, log = run_team(robots=6, opponents=0, seed=1, seconds=5.0, game_state="PREPARE_KICKOFF", game_team="theirs")
    final = log[-1][0]
    for r in final.robots:
        assert r.x_m <= 0.0 and math.hypot(r.x_m, r.y_m) >= 0.5 + R - 0.05, r
    _sim, log = run_team(robots=6, opponents=0, seed=1, seconds=6.0, game_state="BALL_PLACEMENT", game_team="theirs",
                        designated_m=2 + 1j)  # fmt: skip
    final = log[-1][0]
    ball = complex(final.ball.x_m, final.ball.y_m)
    for r in final.robots:
        assert distance_to_segment(complex(r.x_m, r.y_m), ball, 2 + 1j) >= 0.5 + R - 0.05, r
    speeds = [math.hypot(r.vx_mps, r.vy_mps) for _, (w, _) in zip(range(10**6), log, strict=False) for r in w.robots]
    assert max(speeds) <= 1.5 + 0.1, "the STOP speed in a ball placement"


def test_the_game_options_are_checked_before_anything_starts():
    import subprocess
    import sys

    for argv, words in [
        (["sim", "--game-state", "STOP", "--game-team", "ours"], "--game-team: STOP belongs to no team"),
        (["world-model", "--game-state", "KICKOFF"], "--game-team: KICKOFF is a set piece"),
        (["world-model", "--game-state", "BALL_PLACEMENT", "--game-team", "theirs"], "--designated: BALL_PLACEMENT"),
        (["world-model", "--designated", "1,nan"], "--designated: expected finite X,Y"),
    ]:
        run = subprocess.run([sys.executable, "-m", "team_planner", *argv], capture_output=True, text=True, timeout=60)
        assert run.returncode == 2 and words in run.stderr, (argv, run.stderr)

"""Team coordination: legal formations that follow the ball, one assignment for every agent, hysteresis.

Every call of ``assign``, ``formation``, ``keeper_slot`` and ``min_cost_matching`` below is checked
against the implementation before the scipy matching (tests/coordination_reference.py): same result,
bit for bit, or the same error. Run this file as a script to time ``assign`` against it.
"""

from __future__ import annotations

import functools
import itertools
import math
import time

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from team_planner.planning import coordination, protocol
from team_planner.planning.coordination import (
    ATTACKER_STANDOFF_M,
    COST_RESOLUTION_M,
    FIELD_MARGIN_M,
    FIELD_SLOTS,
    HYSTERESIS_M,
    KEEPER,
    MIN_SPACING_M,
    ROLES,
    STOP_DISTANCE_M,
    Assignment,
    Slot,
    from_wire,
    to_wire,
)
from tests import coordination_reference as reference

PLAIN_STATES = ("RUNNING", "STOP", "HALT")  # the game states of no team, that the reference knows


def plain(result):
    """A result as plain data, comparable across the two modules' classes: slots as (name, target)."""
    if isinstance(result, coordination.Assignment | reference.Assignment):
        return result.robot_ids, tuple((s.name, s.target) for s in result.slots)
    if isinstance(result, coordination.Slot | reference.Slot):
        return result.name, result.target
    if isinstance(result, tuple) and all(isinstance(s, coordination.Slot | reference.Slot) for s in result):
        return tuple(map(plain, result))
    return result


def checked(name: str):
    """``coordination.<name>``, asserting on every call that the reference gives the same (or the same error)."""
    current, before = getattr(coordination, name), getattr(reference, name)

    @functools.wraps(current)
    def call(*args, **kwargs):
        try:
            expected = plain(before(*args, **kwargs))
        except ValueError as error:
            expected = error
        try:
            got = current(*args, **kwargs)
        except ValueError as error:
            assert isinstance(expected, ValueError) and str(error) == str(expected), (error, expected)
            raise
        assert plain(got) == expected, (name, args, kwargs)
        return got

    return call


assign, formation, keeper_slot, min_cost_matching = map(
    checked, ("assign", "formation", "keeper_slot", "min_cost_matching")
)

DIV_A = protocol.Field.division_a()
DIV_B = protocol.Field(9.0, 6.0, 1.0, 2.0, 1.0, 0.09)
FIELDS = (DIV_A, DIV_B)
TOL_M = 1e-6
JUMP_ZONE_M = 1.25  # STOP radius + spacing + margin: how near a switch point can be to its cause


def grown_area_distance(ball: complex, field: protocol.Field) -> float:
    """Distance from the ball to the nearer defense area grown by robot radius + 0.1 m (0 inside)."""
    grow = field.robot_radius_m + 0.1
    half_l, side = field.length_m / 2, field.defense_width_m / 2 + grow
    dy = max(abs(ball.imag) - side, 0.0)
    dx = max(half_l - field.defense_depth_m - grow - abs(ball.real), 0.0)
    return math.hypot(dx, dy)


def their_grown_area_distance(z: complex, field: protocol.Field) -> float:
    """Distance from ``z`` to the other team's area grown by radius + 0.1 m + the 0.2 m of STOP."""
    grow = field.robot_radius_m + 0.1 + 0.2
    dy = max(abs(z.imag) - field.defense_width_m / 2 - grow, 0.0)
    dx = max(field.length_m / 2 - field.defense_depth_m - grow - z.real, 0.0)
    return math.hypot(dx, dy)


def in_grown_area(z: complex, field: protocol.Field) -> bool:
    grow = field.robot_radius_m + 0.1
    beyond_front = abs(z.real) > field.length_m / 2 - field.defense_depth_m - grow + TOL_M
    return beyond_front and abs(z.imag) < field.defense_width_m / 2 + grow - TOL_M


def assert_legal(ball: complex, field: protocol.Field, game_state: str, keeper: Slot, slots: tuple[Slot, ...]):
    half_l, half_w = field.length_m / 2, field.width_m / 2
    targets = [keeper.target] + [s.target for s in slots]
    for z in targets:
        assert abs(z.real) <= half_l - FIELD_MARGIN_M + TOL_M and abs(z.imag) <= half_w - FIELD_MARGIN_M + TOL_M, z
    assert -half_l <= keeper.target.real <= -half_l + field.defense_depth_m, keeper
    assert abs(keeper.target.imag) <= field.defense_width_m / 2, keeper
    for s in slots:
        assert not in_grown_area(s.target, field), s
    for a, b in itertools.combinations(targets, 2):
        assert abs(a - b) >= MIN_SPACING_M - TOL_M, (a, b)
    if game_state == "RUNNING":
        assert all(abs(s.target - ball) >= ATTACKER_STANDOFF_M - TOL_M for s in slots)
    else:
        assert all(abs(z - ball) >= STOP_DISTANCE_M + field.robot_radius_m - TOL_M for z in targets)


def scene(rng: np.random.Generator, n: int, field: protocol.Field = DIV_A) -> tuple[list[int], np.ndarray, complex]:
    """``n`` robots with shuffled ids from 0..15 at random places, and a ball."""
    ids = [int(i) for i in rng.permutation(16)[:n]]
    half_l, half_w = field.length_m / 2, field.width_m / 2
    where = rng.uniform(-half_l, half_l, n) + 1j * rng.uniform(-half_w, half_w, n)
    return ids, where, complex(rng.uniform(-half_l, half_l), rng.uniform(-half_w, half_w))


def names(a: Assignment) -> dict[int, str]:
    return {rid: s.name for rid, s in zip(a.robot_ids, a.slots, strict=True)}


# ---------------------------------------------------------------------------------------------
# Formation


# A ball in field-size units (x times the length, y times the width): anywhere, a little beyond the
# lines, or on special lines (goal lines, touch lines, the centre, near the defense areas' sides).
ball_strategy = st.one_of(
    st.builds(complex, st.floats(-0.55, 0.55), st.floats(-0.55, 0.55)),
    st.builds(
        complex,
        st.sampled_from([-0.5, -0.36, -0.3, 0.0, 0.3, 0.36, 0.5]),
        st.sampled_from([-0.5, -0.22, -0.2, 0.0, 0.2, 0.22, 0.5]),
    ),
)


def scaled(ball: complex, field: protocol.Field) -> complex:
    return complex(ball.real * field.length_m, ball.imag * field.width_m)


@given(
    ball=ball_strategy,
    field=st.sampled_from(FIELDS),
    n_field=st.integers(0, len(FIELD_SLOTS)),
    game_state=st.sampled_from(PLAIN_STATES),
)
def test_formation_is_legal_for_any_ball(ball, field, n_field, game_state):
    b = scaled(ball, field)
    slots = formation(b, n_field, field, game_state)
    assert [s.name for s in slots] == list(FIELD_SLOTS[:n_field])
    assert_legal(b, field, game_state, keeper_slot(b, field, game_state), slots)


def special_balls(field: protocol.Field) -> list[complex]:
    """Corners, goal centres, defense-area corners (plain and grown) and the axis in front of them."""
    half_l, half_w = field.length_m / 2, field.width_m / 2
    front, side = half_l - field.defense_depth_m, field.defense_width_m / 2
    grow = field.robot_radius_m + 0.1
    points = [complex(sx * half_l, sy * half_w) for sx in (-1, 1) for sy in (-1, 1)]
    points += [
        complex(sx * x, sy * y)
        for sx in (-1, 1)
        for sy in (-1, 1)
        for x, y in ((front, side), (front - grow, side + grow))
    ]
    points += [complex(sx * half_l, 0.0) for sx in (-1, 1)] + [
        complex(sx * (front - grow - d), 0.0) for sx in (-1, 1) for d in (0.0, 0.1, 0.3)
    ]
    points += [complex(sx * (half_l + 0.3), sy * (half_w + 0.3)) for sx in (-1, 1) for sy in (-1, 0, 1)]
    return points


@pytest.mark.parametrize("field", FIELDS, ids=["A", "B"])
@pytest.mark.parametrize("game_state", PLAIN_STATES)
def test_formation_is_legal_at_corners_and_defense_areas(field, game_state):
    for ball in special_balls(field):
        for n_field in (1, 4, 10, len(FIELD_SLOTS)):
            slots = formation(ball, n_field, field, game_state)
            assert_legal(ball, field, game_state, keeper_slot(ball, field, game_state), slots)


def test_targets_move_with_the_ball_in_open_play():
    # Where the supporters' centre follows the ball and nothing is in the way, the formation translates:
    # supporters exactly, the attacker stays the standoff behind the ball, defenders slide along the area.
    rng = np.random.default_rng(7)
    for _ in range(200):
        ball = complex(rng.uniform(-1.3, 2.4), rng.uniform(-1.7, 1.7))
        step = 1e-3 * np.exp(1j * rng.uniform(0, 2 * np.pi))
        before, after = formation(ball, 10, DIV_A), formation(ball + step, 10, DIV_A)
        for s0, s1 in zip(before, after, strict=True):
            moved = abs(s1.target - s0.target)
            assert moved <= 3 * abs(step), (ball, s0.name, moved)
            if s0.role == "supporter":
                assert abs((s1.target - s0.target) - step) < 1e-12
        attacker = before[0]
        assert abs(abs(attacker.target - ball) - ATTACKER_STANDOFF_M) < 1e-12
        assert abs(keeper_slot(ball + step, DIV_A).target - keeper_slot(ball, DIV_A).target) <= abs(step)


def check_jump(field, ball, slot_name, old, new, game_state="RUNNING"):
    """A jump is only allowed at a documented switch point: the ball near a defense area or a field line
    (a slot goes round the ball or the area one way or the other), a supporter meeting the ball, or in
    STOP a slot pushed round the corner of the other team's area grown by the 0.2 m the rules keep."""
    if (
        game_state == "STOP"
        and min(their_grown_area_distance(old, field), their_grown_area_distance(new, field)) < 1e-6
    ):
        return
    if slot_name.startswith("supporter"):
        assert min(abs(old - ball), abs(new - ball)) < JUMP_ZONE_M, (ball, slot_name, old, new)
        return
    to_line = min(field.length_m / 2 - abs(ball.real), field.width_m / 2 - abs(ball.imag))
    assert min(grown_area_distance(ball, field), to_line) < JUMP_ZONE_M, (ball, slot_name, old, new)


def targets_of(ball, field, n_field, game_state):
    slots = (keeper_slot(ball, field, game_state), *formation(ball, n_field, field, game_state))
    return [s.name for s in slots], np.array([s.target for s in slots])


@pytest.mark.parametrize("field", FIELDS, ids=["A", "B"])
@pytest.mark.parametrize("game_state", ["RUNNING", "STOP"])
def test_targets_are_continuous_except_at_switch_points(field, game_state):
    # Sweep the ball across the whole field (and a little beyond) in 1 cm steps, along and across.
    step, jumps, steps = 0.01, 0, 0
    half_l, half_w = field.length_m / 2 + 0.1, field.width_m / 2 + 0.1
    sweeps = [np.arange(-half_l, half_l, step) + 1j * y for y in np.linspace(-half_w, half_w, 5)]
    sweeps += [x + 1j * np.arange(-half_w, half_w, step) for x in (-half_l + 0.6, -half_l + 1.5, 0.5, half_l - 0.9)]
    for line in sweeps:
        slot_names, before = targets_of(line[0], field, 10, game_state)
        for ball in line[1:]:
            _, after = targets_of(ball, field, 10, game_state)
            jumped = np.nonzero(np.abs(after - before) > 10 * step)[0]
            for k in jumped:
                check_jump(field, ball, slot_names[k], before[k], after[k], game_state)
            jumps, steps = jumps + bool(len(jumped)), steps + 1
            before = after
    assert jumps < 0.01 * steps  # switch points are isolated, not a way of life


@given(ball=ball_strategy, angle=st.floats(0, 2 * math.pi), game_state=st.sampled_from(["RUNNING", "STOP"]))
def test_a_tiny_ball_move_moves_targets_a_little_away_from_switch_points(ball, angle, game_state):
    b = scaled(ball, DIV_A)
    step = 1e-4 * complex(math.cos(angle), math.sin(angle))
    slot_names, before = targets_of(b, DIV_A, 10, game_state)
    _, after = targets_of(b + step, DIV_A, 10, game_state)
    for k in np.nonzero(np.abs(after - before) > 100 * abs(step))[0]:
        check_jump(DIV_A, b, slot_names[k], before[k], after[k], game_state)


def test_formation_priorities_and_roles():
    slots = formation(0j, len(FIELD_SLOTS), DIV_A)
    assert slots[0].name == "attacker" and slots[1].role == "defender"
    assert {s.role for s in slots} | {KEEPER} == set(ROLES)
    assert len({s.name for s in slots}) == len(slots)
    # in the open field the attacker waits behind the ball on the line to the opponents' goal
    ball = 1.0 + 1.0j
    attacker = formation(ball, 1, DIV_A)[0].target
    goal = DIV_A.length_m / 2
    assert attacker.real < ball.real
    assert abs(np.angle((goal - ball) / (ball - attacker))) < 1e-12
    stop = formation(ball, 1, DIV_A, "STOP")[0].target
    assert abs(stop - ball) >= STOP_DISTANCE_M + DIV_A.robot_radius_m
    # the centre defender stands on the line from our goal centre to the ball
    defender = formation(ball, 2, DIV_A)[1].target
    assert abs(np.angle((ball + goal) / (defender + goal))) < 1e-12
    # the keeper faces the ball from inside our defense area
    keeper = keeper_slot(ball, DIV_A).target
    assert abs(np.angle((ball + goal) / (keeper + goal))) < 1e-12


def test_formation_rejects_bad_input():
    with pytest.raises(ValueError, match="n_field"):
        formation(0j, len(FIELD_SLOTS) + 1, DIV_A)
    with pytest.raises(ValueError, match="game_state"):
        formation(0j, 3, DIV_A, "PLAYING")
    with pytest.raises(ValueError, match="finite"):
        keeper_slot(complex(math.nan, 0.0), DIV_A)


# ---------------------------------------------------------------------------------------------
# Matching


def brute_force(cost: np.ndarray) -> tuple[int, ...]:
    """The first (lexicographically) column tuple of least total cost."""
    n, m = cost.shape
    return min(itertools.permutations(range(m), n), key=lambda cols: sum(cost[i, c] for i, c in enumerate(cols)))


def test_matching_is_optimal_against_brute_force(rng):
    for _ in range(300):
        n = int(rng.integers(1, 8))
        m = n + int(rng.integers(0, 2)) if n < 7 else n
        cost = rng.uniform(0.0, 10.0, (n, m))
        got, best = min_cost_matching(cost), brute_force(cost)
        assert len(set(got)) == n
        total = sum(cost[i, c] for i, c in enumerate(got))
        assert total <= sum(cost[i, c] for i, c in enumerate(best)) + n * 1e-6


def test_matching_breaks_ties_lexicographically(rng):
    # Small integer costs tie all the time: the answer is brute force's first best, exactly.
    for _ in range(300):
        n = int(rng.integers(1, 7))
        m = n + int(rng.integers(0, 2))
        cost = rng.integers(0, 3, (n, m)).astype(float)
        assert min_cost_matching(cost) == brute_force(cost)
    assert min_cost_matching(np.zeros((11, 11))) == tuple(range(11))
    assert min_cost_matching(np.zeros((0, 3))) == ()


def test_matching_rejects_bad_costs():
    with pytest.raises(ValueError, match="n <= m"):
        min_cost_matching(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="finite"):
        min_cost_matching(np.array([[0.0, math.inf]]))


# ---------------------------------------------------------------------------------------------
# Assignment


@pytest.mark.parametrize("n_alive", range(1, 12))
@pytest.mark.parametrize("keeper_alive", [True, False])
def test_every_slot_is_filled_exactly_once(n_alive, keeper_alive, rng):
    ids, where, ball = scene(rng, 12)
    keeper_id = ids[0]
    alive = set(ids[:n_alive]) if keeper_alive else set(ids[1 : n_alive + 1])
    a = assign(ids, where, ball, DIV_A, keeper_id, alive)
    assert a.robot_ids == tuple(sorted(alive))
    expected = [KEEPER, *FIELD_SLOTS[: n_alive - 1]] if keeper_alive else list(FIELD_SLOTS[:n_alive])
    assert sorted(s.name for s in a.slots) == sorted(expected)
    if keeper_alive:
        assert a.slot_of(keeper_id).name == KEEPER
    assert a.slot_of(keeper_id if not keeper_alive else -1) is None


@given(
    seed=st.integers(0, 2**32 - 1),
    order=st.permutations(range(11)),
    dead=st.sets(st.integers(0, 10), max_size=4),
    game_state=st.sampled_from(PLAIN_STATES),
)
def test_input_order_never_matters(seed, order, dead, game_state):
    rng = np.random.default_rng(seed)
    ids, where, ball = scene(rng, 11)
    alive = {ids[i] for i in range(11) if i not in dead}
    previous = assign(ids, where + 0.3, ball - 0.5, DIV_A, ids[0], alive)
    expected = assign(ids, where, ball, DIV_A, ids[0], alive, previous, game_state)
    shuffled = assign([ids[i] for i in order], where[list(order)], ball, DIV_A, ids[0], alive, previous, game_state)
    assert shuffled == expected
    mask = np.array([ids[i] in alive for i in order])
    assert (
        assign([ids[i] for i in order], where[list(order)], ball, DIV_A, ids[0], mask, previous, game_state) == expected
    )


def test_equal_costs_go_to_the_lower_id():
    # Two robots on the same spot: whichever comes first in the input, the lower id takes the attacker.
    ball = 1.0 + 0.0j
    slots = formation(ball, 2, DIV_A)
    spot = (slots[0].target + slots[1].target) / 2
    for ids in ([7, 3, 1], [1, 3, 7], [3, 7, 1]):
        where = [keeper_slot(ball, DIV_A).target if i == 1 else spot for i in ids]
        a = assign(ids, where, ball, DIV_A, keeper_id=1)
        assert names(a) == {1: KEEPER, 3: "attacker", 7: "defender_centre"}


def two_robots_nearly_tied(ball: complex, gain_m: float):
    """Robots 1 and 2 between the attacker and defender slots; 1 -> defender, 2 -> attacker saves ``gain_m``."""
    attacker, defender = (s.target for s in formation(ball, 2, DIV_A))
    middle, unit = (attacker + defender) / 2, (defender - attacker) / abs(defender - attacker)
    where = [keeper_slot(ball, DIV_A).target, middle + gain_m / 2 * unit, middle]
    return [0, 1, 2], np.array(where)


def test_hysteresis_keeps_a_nearly_equal_assignment():
    ball = 1.0 + 0.5j
    ids, where = two_robots_nearly_tied(ball, gain_m=0.1)
    fresh = assign(ids, where, ball, DIV_A, keeper_id=0)
    assert names(fresh) == {0: KEEPER, 1: "defender_centre", 2: "attacker"}
    before = Assignment((0, 1, 2), (Slot(KEEPER, 0j), Slot("attacker", 0j), Slot("defender_centre", 0j)))
    kept = assign(ids, where, ball, DIV_A, 0, previous=before, hysteresis_m=0.3)
    assert names(kept) == {0: KEEPER, 1: "attacker", 2: "defender_centre"}
    swapped = assign(ids, where, ball, DIV_A, 0, previous=before, hysteresis_m=0.0)
    assert names(swapped) == names(fresh)
    # and the robots keep it frame after frame while they drive towards their slots
    current = kept
    for _ in range(10):
        where = where + 0.2 * (np.array([s.target for s in current.slots]) - where)
        current = assign(ids, where, ball, DIV_A, 0, previous=current)
        assert names(current) == names(kept)


def test_a_gain_beyond_the_hysteresis_still_reassigns():
    # The bonus is per robot: a swap of two robots must save more than twice the hysteresis.
    ball = 1.0 + 0.5j
    before = Assignment((0, 1, 2), (Slot(KEEPER, 0j), Slot("attacker", 0j), Slot("defender_centre", 0j)))
    kept = {0: KEEPER, 1: "attacker", 2: "defender_centre"}
    ids, where = two_robots_nearly_tied(ball, gain_m=0.5)
    assert names(assign(ids, where, ball, DIV_A, 0, previous=before)) == kept
    ids, where = two_robots_nearly_tied(ball, gain_m=0.7)
    assert names(assign(ids, where, ball, DIV_A, 0, previous=before)) == {
        0: KEEPER,
        1: "defender_centre",
        2: "attacker",
    }


def test_the_ball_moving_to_the_other_side_reassigns():
    ids = [0, 1, 2]
    where = np.array([keeper_slot(0j, DIV_A).target, 0.0 + 1.0j, 0.0 - 1.0j])
    first = assign(ids, where, 0.5 + 3.0j, DIV_A, 0)
    assert names(first) == {0: KEEPER, 1: "attacker", 2: "defender_centre"}
    ball = 0.5 - 3.0j  # the robots have not moved yet, the ball is over on the other side
    attacker, defender = (s.target for s in formation(ball, 2, DIV_A))
    gain = abs(where[1] - attacker) + abs(where[2] - defender) - abs(where[1] - defender) - abs(where[2] - attacker)
    assert gain > 2 * 0.3  # the test's premise: the swap saves more than both robots' bonuses
    assert names(assign(ids, where, ball, DIV_A, 0, previous=first)) == {0: KEEPER, 1: "defender_centre", 2: "attacker"}


@given(seed=st.integers(0, 2**32 - 1), keeper_alive=st.booleans())
def test_small_moves_never_flip_roles(seed, keeper_alive):
    # A robot's cost changes by at most its own move: below half the hysteresis, the optimum is kept.
    rng = np.random.default_rng(seed)
    ids, where, ball = scene(rng, 11)
    keeper_id = ids[0] if keeper_alive else None
    first = assign(ids, where, ball, DIV_A, keeper_id)
    jitter = 0.1 * rng.uniform(0, 1, 11) * np.exp(1j * rng.uniform(0, 2 * np.pi, 11))
    again = assign(ids, where + jitter, ball, DIV_A, keeper_id, previous=first)
    assert names(again) == names(first)


def test_a_dead_attackers_role_moves_to_another_robot(rng):
    ids, where, ball = scene(rng, 6)
    a = assign(ids, where, ball, DIV_A, ids[0])
    attacker = a.robot_of("attacker")
    alive = set(ids) - {attacker}
    b = assign(ids, where, ball, DIV_A, ids[0], alive, previous=a)
    assert b.slot_of(attacker) is None
    assert b.robot_of("attacker") in alive
    assert sorted(s.name for s in b.slots) == sorted([KEEPER, *FIELD_SLOTS[:4]])  # the last supporter goes


def test_nobody_takes_a_dead_keepers_role(rng):
    """Only the referee's keeper may enter our defense area (SSL rules): with its agent dead the
    others all take field slots (the defenders guard the area from outside), and the keeper gets
    its slot back when its agent returns. (Issue 15: a stand-in keeper entered the area.)"""
    ids, where, ball = scene(rng, 6)
    keeper_id = ids[0]
    a = assign(ids, where, ball, DIV_A, keeper_id)
    alive = set(ids) - {keeper_id}
    b = assign(ids, where, ball, DIV_A, keeper_id, alive, previous=a)
    assert b.robot_of(KEEPER) is None and b.slot_of(keeper_id) is None
    assert sorted(s.name for s in b.slots) == sorted(FIELD_SLOTS[:5])
    assert b.robot_of("attacker") is not None and b.robot_of("defender_centre") is not None
    assert assign(ids, where, ball, DIV_A, None).robot_of(KEEPER) is None
    assert assign(ids, where, ball, DIV_A, keeper_id, previous=b).robot_of(KEEPER) == keeper_id


def test_nobody_alive_and_bad_input():
    ids, where, ball = scene(np.random.default_rng(1), 4)
    assert assign(ids, where, ball, DIV_A, ids[0], alive=set()) == Assignment((), ())
    with pytest.raises(ValueError, match="duplicate"):
        assign([1, 1], [0j, 1j], ball, DIV_A)
    with pytest.raises(ValueError, match="positions"):
        assign([1, 2], [0j], ball, DIV_A)
    with pytest.raises(ValueError, match="finite"):
        assign([1, 2], [0j, complex(math.nan, 0)], ball, DIV_A)
    with pytest.raises(ValueError, match="alive mask"):
        assign([1, 2], [0j, 1j], ball, DIV_A, alive=np.array([True]))
    with pytest.raises(ValueError, match="numpy bool array"):
        assign([1, 2], [0j, 1j], ball, DIV_A, alive=[True, False])


def test_slots_of_an_assignment_are_ordinary_frozen_slots():
    # The formation fills its slots without the dataclass __init__ (for speed): they must be the same objects.
    ids, where, ball = scene(np.random.default_rng(4), 11)
    a = assign(ids, where, ball, DIV_A, ids[0])
    for s in a.slots:
        assert type(s) is Slot and s == Slot(s.name, s.target) and hash(s) == hash(Slot(s.name, s.target))
        with pytest.raises(AttributeError):
            s.name = "attacker"


def test_the_wire_round_trip():
    ids, where, ball = scene(np.random.default_rng(2), 11)
    a = assign(ids, where, ball, DIV_A, ids[0])
    message = to_wire(a, frame=42)
    assert message.frame == 42 and [r[0] for r in message.roles] == sorted(ids)
    decoded = protocol.decode_assignment(protocol.encode(message))
    assert from_wire(decoded) == a


def test_assign_is_fast():
    rng = np.random.default_rng(3)
    cases = [scene(rng, 11) for _ in range(300)]
    previous, times = None, []
    for ids, where, ball in cases:
        start = time.perf_counter()
        previous = coordination.assign(ids, where, ball, DIV_A, ids[0], previous=previous)  # unchecked: timed alone
        times.append(time.perf_counter() - start)
    median_us = 1e6 * float(np.median(times))
    print(f"assign, 11 robots, random scenes: median {median_us:.0f} us, p90 {1e6 * np.percentile(times, 90):.0f} us")
    assert median_us < 5000


# ---------------------------------------------------------------------------------------------
# Against the reference: random worlds, and worlds full of exact ties


def special_points(field: protocol.Field) -> list[complex]:
    """Balls where formations change shape: corners, goal centres, defense-area corners, the centre."""
    return [0j, *special_balls(field)]


def random_world(rng: np.random.Generator) -> dict:
    """The keyword arguments of one ``assign`` call: 0..16 robots of random ids, some dead, some near
    their slots, a ball anywhere (often on a special point), any keeper, previous and game state."""
    field = FIELDS[int(rng.integers(2))]
    half_l, half_w = field.length_m / 2 + 0.4, field.width_m / 2 + 0.4
    n = int(rng.integers(0, 17))
    ids = [int(i) for i in rng.permutation(32)[:n]]
    points = special_points(field)
    ball = (
        points[int(rng.integers(len(points)))]
        if rng.random() < 0.3
        else complex(*rng.uniform(-1, 1, 2) * (half_l, half_w))
    )
    game_state = protocol.GAME_STATES[int(rng.integers(3))]
    where = rng.uniform(-half_l, half_l, n) + 1j * rng.uniform(-half_w, half_w, n)
    slots = [
        keeper_slot(ball, field, game_state),
        *formation(ball, min(max(n - 1, 0), len(FIELD_SLOTS)), field, game_state),
    ]
    near = rng.random(n) < 0.5  # these stand near a slot, so the hysteresis decides
    for i in np.flatnonzero(near):
        where[i] = slots[int(rng.integers(len(slots)))].target + 0.3 * complex(*rng.normal(size=2))
    keeper_id = [None, 99, *ids][int(rng.integers(n + 2))]
    choice = rng.random()
    if choice < 0.25:
        alive = None
    elif choice < 0.5:
        alive = np.array(rng.random(n) < 0.8, dtype=bool)
    else:
        alive = [r for r in ids if rng.random() < 0.8] + ([77] if choice < 0.6 else [])
    if rng.random() < 0.3:
        previous = None
    elif rng.random() < 0.7:
        previous = reference.assign(ids, where + 0.4 * rng.normal(size=n), ball + 0.3, field, keeper_id, alive)
    else:  # any names, some not in this formation, some robots not in this world
        names = [KEEPER, *FIELD_SLOTS]
        held = [r for r in ids if rng.random() < 0.7] + [50]
        previous = Assignment(tuple(held), tuple(Slot(names[int(rng.integers(len(names)))], 0j) for _ in held))
    hysteresis_m = [HYSTERESIS_M, 0.0, float(rng.uniform(0.0, 1.0))][int(rng.integers(3))]
    if rng.random() < 0.3:  # positions as a list of Python complex, ids as a numpy array: both are read
        where, ids = where.tolist(), np.array(ids, dtype=int)
    return dict(robot_ids=ids, positions=where, ball=ball, field=field, keeper_id=keeper_id, alive=alive,
                previous=previous, game_state=game_state, hysteresis_m=hysteresis_m)  # fmt: skip


def test_assign_matches_the_reference_on_random_worlds():
    rng = np.random.default_rng(20261217)
    for _ in range(1000):
        world = random_world(rng)
        assert plain(coordination.assign(**world)) == plain(reference.assign(**world)), world


def matched_cost_um(a, world: dict) -> int:
    """What the field matching minimises for assignment ``a`` of ``world``: travel less the hysteresis
    bonus of every non-keeper robot, as integer micrometres (as both implementations compare it)."""
    where = dict(zip(world["robot_ids"], np.asarray(world["positions"], dtype=complex).tolist(), strict=True))
    previous = world["previous"]
    held = {} if previous is None else {r: s.name for r, s in zip(previous.robot_ids, previous.slots, strict=True)}
    total = 0
    for rid, s in zip(a.robot_ids, a.slots, strict=True):
        if s.name != KEEPER:
            cost = abs(where[rid] - s.target) - world["hysteresis_m"] * (held.get(rid) == s.name)
            total += int(np.rint(cost / COST_RESOLUTION_M))
    return total


def tied_world(rng: np.random.Generator) -> dict:
    """A world made of exact ties: the ball on the x axis (the formation is nearly mirror-symmetric),
    robots in mirror pairs, several robots on one spot, and robots exactly on (mirrored) slot targets."""
    field = FIELDS[int(rng.integers(2))]
    half_l, half_w = field.length_m / 2, field.width_m / 2
    n = int(rng.integers(3, 17))
    ids = [int(i) for i in rng.permutation(24)[:n]]
    ball = complex(float(rng.choice([0.0, 1.0, -2.0, rng.uniform(-half_l, half_l)])), 0.0)
    game_state = protocol.GAME_STATES[int(rng.integers(3))]
    targets = [s.target for s in formation(ball, min(n - 1, len(FIELD_SLOTS)), field, game_state)]
    spots = []
    while len(spots) < n:
        kind = rng.random()
        if kind < 0.3:  # a mirror pair
            z = complex(rng.uniform(-half_l, half_l), rng.uniform(0, half_w))
            spots += [z, z.conjugate()]
        elif kind < 0.55 and spots:  # on the same spot as another robot
            spots.append(spots[int(rng.integers(len(spots)))])
        elif kind < 0.8:  # exactly on a slot's target, or on its mirror image
            z = targets[int(rng.integers(len(targets)))]
            spots += [z, z.conjugate()]
        else:  # on the axis, on a coarse grid: equal distances to mirrored slots
            spots.append(complex(0.5 * int(rng.integers(-2 * half_l, 2 * half_l)), 0.0))
    where = np.array(spots[:n])
    keeper_id = ids[0] if rng.random() < 0.8 else None
    previous = None
    if rng.random() < 0.3:  # everyone's bonus on slots that now tie anyway
        previous = reference.assign(ids, where[::-1].copy(), ball, field, keeper_id)
    return dict(robot_ids=ids, positions=where, ball=ball, field=field, keeper_id=keeper_id, alive=None,
                previous=previous, game_state=game_state, hysteresis_m=HYSTERESIS_M)  # fmt: skip


def test_exact_ties_are_deterministic_and_optimal():
    # On exact ties (equal integer-micrometre totals) scipy may reach another optimum than the hand-written
    # Kuhn-Munkres did; the tie-break term makes two rows trading columns resolve as before (lower row, lower
    # column), so differences are rare and only where longer cycles tie. Either way: the same answer for every
    # caller and every input order, and the reference's optimal cost.
    rng = np.random.default_rng(1217)
    differ = 0
    for _ in range(1000):
        world = tied_world(rng)
        got = coordination.assign(**world)
        assert plain(coordination.assign(**world)) == plain(got)
        order = rng.permutation(len(world["robot_ids"]))
        shuffled = {
            **world,
            "robot_ids": [world["robot_ids"][i] for i in order],
            "positions": world["positions"][order],
        }
        assert plain(coordination.assign(**shuffled)) == plain(got)
        expected = reference.assign(**world)
        assert got.robot_ids == expected.robot_ids
        assert sorted(plain(got)[1]) == sorted(plain(expected)[1])  # the same slots and targets...
        assert got.robot_of(KEEPER) == expected.robot_of(KEEPER)
        assert matched_cost_um(got, world) == matched_cost_um(expected, world)  # ...matched at the same cost
        differ += plain(got) != plain(expected)
    print(f"exact-tie worlds where scipy chose another optimum than the reference: {differ} of 1000")
    assert differ < 100


def test_matching_ties_cost_what_the_reference_costs(rng):
    # Half-metre steps tie all the time; offsets of 12 m and 50 m leave room only for smaller tie-break
    # bases, 200 km for none at all, so every branch of the tie-break is exercised.
    for _ in range(400):
        n = int(rng.integers(1, 16))
        m = min(n + int(rng.integers(0, 3)), 16)
        cost = 0.5 * rng.integers(0, 4, (n, m)) + float(rng.choice([0.0, 12.0, 50.0, 2e5]))
        got, expected = coordination.min_cost_matching(cost), reference.min_cost_matching(cost)
        assert len(set(got)) == n and got == coordination.min_cost_matching(cost.copy())
        quantized = np.rint(cost / COST_RESOLUTION_M).astype(np.int64)
        assert quantized[np.arange(n), got].sum() == quantized[np.arange(n), expected].sum()
        if n <= 6 and cost.max() < 20:  # room for the lexicographic base: the reference's very answer
            assert got == expected


def test_matching_equal_rows_resolve_as_the_reference(rng):
    # Robots on one spot have equal cost rows: the lower row takes the lower column, as before, at any size.
    for _ in range(200):
        n = int(rng.integers(2, 16))
        cost = rng.uniform(0.0, 12.0, (n, n))
        for _ in range(int(rng.integers(1, n))):
            cost[int(rng.integers(n))] = cost[int(rng.integers(n))]
        assert coordination.min_cost_matching(cost) == reference.min_cost_matching(cost)


# ---------------------------------------------------------------------------------------------
# Timing, not a test: ``python3 -m tests.test_coordination`` prints assign's p50/p99 before and after


def kickoff_frames(game_state: str = "RUNNING", robots: int = 11) -> list[dict]:
    """``assign``'s arguments on the simulator's kickoff frame (ball on the centre spot, our robots in
    their kickoff layout), with last frame's answer as ``previous``, as an agent calls it."""
    from team_planner.world_model.frames import field_of, world_state
    from team_planner.world_model.referee import Game
    from team_planner.world_model.scenarios import make_sim

    sim = make_sim("kickoff", robots, robots, 0)
    world = world_state(sim, 1, "blue", 0.0, game=Game(game_state), field=field_of(sim), cache={})
    ids, where = [r.id for r in world.robots], np.array([complex(r.x_m, r.y_m) for r in world.robots])
    ball = complex(world.ball.x_m, world.ball.y_m)
    frame = dict(robot_ids=ids, positions=where, ball=ball, field=world.field, keeper_id=world.keeper_id,
                 game_state=game_state)  # fmt: skip
    return [{**frame, "previous": coordination.assign(**frame)}]


def random_frames(count: int = 300) -> list[dict]:
    """``assign``'s arguments on random 11-robot scenes (the ball anywhere, so some slots are placed the
    slow, exact way), each with the one before's answer as ``previous``."""
    rng = np.random.default_rng(3)
    frames, previous = [], None
    for _ in range(count):
        ids, where, ball = scene(rng, 11)
        frames.append(dict(robot_ids=ids, positions=where, ball=ball, field=DIV_A, keeper_id=ids[0], previous=previous))
        previous = coordination.assign(**frames[-1])
    return frames


def time_assign_us(frames: list[dict], calls: int = 2000, implementation=None) -> dict:
    """p50 and p99 microseconds of ``implementation(**frame)`` (default ``coordination.assign``) over
    ``calls`` calls cycling through ``frames``, after one warm-up call."""
    run = coordination.assign if implementation is None else implementation
    run(**frames[0])
    samples = np.empty(calls)
    for i in range(calls):
        frame = frames[i % len(frames)]
        start = time.perf_counter_ns()
        run(**frame)
        samples[i] = time.perf_counter_ns() - start
    return {"p50": float(np.percentile(samples, 50)) / 1e3, "p99": float(np.percentile(samples, 99)) / 1e3}


def compare_timings(calls: int = 2000, rounds: int = 5) -> None:
    """Before (the reference) and after, interleaved in ``rounds`` so both see the same machine load."""
    cases = {"kickoff, RUNNING": kickoff_frames("RUNNING"), "kickoff, STOP": kickoff_frames("STOP"),
             "random scenes": random_frames()}  # fmt: skip
    implementations = {"before": reference.assign, "after": coordination.assign}
    for case, frames in cases.items():
        runs = {name: [] for name in implementations}
        for _ in range(rounds):
            for name, run in implementations.items():
                runs[name].append(time_assign_us(frames, calls // rounds, run))
        for name, timed in runs.items():
            p50, p99 = (sorted(r[q] for r in timed)[rounds // 2] for q in ("p50", "p99"))
            best = min(r["p50"] for r in timed)
            print(
                f"assign, 11 robots, {case:<17} {name:<6} p50 {p50:7.1f} us  p99 {p99:7.1f} us  (best p50 {best:.1f})"
            )


if __name__ == "__main__":
    compare_timings()

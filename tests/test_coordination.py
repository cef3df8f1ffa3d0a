"""Team coordination: legal formations that follow the ball, one assignment for every agent, hysteresis."""

from __future__ import annotations

import itertools
import math
import time

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from team_planner import protocol
from team_planner.coordination import (
    ATTACKER_STANDOFF_M,
    FIELD_MARGIN_M,
    FIELD_SLOTS,
    KEEPER,
    MIN_SPACING_M,
    ROLES,
    STOP_DISTANCE_M,
    Assignment,
    Slot,
    assign,
    formation,
    from_wire,
    keeper_slot,
    min_cost_matching,
    to_wire,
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
    game_state=st.sampled_from(protocol.GAME_STATES),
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
@pytest.mark.parametrize("game_state", protocol.GAME_STATES)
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


def check_jump(field, ball, slot_name, old, new):
    """A jump is only allowed at a documented switch point: the ball near a defense area or a field line
    (a slot goes round the ball or the area one way or the other), or a supporter meeting the ball."""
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
                check_jump(field, ball, slot_names[k], before[k], after[k])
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
        check_jump(DIV_A, b, slot_names[k], before[k], after[k])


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
    assert sorted(s.name for s in a.slots) == sorted([KEEPER, *FIELD_SLOTS[: n_alive - 1]])
    if keeper_alive:
        assert a.slot_of(keeper_id).name == KEEPER
    assert a.slot_of(keeper_id if not keeper_alive else -1) is None


@given(
    seed=st.integers(0, 2**32 - 1),
    order=st.permutations(range(11)),
    dead=st.sets(st.integers(0, 10), max_size=4),
    game_state=st.sampled_from(protocol.GAME_STATES),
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


def test_a_dead_keepers_role_moves_to_the_nearest_robot(rng):
    ids, where, ball = scene(rng, 6)
    keeper_id = ids[0]
    a = assign(ids, where, ball, DIV_A, keeper_id)
    alive = set(ids) - {keeper_id}
    b = assign(ids, where, ball, DIV_A, keeper_id, alive, previous=a)
    goal_keeper = keeper_slot(ball, DIV_A).target
    nearest = min(alive, key=lambda r: (abs(where[ids.index(r)] - goal_keeper), r))
    assert b.robot_of(KEEPER) == nearest
    assert b.robot_of("attacker") is not None and b.slot_of(keeper_id) is None
    # the stand-in keeps the role against a slightly nearer robot, and hands it back when the keeper returns
    other = next(r for r in sorted(alive) if r != nearest)
    moved = where.copy()
    moved[ids.index(nearest)] = goal_keeper + 0.1
    moved[ids.index(other)] = goal_keeper - 0.05
    c = assign(ids, moved, ball, DIV_A, keeper_id, alive, previous=b)
    assert c.robot_of(KEEPER) == nearest
    assert assign(ids, moved, ball, DIV_A, keeper_id, alive, hysteresis_m=0.0).robot_of(KEEPER) == other
    assert assign(ids, moved, ball, DIV_A, keeper_id, previous=c).robot_of(KEEPER) == keeper_id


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
        previous = assign(ids, where, ball, DIV_A, ids[0], previous=previous)
        times.append(time.perf_counter() - start)
    median_us = 1e6 * float(np.median(times))
    print(f"assign, 11 robots, random scenes: median {median_us:.0f} us, p90 {1e6 * np.percentile(times, 90):.0f} us")
    assert median_us < 5000

"""Named start positions for the simulator, and :func:`make_sim` to build a run from one.

A scenario turns ``(robots, opponents, rng, params)`` into a :class:`~team_planner.world_model.sim.Layout`.
Formations are written in Division A metres and scaled to the chosen division's length and
width, so they keep clear of the centre circle and the defense areas in either division. Our
keeper (``params.keeper_id``, if it is one of the ids 0..N-1) starts in our defense area; every
other robot of ours starts outside both areas. Positions are complex ``x + 1j*y``, world frame.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from team_planner.planning.obstacles import DIVISION_B
from team_planner.world_model.sim import (
    BEHAVIOURS,
    CARRY_GAP_M,
    Layout,
    Sim,
    SimParams,
    check_seed,
    defense_depth_m,
    param_names,
)

MAX_ROBOTS = 11  # per team, as in SSL Division A
DEFAULT_SCENARIO = "play"  # what `sim` and `world-model` run unless told otherwise
_REFERENCE_HALF = 6.0 + 4.5j  # Division A half length + 1j * half width: the slots below are in its metres
_KEEPER_SLOT = (-5.5, 0.0)
_OUR_SLOTS = (  # field players in fill order: our half, outside the centre circle and the defense area
    (-1.0, 0.0),
    (-1.5, 1.5),
    (-1.5, -1.5),
    (-2.5, 0.6),
    (-2.5, -0.6),
    (-3.0, 2.8),
    (-3.0, -2.8),
    (-3.6, 1.2),
    (-3.6, -1.2),
    (-2.0, 3.8),
    (-2.0, -3.8),
)
_GRID_SLOTS = tuple((x, y) for y in (0.8, -0.8, 2.4, -2.4) for x in (-2.0, -2.8, -1.2))[:MAX_ROBOTS]
_LANES_X = tuple(sorted((-4.0 + 0.8 * k for k in range(MAX_ROBOTS)), key=lambda x: (abs(x + 2.0), x)))
_LANE_END_Y = 3.6
_CLEARANCE_M = 0.1  # random starts keep this much free space between discs and from lines
_MAX_DRAWS = 10_000


@dataclass(frozen=True, slots=True)
class Scenario:
    """A named way to start: ``build(robots, opponents, rng, params) -> Layout``."""

    name: str
    description: str
    build: Callable[[int, int, np.random.Generator, SimParams], Layout]
    params: dict = field(default_factory=dict)  # SimParams of its own (the caller's win)


def _scaled(slots, params: SimParams) -> np.ndarray:
    """Division A slot coordinates ``(K, 2)`` -> complex positions on ``params.division``."""
    d = params.division
    xy = np.asarray(slots, dtype=float).reshape(-1, 2)
    return xy[:, 0] * (d.field_length_m / 2 / _REFERENCE_HALF.real) + 1j * xy[:, 1] * (
        d.field_width_m / 2 / _REFERENCE_HALF.imag
    )


def _ours(robots: int, slots, params: SimParams) -> np.ndarray:
    """Our robots 0..N-1: the keeper in goal, the others in ``slots`` in order."""
    field = iter(_scaled(slots, params))
    keeper = complex(_scaled(_KEEPER_SLOT, params)[0])
    return np.array([keeper if i == params.keeper_id else next(field) for i in range(robots)], complex)


def _theirs(opponents: int, params: SimParams) -> np.ndarray:
    """Opponents mirrored through the centre: their keeper (id 0) in their goal, the rest in their half."""
    return -np.concatenate([_scaled(_KEEPER_SLOT, params), _scaled(_OUR_SLOTS, params)])[:opponents]


def _their_half_region(params: SimParams) -> tuple[complex, complex]:
    d = params.division
    hx, hy = d.field_length_m / 2 - params.walk_margin_m, d.field_width_m / 2 - params.walk_margin_m
    return complex(d.field_length_m / 12, -hy), complex(hx, hy)  # keeps off the centre circle


def kickoff(robots: int, opponents: int, rng: np.random.Generator, params: SimParams) -> Layout:
    ours = _ours(robots, _OUR_SLOTS, params)
    theirs = _theirs(opponents, params)
    behaviour = tuple("stand" if k == 0 else "random_walk" for k in range(opponents))
    return Layout(
        ours,
        np.zeros(robots),
        theirs,
        np.full(opponents, np.pi),
        behaviour,
        opponent_walk_region_m=(_their_half_region(params),) * opponents,
    )


def play(robots: int, opponents: int, rng: np.random.Generator, params: SimParams) -> Layout:
    """A game that goes on by itself: their keeper guards its goal mouth, two strikers kick the
    ball on whenever they reach it (seeded kicks), the others roam the whole field, ours included."""
    d = params.division
    goal_x = d.field_length_m / 2 - 0.5 * d.defense_depth_m
    guard = ((goal_x + 0.4j * d.defense_width_m), (goal_x - 0.4j * d.defense_width_m))
    behaviour = tuple("patrol" if k == 0 else "kick" if k <= 2 else "random_walk" for k in range(opponents))
    return Layout(
        _ours(robots, _OUR_SLOTS, params),
        np.zeros(robots),
        _theirs(opponents, params),
        np.full(opponents, np.pi),
        behaviour,
        opponent_waypoints_m=(guard,) + ((),) * max(opponents - 1, 0) if opponents else (),
    )


def game(robots: int, opponents: int, rng: np.random.Generator, params: SimParams) -> Layout:
    """A match (``sim --game``, ``bench game``): as ``play``, but their two strikers go round the
    ball and kick it towards our goal, and take their set pieces."""
    layout = play(robots, opponents, rng, params)
    strikers = tuple("strike" if b == "kick" else b for b in layout.opponent_behaviour)
    return replace(layout, opponent_behaviour=strikers)


def crossing(robots: int, opponents: int, rng: np.random.Generator, params: SimParams) -> Layout:
    """Our robots in a grid; opponents patrol lanes along y between its columns, nearest lanes first,
    each from a seeded point of its lane in a seeded direction (so seeds meet in different places)."""
    ours = _ours(robots, _GRID_SLOTS, params)
    ends = [((x, _LANE_END_Y), (x, -_LANE_END_Y))[:: 1 if rng.random() < 0.5 else -1] for x in _LANES_X]
    loops = [tuple(_scaled(pair, params)) for pair in ends[:opponents]]
    start = np.array([a + rng.uniform(0.0, 1.0) * (b - a) for a, b in loops], complex)
    heading = np.array([np.angle(b - a) for a, b in loops])
    loops = [(b, a) for a, b in loops]  # from the start, on to the lane's far end first
    ball = complex(_scaled((0.4, 0.0), params)[0])  # between two lanes
    return Layout(ours, np.zeros(robots), start, heading, ("patrol",) * opponents, tuple(loops), ball_position_m=ball)


def chase(robots: int, opponents: int, rng: np.random.Generator, params: SimParams) -> Layout:
    """Opponents run from their half at a ball rolling slowly in ours (a seeded start and roll)."""
    ours = _ours(robots, _OUR_SLOTS, params)
    ball = _draw_ball(
        rng, params, list(ours), lambda: complex(_scaled((rng.uniform(-3.0, -1.0), rng.uniform(-1.5, 1.5)), params)[0])
    )
    return Layout(
        ours,
        np.zeros(robots),
        _theirs(opponents, params),
        np.full(opponents, np.pi),
        ("chase_ball",) * opponents,
        ball_position_m=ball,
        ball_velocity_mps=rng.uniform(0.5, 1.0) * np.exp(1j * rng.uniform(-np.pi, np.pi)),
    )


def empty(robots: int, opponents: int, rng: np.random.Generator, params: SimParams) -> Layout:
    """Our kickoff formation alone (``opponents`` is ignored)."""
    return Layout(_ours(robots, _OUR_SLOTS, params), np.zeros(robots))


def random_scatter(robots: int, opponents: int, rng: np.random.Generator, params: SimParams) -> Layout:
    """Seeded: non-overlapping robots anywhere in the field (our keeper in our area, nobody else in
    either area), opponents with random behaviours and patrol loops, a ball rolling somewhere free."""
    placed: list[complex] = []
    ours = [_draw(rng, params, placed, keeper=i == params.keeper_id) for i in range(robots)]
    theirs = [_draw(rng, params, placed) for _ in range(opponents)]
    behaviour = tuple(str(b) for b in rng.choice(BEHAVIOURS, size=opponents))
    loops = tuple(tuple(_field_point(rng, params, params.walk_margin_m, rng.integers(2, 5))) for _ in theirs)
    ball = _draw_ball(rng, params, placed)
    speed, direction = rng.uniform(0.0, 1.5), rng.uniform(-np.pi, np.pi)
    return Layout(
        np.array(ours, complex),
        rng.uniform(-np.pi, np.pi, robots),
        np.array(theirs, complex),
        rng.uniform(-np.pi, np.pi, opponents),
        behaviour,
        loops,
        ball_position_m=ball,
        ball_velocity_mps=speed * np.exp(1j * direction),
    )


@dataclass(frozen=True, slots=True)
class Challenge:
    """One of the 2025 obstacle-avoidance challenge's example scenarios (RoboCup-SSL/technical-
    challenge-rules, 2025, appendix A), read off the rules' figures and mirrored into our frame
    (their goal at +x): our one robot (id 0) from ``start_m`` to :data:`CHALLENGE_TARGET_M` during
    their ball placement to ``designated_m``, past their robots ``theirs_m`` (``patrols_m``: loops
    of those that move, ``carrier``: the one that carries the ball along its loop, or None) and,
    with ``line``, the virtual line between two of them (ids). Division B, opponents at 1 m/s."""

    start_m: complex
    theirs_m: tuple[complex, ...]
    patrols_m: dict
    ball_m: complex | None
    designated_m: complex
    carrier: int | None = None
    line: tuple[int, int] | None = None


CHALLENGE_TARGET_M = 4.35 + 1.35j  # (-4350, -1350) mm on the rules' figures, their goal on -x there
CHALLENGE_PARAMS = {"division": DIVISION_B, "opponent_max_speed_mps": 1.0}
CHALLENGES = {
    1: Challenge(  # three robots in a row across the way, their keeper in goal; the placement far off
        0.58 + 2.45j, (3.10 + 2.01j, 2.96 + 1.74j, 2.86 + 1.50j, 4.34 + 0j), {}, -2.0 - 2.0j, -2.0 - 2.0j
    ),
    2: Challenge(  # the ball carried back and forth at 1 m/s, two robots 0.2 m apart, a line between 2 and 3
        4.19 - 2.69j,
        (3.93 - 1.48j, 3.09 - 0.01j, 3.18 + 1.73j, 3.18 + 1.33j, 2.71 - 0.01j),
        {0: (3.93 - 1.48j, 1.80 - 1.48j), 2: (3.18 + 1.73j, 1.77 + 1.73j)},
        None,
        0.52 + 0j,
        carrier=0,
        line=(2, 3),
    ),
}


def _challenge(number: int):
    """The :class:`Layout` builder of challenge ``number`` (``robots`` 1, ``opponents`` its own)."""
    c = CHALLENGES[number]

    def build(robots: int, opponents: int, rng: np.random.Generator, params: SimParams) -> Layout:
        if robots != 1 or opponents != len(c.theirs_m):
            raise ValueError(f"challenge-{number} is one robot of ours against {len(c.theirs_m)} of theirs: "
                             f"--robots 1 --opponents {len(c.theirs_m)}, got {robots} and {opponents}")  # fmt: skip
        theirs = np.array(c.theirs_m, complex)
        behaviour = tuple("carry" if k == c.carrier else "patrol" if k in c.patrols_m else "stand"
                          for k in range(len(theirs)))  # fmt: skip
        loops = tuple(c.patrols_m.get(k, (theirs[k], theirs[k])) for k in range(len(theirs)))
        ball = c.ball_m
        if ball is None:  # at the carrier's front, facing along its loop
            ball = theirs[c.carrier] - (params.robot_radius_m + params.ball_radius_m + CARRY_GAP_M)
        heading = math.atan2((CHALLENGE_TARGET_M - c.start_m).imag, (CHALLENGE_TARGET_M - c.start_m).real)
        return Layout(np.array([c.start_m]), np.array([heading]), theirs, np.full(len(theirs), math.pi), behaviour,
                      loops, ball_position_m=ball)  # fmt: skip

    return build


def _challenge_scenario(number: int) -> Scenario:
    c = CHALLENGES[number]
    line = f", --virtual-line {c.line[0]},{c.line[1]}" if c.line else ""
    about = (f"the 2025 obstacle challenge's example {number} (Division B, --robots 1 --opponents {len(c.theirs_m)}, "
             f"their BALL_PLACEMENT to {c.designated_m.real:g},{c.designated_m.imag:g}{line})")  # fmt: skip
    return Scenario(f"challenge-{number}", about, _challenge(number), CHALLENGE_PARAMS)


def _field_point(rng: np.random.Generator, params: SimParams, inset_m: float, count: int = 1) -> np.ndarray:
    d = params.division
    hx, hy = d.field_length_m / 2 - inset_m, d.field_width_m / 2 - inset_m
    return rng.uniform(-hx, hx, count) + 1j * rng.uniform(-hy, hy, count)


def _keeper_point(rng: np.random.Generator, params: SimParams) -> complex:
    d, inset = params.division, params.robot_radius_m + _CLEARANCE_M
    goal_line = -d.field_length_m / 2
    return complex(
        rng.uniform(goal_line + inset, goal_line + d.defense_depth_m), rng.uniform(-1, 1) * d.defense_width_m / 2
    )


def _draw(rng: np.random.Generator, params: SimParams, placed: list[complex], keeper: bool = False) -> complex:
    """Rejection-sample a free robot position and append it to ``placed``."""
    spacing = 2 * params.robot_radius_m + _CLEARANCE_M
    for _ in range(_MAX_DRAWS):
        if keeper:
            z = _keeper_point(rng, params)
        else:
            z = complex(_field_point(rng, params, params.robot_radius_m + _CLEARANCE_M)[0])
            if defense_depth_m(np.array([z]), params)[0] > -_CLEARANCE_M:
                continue
        if not placed or np.abs(np.asarray(placed) - z).min() >= spacing:
            placed.append(z)
            return z
    raise ValueError(f"could not place {len(placed) + 1} robots without overlaps on this field")


def _draw_ball(rng: np.random.Generator, params: SimParams, placed: list[complex], point=None) -> complex:
    """Rejection-sample a ball position clear of ``placed`` from ``point()`` (default: anywhere in the field)."""
    spacing = params.robot_radius_m + params.ball_radius_m + _CLEARANCE_M
    for _ in range(_MAX_DRAWS):
        z = point() if point is not None else complex(_field_point(rng, params, params.ball_radius_m + _CLEARANCE_M)[0])
        if not placed or np.abs(np.asarray(placed) - z).min() >= spacing:
            return z
    raise ValueError("could not place the ball clear of the robots")


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("play", "a game goes on: their strikers kick the ball on, the rest roam, their keeper guards", play),
        Scenario("game", "a match: as play, their strikers kick towards our goal and take their set pieces", game),
        Scenario("kickoff", "our formation in our half; their keeper stands, the rest random-walk in theirs", kickoff),
        Scenario("crossing", "opponents patrol lanes across the field through our robots' grid", crossing),
        Scenario("chase", "opponents chase a ball rolling in our half", chase),
        Scenario("empty", "our kickoff formation, no opponents", empty),
        Scenario("random", "seeded random positions, behaviours and ball", random_scatter),
        *(_challenge_scenario(n) for n in CHALLENGES),
    )
}


def make_sim(scenario: str = "kickoff", robots: int = 6, opponents: int = 6, seed: int = 0, **params) -> Sim:
    """A simulator at ``t = 0`` in the named scenario.

    ``robots`` (1..11) of ours get ids 0..robots-1; ``opponents`` (0..11) get ids 0..opponents-1;
    ``seed`` (int >= 0) drives the scenario's draws and the random walks; ``params`` are
    :class:`~team_planner.world_model.sim.SimParams` fields. Bad values raise ``ValueError``.
    """
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; known: {', '.join(SCENARIOS)}")
    _check_count("robots", robots, 1)
    _check_count("opponents", opponents, 0)
    seed = check_seed(seed)
    unknown = sorted(set(params) - set(param_names()))
    if unknown:
        raise ValueError(f"unknown sim parameter(s) {', '.join(unknown)}; known: {', '.join(param_names())}")
    sim_params = SimParams(**{**SCENARIOS[scenario].params, **params})
    layout = SCENARIOS[scenario].build(robots, opponents, np.random.default_rng(seed), sim_params)
    return Sim.from_layout(layout, sim_params, seed)


def _check_count(name: str, value, lowest: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or not lowest <= value <= MAX_ROBOTS:
        raise ValueError(f"{name} must be an int in {lowest}..{MAX_ROBOTS}, got {value!r}")

"""Reference: team_planner/coordination.py as it was before the scipy matching (commit 74fb826), frozen.

The tests in tests/test_coordination.py check the current module against this copy: same slots, same
targets and the same assignment (on exact ties: the same optimal cost). Do not edit it to follow
changes of the module; it is the "before".

Team coordination: roles, a formation that moves with the ball, and one assignment every agent agrees on.

Every planner agent runs :func:`assign` on the same world frame and gets the same answer, whatever
order the robots are listed in, so no process hands out roles and none is a single point of failure.

- :func:`keeper_slot` and :func:`formation` turn the ball into targets (dynamic targets): the keeper
  on a short arc in front of our goal, then the field slots in priority order (attacker, defenders,
  supporters). Each target is the nearest legal point to where its slot would like to stand: inside
  the field, outside both defense areas (the keeper: inside ours), apart from the slots placed before
  it and, in STOP, away from the ball.
- :func:`assign` gives the keeper id the keeper slot and the other alive robots the first field slots
  by a minimum-cost matching (:func:`min_cost_matching`, exact, deterministic ties) of travel
  distance, with a bonus for keeping the previous slot (hysteresis). Robots whose agent is not
  alive get no slot; with fewer robots the lowest-priority slots stay empty.

Positions are complex ``x + 1j*y`` in the SSL field frame (origin at the field centre, our goal at
``x = -length/2``). Pure: no I/O, no clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence  # noqa: UP035 (the purity test admits typing, not collections.abc)

import numpy as np

from team_planner.planning import protocol

ROLES = ("keeper", "attacker", "defender", "supporter")
KEEPER = "keeper"

FIELD_MARGIN_M = 0.2  # targets stay this far inside the field lines
DEFENSE_MARGIN_M = 0.1  # field targets stay robot radius + this outside both defense areas
KEEPER_INSET_M = 0.25  # keeper this deep inside our defense area: 0.25 + 0.19 m from any field target
MIN_SPACING_M = 0.4  # between any two targets
STOP_DISTANCE_M = 0.5  # the rule in STOP (and HALT): robots keep this plus their radius from the ball
THEIR_AREA_DISTANCE_M = 0.2  # STOP (and HALT): field targets keep this more from the other team's area
STOP_MARGIN_M = 0.1  # beyond the rule, so a robot that overshoots its target a little is still legal
ATTACKER_STANDOFF_M = 0.2  # ball centre to attacker centre while running; other field targets keep it too
KEEPER_ARC_M = 0.5  # keeper distance from our goal centre
DEFENDER_STEP_M = 0.6  # along the defense-area outline: even around a corner that leaves 0.6/sqrt(2) > 0.4 m
DEFENDER_GAP_M = 0.6  # supporters stay this far up-field of our defense area's grown front face
HYSTERESIS_M = 0.3  # bonus per robot for keeping its slot: a swap of k robots must save k times this
COST_RESOLUTION_M = 1e-6  # costs are compared as integer micrometres: exact, and equal costs really tie

_TOL_M = 1e-9  # a candidate on a constraint's boundary counts as legal

# Field slots in priority order: with fewer alive robots the last ones stay empty.
FIELD_SLOTS = (
    "attacker",
    "defender_centre",
    "supporter_up_left",
    "defender_left",
    "defender_right",
    "supporter_up_right",
    "supporter_left",
    "supporter_right",
    "supporter_back_left",
    "supporter_back_right",
    "supporter_far_up",
    "supporter_wide_left",
    "supporter_wide_right",
    "supporter_far_left",
    "supporter_far_right",
)
# Defenders stand on the outline of our (grown) defense area, offset along it from the point where the
# goal-to-ball line leaves it; left is +y (seen from our goal), i.e. towards the outline's start.
_DEFENDER_OFFSET_M = {"defender_centre": 0.0, "defender_left": -DEFENDER_STEP_M, "defender_right": DEFENDER_STEP_M}
# Supporters keep fixed offsets (Division A metres, scaled down on smaller fields; up-field = +x, left = +y)
# from a centre that follows the ball but is clamped so every supporter in use stays inside the field, off
# both defense areas and DEFENDER_GAP_M in front of the defenders: spacing among them holds by construction.
_SUPPORTER_OFFSET_M = {
    "supporter_up_left": 1.5 + 1.5j,
    "supporter_up_right": 1.5 - 1.5j,
    "supporter_left": -0.5 + 2.5j,
    "supporter_right": -0.5 - 2.5j,
    "supporter_back_left": -2.0 + 1.0j,
    "supporter_back_right": -2.0 - 1.0j,
    "supporter_far_up": 3.0 + 0.0j,
    "supporter_wide_left": 1.5 + 3.5j,
    "supporter_wide_right": 1.5 - 3.5j,
    "supporter_far_left": 3.0 + 3.0j,
    "supporter_far_right": 3.0 - 3.0j,
}


@dataclass(frozen=True, slots=True)
class Slot:
    """A place in the formation: a unique ``name`` such as ``"defender_left"`` and its target, m."""

    name: str
    target: complex

    @property
    def role(self) -> str:
        """The role the slot plays, one of :data:`ROLES` (``"defender_left"`` -> ``"defender"``)."""
        return self.name.partition("_")[0]


@dataclass(frozen=True, slots=True)
class Assignment:
    """Who takes which slot: ``slots[k]`` belongs to ``robot_ids[k]``; ids ascending, alive robots only."""

    robot_ids: tuple[int, ...]
    slots: tuple[Slot, ...]

    def slot_of(self, robot_id: int) -> Slot | None:
        """The slot of ``robot_id``, or None when it has none (dead, or not listed)."""
        for rid, slot in zip(self.robot_ids, self.slots, strict=True):
            if rid == robot_id:
                return slot
        return None

    def robot_of(self, name: str) -> int | None:
        """The robot holding slot ``name``, or None when the slot is empty."""
        for rid, slot in zip(self.robot_ids, self.slots, strict=True):
            if slot.name == name:
                return rid
        return None


@dataclass(frozen=True, slots=True)
class _Region:
    """Where a target may stand: the closed ``box`` (x0, x1, y0, y1) less the open boxes ``holes``, m."""

    box: tuple[float, float, float, float]
    holes: tuple[tuple[float, float, float, float], ...]


# ---------------------------------------------------------------------------------------------
# Formation


def keeper_slot(ball: complex, field: protocol.Field, game_state: str = "RUNNING") -> Slot:
    """The keeper's slot: on an arc of radius KEEPER_ARC_M around our goal centre, facing the ball.

    Stays in front of the goal mouth, KEEPER_INSET_M inside our defense area and, in STOP or HALT,
    away from the ball. Only a ball straight behind our goal centre is a switch point.
    """
    ball = _checked_ball(ball)
    goal = complex(-field.length_m / 2, 0.0)
    offset = ball - goal
    heading = 0.0 if offset == 0 else min(max(math.atan2(offset.imag, offset.real), -math.pi / 2), math.pi / 2)
    want = goal + KEEPER_ARC_M * complex(math.cos(heading), math.sin(heading))
    half_goal = field.goal_width_m / 2
    want = complex(want.real, min(max(want.imag, -half_goal), half_goal))
    x0 = -field.length_m / 2 + FIELD_MARGIN_M
    half = field.defense_width_m / 2 - KEEPER_INSET_M
    region = _Region((x0, max(x0, goal.real + field.defense_depth_m - KEEPER_INSET_M), -half, half), ())
    return Slot(KEEPER, _nearest_legal(want, region, _ball_disc(ball, field, game_state, keeper=True)))


def formation(ball: complex, n_field: int, field: protocol.Field, game_state: str = "RUNNING") -> tuple[Slot, ...]:
    """The first ``n_field`` field slots of :data:`FIELD_SLOTS` with their targets for this ball.

    Each slot's target is the nearest legal point to its wish, placed in priority order. Wishes: the
    attacker behind the ball on the line to the opponents' goal, ATTACKER_STANDOFF_M away (STOP, HALT:
    the STOP distance); defenders on our grown defense area's outline around the goal-to-ball line;
    supporters at fixed offsets around a centre that follows the ball (clamped, see _SUPPORTER_OFFSET_M).
    Legal: FIELD_MARGIN_M inside the field, robot radius + DEFENSE_MARGIN_M outside both defense areas,
    MIN_SPACING_M from every slot placed before, and ATTACKER_STANDOFF_M (STOP, HALT: STOP_DISTANCE_M +
    radius + STOP_MARGIN_M) from the ball.

    Targets move continuously with the ball except at switch points, where a wish that is not legal
    has two nearest legal points: the ball in or next to a defense area, or next to a field line with
    a wish beyond it (the attacker or a defender goes round the ball or the area by one side or the
    other), a supporter meeting the ball or the attacker (only once the supporters' centre has stopped
    following the ball), and the ball at the opponents' goal centre.
    """
    ball = _checked_ball(ball)
    if not 0 <= n_field <= len(FIELD_SLOTS):
        raise ValueError(f"n_field must be in 0..{len(FIELD_SLOTS)}, got {n_field}")
    region = _field_region(field)
    discs = _ball_disc(ball, field, game_state, keeper=False)
    names = FIELD_SLOTS[:n_field]
    wishes = _wishes(ball, field, discs[0][1], names)
    slots = []
    for name in names:
        target = _nearest_legal(wishes[name], region, discs)
        slots.append(Slot(name, target))
        discs.append((target, MIN_SPACING_M))
    if game_state in ("STOP", "HALT"):  # and then off the other team's area, in priority order
        targets = [s.target for s in slots]
        x0, x1, y0, y1 = region.holes[1]
        grown = (x0 - THEIR_AREA_DISTANCE_M, x1, y0 - THEIR_AREA_DISTANCE_M, y1 + THEIR_AREA_DISTANCE_M)
        kept = _Region(region.box, (region.holes[0], grown))
        for k, target in enumerate(targets):
            if _in_hole(target, grown):
                others = [(t, MIN_SPACING_M) for j, t in enumerate(targets) if j != k]
                targets[k] = _nearest_legal(target, kept, [discs[0], *others])
        slots = [Slot(s.name, t) for s, t in zip(slots, targets, strict=True)]
    return tuple(slots)


def _checked_ball(ball: complex) -> complex:
    ball = complex(ball)
    if not (math.isfinite(ball.real) and math.isfinite(ball.imag)):
        raise ValueError(f"ball position must be finite, got {ball}")
    return ball


def _ball_disc(ball: complex, field: protocol.Field, game_state: str, keeper: bool) -> list[tuple[complex, float]]:
    """The disc around the ball that targets keep out of, as a list of (centre, radius) to grow."""
    if game_state not in protocol.GAME_STATES:
        raise ValueError(f"game_state must be one of {', '.join(protocol.GAME_STATES)}, got {game_state!r}")
    if game_state != "RUNNING":  # HALT too: robots may be released into STOP at any moment
        return [(ball, STOP_DISTANCE_M + field.robot_radius_m + STOP_MARGIN_M)]
    # While running the keeper may go for the ball; field players keep out of the attacker's way.
    return [] if keeper else [(ball, ATTACKER_STANDOFF_M)]


def _field_region(field: protocol.Field) -> _Region:
    half_l, half_w = field.length_m / 2, field.width_m / 2
    grow = field.robot_radius_m + DEFENSE_MARGIN_M
    front = half_l - field.defense_depth_m - grow  # |x| of a grown defense area's front face
    side = field.defense_width_m / 2 + grow
    beyond = half_l + 1.0  # holes reach past the goal lines, so only their open sides bound the region
    box = (-half_l + FIELD_MARGIN_M, half_l - FIELD_MARGIN_M, -half_w + FIELD_MARGIN_M, half_w - FIELD_MARGIN_M)
    return _Region(box, ((-beyond, -front, -side, side), (front, beyond, -side, side)))


def _wishes(ball: complex, field: protocol.Field, standoff_m: float, names: tuple[str, ...]) -> dict[str, complex]:
    """Where each field slot in ``names`` would stand if nothing were in the way, m."""
    to_goal = complex(field.length_m / 2, 0.0) - ball
    ahead = to_goal / abs(to_goal) if to_goal != 0 else 1.0 + 0j  # at the goal centre any side will do
    wishes = {"attacker": ball - standoff_m * ahead}
    wishes.update(_defender_wishes(ball, field))
    wishes.update(_supporter_wishes(ball, field, [n for n in names if n in _SUPPORTER_OFFSET_M]))
    return wishes


def _supporter_wishes(ball: complex, field: protocol.Field, names: list[str]) -> dict[str, complex]:
    """The supporters' points: offsets from a centre, the ball clamped to where they all fit."""
    if not names:
        return {}
    scale = min(1.0, field.length_m / 12.0, field.width_m / 9.0)  # offsets are laid out for Division A
    offsets = [scale * _SUPPORTER_OFFSET_M[n] for n in names]
    grow = field.robot_radius_m + DEFENSE_MARGIN_M
    front = field.length_m / 2 - field.defense_depth_m - grow
    side = field.width_m / 2 - FIELD_MARGIN_M
    # Up-field they may reach the opponents' front face; back they stay DEFENDER_GAP_M off ours.
    x = _clamp_mid(
        ball.real, -front + DEFENDER_GAP_M - min(o.real for o in offsets), front - max(o.real for o in offsets)
    )
    y = _clamp_mid(ball.imag, -side - min(o.imag for o in offsets), side - max(o.imag for o in offsets))
    return {n: complex(x, y) + o for n, o in zip(names, offsets, strict=True)}


def _clamp_mid(value: float, low: float, high: float) -> float:
    """``value`` clamped to [low, high]; the midpoint when the interval is empty (a tiny field)."""
    return (low + high) / 2 if low > high else min(max(value, low), high)


def _defender_wishes(ball: complex, field: protocol.Field) -> dict[str, complex]:
    """Defender points on our grown defense area's outline, the centre one on the goal-to-ball line.

    The outline runs from the +y side at the field margin, along the front face, to the -y side; the
    group slides along it as a whole so every defender stays on it (and DEFENDER_STEP_M apart).
    """
    half_l = field.length_m / 2
    grow = field.robot_radius_m + DEFENSE_MARGIN_M
    depth = field.defense_depth_m + grow  # goal line to the grown front face
    side = field.defense_width_m / 2 + grow
    start_x = -half_l + FIELD_MARGIN_M
    run = max(0.0, -half_l + depth - start_x)  # length of each side piece
    total = 2 * run + 2 * side
    offset = ball + half_l  # from our goal centre
    heading = 0.0 if offset == 0 else min(max(math.atan2(offset.imag, offset.real), -math.pi / 2), math.pi / 2)
    cos, sin = math.cos(heading), math.sin(heading)
    # Where the goal-to-ball ray leaves the grown box: the front face or a side, whichever comes first.
    reach = min(depth / cos if cos > 0 else math.inf, side / abs(sin) if sin != 0 else math.inf)
    exit_x, exit_y = reach * cos - half_l, reach * sin
    if exit_x < -half_l + depth - 1e-12:  # on a side
        along = exit_x - start_x if exit_y > 0 else total - (exit_x - start_x)
    else:
        along = run + (side - exit_y)
    span = max(abs(o) for o in _DEFENDER_OFFSET_M.values())
    along = min(max(along, span), total - span)

    def point(s: float) -> complex:
        if s <= run:
            return complex(start_x + s, side)
        if s <= run + 2 * side:
            return complex(-half_l + depth, side - (s - run))
        return complex(start_x + (total - s), -side)

    return {name: point(along + o) for name, o in _DEFENDER_OFFSET_M.items()}


# ---------------------------------------------------------------------------------------------
# The nearest legal point: the wish itself, or the nearest point of the legal set's boundary


def _nearest_legal(wish: complex, region: _Region, discs: list[tuple[complex, float]]) -> complex:
    """The point of ``region`` outside every open disc (centre, radius) nearest to ``wish``.

    Active set: the nearest point under only the constraints seen violated so far is the answer once
    it violates none of the others (the true legal set lies inside the relaxed one); otherwise the
    violated ones join and it is solved again. The set only grows, so this ends.
    """
    x0, x1, y0, y1 = region.box
    clamped = complex(min(max(wish.real, x0), x1), min(max(wish.imag, y0), y1))
    holes = [h for h in region.holes if _in_hole(clamped, h)]
    near = [d for d in discs if _in_disc(clamped, d)]
    if not holes and not near:  # the nearest box point is legal, so nothing nearer can be
        return clamped
    while True:
        best = _relaxed_nearest(wish, region.box, holes, near)
        if best is None:  # the discs cover every legal point (not on a real field): spacing yields
            return clamped if not discs else _nearest_legal(wish, region, [])
        more_holes = [h for h in region.holes if h not in holes and _in_hole(best, h)]
        more_discs = [d for d in discs if d not in near and _in_disc(best, d)]
        if not more_holes and not more_discs:
            return best
        holes += more_holes
        near += more_discs


def _in_hole(z: complex, hole: tuple[float, float, float, float]) -> bool:
    """Strictly inside the open box (a point on its outline is legal)."""
    x0, x1, y0, y1 = hole
    return x0 + _TOL_M < z.real < x1 - _TOL_M and y0 + _TOL_M < z.imag < y1 - _TOL_M


def _in_disc(z: complex, disc: tuple[complex, float]) -> bool:
    return abs(z - disc[0]) < disc[1] - _TOL_M


def _relaxed_nearest(wish: complex, box: tuple, holes: list, discs: list) -> complex | None:
    """The nearest point to ``wish`` in ``box`` outside ``holes`` and ``discs``, or None if there is none.

    The nearest point is the wish, or on one boundary curve (a box edge line or a circle): the wish's
    projection onto it or where it meets another curve. Those candidates are complete; the nearest
    legal one wins, ties to the first generated (a fixed order), so the answer is deterministic.
    """
    x0, x1, y0, y1 = box
    xs = [x0, x1, *(x for h in holes for x in h[:2] if x0 < x < x1)]
    ys = [y0, y1, *(y for h in holes for y in h[2:] if y0 < y < y1)]
    points = [wish, *(complex(x, wish.imag) for x in xs), *(complex(wish.real, y) for y in ys)]
    points += [complex(x, y) for x in xs for y in ys]
    for k, (centre, radius) in enumerate(discs):
        away = wish - centre
        # The wish on a disc's centre: every point of its circle is as near, so any fixed one will do.
        points.append(centre + radius * (away / abs(away) if away != 0 else 1.0))
        points += _line_circle(xs, centre, radius, vertical=True)
        points += _line_circle(ys, centre, radius, vertical=False)
        for other, other_radius in discs[k + 1 :]:
            points += _circle_circle(centre, radius, other, other_radius)
    for z in sorted(points, key=lambda z: abs(z - wish)):  # sorted() is stable: ties keep their order
        inside = x0 - _TOL_M <= z.real <= x1 + _TOL_M and y0 - _TOL_M <= z.imag <= y1 + _TOL_M
        if inside and not any(_in_hole(z, h) for h in holes) and not any(_in_disc(z, d) for d in discs):
            return z
    return None


def _line_circle(lines: list[float], centre: complex, radius: float, vertical: bool) -> list[complex]:
    """Where the lines x = c (vertical) or y = c meet the circle: both roots, none where they miss."""
    across, along = (centre.real, centre.imag) if vertical else (centre.imag, centre.real)
    points = []
    for c in lines:
        h2 = radius**2 - (c - across) ** 2
        if h2 >= 0:
            half = math.sqrt(h2)
            for b in (along + half, along - half):
                points.append(complex(c, b) if vertical else complex(b, c))
    return points


def _circle_circle(c1: complex, r1: float, c2: complex, r2: float) -> list[complex]:
    """Where two circles meet: both roots, none where they miss or share a centre."""
    link = c2 - c1
    d = abs(link)
    if d == 0:
        return []
    a = (r1**2 - r2**2 + d**2) / (2 * d)
    h2 = r1**2 - a**2
    if h2 < 0:
        return []
    unit = link / d
    base = c1 + a * unit
    half = 1j * unit * math.sqrt(h2)
    return [base + half, base - half]


# ---------------------------------------------------------------------------------------------
# Assignment


def assign(
    robot_ids: Sequence[int],
    positions: Sequence[complex] | np.ndarray,
    ball: complex,
    field: protocol.Field,
    keeper_id: int | None = None,
    alive: Iterable[int] | np.ndarray | None = None,
    previous: Assignment | None = None,
    game_state: str = "RUNNING",
    hysteresis_m: float = HYSTERESIS_M,
) -> Assignment:
    """Slots for the alive robots: the keeper slot and the first ``n_alive - 1`` field slots.

    Args:
        robot_ids: our robots' ids, shape (N,), any order, no duplicates.
        positions: their positions, complex, shape (N,), m.
        ball: the ball, m (the last known position when vision has lost it).
        keeper_id: the keeper's id (the referee's); when it is dead or None nobody takes the keeper
            slot (only the referee's keeper may enter our defense area).
        alive: ids whose agent is alive, or a bool array of shape (N,); None = all. Dead robots get no slot.
        previous: the last assignment: a robot keeping its slot there gets ``hysteresis_m`` off its cost.
        game_state: one of ``protocol.GAME_STATES``.

    The field robots take the field slots by a minimum-cost matching of plain distance, not squared:
    the bonus is then in metres of travel, and a least total distance has no crossing paths. A change
    of k robots' slots happens only when it saves more than k * ``hysteresis_m``. Input order never
    matters: everything is computed on the robots sorted by id, ties go to the lower id.
    """
    ids, where = _alive_sorted(robot_ids, positions, alive)
    if not ids:
        return Assignment((), ())
    before = (
        {} if previous is None else {rid: s.name for rid, s in zip(previous.robot_ids, previous.slots, strict=True)}
    )
    keeper = keeper_slot(ball, field, game_state)
    k = ids.index(keeper_id) if keeper_id in ids else None  # dead or unnamed: nobody keeps goal
    if k is None and len(ids) > len(FIELD_SLOTS):  # 16 robots and no keeper: the highest ids get no slot
        ids, where = ids[: len(FIELD_SLOTS)], where[: len(FIELD_SLOTS)]
    rest = [i for i in range(len(ids)) if i != k]
    slots = formation(ball, len(rest), field, game_state)
    cost = np.abs(where[rest][:, None] - np.array([s.target for s in slots], dtype=complex)[None, :])
    column_of = {s.name: j for j, s in enumerate(slots)}
    for row, i in enumerate(rest):
        j = column_of.get(before.get(ids[i]))
        if j is not None:
            cost[row, j] -= hysteresis_m
    columns = min_cost_matching(cost)
    chosen = [keeper] * len(ids)  # the keeper's entry stays only when k is one
    for i, column in zip(rest, columns, strict=True):
        chosen[i] = slots[column]
    return Assignment(tuple(ids), tuple(chosen))


def _alive_sorted(robot_ids, positions, alive) -> tuple[list[int], np.ndarray]:
    """The alive robots' ids ascending and their positions (complex, shape (n,))."""
    ids = [int(r) for r in robot_ids]
    where = np.asarray(positions, dtype=complex).reshape(-1)
    if len(where) != len(ids):
        raise ValueError(f"{len(ids)} robot ids but {len(where)} positions")
    if len(set(ids)) != len(ids):
        raise ValueError(f"duplicate robot ids in {ids}")
    if not np.all(np.isfinite(where)):
        raise ValueError("robot positions must be finite")
    if alive is None:
        keep = [True] * len(ids)
    elif isinstance(alive, np.ndarray) and alive.dtype == bool:
        if alive.shape != (len(ids),):
            raise ValueError(f"alive mask of shape {alive.shape}, expected ({len(ids)},)")
        keep = alive.tolist()
    else:
        alive = list(alive)
        if any(isinstance(r, bool | np.bool_) for r in alive):  # True would silently mean robot 1
            raise ValueError("alive is a set of ids; pass a mask as a numpy bool array")
        alive_ids = {int(r) for r in alive}
        keep = [r in alive_ids for r in ids]
    order = sorted((r, i) for i, r in enumerate(ids) if keep[i])
    return [r for r, _ in order], where[[i for _, i in order]]


# ---------------------------------------------------------------------------------------------
# Minimum-cost matching


def min_cost_matching(cost: np.ndarray) -> tuple[int, ...]:
    """The column each row takes in a minimum-cost matching of every row, shape (n, m) with n <= m.

    Exact and deterministic: costs are compared as integer multiples of COST_RESOLUTION_M, and among
    equal totals the lexicographically smallest columns (row 0 first) win, so ties never depend on
    the algorithm's internals. Shortest augmenting paths with potentials (Kuhn-Munkres), O(n^2 m).
    """
    cost = np.asarray(cost, dtype=float)
    if cost.ndim != 2 or cost.shape[0] > cost.shape[1]:
        raise ValueError(f"cost must be (n, m) with n <= m, got shape {cost.shape}")
    if not np.all(np.abs(cost) < 1e9):  # so the micrometre counts fit an int64
        raise ValueError("costs must be finite and below 1e9 in magnitude")
    n, m = cost.shape
    if n == 0:
        return ()
    # Ties broken by a perturbation below one resolution step: column j of row i adds j * m**(n-1-i),
    # whose sums are distinct base-m numbers (so the optimum is unique) and all smaller than m**n.
    base = m**n
    weights = [m ** (n - 1 - i) for i in range(n)]
    quantized = np.rint(cost / COST_RESOLUTION_M).astype(np.int64)
    tie = np.arange(m)[None, :] * np.array(weights, dtype=object)[:, None]
    if (int(np.abs(quantized).max()) + 1) * base < 2**62:  # the usual case: numpy's int64 does it at once
        exact = (quantized * base + tie.astype(np.int64)).tolist()
    else:
        exact = (quantized.astype(object) * base + tie).tolist()
    return _kuhn_munkres(exact, n, m)


def _kuhn_munkres(cost: list[list[int]], n: int, m: int) -> tuple[int, ...]:
    """Exact integer Kuhn-Munkres on ``cost`` (n rows of m, n <= m); returns the column of each row.

    Duals ``u, v`` keep every reduced cost ``cost[i][j] - u[i] - v[j]`` >= 0 and matched pairs at 0;
    each free row gets matched along a shortest alternating path (Dijkstra on reduced costs), after
    which the duals move so that stays true. v only ever falls, so free columns keep v = 0 (n < m).
    """
    u, v = [0] * n, [0] * m
    row_of, col_of = [-1] * m, [-1] * n
    if n == m:  # warm start: each column priced at its cheapest row, which takes it if still free
        for j, column in enumerate(zip(*cost, strict=True)):
            v[j] = min(column)
            i = column.index(v[j])
            if col_of[i] < 0:
                row_of[j], col_of[i] = i, j
    for root in range(n):
        if col_of[root] >= 0:
            continue
        row = cost[root]
        dist = [row[j] - u[root] - v[j] for j in range(m)]  # reduced path length to each column
        pred = [root] * m  # the row before each column on its shortest path
        todo, done = list(range(m)), []
        while True:
            j = min(todo, key=dist.__getitem__)
            todo.remove(j)
            if row_of[j] < 0:  # a free column: the path ends here
                break
            done.append(j)
            i = row_of[j]
            ci, ui, dj = cost[i], u[i], dist[j]
            for k in todo:
                through = dj + ci[k] - ui - v[k]
                if through < dist[k]:
                    dist[k], pred[k] = through, i
        end = dist[j]
        for k in done:  # columns settled nearer than the end: keep their matched pairs tight
            v[k] += dist[k] - end
            u[row_of[k]] -= dist[k] - end
        u[root] += end
        while True:  # flip the path: each column on it takes the row before it
            i = pred[j]
            row_of[j] = i
            j, col_of[i] = col_of[i], j
            if i == root:
                break
    return tuple(col_of)


# ---------------------------------------------------------------------------------------------
# The wire


def to_wire(assignment: Assignment, frame: int) -> protocol.Assignment:
    """The wire message of ``assignment`` for world frame ``frame``: (robot_id, slot name, x, y) per robot."""
    roles = tuple(
        (rid, s.name, float(s.target.real), float(s.target.imag))
        for rid, s in zip(assignment.robot_ids, assignment.slots, strict=True)
    )
    return protocol.Assignment(frame, roles)


def from_wire(message: protocol.Assignment) -> Assignment:
    """An :class:`Assignment` from the wire (e.g. to seed ``previous`` after an agent restarts)."""
    roles = sorted(message.roles)
    return Assignment(tuple(r[0] for r in roles), tuple(Slot(r[1], complex(r[2], r[3])) for r in roles))

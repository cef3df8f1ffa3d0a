"""Team coordination: roles, a formation that moves with the ball, and one assignment every agent agrees on.

Every planner agent runs :func:`assign` on the same world frame and gets the same answer, whatever
order the robots are listed in, so no process hands out roles and none is a single point of failure.

- :func:`keeper_slot` and :func:`formation` turn the ball into targets (dynamic targets): the keeper
  on a short arc in front of our goal, then the field slots in priority order (attacker, defenders,
  supporters). Each target is the nearest legal point to where its slot would like to stand: inside
  the field, outside both defense areas (the keeper: inside ours), apart from the slots placed before
  it and, in STOP, away from the ball.
- :func:`assign` gives the keeper id the keeper slot and the other alive robots the first field slots
  by a minimum-cost matching (:func:`min_cost_matching`: scipy's exact solver on integer costs, with a
  fixed tie-break) of travel distance, with a bonus for keeping the previous slot (hysteresis). Robots
  whose agent is not alive get no slot; with fewer robots the lowest-priority slots stay empty.

Positions are complex ``x + 1j*y`` in the SSL field frame (origin at the field centre, our goal at
``x = -length/2``). Pure: no I/O, no clock (the per-field geometry and tie-break tables are memoised).
The formation and the costs of the matching are compiled (:mod:`jit_formation`, bit for bit the
scalar Python it replaced, tests/coordination_reference.py); the rare exact placement stays Python.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Iterable, Sequence  # noqa: UP035 (the purity test admits typing, not collections.abc)

import numpy as np
from scipy.optimize import linear_sum_assignment

from team_planner.planning import jit_formation, protocol

ROLES = ("keeper", "attacker", "defender", "supporter")
KEEPER = "keeper"

FIELD_MARGIN_M = 0.2  # targets stay this far inside the field lines
DEFENSE_MARGIN_M = 0.1  # field targets stay robot radius + this outside both defense areas
KEEPER_INSET_M = 0.25  # keeper this deep inside our defense area: 0.25 + 0.19 m from any field target
MIN_SPACING_M = 0.4  # between any two targets
STOP_DISTANCE_M = 0.5  # the rule in STOP (and HALT): robots keep this plus their radius from the ball
STOP_MARGIN_M = 0.1  # beyond the rule, so a robot that overshoots its target a little is still legal
ATTACKER_STANDOFF_M = 0.2  # ball centre to attacker centre while running; other field targets keep it too
KEEPER_ARC_M = 0.5  # keeper distance from our goal centre
DEFENDER_STEP_M = 0.6  # along the defense-area outline: even around a corner that leaves 0.6/sqrt(2) > 0.4 m
DEFENDER_GAP_M = 0.6  # supporters stay this far up-field of our defense area's grown front face
HALFWAY_MARGIN_M = 0.1  # kickoffs: field targets stay radius + this inside our half
PENALTY_BEHIND_M = 1.0  # penalties: the rule's distance behind the ball (plus radius and STOP_MARGIN_M)
THEIR_AREA_DISTANCE_M = 0.2  # STOP and free kicks (SSL rules): body to the other team's defense area
CORRIDOR_STEP_M = 0.25  # a ball placement's line is kept clear as discs this far apart along it
HYSTERESIS_M = 0.3  # bonus per robot for keeping its slot: a swap of k robots must save k times this
COST_RESOLUTION_M = 1e-6  # costs are compared as integer micrometres: exact, and equal costs really tie

_TOL_M = 1e-9  # a candidate on a constraint's boundary counts as legal
_EXACT_BUDGET = 2**53  # doubles hold every integer below this exactly
_MEMO_LIMIT = 64  # memo tables are dropped beyond this many entries (many fields or matrix shapes)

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

_FIELD_COLUMN = {name: j for j, name in enumerate(FIELD_SLOTS)}  # slot name -> index (cost column)
_DEFENDER_OFFSETS_M = tuple(_DEFENDER_OFFSET_M.values())  # centre, left, right
_DEFENDER_SPAN_M = max(abs(o) for o in _DEFENDER_OFFSETS_M)
_HALF_PI = math.pi / 2


@dataclass(frozen=True, slots=True)
class Slot:
    """A place in the formation: a unique ``name`` such as ``"defender_left"`` and its target, m."""

    name: str
    target: complex

    @property
    def role(self) -> str:
        """The role the slot plays, one of :data:`ROLES` (``"defender_left"`` -> ``"defender"``)."""
        return self.name.partition("_")[0]


# Slot(name, target) runs the frozen dataclass __init__, one object.__setattr__ per field; the formation
# makes a dozen per frame, so it fills the same two slots through their descriptors, a third faster.
_SLOT_NAME, _SLOT_TARGET = Slot.name.__set__, Slot.target.__set__


def _slot(name: str, target: complex) -> Slot:
    """``Slot(name, target)``, built without the frozen ``__init__`` (same object, equal and hashing alike)."""
    slot = object.__new__(Slot)
    _SLOT_NAME(slot, name)
    _SLOT_TARGET(slot, target)
    return slot


def _slots(names: Sequence[str], targets: list[complex]) -> tuple[Slot, ...]:
    """``tuple(map(_slot, names, targets))`` in C-level loops, without a Python frame per slot."""
    slots = list(map(object.__new__, [Slot] * len(targets)))
    list(map(_SLOT_NAME, slots, names))  # the setters return None: the lists only drive the loops
    list(map(_SLOT_TARGET, slots, targets))
    return tuple(slots)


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


@dataclass(frozen=True, slots=True)
class _Geometry:
    """What the formation needs of one field, worked out once per field, m.

    Every value is computed by the same expression, in the same order, as where it is used, so the
    targets come out bit for bit as if it were computed inline each time.
    """

    region: _Region  # the field targets' legal set, for the exact (slow) path
    keeper_region: _Region
    our_goal: complex  # its centre
    half_goal_m: float
    # The kernel's view (jit_formation.field_costs), read-only arrays: ``packed`` (GEOMETRY_SIZE,) the
    # field box, the grown defense areas' |x| front and |y| side (a clamped point beyond both is inside
    # one; tolerance included), their goal's x and our grown area's outline (see
    # jit_formation._defender_wishes); ``offsets`` (15,) the supporters' offsets per field slot, scaled
    # to the field, 0 for the others; ``bounds`` (16, 4) per slot count the supporters' centre bounds
    # (x low, x high, y low, y high), NaN where no supporter is in use.
    packed: np.ndarray = dataclasses.field(compare=False)
    offsets: np.ndarray = dataclasses.field(compare=False)
    bounds: np.ndarray = dataclasses.field(compare=False)


_GEOMETRY: dict[tuple, _Geometry] = {}
_UNLIMITED = (-math.inf, math.inf)


def _geometry(field: protocol.Field, x_limits: tuple[float, float] = _UNLIMITED) -> _Geometry:
    """The memoised :class:`_Geometry` of ``field``, its field targets' x kept within ``x_limits``, m."""
    key = (field, x_limits)
    g = _GEOMETRY.get(key)
    if g is None:
        if len(_GEOMETRY) >= _MEMO_LIMIT:
            _GEOMETRY.clear()
        g = _GEOMETRY[key] = _make_geometry(field, x_limits)
    return g


def _make_geometry(field: protocol.Field, x_limits: tuple[float, float] = _UNLIMITED) -> _Geometry:
    half_l, half_w = field.length_m / 2, field.width_m / 2
    grow = field.robot_radius_m + DEFENSE_MARGIN_M
    front = half_l - field.defense_depth_m - grow  # |x| of a grown defense area's front face
    side = field.defense_width_m / 2 + grow
    beyond = half_l + 1.0  # holes reach past the goal lines, so only their open sides bound the region
    box = (-half_l + FIELD_MARGIN_M, half_l - FIELD_MARGIN_M, -half_w + FIELD_MARGIN_M, half_w - FIELD_MARGIN_M)
    if x_limits != _UNLIMITED:  # a set piece's: within the field, and never an empty box
        high = min(max(x_limits[1], box[0]), box[1])
        box = (min(max(x_limits[0], box[0]), high), high, box[2], box[3])
    x0 = -field.length_m / 2 + FIELD_MARGIN_M
    half = field.defense_width_m / 2 - KEEPER_INSET_M
    keeper_box = (x0, max(x0, -field.length_m / 2 + field.defense_depth_m - KEEPER_INSET_M), -half, half)
    depth = field.defense_depth_m + grow
    start_x = -half_l + FIELD_MARGIN_M
    run = max(0.0, -half_l + depth - start_x)
    scale = min(1.0, field.length_m / 12.0, field.width_m / 9.0)  # offsets are laid out for Division A
    offsets = tuple(scale * _SUPPORTER_OFFSET_M[name] if name in _SUPPORTER_OFFSET_M else 0j for name in FIELD_SLOTS)
    # The holes are mirror images (a - b == -(b - a) exactly in IEEE arithmetic) whose far ends lie
    # beyond the box: a clamped point is inside one iff |x| > front + tol and |y| < side - tol.
    packed = (
        *(*box, front + _TOL_M, side - _TOL_M, field.length_m / 2),
        *(half_l, depth, side, start_x, run, 2 * run + 2 * side),
        *(-half_l + depth, run + 2 * side, -half_l + depth - 1e-12, 2 * run + 2 * side - _DEFENDER_SPAN_M),
    )
    bounds = [_supporter_bounds(field, offsets, n, box) or (math.nan,) * 4 for n in range(len(FIELD_SLOTS) + 1)]
    return _Geometry(
        region=_Region(box, ((-beyond, -front, -side, side), (front, beyond, -side, side))),
        keeper_region=_Region(keeper_box, ()),
        our_goal=complex(-field.length_m / 2, 0.0),
        half_goal_m=field.goal_width_m / 2,
        packed=_frozen(np.array(packed)),
        offsets=_frozen(np.array(offsets)),
        bounds=_frozen(np.array(bounds)),
    )


def _frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


_DEFENDER_OFFSETS = _frozen(np.array(_DEFENDER_OFFSETS_M))
_SPACING_LIMIT_M = MIN_SPACING_M - _TOL_M  # a point nearer an earlier slot than this breaks its disc
_NO_ROBOTS = _frozen(np.empty(0, complex))
_NO_HELD = _frozen(np.empty(0, np.int64))


def _supporter_bounds(field: protocol.Field, offsets: tuple[complex, ...], n: int, box: tuple) -> tuple | None:
    """Where the supporters' centre may go so that all supporters among the first ``n`` slots fit
    (in x also within ``box``, where they can: otherwise the box clamps them)."""
    used = [o for name, o in zip(FIELD_SLOTS[:n], offsets, strict=False) if name in _SUPPORTER_OFFSET_M]
    if not used:
        return None
    grow = field.robot_radius_m + DEFENSE_MARGIN_M
    front = field.length_m / 2 - field.defense_depth_m - grow
    side = field.width_m / 2 - FIELD_MARGIN_M
    # Up-field they may reach the opponents' front face; back they stay DEFENDER_GAP_M off ours.
    x = (-front + DEFENDER_GAP_M - min(o.real for o in used), front - max(o.real for o in used))
    low, high = max(x[0], box[0] - min(o.real for o in used)), min(x[1], box[1] - max(o.real for o in used))
    x = (low, high) if low <= high else x
    return (*x, -side - min(o.imag for o in used), side - max(o.imag for o in used))


# ---------------------------------------------------------------------------------------------
# Formation


@dataclass(frozen=True, slots=True)
class _Rules:
    """What a game state asks of the targets (see docs/protocol.md): field slots keep the STOP
    distance from the ball (else ATTACKER_STANDOFF_M), the keeper too; the field slots' x within
    ``x_limits``; the attacker behind the ball at ATTACKER_STANDOFF_M whatever the others keep
    (``kicker``); ``corridor``: the ball placement line kept clear, (from, to) m (of ours: by all
    but the placer, the attacker)."""

    stop_disc: bool = False
    keeper_disc: bool = False
    x_limits: tuple[float, float] = _UNLIMITED
    kicker: bool = False
    corridor: tuple[complex, complex] | None = None
    their_area: bool = False  # field slots keep THEIR_AREA_DISTANCE_M more from the other team's area


_RUNNING = _Rules()
_STOPPED = _Rules(stop_disc=True, keeper_disc=True)
_STOP = _Rules(stop_disc=True, keeper_disc=True, their_area=True)
_OUR_FREE_KICK = _Rules(their_area=True)


def _rules(game_state: str, game_team: str | None, ball: complex, field: protocol.Field, designated) -> _Rules:
    """The :class:`_Rules` of a game state; ValueError for an unknown or inconsistent one."""
    if game_state == "RUNNING" and game_team is None:  # the common case first
        return _RUNNING
    if game_state not in protocol.GAME_STATES:
        raise ValueError(f"game_state must be one of {', '.join(protocol.GAME_STATES)}, got {game_state!r}")
    if (problem := protocol.game_problem(game_state, game_team, designated)) is not None:
        raise ValueError(problem.partition(": ")[2])
    ours = game_team == "ours"
    if game_state in ("STOP", "HALT"):  # HALT too: robots may be released into STOP at any moment
        return _STOP
    if game_state == "TIMEOUT":
        return _STOPPED
    if game_state == "FREE_KICK":
        return _OUR_FREE_KICK if ours else _STOP
    if game_state == "BALL_PLACEMENT":
        return _Rules(True, True, kicker=ours, corridor=(ball, complex(designated)))  # ours: off our placer's way
    step, r = 0.01, field.robot_radius_m  # limits that follow the ball are rounded outwards to 1 cm (memo keys)
    if game_state in ("PREPARE_KICKOFF", "KICKOFF"):
        return _Rules(True, True, (-math.inf, -(r + HALFWAY_MARGIN_M)), kicker=ours)
    behind = PENALTY_BEHIND_M + r + STOP_MARGIN_M
    if ours:  # penalties: the others behind the ball, as the kick goes
        return _Rules(True, True, (-math.inf, math.floor((ball.real - behind) / step) * step), kicker=True)
    return _Rules(True, True, (math.ceil((ball.real + behind) / step) * step, math.inf))


SLOW_STATES = ("STOP", "TIMEOUT", "BALL_PLACEMENT")  # our robots drive at most the STOP speed (not in ours)
NEAR_THEIR_AREA_STATES = ("STOP", "FREE_KICK")  # robots keep THEIR_AREA_DISTANCE_M from the other team's area


def our_area_depth_m(z, field: protocol.Field):
    """How deep ``z`` (complex, or an array of them) lies inside our defense area, m: the
    distance to its nearest edge on the field's side, negative outside."""
    front = -field.length_m / 2 + field.defense_depth_m - np.real(z)
    side = field.defense_width_m / 2 - np.abs(np.imag(z))
    return np.minimum(front, side)


def keeps_off_ball(game_state: str, game_team: str | None) -> bool:
    """Whether every robot of ours keeps the STOP distance from the ball, on its way too: in STOP
    and timeouts, and in the other team's set pieces (in ours, our kicker goes to the ball)."""
    return game_state in ("STOP", "TIMEOUT") or (game_team == "theirs" and game_state in protocol.SET_PIECES)


def keeper_slot(
    ball: complex, field: protocol.Field, game_state: str = "RUNNING", game_team: str | None = None, designated=None
) -> Slot:
    """The keeper's slot: on an arc of radius KEEPER_ARC_M around our goal centre, facing the ball.

    Stays in front of the goal mouth, KEEPER_INSET_M inside our defense area and, but while
    running, away from the ball. Only a ball straight behind our goal centre is a switch point.
    """
    ball = _checked_ball(ball)
    rules = _rules(game_state, game_team, ball, field, designated)
    return _slot(KEEPER, _keeper_target(ball, field, _geometry(field), rules))


def _keeper_target(ball: complex, field: protocol.Field, g: _Geometry, rules: _Rules) -> complex:
    """:func:`keeper_slot`'s target (clamps as conditionals, not min/max calls: same values, faster)."""
    offset = ball - g.our_goal
    heading = 0.0
    if offset != 0:
        heading = math.atan2(offset.imag, offset.real)
        heading = -_HALF_PI if heading < -_HALF_PI else heading
        heading = _HALF_PI if heading > _HALF_PI else heading
    want = g.our_goal + KEEPER_ARC_M * complex(math.cos(heading), math.sin(heading))
    y = want.imag
    y = -g.half_goal_m if y < -g.half_goal_m else y
    y = g.half_goal_m if y > g.half_goal_m else y
    discs = _ball_disc(ball, field, rules, keeper=True)
    if rules.corridor is not None:  # a ball placement: its line is kept clear
        lane = corridor_discs(*rules.corridor, discs[0][1])
        target = _nearest_legal(complex(want.real, y), g.keeper_region, discs + lane)
        if not any(_in_disc(target, d) for d in discs + lane):
            return target
        # the line crosses the whole goal mouth: the keeper leaves its area (it may) rather than stand on it
        return _nearest_legal(complex(want.real, y), _Region(g.region.box, g.region.holes[1:]), discs + lane)
    if discs:
        return _nearest_legal(complex(want.real, y), g.keeper_region, discs)
    x0, x1, y0, y1 = g.keeper_region.box  # no holes, no discs: _nearest_legal would only clamp
    x = want.real
    x = x0 if x < x0 else x
    x = x1 if x > x1 else x
    y = y0 if y < y0 else y
    return complex(x, y1 if y > y1 else y)


def formation(
    ball: complex,
    n_field: int,
    field: protocol.Field,
    game_state: str = "RUNNING",
    game_team: str | None = None,
    designated=None,
) -> tuple[Slot, ...]:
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

    Set pieces (``game_team``'s; ``designated``: a ball placement's target, m) add their rules, see
    :class:`_Rules` and docs/protocol.md.
    """
    ball = _checked_ball(ball)
    if not 0 <= n_field <= len(FIELD_SLOTS):
        raise ValueError(f"n_field must be in 0..{len(FIELD_SLOTS)}, got {n_field}")
    rules = _rules(game_state, game_team, ball, field, designated)
    (disc,) = _ball_disc(ball, field, rules, keeper=False)  # field slots always keep one
    targets, _, _ = _field_targets(ball, n_field, field, rules, disc)
    return _slots(FIELD_SLOTS[:n_field], targets)


def _field_targets(
    ball: complex,
    n: int,
    field: protocol.Field,
    rules: _Rules,
    disc: tuple[complex, float],
    robots: np.ndarray = _NO_ROBOTS,
    held: np.ndarray = _NO_HELD,
    hysteresis_m: float = 0.0,
) -> tuple[list[complex], np.ndarray, float]:
    """The targets of the first ``n`` field slots, m, and the matching's costs for ``robots``.

    :func:`formation`'s placement in priority order, all slots at once, compiled
    (:func:`jit_formation.field_costs`): a slot whose wish clamped to the field box is legal (outside
    both areas, the ball's ``disc`` and the discs of the slots before it) takes it, as
    :func:`_nearest_legal` would. Only a slot failing that goes through :func:`_nearest_legal` (see
    :func:`_settle`); mostly none does. ``robots`` (r,), m; ``held`` (r,) each one's previous field
    slot index or -1, which takes ``hysteresis_m`` off its cost. Returns the targets, the solver's
    integer costs (r, n) and the largest cost magnitude, m (from 1e9 on the costs are not computed).
    """
    if n == 0:
        return [], np.empty((robots.size, 0)), abs(hysteresis_m)
    g = _geometry(field, rules.x_limits)
    tables = _tie_break(robots.size, n)
    wishes, targets, first, distance, cost, largest_m = jit_formation.field_costs(
        *(ball, disc[1], n, g.packed, g.offsets, g.bounds, _DEFENDER_OFFSETS, disc[1] - _TOL_M, _SPACING_LIMIT_M),
        *(robots, held, hysteresis_m, COST_RESOLUTION_M, *tables),
    )
    if first == n and not (rules.kicker or rules.corridor or rules.their_area):
        return targets.tolist(), cost, largest_m
    targets, points = targets.tolist(), np.concatenate(([ball], targets))
    if first < n:
        front, side = float(g.packed[jit_formation.AREA_FRONT]), float(g.packed[jit_formation.AREA_SIDE])
        in_area = np.array([(z.real > front or z.real < -front) and -side < z.imag < side for z in targets])
        close = distance[: n + 1] < _thresholds(n, disc[1])  # (n + 1, n + 1): a disc broken
        _settle(first, wishes.tolist(), targets, points, in_area, close, g.region, disc)
    _set_piece(rules, ball, field, targets, points, disc)
    cost, largest_m = jit_formation.settled_costs(
        distance, points, robots, held, hysteresis_m, COST_RESOLUTION_M, *tables
    )
    return targets, cost, largest_m


def _set_piece(rules: _Rules, ball: complex, field: protocol.Field, targets, points, disc) -> None:
    """A set piece's rules on placed targets, in place (``targets``, ``points[1:]``): the attacker
    behind the ball at ATTACKER_STANDOFF_M (it stays MIN_SPACING_M from the others: they keep the
    STOP distance); then, in priority order, each target on a ball placement's line moved off it,
    and each target too near the other team's defense area (STOP and free kicks) moved out."""
    region = _geometry(field).region  # the kicker goes where the rules send it: the whole field
    if rules.kicker and targets:
        goal = complex(field.length_m / 2, 0.0)
        away = ball - goal
        wish = ball + ATTACKER_STANDOFF_M * (away / abs(away) if away != 0 else -1.0)
        targets[0] = points[1] = _nearest_legal(wish, region, [(ball, ATTACKER_STANDOFF_M)])
    if rules.their_area:
        _off_their_area(field, targets, points, disc)
    if rules.corridor is None:
        return
    lane = corridor_discs(*rules.corridor, disc[1])
    for k, target in enumerate(targets):
        if any(_in_disc(target, d) for d in lane) and not (rules.kicker and k == 0):  # our placer takes the line
            others = [(t, MIN_SPACING_M) for j, t in enumerate(targets) if j != k]
            targets[k] = points[1 + k] = _nearest_legal(target, region, [disc, *lane, *others])


def _off_their_area(field: protocol.Field, targets, points, disc) -> None:
    """Targets within THEIR_AREA_DISTANCE_M (plus radius and DEFENSE_MARGIN_M) of the other team's
    defense area moved to the nearest legal point outside, in priority order, in place."""
    g = _geometry(field)
    (x0, x1, y0, y1) = g.region.holes[1]
    grown = (x0 - THEIR_AREA_DISTANCE_M, x1, y0 - THEIR_AREA_DISTANCE_M, y1 + THEIR_AREA_DISTANCE_M)
    region = _Region(g.region.box, (g.region.holes[0], grown))
    for k, target in enumerate(targets):
        if _in_hole(target, grown):
            others = [(t, MIN_SPACING_M) for j, t in enumerate(targets) if j != k]
            targets[k] = points[1 + k] = _nearest_legal(target, region, [disc, *others])


def corridor_discs(start: complex, end: complex, clear_m: float) -> list[tuple[complex, float]]:
    """Discs whose union covers every point within ``clear_m`` of the segment ``start``-``end``, m:
    centres CORRIDOR_STEP_M apart at most, radius grown so the gaps between them are covered too."""
    count = max(1, math.ceil(abs(end - start) / CORRIDOR_STEP_M))
    radius = math.hypot(clear_m, abs(end - start) / count / 2)
    return [(start + (end - start) * (i / count), radius) for i in range(count + 1)]


def _settle(k, wishes, targets, points, in_area, close, region, disc) -> None:
    """Place slot ``k`` and the failing slots after it exactly, in place (``targets``, ``points[1:]``).

    ``close[1 + j, 1 + l]``: slot j's clamped wish inside slot l's disc, l < j; a placed slot's column
    is redone with its real target, so later slots are judged against where it really stands.
    """
    n = len(targets)
    while True:
        discs = [disc] + [(t, MIN_SPACING_M) for t in targets[:k]]  # as formation adds them, in order
        targets[k] = _nearest_legal(wishes[k], region, discs)
        points[1 + k] = targets[k]
        if k + 1 == n:
            return
        close[k + 2 :, k + 1] = np.abs(points[k + 2 :] - targets[k]) < MIN_SPACING_M - _TOL_M  # (n + 1,) points
        later = np.flatnonzero(in_area[k + 1 :] | close[k + 2 :].any(axis=1))
        if not later.size:
            return
        k += 1 + int(later[0])


_THRESHOLDS: dict[tuple[int, float], np.ndarray] = {}


def _thresholds(n: int, ball_radius_m: float) -> np.ndarray:
    """Distances below which a point breaks a disc: shape (n + 1, n + 1), the ball first.

    Slot j (row 1 + j) keeps ``ball_radius_m`` from the ball (column 0) and MIN_SPACING_M from
    every slot l < j (columns 1 .. j), less the tolerance; 0 elsewhere, which no distance is below.
    """
    key = (n, ball_radius_m)
    table = _THRESHOLDS.get(key)
    if table is None:
        if len(_THRESHOLDS) >= _MEMO_LIMIT:
            _THRESHOLDS.clear()
        table = np.tril(np.full((n + 1, n + 1), MIN_SPACING_M - _TOL_M), -1)
        table[1:, 0] = ball_radius_m - _TOL_M
        table.setflags(write=False)
        _THRESHOLDS[key] = table
    return table


def _checked_ball(ball: complex) -> complex:
    ball = complex(ball)
    if not (math.isfinite(ball.real) and math.isfinite(ball.imag)):
        raise ValueError(f"ball position must be finite, got {ball}")
    return ball


def _ball_disc(ball: complex, field: protocol.Field, rules: _Rules, keeper: bool) -> list[tuple[complex, float]]:
    """The disc around the ball that targets keep out of, as a list of (centre, radius) to grow."""
    if rules.keeper_disc if keeper else rules.stop_disc:
        return [(ball, STOP_DISTANCE_M + field.robot_radius_m + STOP_MARGIN_M)]
    # While running the keeper may go for the ball; field players keep out of the attacker's way.
    return [] if keeper else [(ball, ATTACKER_STANDOFF_M)]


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
    game_team: str | None = None,
    designated=None,
) -> Assignment:
    """Slots for the alive robots: the keeper slot (the keeper alive) and the first field slots.

    Args:
        robot_ids: our robots' ids, shape (N,), any order, no duplicates.
        positions: their positions, complex, shape (N,), m.
        ball: the ball, m (the last known position when vision has lost it).
        keeper_id: the keeper's id (the referee's); when it is dead or None nobody gets the keeper slot
            (only the referee's keeper may enter our defense area) and every alive robot a field slot.
        alive: ids whose agent is alive, or a bool array of shape (N,); None = all. Dead robots get no slot.
        previous: the last assignment: a robot keeping its slot there gets ``hysteresis_m`` off its cost.
        game_state: one of ``protocol.GAME_STATES``; ``game_team`` whose set piece it is, "ours" or
            "theirs"; ``designated``: a ball placement's target, m (see :class:`_Rules`).

    The field robots take the field slots by a minimum-cost matching of plain distance, not squared:
    the bonus is then in metres of travel, and a least total distance has no crossing paths. A change
    of k robots' slots happens only when it saves more than k * ``hysteresis_m``. Input order never
    matters: everything is computed on the robots sorted by id; exact ties are broken by a fixed rule
    on (robot index, slot index), see :func:`min_cost_matching`.
    """
    ids, order, listed = _alive_sorted(robot_ids, positions, alive)
    if not ids:
        return Assignment((), ())
    # Each robot's previous slot, the last listed winning (a dict, as ever); C-level zip, no per-robot frame.
    held = {} if previous is None else dict(zip(previous.robot_ids, previous.slots, strict=True))
    ball = _checked_ball(ball)
    g = _geometry(field)
    rules = _rules(game_state, game_team, ball, field, designated)
    # Only the referee's keeper may enter our defense area (SSL rules): with its agent dead (or
    # none named) nobody takes the keeper slot, and the defenders guard the area from outside.
    k = ids.index(keeper_id) if keeper_id in ids else None
    if k is None and len(ids) > len(FIELD_SLOTS):  # 16 robots and no keeper: the highest ids get no slot
        ids, order = ids[: len(FIELD_SLOTS)], order[: len(FIELD_SLOTS)]
    n = len(ids) - (k is not None)
    (disc,) = _ball_disc(ball, field, rules, keeper=False)  # field slots always keep one
    rest = order if k is None else order[:k] + order[k + 1 :]
    robots = np.fromiter(map(listed.__getitem__, rest), complex, n)
    # Each robot's previous field slot (FIELD_SLOTS index; -1: none, the keeper's or a name beyond them).
    field_ids = ids if k is None else ids[:k] + ids[k + 1 :]
    columns = [-1 if (slot := held.get(r)) is None else _FIELD_COLUMN.get(slot.name, -1) for r in field_ids]
    targets, cost, largest_m = _field_targets(ball, n, field, rules, disc, robots, np.array(columns, np.int64),
                                              hysteresis_m)  # fmt: skip
    if not largest_m < 1e9:
        raise ValueError("costs must be finite and below 1e9 in magnitude")
    slots = _slots(FIELD_SLOTS[:n], targets)
    chosen = list(map(slots.__getitem__, linear_sum_assignment(cost)[1].tolist())) if n else []
    if k is not None:
        chosen.insert(k, _slot(KEEPER, _keeper_target(ball, field, g, rules)))
    return Assignment(tuple(ids), tuple(chosen))


def _alive_sorted(robot_ids, positions, alive) -> tuple[list[int], list[int], list[complex]]:
    """The alive robots' ids ascending, their indices into ``positions``, and all positions as a list, m."""
    ids = list(map(int, robot_ids))
    listed = _position_list(positions, len(ids))
    if len(listed) != len(ids):
        raise ValueError(f"{len(ids)} robot ids but {len(listed)} positions")
    if len(set(ids)) != len(ids):
        raise ValueError(f"duplicate robot ids in {ids}")
    if not _finite(sum(listed)) and not all(map(_finite, listed)):  # the sum is not finite if any term is
        raise ValueError("robot positions must be finite")
    order = sorted(range(len(ids)), key=ids.__getitem__)
    if alive is None:
        pass
    elif isinstance(alive, np.ndarray) and alive.dtype == bool:
        if alive.shape != (len(ids),):
            raise ValueError(f"alive mask of shape {alive.shape}, expected ({len(ids)},)")
        keep = alive.tolist()
        order = [i for i in order if keep[i]]
    else:
        alive = list(alive)
        kinds = set(map(type, alive))  # neither bool nor numpy's bool can be subclassed: isinstance, C-level
        if bool in kinds or np.bool_ in kinds:  # True would silently mean robot 1
            raise ValueError("alive is a set of ids; pass a mask as a numpy bool array")
        alive_ids = set(map(int, alive))
        order = [i for i in order if ids[i] in alive_ids]
    return list(map(ids.__getitem__, order)), order, listed


def _position_list(positions, n: int) -> list[complex]:
    """``positions`` flattened to Python complex numbers, m.

    A list of n numbers goes through ``np.fromiter``: ``np.asarray`` spends four times as long on
    working out the type of a list. Anything else, or a list fromiter refuses, as before.
    """
    if type(positions) is list and len(positions) == n:
        try:
            return np.fromiter(positions, complex, n).tolist()
        except (TypeError, ValueError):
            pass
    return np.asarray(positions, dtype=complex).reshape(-1).tolist()


def _finite(z: complex) -> bool:
    return math.isfinite(z.real) and math.isfinite(z.imag)


# ---------------------------------------------------------------------------------------------
# Minimum-cost matching


def min_cost_matching(cost: np.ndarray) -> tuple[int, ...]:
    """The column each row takes in a minimum-cost matching of every row, shape (n, m) with n <= m.

    Exact: costs are compared as integer multiples of COST_RESOLUTION_M (within 1e9 in magnitude),
    and scipy's solver (``linear_sum_assignment``) only adds and compares them. Deterministic: equal
    totals are told apart by a fixed tie-break on (row, column), see :func:`_tie_break`; among equal
    totals the lexicographically smallest columns (row 0 first) win wherever the integers allow it
    (small n; two rows trading columns always), so ties never depend on the solver's internals there.
    """
    cost = np.asarray(cost, dtype=float)
    if cost.ndim != 2 or cost.shape[0] > cost.shape[1]:
        raise ValueError(f"cost must be (n, m) with n <= m, got shape {cost.shape}")
    largest_m = float(np.abs(cost).max()) if cost.size else 0.0
    if not largest_m < 1e9:  # NaN fails this too
        raise ValueError("costs must be finite and below 1e9 in magnitude")
    if cost.shape[0] == 0:
        return ()
    return tuple(_matching(cost, largest_m))


def _matching(cost: np.ndarray, largest_m: float) -> list[int]:
    """:func:`min_cost_matching` of a checked ``cost`` (n, m), n >= 1, no entry above ``largest_m`` in size."""
    n, m = cost.shape
    exact = jit_formation.scaled_costs(np.ascontiguousarray(cost), largest_m, COST_RESOLUTION_M, *_tie_break(n, m))
    return linear_sum_assignment(exact)[1].tolist()  # rows come back as 0 .. n-1


_TIE_BREAKS: dict[tuple[int, int], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _tie_break(n: int, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The tie-break options for integer costs of shape (n, m): ``(limits (k,), scales (k,), ties (k, n, m))``.

    The solver gets ``cost * scale + tie`` for the first option (the largest base) whose limit
    admits the largest integer cost (:func:`jit_formation.scaled_costs`), the integer costs alone
    when none does.

    ``tie[i, j] = base**(n-1-i) * j``, shape (n, m), and ``scale`` exceeds any matching's sum of tie
    terms, so the optimum stays an optimum of ``cost`` and only equal totals are decided by the tie
    terms. Why: scipy's solver returns whichever optimum its internals reach first; on a tie every
    agent would still agree (same matrix, same code) but the answer would hinge on the solver, not
    on a rule. With ``base = m`` the tie sums are distinct base-m numbers ordered like the column
    tuples, i.e. exactly the lexicographically smallest optimum (the rule the hand-written
    Kuhn-Munkres followed). The solver only adds and compares, so every sum must stay an integer
    below 2**53: for 10 field robots (costs ~1e7 um) only base 4 fits. With a smaller base the
    weights still fall with the row, so two rows that tie by trading columns still resolve
    lexicographically (the lower row the lower column), and longer tied cycles by a fixed, rarely
    lexicographic rule; where even base 2 does not fit (costs beyond ~160 m with 15 rows, ~12 km with
    10; any real cost from some 25 rows on) there is no tie term: still deterministic, but the solver's
    own order decides.
    """
    tables = _TIE_BREAKS.get((n, m))
    if tables is None:
        if len(_TIE_BREAKS) >= _MEMO_LIMIT:
            _TIE_BREAKS.clear()
        options = _tie_options(n, m) if n else []
        tables = _TIE_BREAKS[(n, m)] = (
            np.array([o[0] for o in options]),
            np.array([o[1] for o in options]),
            np.array([o[2] for o in options]).reshape(len(options), n, m),
        )
    return tables


def _tie_options(n: int, m: int) -> list[tuple[float, float, np.ndarray]]:
    """``(largest cost allowed, scale, tie)`` for each base that fits at all, the largest base first."""
    budget = _EXACT_BUDGET // (8 * n)  # the solver's duals and path lengths sum a few n entries
    options = []
    for base in range(2, max(m, 2) + 1):  # upwards: the allowed cost only shrinks, so stop at the first misfit
        weights = [base ** (n - 1 - i) for i in range(n)]
        scale = (m - 1) * sum(weights) + 1  # above the largest sum of tie terms
        limit = (budget - scale) // scale
        if limit <= 0:
            break
        options.append((float(limit), float(scale), np.outer(weights, np.arange(m, dtype=float))))
    return options[::-1]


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


def warm_up() -> None:
    """Compile (or load from numba's on-disk cache) the formation kernels for the types :func:`assign`
    passes, so no robot waits for the compiler: a process calls it before it declares itself alive.
    The second ball stands in our defense area, so the rare exact placement's kernel loads too."""
    field = protocol.Field.division_a()
    for ball in (0j, complex(-5.5, 0.0)):
        assign([0, 1, 2], [-5.0 + 0j, 1.0 + 1j, 2.0 - 1j], ball, field, 0)

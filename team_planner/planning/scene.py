"""One world frame as the planner sees it, built once for every robot of our team.

A :class:`Scene` holds what our robots must avoid in one frame: the opponents as the shapes the
world model published, our robots as circles, the ball in STOP (kept 0.5 m from, SSL rules), the
field boundary and both defense areas, of which the keeper may enter ours. Each robot's
:class:`robust.SafetyModel` (that set less its own circle, offset to hard and soft shapes, with
the flow's constants) is built on its first request and kept for the frame, and so is the team
assignment: agents hosted in one process share the frame's work. :meth:`Scene.plan` plans one
robot's interval in it. Region models (field and areas) and offset shapes are solved once per
process, in the :class:`SceneCache` the caller keeps between frames.

Pure: no I/O, no clock; the frame is the wire's :class:`protocol.WorldState`, already checked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from team_planner.planning import coordination, jit, jit_moving, jit_safety, moving, robust
from team_planner.planning.obstacles import EMPTY, Obstacles
from team_planner.planning.offset import swept_rows
from team_planner.planning.protocol import WorldState
from team_planner.planning.robust import (
    NO_MASK,
    RobustParams,
    SafetyModel,
    interval_result,
    plan_interval,
    region_model,
    run_interval,
    with_obstacles,
)

STOP_BALL_DISTANCE_M = 0.5  # SSL rules: in STOP robots keep 0.5 m from the ball
DEFAULT_TRACKING_MARGIN_M = 0.02  # what a robot following a frame's command strays off the arc (agents' default)


@dataclass
class SceneCache:
    """What outlives a frame: region models by (field, keeper rule, margins), offset shapes."""

    regions: dict = field(default_factory=dict)
    offsets: jit.GrowthTable = field(default_factory=jit.growth_table)  # robust.with_obstacles' offset growths
    sweeps: dict = field(default_factory=dict)  # offset.swept_rows's growths, for moving opponents


class Scene:
    """The obstacles of one world frame for every robot of our team.

    ``margin_m``: the planner's margin band (``RobustParams.margin_m``); ``tracking_margin_m``:
    added to the robot radius, for the way a robot executing a frame's command ends up a little
    off the planned arc (see ``team_planner.agents.core.AgentConfig``).
    """

    def __init__(self, world: WorldState, margin_m: float, tracking_margin_m: float, cache: SceneCache | None = None):
        self.world = world
        self.margin_m = float(margin_m)
        self.tracking_margin_m = float(tracking_margin_m)
        self._cache = cache if cache is not None else SceneCache()
        self._rows: tuple | None = None  # (rows, ids) of _frame_rows, on first use
        self._every: Obstacles | None = None  # all of them as obstacles, on first use
        self._models: dict = {}
        self._soft_rows: dict = {}  # (robot id, keeper) -> its rows of the frame's soft shapes (Scene.reachable)
        self._assignments: dict = {}
        self._moving: tuple | None = None  # _movers, on first use
        self._moving_mates: list | None = None  # _near_teammate's (id, centre) of our moving robots

    def assignment(self, alive: set[int] | None, previous: coordination.Assignment | None) -> coordination.Assignment:
        """The team's assignment (:func:`assign_team`), once per (alive, previous) in this frame."""
        key = (None if alive is None else frozenset(alive), id(previous))
        entry = self._assignments.get(key)
        if entry is None or entry[0] is not previous:
            entry = self._assignments[key] = (previous, assign_team(self.world, alive, previous))
        return entry[1]

    def physical(self, robot_id: int) -> Obstacles:
        """What robot ``robot_id`` avoids before any offset, (M,): opponents' shapes, the other
        robots as circles, the ball in STOP."""
        rows, ids = self._table()
        if robot_id not in ids:
            return self._frame()[0]
        return _obstacles(*jit.shape_rows(rows, ids[robot_id]))  # less its own circle

    def region(self, keeper: bool, off_their_area: bool = False) -> SafetyModel:
        """Field and defense areas; the keeper may enter its own area (at x < 0). In STOP and free
        kicks the other team's area is grown by ``coordination.THEIR_AREA_DISTANCE_M`` (SSL rules),
        and in every state with ``off_their_area`` (a goal that asks it)."""
        f = self.world.field
        near_their_area = off_their_area or self.world.game_state in coordination.NEAR_THEIR_AREA_STATES
        extra = coordination.THEIR_AREA_DISTANCE_M if near_their_area else 0.0
        key = (f, keeper, self.margin_m, self.tracking_margin_m, extra)
        model = self._cache.regions.get(key)
        if model is None:
            half = f.length_m / 2
            areas = [(complex(-half, 0.0), f.defense_depth_m, f.defense_width_m),
                     (complex(half, 0.0), f.defense_depth_m + extra, f.defense_width_m + 2 * extra)]  # fmt: skip
            size = (f.length_m, f.width_m)
            radius = f.robot_radius_m + self.tracking_margin_m
            model = self._cache.regions[key] = region_model(radius, self.margin_m, size, areas[1:] if keeper else areas)
        return model

    def safety_model(self, robot_id: int, keeper: bool, off_their_area: bool = False,
                     off_ball: bool = False) -> SafetyModel:  # fmt: skip
        """What robot ``robot_id``'s robust planner avoids (the recorder draws the same);
        ``off_their_area``: see :meth:`region`; ``off_ball``: the ball kept STOP_BALL_DISTANCE_M
        clear too, in a game state that does not ask it (a goal that does)."""
        off_ball = off_ball and self._ball_row() is not None
        key = (robot_id, keeper) if not (off_their_area or off_ball) else (robot_id, keeper, off_their_area, off_ball)
        model = self._models.get(key)
        if model is None:
            physical = self.physical(robot_id)
            if off_ball:
                physical = Obstacles.concat(physical, _obstacles(*jit.shape_rows(np.array([self._ball_row()]), -1)))
            region = self.region(keeper, off_their_area)
            model = self._models[key] = with_obstacles(region, physical, self._cache.offsets)
        return model

    def _ball_row(self) -> tuple | None:
        """The ball's disc as a frame row, when the frame's rows do not hold it already."""
        world = self.world
        if world.ball is None or coordination.keeps_off_ball(world.game_state, world.game_team):
            return None
        return _ball_row(world.ball)

    def plan_together(self, robot_ids: list[int], states: list, targets: list[complex], params: RobustParams,
                      until_t_s: float) -> list:  # fmt: skip
        """:meth:`plan` for several of our robots (none the keeper) in one kernel call: each robot
        avoids exactly what its :meth:`safety_model` holds (row by row), so the answers are
        :meth:`plan`'s, but the Python around the kernel is paid once. ``states``: one robot
        each, all at one time; returns ``[(state, robust.Command)]`` in order."""
        if len(robot_ids) == 1:
            return [self.plan(robot_ids[0], False, states[0], targets[0], params, until_t_s)]
        every, ids = self._frame()
        model = self._everything(False)
        flow_c, flow_f, hard_c, hard_f, _, _ = model.static_sets.compiled
        (soft_c, soft_f), region, _ = model.compiled
        own = [ids[r] for r in robot_ids]
        flow_c, flow_f = _without_own((flow_c, flow_f), own, extra=len(model.plates))
        hard_c, hard_f, soft_c, soft_f = _without_own((hard_c, hard_f, soft_c, soft_f), own)
        state_c = np.concatenate([s.packed[0] for s in states], axis=1)
        state_f = np.concatenate([s.packed[1] for s in states], axis=1)
        goal = np.array(targets, dtype=complex)
        sets = (flow_c, flow_f, hard_c, hard_f, NO_MASK, False)
        done = run_interval(state_c, state_f, goal, sets, len(every) - 1, (soft_c, soft_f), region, params, until_t_s)
        h = params.flow.step_s
        return [interval_result(state_c, state_f, *done, h, slice(i, i + 1)) for i in range(len(robot_ids))]

    def _table(self) -> tuple[np.ndarray, dict[int, int]]:
        """The frame's obstacle rows and our robots' rows in it (:func:`_frame_rows`), on first use."""
        if self._rows is None:
            self._rows = _frame_rows(self.world)
        return self._rows

    def placement_band(self) -> int:
        """How many of the frame's obstacles, the last ones, are the discs of the other team's ball
        placement line (:func:`_corridor_rows`): a band a robot inside it must leave, crossing it
        if that is the short way, not a thing it may not touch."""
        rows, _ = self._table()
        return max(len(rows) - len(self.world.opponents) - len(self.world.robots) - 1, 0)  # less the ball's

    def _frame(self) -> tuple[Obstacles, dict[int, int]]:
        """Every obstacle of the frame (M,), our robots' circles included, and their indices."""
        rows, ids = self._table()
        if self._every is None:
            self._every = _obstacles(*jit.shape_rows(rows, -1)) if len(rows) else EMPTY
        return self._every, ids

    def _everything(self, keeper: bool) -> SafetyModel:
        """The safety model of every obstacle of the frame, our robots' circles included."""
        key = ("everything", keeper)
        model = self._models.get(key)
        if model is None:
            model = self._models[key] = with_obstacles(self.region(keeper), self._frame()[0], self._cache.offsets)
        return model

    def own_model(self, robot_id: int, keeper: bool, model: SafetyModel | None = None) -> tuple[SafetyModel, int]:
        """What robot ``robot_id`` avoids, for the checks around its plan (:mod:`jit_safety`):
        ``(model, skip)``, ``model`` itself (its own, from :meth:`moving_view`), its
        :meth:`safety_model` if built already, or else the frame's every obstacle with column
        ``skip`` (its own circle) to leave out (-1: none)."""
        if model is None:
            model = self._models.get((robot_id, keeper))
        if model is None:
            return self._everything(keeper), self._frame()[1].get(robot_id, -1)
        return model, -1

    def share(self) -> None:
        """Build the frame's model of every obstacle now: a process hosting several robots plans
        them with it (:meth:`plan_together`), and their per-frame checks (:meth:`reachable`) then
        read it too instead of building a model of each robot's own."""
        self._everything(False)

    def reachable(self, robot_id: int, keeper: bool, points: np.ndarray, model: SafetyModel | None = None):
        """Where robot ``robot_id``'s planner moves ``points`` (N,) complex out of the shapes
        (:func:`robust.reachable_target`, compiled), in ``model`` (its own, from
        :meth:`moving_view`) or its :meth:`safety_model`, or, after :meth:`share`, the frame's
        every shape but its own circle: the same points either way."""
        if model is None:
            model = self._models.get((robot_id, keeper))
        if model is None and ("everything", keeper) not in self._models:
            model = self.safety_model(robot_id, keeper)  # its plan needs it anyway (:meth:`plan`)
        if model is not None:
            (soft_c, soft_f), region, _ = model.compiled
        else:
            rows = self._soft_rows.get((robot_id, keeper))
            if rows is None:
                (soft_c, soft_f), region, _ = self._everything(keeper).compiled
                own = self._frame()[1].get(robot_id, -1)
                if own >= 0:  # its own circle sent out of reach: no point is inside it (dropping the column cost 5x)
                    soft_c = soft_c.copy()
                    soft_c[0, 0, own] = FAR_M
                rows = self._soft_rows[(robot_id, keeper)] = (soft_c, soft_f, region)
            soft_c, soft_f, region = rows
        return jit.reachable_targets(points, soft_c, soft_f, *region)[0]

    def plan(self, robot_id: int, keeper: bool, state, target: complex, params: RobustParams, until_t_s: float,
             model: SafetyModel | None = None):  # fmt: skip
        """Robot ``robot_id``'s robust interval to ``until_t_s`` from ``state`` (one robot):
        ``(state, robust.Command)``, see :func:`robust.plan_interval`; ``model``: the robot's own
        (:meth:`moving_view`), else its :meth:`safety_model`."""
        model = self.safety_model(robot_id, keeper) if model is None else model
        return plan_interval(state, np.array([target]), model, params, until_t_s, teammates=False)

    def moving_view(self, robot_id: int, keeper: bool, z: complex, velocity_mps: complex, target: complex,
                    decel_mps2: float, hold: bool = False, off_their_area: bool = False,
                    off_ball: bool = False) -> tuple[complex, SafetyModel | None, bool]:  # fmt: skip
        """Where robot ``robot_id`` at ``z`` should go and what it avoids, given the opponents that
        move (:mod:`moving`): ``(aim, model, guided)``, the aim a dodge or ``target``, ``model`` the
        robot's own safety model with each moving opponent swept for it, or None when no moving
        opponent concerns it and the frame's shared shapes (the world model's sweeps) serve;
        ``guided``: whether the grid guide may lead it (``RobustParams.guide``; not near a mover,
        :func:`moving.yields_guide`); ``hold``: the robot had its own view a moment ago, so it keeps
        one while any opponent moves (a concern that came and went every other frame swung the
        flow's sink by 0.5 rad from frame to frame, and the robot's yaw at +-12 rad/s);
        ``off_their_area``, ``off_ball``: see :meth:`safety_model`."""
        guided = not self._near_teammate(robot_id, z)
        movers = self._movers()
        if movers is None:
            return target, None, guided
        centers, velocities, rows_at = movers
        radius = np.full(centers.shape, self.world.field.robot_radius_m)
        clearance = self.world.field.robot_radius_m + self.tracking_margin_m + self.margin_m
        if keeper and coordination.our_area_depth_m(z, self.world.field) > 2 * radius[0] + clearance:
            # deep in our area: only opponents in it can come at the keeper (the rules keep the
            # others out; a striker chasing its shot swept over the keeper's block and it stepped aside)
            inside = coordination.our_area_depth_m(centers, self.world.field) > -radius[0]
            if not inside.any():
                return target, None, guided and not any(abs(c - z) < moving.GUIDE_REACH_M for c in centers.tolist())
            centers, velocities, rows_at, radius = centers[inside], velocities[inside], rows_at[inside], radius[inside]
        concerned, threat = jit_moving.screen(z, velocity_mps, target, decel_mps2, centers, radius, velocities,
                                              clearance, moving.STILL_MPS, moving.MIN_HORIZON_S,
                                              moving.MAX_HORIZON_S)  # fmt: skip
        if not concerned and threat < 0 and not hold:  # the common case, compiled: the shared shapes serve
            return target, None, guided and not any(abs(c - z) < moving.GUIDE_REACH_M for c in centers.tolist())
        region = self.region(keeper, off_their_area)
        aim = moving.dodge(z, target, centers, radius, velocities, clearance, region) if threat >= 0 else target
        swept = moving.sweeps(centers, radius, velocities, z, velocity_mps, clearance, target, decel_mps2,
                              None if aim == target else aim)  # fmt: skip
        center, a, b, angle = swept_rows(*swept[:2], velocities, swept[2], self._cache.sweeps)
        rows, ids = self._table()
        rows = rows.copy()
        rows[rows_at] = np.column_stack([center.real, center.imag, a, b, angle])
        if off_ball and self._ball_row() is not None:
            rows = np.vstack([rows, self._ball_row()])
        physical = _obstacles(*jit.shape_rows(rows, ids.get(robot_id, -1)))
        return aim, with_obstacles(region, physical, self._cache.offsets), False

    def _near_teammate(self, robot_id: int, z: complex) -> bool:
        """Whether a teammate that moves is within moving.GUIDE_REACH_M of ``z`` (the grid guide
        then yields too: laid round its circle of this instant, it led two defenders into each
        other in the crossing scenario). :func:`moving.yields_guide`'s test, in Python over the
        frame's few moving team-mates (numpy's cost per call was most of it)."""
        if self._moving_mates is None:
            self._moving_mates = [(r.id, complex(r.x_m, r.y_m)) for r in self.world.robots
                                  if abs(complex(r.vx_mps, r.vy_mps)) > moving.STILL_MPS]  # fmt: skip
        return any(i != robot_id and abs(c - z) < moving.GUIDE_REACH_M for i, c in self._moving_mates)

    def _movers(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The opponents that move: their centres, velocities and rows in the frame's table, (K,);
        None when none moves."""
        if self._moving is None:
            opponents = self.world.opponents
            v = np.array([complex(o.vx_mps, o.vy_mps) for o in opponents], dtype=complex)
            rows_at = np.flatnonzero(np.abs(v) > moving.STILL_MPS)
            centre = np.array([complex(opponents[i].x_m, opponents[i].y_m) for i in rows_at], dtype=complex)
            self._moving = (centre, v[rows_at], rows_at) if rows_at.size else ()
        return self._moving or None


FAR_M = 1e6 + 0j  # a shape centred here holds no point of the field (Scene.reachable)
TEAMMATE_SWEEP_S = 0.1  # how far ahead a teammate's disc is swept: the command's delay, with room


def _without_own(arrays: tuple, own: list[int], extra: int = 0) -> tuple:
    """Row i of each (R, 1, M + extra) array without column ``own[i]``: (R, N, M - 1 + extra).

    The ``extra`` trailing columns (the plates of a flow set) are kept in every row."""
    m = arrays[0].shape[-1] - extra
    keep = np.ones((len(own), m + extra), dtype=bool)
    keep[np.arange(len(own)), own] = False
    columns = np.nonzero(keep)[1].reshape(len(own), m - 1 + extra)
    return tuple(np.ascontiguousarray(a[:, 0, columns]) for a in arrays)


def _frame_rows(world: WorldState) -> tuple[np.ndarray, dict[int, int]]:
    """Every obstacle of the frame as rows (M, 5) of ``x, y, a, b, angle`` (m, rad): the opponents'
    shapes, all our robots as discs holding their sweeps over TEAMMATE_SWEEP_S, the ball when we
    keep off it (and the other team's ball placement line); and each of our robots' row in it."""
    rows = [(o.shape.cx_m, o.shape.cy_m, o.shape.a_m, o.shape.b_m, o.shape.angle_rad) for o in world.opponents]
    ids = {r.id: len(rows) + k for k, r in enumerate(world.robots)}
    rows += _teammate_rows(world)
    if world.ball is not None and coordination.keeps_off_ball(world.game_state, world.game_team):
        ball = complex(world.ball.x_m, world.ball.y_m)
        rows.append(_ball_row(world.ball))
        if world.game_state == "BALL_PLACEMENT":
            rows += _corridor_rows(ball, complex(world.designated_position.x_m, world.designated_position.y_m))
    return np.array(rows, dtype=float).reshape(len(rows), 5), ids


def _ball_row(ball) -> tuple:
    """The ball's disc kept STOP_BALL_DISTANCE_M clear, as a frame row."""
    return (ball.x_m, ball.y_m, STOP_BALL_DISTANCE_M, STOP_BALL_DISTANCE_M, 0.0)


def _teammate_rows(world: WorldState) -> list[tuple]:
    """Our robots' discs, each grown to hold its sweep along its velocity over TEAMMATE_SWEEP_S: a
    teammate moves on while a command takes effect, and two robots that close on each other need
    that much room each. A circle round the sweep's middle, not the sweep's ellipse: circles keep
    the scene's exact offsets (an ellipse per moving teammate had the scene's safety model take
    0.43 instead of 0.06 ms a frame)."""
    radius, half_s = world.field.robot_radius_m, TEAMMATE_SWEEP_S / 2
    rows = []
    for r in world.robots:
        grown = radius + math.hypot(r.vx_mps, r.vy_mps) * half_s
        rows.append((r.x_m + r.vx_mps * half_s, r.y_m + r.vy_mps * half_s, grown, grown, 0.0))
    return rows


def _corridor_rows(ball: complex, to: complex) -> list[tuple]:
    """The other team's ball placement line, kept STOP_BALL_DISTANCE_M clear: the discs the
    formation keeps its targets out of (:func:`coordination.corridor_discs`, 0.25 m apart, 1.5 cm
    beyond the band; the first one round the ball, a little larger than the ball's own). One ellipse over the
    band, 0.21 m wider than it at its middle, had robots inside it that could only go deeper into
    it by moving away from the line, and the safety check stopped them there."""
    discs = coordination.corridor_discs(ball, to, STOP_BALL_DISTANCE_M)
    return [(c.real, c.imag, r, r, 0.0) for c, r in discs]


def _obstacles(c: np.ndarray, f: np.ndarray) -> Obstacles:
    """Obstacles from :func:`jit.shape_rows`' arrays, (2, M) and (5, M); the protocol has checked
    every number (finite, a >= b >= 0): no second validation."""
    return Obstacles._trusted(c[0], f[0], f[1], f[2], f[3], f[4], c[1])


def assign_team(world: WorldState, alive=None, previous=None) -> coordination.Assignment:
    """The team's assignment for ``world``: the same in every agent that sees the same frame.

    ``alive``: ids whose agent is live (None: all); ``previous``: the last assignment (hysteresis).
    """
    ball = 0j if world.ball is None else complex(world.ball.x_m, world.ball.y_m)
    ids = [r.id for r in world.robots]
    positions = [complex(r.x_m, r.y_m) for r in world.robots]  # assign reads a list faster than an array
    at = world.designated_position
    designated = None if at is None else complex(at.x_m, at.y_m)
    return coordination.assign(ids, positions, ball, world.field, world.keeper_id, alive, previous, world.game_state,
                               game_team=world.game_team, designated=designated)  # fmt: skip


def warm_up(paper: bool = True) -> None:
    """Compile (or load from numba's cache) every kernel a scene and its planners run:
    :func:`robust.warm_up` (``paper`` as there), :func:`coordination.warm_up` and the frame's
    obstacle rows. A process calls it before it declares itself alive."""
    robust.warm_up(paper)
    coordination.warm_up()
    jit_moving.screen(0j, 0j, 0j, 3.0, np.array([1j]), np.array([0.09]), np.array([1 + 0j]), 0.2, 1e-3, 0.3, 1.5)
    jit.shape_rows(np.zeros((1, 5)), -1)
    jit_safety.warm_up()

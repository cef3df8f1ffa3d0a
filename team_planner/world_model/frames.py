"""The simulator's state as wire messages: a :class:`WorldState` per frame, events as :class:`Event`.

Pure: the process shell passes the clock readings in. Opponents carry the shape the planner
should avoid: the disc swept along their velocity over ``horizon_s`` (a circle when still), as
:func:`team_planner.planning.offset.swept_rows` bounds it (physical size; the planner adds its margin).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from team_planner.planning.offset import swept_rows
from team_planner.planning.protocol import (
    MAX_DETAIL_CHARS,
    Ball,
    Event,
    Field,
    Opponent,
    Point,
    Robot,
    Shape,
    WorldState,
)
from team_planner.world_model.referee import Game
from team_planner.world_model.sim import Sim, SimEvent

DEFAULT_HORIZON_S = 0.3
OPPONENT_STILL_MPS = 0.2  # a tracked opponent slower than this stands: the tracker's velocity of a robot at rest
# wanders to 0.14 m/s (5 mm of vision noise, sim --via ssl), and a "mover" there turned off the planner's grid
# guide: our robot dithered 20 s in front of a row of still robots (the obstacle challenge's example 1)
VIRTUAL_LINE_ID = 15  # the opponent id a virtual line is published under (SSL ids are 0..15; a challenge has 5)
LINE_LEAD_S = 0.1  # a virtual line between moving robots is grown by how far they go in this long


def field_of(sim: Sim) -> Field:
    d = sim.division
    return Field(
        length_m=d.field_length_m,
        width_m=d.field_width_m,
        defense_depth_m=d.defense_depth_m,
        defense_width_m=d.defense_width_m,
        goal_width_m=d.defense_width_m / 2,  # SSL goals are half as wide as the defense area
        robot_radius_m=sim.params.robot_radius_m,
    )


def world_state(
    sim: Sim,
    frame: int,
    team: str,
    publish_time_s: float,
    horizon_s: float = DEFAULT_HORIZON_S,
    game: Game = Game(),  # noqa: B008 (frozen)
    field: Field | None = None,
    cache: dict | None = None,
) -> WorldState:
    """Frame ``frame`` of the simulator as our team ``team`` sees it (capture time = sim time).

    ``cache``: kept by the caller between frames for the opponents' shapes (see
    :func:`team_planner.planning.offset.swept_rows`).
    """
    radius = sim.params.robot_radius_m
    z, v = sim.robot_positions_m, sim.robot_velocities_mps
    robots = tuple(
        Robot(int(i), x, y, th, vx, vy, w)
        for i, x, y, th, vx, vy, w in zip(
            sim.robot_ids.tolist(),
            z.real.tolist(),
            z.imag.tolist(),
            sim.robot_headings_rad.tolist(),
            v.real.tolist(),
            v.imag.tolist(),
            sim.robot_yaw_rates_radps.tolist(),
            strict=True,
        )
    )
    return WorldState(
        frame=frame,
        capture_time_s=float(sim.time_s),
        publish_time_s=publish_time_s,
        team=team,
        field=field if field is not None else field_of(sim),
        ball=_ball(sim),
        robots=robots,
        opponents=_opponents(sim, radius, horizon_s, cache),
        keeper_id=int(sim.keeper_id) if sim.keeper_id in set(sim.robot_ids.tolist()) else None,
        **_game_fields(game),
    )


def _game_fields(game: Game) -> dict:
    """A :class:`Game`'s fields of a world frame."""
    at = game.designated_m
    designated = None if at is None else Point(at.real, at.imag)
    return {"game_state": game.state, "game_team": game.team, "designated_position": designated}


def _ball(sim: Sim) -> Ball:
    b, v = complex(sim.ball_position_m), complex(sim.ball_velocity_mps)
    return Ball(b.real, b.imag, v.real, v.imag)


def _opponents(sim: Sim, radius_m: float, horizon_s: float, cache: dict | None) -> tuple[Opponent, ...]:
    ids, headings = sim.opponent_ids.tolist(), sim.opponent_headings_rad.tolist()
    return opponents_of(
        ids, sim.opponent_positions_m, headings, sim.opponent_velocities_mps, radius_m, horizon_s, cache
    )


def opponents_of(ids, z, headings, v, radius_m: float, horizon_s: float, cache: dict | None) -> tuple[Opponent, ...]:
    """Opponents ``ids`` at ``z`` (M,) moving at ``v`` (M,), m and m/s, each with the disc of
    ``radius_m`` it sweeps over ``horizon_s`` as the shape the planner avoids."""
    z, v = np.asarray(z, dtype=complex), np.asarray(v, dtype=complex)
    if not len(z):
        return ()
    center, a, b, angle = swept_rows(z, radius_m, v, horizon_s, cache)
    rows = zip(
        ids,
        z.real.tolist(),
        z.imag.tolist(),
        headings,
        v.real.tolist(),
        v.imag.tolist(),
        center.real.tolist(),
        center.imag.tolist(),
        a.tolist(),
        b.tolist(),
        angle.tolist(),
        strict=True,
    )
    return tuple(
        Opponent(int(i), x, y, th, vx, vy, Shape(cx, cy, a, b, ang)) for i, x, y, th, vx, vy, cx, cy, a, b, ang in rows
    )


def event_of(event: SimEvent, frame: int, team: str = "blue") -> Event:
    """A simulator event as the wire's :class:`Event` (opponents keep their ``100 + id``; the
    text names robots as the field shows them for our ``team`` colour, ``B3``, ``Y4``)."""
    ids = tuple(int(i) for i in event.robot_ids)
    return Event(event.kind, frame, float(event.time_s), ids, event.text(team)[:MAX_DETAIL_CHARS])


def tracked_world_state(
    tracked,
    frame: int,
    team: str,
    our_color: str,
    field: Field,
    publish_time_s: float,
    horizon_s: float = DEFAULT_HORIZON_S,
    game: Game = Game(),  # noqa: B008 (frozen)
    keeper_id: int | None = None,
    cache: dict | None = None,
) -> WorldState:
    """Frame ``frame`` of the vision tracker's estimate (:class:`team_planner.world_model.tracker.Tracked`):
    ``our_color``'s robots are ours, the other team's are opponents (swept shapes as the
    simulator's, ``field.robot_radius_m`` in size; one slower than OPPONENT_STILL_MPS at rest);
    capture time = the vision's."""
    ours, theirs = (tracked.blue, tracked.yellow) if our_color == "blue" else (tracked.yellow, tracked.blue)
    robots = tuple(
        Robot(r.id, r.z.real, r.z.imag, r.theta_rad, r.velocity_mps.real, r.velocity_mps.imag, r.yaw_rate_radps)
        for r in ours
    )
    opponents = opponents_of([r.id for r in theirs], [r.z for r in theirs], [r.theta_rad for r in theirs],
                             [_still(r.velocity_mps) for r in theirs], field.robot_radius_m, horizon_s,
                             cache)  # fmt: skip
    b = tracked.ball
    ball = None if b is None else Ball(b.z.real, b.z.imag, b.velocity_mps.real, b.velocity_mps.imag)
    return WorldState(
        frame=frame,
        capture_time_s=float(tracked.t_s),
        publish_time_s=publish_time_s,
        team=team,
        field=field,
        ball=ball,
        robots=robots,
        opponents=opponents,
        keeper_id=keeper_id if any(r.id == keeper_id for r in ours) else None,
        **_game_fields(game),
    )


def _still(velocity_mps: complex) -> complex:
    return 0j if abs(velocity_mps) < OPPONENT_STILL_MPS else velocity_mps


def with_virtual_line(world: WorldState, pair: tuple[int, int] | None) -> WorldState:
    """``world`` with the segment between their robots ``pair`` (ids) as one more opponent, id
    VIRTUAL_LINE_ID, at rest: a line ours must not touch (the 2025 obstacle challenge's). A plate
    (the planner's own Joukowsky shape) while its ends stand; grown by how far they move in
    LINE_LEAD_S while they move (a line swung by a robot at 1 m/s was touched over the vision's
    latency). Unchanged without ``pair`` or either robot."""
    if pair is None:
        return world
    ends = {o.id: o for o in world.opponents}
    if pair[0] not in ends or pair[1] not in ends:
        return world
    (a, va), (b, vb) = ((complex(o.x_m, o.y_m), complex(o.vx_mps, o.vy_mps)) for o in (ends[pair[0]], ends[pair[1]]))
    mid, angle = (a + b) / 2, math.atan2((b - a).imag, (b - a).real)
    lead = max(abs(va), abs(vb)) * LINE_LEAD_S
    shape = Shape(mid.real, mid.imag, abs(b - a) / 2 + lead, lead, angle)
    others = tuple(o for o in world.opponents if o.id != VIRTUAL_LINE_ID)
    return replace(world, opponents=(*others, Opponent(VIRTUAL_LINE_ID, mid.real, mid.imag, angle, 0.0, 0.0, shape)))

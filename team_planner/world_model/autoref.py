"""The game states' rules for our robots, checked frame by frame as an autoref would (SSL rules).

Contacts, field lines and defense areas are the simulator's (:mod:`team_planner.world_model.sim`); this module
checks what each game state adds, on the wire's :class:`WorldState`, so it serves any world source:

- ``too_fast_in_stop``: faster than :data:`STOP_SPEED_MPS` in STOP;
- ``too_close_to_ball``: a robot's disc within :data:`BALL_DISTANCE_M` of the ball in STOP,
  timeouts and the other team's set pieces;
- ``too_close_to_their_defense_area``: within :data:`THEIR_AREA_DISTANCE_M` of the other team's
  defense area in STOP and free kicks;
- ``kickoff_position``: in a kickoff, any part of a robot in the other half, or in the centre
  circle (but our kicker in ours);
- ``placement_interference``: within :data:`BALL_DISTANCE_M` of the line from the ball to the
  other team's ball placement target for more than :data:`PLACEMENT_HOLD_S` at a time (as the
  league's autorefs count it: the carrier moves, and a robot it comes at needs time to step aside).

Each rule applies :data:`GRACE_S` after its game state began (the robots need time to get there),
and a robot breaking it counts once until it keeps it again. Pure but for the :class:`Autoref`'s
memory of who breaks what; no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from team_planner.planning.coordination import NEAR_THEIR_AREA_STATES, THEIR_AREA_DISTANCE_M
from team_planner.planning.obstacles import segment_distance_m
from team_planner.planning.protocol import WorldState, robot_label

GRACE_S = 2.0  # SSL rules: a robot gets this long to obey a new game state
PLACEMENT_HOLD_S = 2.0  # in their placement's tube this long at a stretch (TIGERs' and ER-Force's autorefs)
STOP_SPEED_MPS = 1.5
BALL_DISTANCE_M = 0.5  # body to ball, and body to their ball placement line
CENTRE_CIRCLE_RADIUS_M = 0.5
SPEED_TOLERANCE_MPS = 0.05  # measured speed noise the rule forgives (the game controller allows more)
RULE_KINDS = (
    "too_fast_in_stop",
    "too_close_to_ball",
    "too_close_to_their_defense_area",
    "kickoff_position",
    "placement_interference",
)
_OFF_BALL = ("STOP", "TIMEOUT")  # and the other team's set pieces
_KICKOFF = ("KICKOFF",)  # from NORMAL_START on: the game controller waits in PREPARE_KICKOFF until the teams stand


@dataclass(frozen=True, slots=True)
class Violation:
    """Robot ``robot_id`` (ours) began to break rule ``kind`` at ``time_s``; ``detail`` says how."""

    kind: str
    time_s: float
    robot_id: int
    detail: str

    def text(self, team: str = "blue") -> str:
        return f"{robot_label(self.robot_id, team)} {self.detail}"


def breaches(world: WorldState) -> list[tuple[str, int, str]]:
    """Every ``(kind, robot_id, detail)`` our robots break in ``world``, grace aside."""
    state, theirs = world.game_state, world.game_team == "theirs"
    out: list[tuple[str, int, str]] = []
    radius = world.field.robot_radius_m
    ball = None if world.ball is None else complex(world.ball.x_m, world.ball.y_m)
    off_ball = state in _OFF_BALL or (theirs and state not in ("RUNNING", "HALT", "STOP", "TIMEOUT"))
    for r in world.robots:
        z = complex(r.x_m, r.y_m)
        where = f"at ({z.real:.3f}, {z.imag:.3f}) m"
        if state == "STOP" and math.hypot(r.vx_mps, r.vy_mps) > STOP_SPEED_MPS + SPEED_TOLERANCE_MPS:
            out.append(("too_fast_in_stop", r.id, f"drove {math.hypot(r.vx_mps, r.vy_mps):.2f} m/s in STOP {where}"))
        if off_ball and ball is not None and abs(z - ball) - radius < BALL_DISTANCE_M:
            gap = abs(z - ball) - radius
            out.append(("too_close_to_ball", r.id, f"came {gap:.3f} m from the ball in {state} {where}"))
        if state in NEAR_THEIR_AREA_STATES and (gap := their_area_gap_m(z, world) - radius) < THEIR_AREA_DISTANCE_M:
            out.append(("too_close_to_their_defense_area", r.id, f"came {gap:.3f} m from their defense area {where}"))
        if state in _KICKOFF and (why := _kickoff_breach(z, r.id, world)):
            out.append(("kickoff_position", r.id, f"{why} in {state} {where}"))
        if state == "BALL_PLACEMENT" and theirs and ball is not None and world.designated_position is not None:
            target = complex(world.designated_position.x_m, world.designated_position.y_m)
            gap = segment_distance_m(z, ball, target) - radius
            if gap < BALL_DISTANCE_M:
                out.append(("placement_interference", r.id, f"came {gap:.3f} m from their placement line {where}"))
    return out


def their_area_gap_m(z: complex, world: WorldState) -> float:
    """Distance from ``z`` to the other team's defense area (at x > 0), m; 0 inside."""
    f = world.field
    x0, y_half = f.length_m / 2 - f.defense_depth_m, f.defense_width_m / 2
    dx, dy = max(x0 - z.real, 0.0), max(abs(z.imag) - y_half, 0.0)
    return math.hypot(dx, dy)


def _kickoff_breach(z: complex, robot_id: int, world: WorldState) -> str:
    """Why a robot stands where a kickoff forbids, or ''."""
    radius = world.field.robot_radius_m
    if z.real + radius > 0.0:
        return "was in the other half"
    kicker = world.game_team == "ours" and _nearest_to_ball(world) == robot_id
    if not kicker and abs(z) - radius < CENTRE_CIRCLE_RADIUS_M:
        return "was in the centre circle"
    return ""


def _nearest_to_ball(world: WorldState) -> int | None:
    if world.ball is None or not world.robots:
        return None
    ball = complex(world.ball.x_m, world.ball.y_m)
    return min(world.robots, key=lambda r: abs(complex(r.x_m, r.y_m) - ball)).id


@dataclass
class Autoref:
    """Counts each breach once, from when it begins until the robot keeps the rule again, after
    :data:`GRACE_S` of its game state (which it learns from the frames it sees)."""

    since_s: float | None = None
    game: tuple = ()
    active: set = field(default_factory=set)
    inside: dict = field(default_factory=dict)  # (placement_interference, robot) -> since when, s

    def observe(self, world: WorldState) -> list[Violation]:
        """The violations that begin in ``world``."""
        game = (world.game_state, world.game_team, world.designated_position)
        if game != self.game:
            self.game, self.since_s, self.active, self.inside = game, world.capture_time_s, set(), {}
        if world.capture_time_s - self.since_s < GRACE_S:
            return []
        t = world.capture_time_s
        now = {(kind, rid): detail for kind, rid, detail in breaches(world)}
        self.inside = {key: self.inside.get(key, t) for key in now if key[0] == "placement_interference"}
        now = {
            key: d
            for key, d in now.items()
            if key[0] != "placement_interference" or t - self.inside[key] >= PLACEMENT_HOLD_S
        }
        began = [Violation(k, t, rid, detail) for (k, rid), detail in now.items() if (k, rid) not in self.active]
        self.active = set(now)
        return began

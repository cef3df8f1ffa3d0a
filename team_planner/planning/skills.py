"""Ball skills of the built-in strategy: take the ball, shoot, pass, receive, clear; as goals.

Each skill is a :class:`protocol.Goal` for one robot, the same order a team's own strategy sends
through the goal API, so the same rules hold for both (the agent moves the point out of shapes,
lines and areas, arrives with the heading, arms the kick). :func:`goal_for` is a pure function of
the world frame and the team's assignment: every agent computes the same skills for the team, as
it computes the same assignment, so who takes the ball and who receives it is agreed without a
word.

- **Take the ball** (the attacker; RUNNING, or our kickoff, free kick or penalty): stand behind the
  ball, facing where it should go, the ball at the kicker, the kick armed (the robot arrives
  along the heading; the kicker fires when the ball touches it).
- **Where it goes**: a shot at the point of their goal mouth with the widest lane past the
  opponents when that lane is open; otherwise a pass to the team-mate with the widest open lane
  (at a speed that reaches it at PASS_ARRIVAL_MPS); otherwise a shot anyway. Our kickoff is
  always a pass when a team-mate is open (its first pass).
- **Receive**: the field player nearest the line of a ball rolling towards our robots meets it on
  that line, the dribbler on.
- **Block** (the keeper): a ball rolling at our goal mouth is met on its line in front of the goal.
- **Clear** (the keeper): a slow ball in our defense area is chipped out towards the field's centre.

Conventions: world frame, x towards the opponents' goal; m, m/s, rad; complex points.
"""

from __future__ import annotations

import math

import numpy as np

from team_planner.planning import coordination
from team_planner.planning.obstacles import segment_distance_m
from team_planner.planning.protocol import KICK_CAP_MPS, Goal, WorldState

BALL_RADIUS_M = 0.0215
SHOT_MPS = 6.0  # under the rules' 6.5 m/s with the kicker's spread
PASS_ARRIVAL_MPS = 1.0  # a pass reaches the receiver this fast: a dribbler holds it
BALL_DECEL_MPS2 = 0.5  # rolling friction the pass speed plans with (carpet: 0.3-0.5)
PASS_MIN_MPS, PASS_MAX_MPS = 1.5, 4.5
CLEAR_MPS = 3.0
CLEAR_COS = 0.3  # a keeper holding the ball chips it on at once when facing within ~70 degrees of +x
KEEPER_LINE_M = 0.17  # the keeper blocks a shot at most this near our goal line (radius and margin)
LANE_MARGIN_M = 0.05  # a lane is open when no opponent comes within robot + ball radius + this of it
GOAL_POINTS = 7  # candidate shot points across their goal mouth (the posts kept a ball's width off)
MIN_PASS_M = 1.0  # a team-mate nearer the ball than this is no pass target
ONE_TOUCH_COS = 0.8  # a receiver facing the rolling ball within ~37 degrees kicks it on at once (a good kick)
SLOW_BALL_MPS = 0.5  # a ball this slow is taken where it lies; faster, it is received
RECEIVE_MPS = 1.5  # a receiver's pace towards the ball's way, as the skills plan with it ...
RECEIVE_REACT_S = 0.3  # ... after this long
RECEIVE_STEP_S, RECEIVE_HORIZON_S = 0.05, 4.0  # the rolling ball's way looked along this far, in these steps
SHOT_RANGE_M = 4.5  # shots from farther than this from their goal are passes (or a kick forward)
LONG_SHOT_GAP_M = 1.0  # a shot from beyond SHOT_RANGE_M when no opponent comes this near its line
FORWARD_MPS = 3.0  # no shot in range and no open pass: the ball kicked on towards their goal
ALIGNED_RAD = 0.12  # the kick is armed only with the robot's heading this near the aim ...
ALIGNED_M = 0.03  # ... and the ball this near the robot's line along it (the kicker fires on touch)
REGION_MARGIN_M = 0.08  # robots keep radius + this from the field lines and the areas (the planner's ~0.07)
AREA_REACH_M = 0.09  # a ball this near a defense area is out of a field player's reach (its centre keeps
# radius + REGION_MARGIN_M off the area, the ball touching it is radius + ball radius from it): ours the keeper's
APPROACH_M = 0.2  # the agent approaches a goal with a heading from this far behind it (team_planner.agents.core)
KICK_TURN_RAD = math.radians(5)
OPPORTUNE_OFF_M = 0.04  # a ball this near the robot's line ahead is kicked as the robot faces, if that is good
OPPORTUNE_PASS_M = 0.25  # ... a pass when a team-mate stands this near the heading's line
FORWARD_COS = 0.7  # ... a kick on towards their goal when facing within ~45 degrees of +x
OPPONENT_REACH_M = 0.4  # an opponent outside our area kicks a ball at most this deep in it (the simulator's 0.26 m)
CLEAR_RUN_M = 3.0  # a clear out of our third that stays inside the touch lines this far
TOUCH_GAP_M = 0.02  # a robot this near the ball (surface to surface) touches it
KICKOFF_CONE_RAD = math.radians(30)  # our kickoff: a kicker touching the ball within this of +x stays in our
# half (its centre (radius + ball radius + the kicker's reach) cos 30 = 0.10 m behind the halfway line)
KICKOFF_KICKS = (np.array([1.0, 1.5, 2.0, 2.5, 3.0, 3.5])[:, None]
                 * np.exp(1j * np.linspace(-KICKOFF_CONE_RAD, KICKOFF_CONE_RAD, 9))).ravel()  # fmt: skip
# ^ the kickoff's lead passes weighed: ball velocities, m/s, in the kicker's cone
OPPONENT_PACE_MPS, OPPONENT_REACT_S = 2.0, 0.1  # a kickoff pass is weighed against opponents this quick
PENALTY_SHOT_M = 4.0  # our penalty: the ball dribbled (kicked on) to rest this far from their goal line ...
PENALTY_NEAR_M = 0.5  # ... and shot once it is this near that
PENALTY_MIN_MPS = 1.0
PRE_KICK_M = 0.12  # the robot lines up this far behind touching the ball, then drives in with the kick armed
KICK_DEPTH_M = 0.03  # the kick spot is this much nearer the ball than touching: the kicker fires on arrival
ROUND_M = 0.3  # a robot on the wrong side of the ball goes round it this far from its centre ...
ROUND_NEAR_M = 0.6  # ... when it is this near it
ROUND_DONE_M = 0.05
COMMITTED_SLACK = 4.0  # a robot that armed the kick keeps it within this many times the line-up tolerances
PLACE_DONE_M = 0.08  # a ball placed this near the designated position (the rule's 0.15, the 0.10) ...
PLACE_STILL_MPS = 0.05  # ... and this still is let go
PLACE_NEAR_M = 0.3  # the carrier's last bit to the spot, slowly
PLACE_SIDEWAYS_M = 0.04  # ... when it is this near the robot's line
PLACE_STALLED_MPS = 0.02  # a carrier pulling the ball back, it and the ball slower than this, goes round it
PLACE_STEP_M = 0.1  # the carried ball's way looked along in these steps ...
PLACE_CORNER_M = 0.35  # ... and led round a defense area it crosses this far out of the area's corner
PLACE_SLOW_M = 0.4  # the placer comes at the ball at PLACE_CONTACT_MPS from this far (surface to surface)
PLACE_CONTACT_MPS = 0.5
PLACE_CLEAR_M = 0.2  # the placer then backs off this far from the ball, surface to surface (the rule's 0.05)
VALID_S = 0.2  # a skill's goal is made afresh every frame; this is only its wire validity
TAKES_BALL = ("RUNNING", "KICKOFF", "FREE_KICK", "PENALTY")  # states in which our attacker may play the ball


def goal_for(world: WorldState, assignment: coordination.Assignment | None, robot_id: int,
             committed: bool = False, barred: int | None = None) -> Goal | None:  # fmt: skip
    """The skill's goal for robot ``robot_id`` in ``world``, or None (the formation's slot).
    ``committed``: the robot armed a kick for this ball last frame; it keeps driving in while it
    is roughly behind the ball (the flow near a line or a shape turns it a little on the way, and
    a strict test flipped it between lining up and kicking at 12 rad/s). ``barred``: the kicker
    of our set piece, which may not touch the ball again before another robot has (the rules'
    double touch): the nearest other field player takes or receives it."""
    if world.ball is None or assignment is None:
        return None
    ball = complex(world.ball.x_m, world.ball.y_m)
    if world.game_state == "BALL_PLACEMENT" and world.game_team == "ours":
        return _place(world, robot_id, ball) if _placer(world, assignment, ball) == robot_id else None
    slot = assignment.slot_of(robot_id)
    ball_v = complex(world.ball.vx_mps, world.ball.vy_mps)
    their_penalty = world.game_state == "PENALTY" and world.game_team == "theirs"
    if their_penalty and slot is not None and slot.role == coordination.KEEPER:
        return _block(world, robot_id, ball, ball_v)  # the keeper saves it (its touch ends the penalty)
    if slot is None or not _ours_to_play(world):
        return None
    if slot.role == coordination.KEEPER:
        return _block(world, robot_id, ball, ball_v) or _clear(world, robot_id, ball, ball_v, committed)
    holder = _holder(world, ball, barred)
    if holder is None and world.game_state == "RUNNING" and abs(ball_v) > SLOW_BALL_MPS:
        return _receive(world, assignment, robot_id, ball, ball_v, barred)
    taker = holder if holder is not None else assignment.robot_of("attacker")  # who plays it: no dribbling on
    if taker is not None and taker == barred:
        taker = _nearest_player(world, ball, barred)[1]
    if taker != robot_id or _in_an_area(ball, world.field, AREA_REACH_M):
        return None
    if world.game_state in ("RUNNING", "PENALTY") and (now := _kick_as_it_faces(world, robot_id, ball)) is not None:
        return now
    aim, speed = kick_aim(world, robot_id, ball)
    return _kick_goal(world, robot_id, ball, aim, speed, committed=committed)


def our_set_piece(world: WorldState) -> bool:
    """Whether ``world`` is our kickoff, free kick or penalty (its ball not yet in play)."""
    return world.game_state in TAKES_BALL[1:] and world.game_team == "ours"


def touched_by_another(world: WorldState, robot_id: int) -> bool:
    """Whether a robot other than ``robot_id`` (either team's) touches the ball in ``world``."""
    if world.ball is None:
        return False
    ball = complex(world.ball.x_m, world.ball.y_m)
    reach = world.field.robot_radius_m + BALL_RADIUS_M + TOUCH_GAP_M
    others = [r for r in world.robots if r.id != robot_id] + list(world.opponents)
    return any(abs(complex(r.x_m, r.y_m) - ball) <= reach for r in others)


def keep_off(world: WorldState, robot_id: int, z: complex) -> Goal:
    """``z`` kept off the ball on the way (a set piece's kicker until another robot has touched
    it: the rules forbid a double touch)."""
    return Goal(robot_id, z.real, z.imag, None, None, VALID_S, None, False, False, True, False, world.publish_time_s)


def _holder(world: WorldState, ball: complex, barred: int | None = None) -> int | None:
    """Our field player (but ``barred``) the ball touches (it received it, or carries it), else None."""
    d, robot_id = _nearest_player(world, ball, barred)
    return robot_id if d <= world.field.robot_radius_m + BALL_RADIUS_M + TOUCH_GAP_M else None


def _nearest_player(world: WorldState, ball: complex, barred: int | None) -> tuple[float, int | None]:
    """Our field player nearest ``ball``, ``barred`` and the keeper left out: (distance m, id);
    (inf, None) when there is none."""
    near = [(abs(complex(r.x_m, r.y_m) - ball), r.id) for r in world.robots if r.id not in (world.keeper_id, barred)]
    return min(near, default=(math.inf, None))


def _ours_to_play(world: WorldState) -> bool:
    state = world.game_state
    return state == "RUNNING" or (state in TAKES_BALL and world.game_team == "ours")


def kick_aim(world: WorldState, robot_id: int, ball: complex) -> tuple[complex, float]:
    """Where the ball at ``ball`` should go and how fast (m/s): a shot through the widest open
    lane, else a pass to the team-mate with the widest open lane, else a shot anyway (our kickoff
    passes first)."""
    f = world.field
    opponents = [complex(o.x_m, o.y_m) for o in world.opponents]
    reach = f.robot_radius_m + BALL_RADIUS_M + LANE_MARGIN_M
    # the widest lane, and of lanes open alike the one nearest the goal's centre (not the post)
    lanes = [(p, _lane_gap(ball, p, opponents)) for p in _goal_mouth(f)]
    shot, shot_gap = max(lanes, key=lambda pg: (min(pg[1], 2 * LONG_SHOT_GAP_M), -abs(pg[0].imag)))
    if world.game_state == "PENALTY":
        return _penalty_kick(ball, shot, f)
    passes = [(z, _lane_gap(ball, z, opponents)) for z in _pass_targets(world, robot_id, ball)]
    open_passes = [(z, gap) for z, gap in passes if gap >= reach]
    kickoff = world.game_state == "KICKOFF"
    if kickoff and (lead := _kickoff_pass(world, robot_id, ball)) is not None:
        return lead
    in_range = _in_shot_range(ball, shot, shot_gap)
    if shot_gap >= reach and in_range and not (kickoff and open_passes):
        return shot, SHOT_MPS
    if open_passes:
        target = max(open_passes, key=lambda zg: (zg[1] >= 2 * reach, zg[0].real - 0.5 * abs(zg[0] - ball)))[0]
        return target, pass_speed_mps(abs(target - ball))
    return shot, SHOT_MPS if in_range else FORWARD_MPS


def _penalty_kick(ball: complex, shot: complex, f) -> tuple[complex, float]:
    """Our penalty (SSL rules: the kicker alone, as many touches as it likes, 10 s): a shot at
    ``shot`` (the widest lane) from PENALTY_SHOT_M of their goal line, else the ball kicked on
    towards their goal's centre to come to rest there (its mates stand 1 m behind: no pass)."""
    stop = complex(f.length_m / 2 - PENALTY_SHOT_M, 0.0)
    if ball.real >= stop.real - PENALTY_NEAR_M:
        return shot, SHOT_MPS
    return stop, max(math.sqrt(2 * BALL_DECEL_MPS2 * abs(stop - ball)), PENALTY_MIN_MPS)


def _kickoff_pass(world: WorldState, robot_id: int, ball: complex) -> tuple[complex, float] | None:
    """Our kickoff's first pass, led into the kicker's cone (its mates wait in our half): of
    KICKOFF_KICKS kicks, the one a team-mate meets (:func:`intercepts_of`) the longest before any
    opponent could (at OPPONENT_PACE_MPS after OPPONENT_REACT_S; against quicker ones the least
    after), the sooner of those a second ahead; as (a point on its way, speed). None when no
    team-mate can meet any of them."""
    mates = np.array([complex(r.x_m, r.y_m) for r in world.robots if r.id not in (robot_id, world.keeper_id)])
    if not mates.size:
        return None
    v = KICKOFF_KICKS
    mine = intercepts_of(mates, ball, v, world.field)[0].min(axis=1)
    theirs = np.array([complex(o.x_m, o.y_m) for o in world.opponents])
    first = (intercepts_of(theirs, ball, v, world.field, OPPONENT_PACE_MPS, OPPONENT_REACT_S)[0].min(axis=1)
             if theirs.size else np.full(v.shape, np.inf))  # fmt: skip
    ok = np.flatnonzero(np.isfinite(mine))  # ahead or, against quick opponents, the least behind
    if not ok.size:
        return None
    margin = np.minimum(first[ok] - mine[ok], 1.0)  # a second ahead is enough: then the sooner
    k = ok[max(range(ok.size), key=lambda c: (margin[c], -mine[ok[c]]))]
    return ball + v[k] / abs(v[k]), float(abs(v[k]))


def _placer(world: WorldState, assignment: coordination.Assignment, ball: complex) -> int | None:
    """Who places our ball: the robot that holds it, else the keeper when it lies in (or by) our
    defense area, else the attacker."""
    holding = [r.id for r in world.robots if _at_kicker(r, ball, world.field)]
    if holding:
        return holding[0]
    ours = ball.real < 0 and _in_an_area(ball, world.field, AREA_REACH_M)
    return world.keeper_id if ours and world.keeper_id is not None else assignment.robot_of("attacker")


def _place(world: WorldState, robot_id: int, ball: complex) -> Goal | None:
    """Our ball placement, by the attacker: drive at the ball, the dribbler on, until it holds it
    at its front; carry it so that it comes to rest on the designated position; let go and back
    off (the rules: the ball within 0.15 m, no robot of ours within 0.05 m). From the frame
    alone, so a ball lost on the way is taken again."""
    goal = _placing(world, robot_id, ball)
    keeper = goal is not None and robot_id == world.keeper_id
    return Goal(**{**_fields(goal), "keeper_in_area": True}) if keeper else goal


def _placing(world: WorldState, robot_id: int, ball: complex) -> Goal | None:
    me = next((r for r in world.robots if r.id == robot_id), None)
    if me is None or world.designated_position is None:
        return None
    f = world.field
    here = complex(me.x_m, me.y_m)
    target = complex(world.designated_position.x_m, world.designated_position.y_m)
    touching = f.robot_radius_m + BALL_RADIUS_M
    if abs(ball - target) <= PLACE_DONE_M and abs(complex(world.ball.vx_mps, world.ball.vy_mps)) < PLACE_STILL_MPS:
        away = ball + _unit(here - ball, -1 + 0j) * (touching + PLACE_CLEAR_M)
        return keep_off(world, robot_id, away)  # placed: let go and step back
    if _at_kicker(me, ball, f):  # it holds the ball: the ball's stop where the robot's front ends up
        # the ball at the front, pushed on (the robot turns with it): the robot ends its front's reach
        # short of the spot; the last bit slowly along its heading (the way to the spot swings about)
        ahead = complex(math.cos(me.theta_rad), math.sin(me.theta_rad))
        off = (target - ball) * ahead.conjugate()  # the spot as the robot sees it: along, sideways
        if abs(target - ball) < PLACE_NEAR_M and abs(off.imag) < PLACE_SIDEWAYS_M:  # straight on or back, no turn
            along = off.real
            if along < 0 and _stalled(me, world.ball):  # the lines leave no room to pull it back
                return _come_at(world, robot_id, ball, target, here, True)
            goal = _goal(world, robot_id, here + along * ahead, None, dribbler=True)
            return Goal(**{**_fields(goal), "max_speed_mps": PLACE_CONTACT_MPS})
        via = _round_the_areas(ball, target, f)
        return _goal(world, robot_id, via - touching * _unit(via - ball, 1 + 0j), None, dribbler=True)
    beside = abs(here.real) > f.length_m / 2 - f.defense_depth_m - PLACE_CORNER_M  # not in front of an area
    if robot_id != world.keeper_id and beside and _crossed_area(here, ball, f, 0.0) is not None:
        # beside an area, the ball beyond it: by its front corner (the flow field stalls at its side)
        return _goal(world, robot_id, _round_the_areas(here, ball, f), None)
    return _come_at(world, robot_id, ball, target, here)


def _come_at(world: WorldState, robot_id: int, ball: complex, target: complex, here: complex,
             far_side: bool = False) -> Goal:  # fmt: skip
    """The placer's way to the ball: from where it is, facing it, slowly at the last (a bump
    pushes it off); ``far_side``: from the spot's far side, round the ball first, so that it
    pushes the ball there (a robot between a ball and the line it belongs by cannot pull it back)."""
    touching = world.field.robot_radius_m + BALL_RADIUS_M
    u = _unit(ball - here, 1 + 0j)
    if far_side:
        u = _unit(target - ball, u)
        if (around := _round_the_ball(world, robot_id, ball, u, touching)) is not None:
            return _goal(world, robot_id, around, None)
    goal = _goal(world, robot_id, ball - (touching - KICK_DEPTH_M) * u, math.atan2(u.imag, u.real), dribbler=True)
    slow = PLACE_CONTACT_MPS if abs(ball - here) < touching + PLACE_SLOW_M else None
    return Goal(**{**_fields(goal), "max_speed_mps": slow})


def _stalled(me, ball) -> bool:
    """Whether the robot ``me`` and the ``ball`` it holds stand still (PLACE_STALLED_MPS)."""
    return max(abs(complex(me.vx_mps, me.vy_mps)), abs(complex(ball.vx_mps, ball.vy_mps))) < PLACE_STALLED_MPS


def _round_the_areas(ball: complex, target: complex, f) -> complex:
    """Where a carried ball goes next on its way to ``target``: ``target``, or, when the straight
    way crosses a defense area (our robots keep out of both), first a front corner of that area,
    PLACE_CORNER_M out: the one on the target's side if the way there is clear, else the ball's."""
    crossed = _crossed_area(ball, target, f)
    if crossed is None:
        return target
    x = math.copysign(f.length_m / 2 - f.defense_depth_m - PLACE_CORNER_M, crossed.real)
    y = f.defense_width_m / 2 + PLACE_CORNER_M
    corner_target, corner_ball = complex(x, math.copysign(y, target.imag)), complex(x, math.copysign(y, ball.imag))
    return corner_target if _crossed_area(ball, corner_target, f) is None else corner_ball


def _crossed_area(a: complex, b: complex, f, grow_m: float = AREA_REACH_M) -> complex | None:
    """The first point of the segment ``a``-``b`` (in PLACE_STEP_M steps) in a defense area grown
    by ``grow_m`` (by default: out of a field player's reach), else None."""
    steps = max(1, int(abs(b - a) / PLACE_STEP_M))
    return next((z for k in range(1, steps) if _in_an_area(z := a + (b - a) * k / steps, f, grow_m)), None)


def _unit(z: complex, otherwise: complex) -> complex:
    return z / abs(z) if abs(z) > 1e-9 else otherwise


def _kick_as_it_faces(world: WorldState, robot_id: int, ball: complex) -> Goal | None:
    """The ball just ahead of the robot and its heading already a good kick (a shot into an open
    lane of their goal mouth, a pass to a team-mate in an open lane, or out of our third towards
    theirs; in our penalty only the shot): straight on, the kick armed, without lining up to the
    best aim first (the other team's strikers take a ball that waits for a line-up; the kicker
    fires along the heading)."""
    me = next((r for r in world.robots if r.id == robot_id), None)
    if me is None:
        return None
    f = world.field
    here, ahead = complex(me.x_m, me.y_m), complex(math.cos(me.theta_rad), math.sin(me.theta_rad))
    if any(abs(complex(r.x_m, r.y_m) - ball) < abs(here - ball) for r in world.robots if r.id != robot_id):
        return None  # a team-mate nearer the ball plays it (a strategy's own kicker, say)
    local = (ball - here) / ahead
    touching = f.robot_radius_m + BALL_RADIUS_M
    if not 0 < local.real <= touching + PRE_KICK_M or abs(local.imag) > OPPORTUNE_OFF_M:
        return None
    speed = _heading_kick_mps(world, robot_id, ball, ahead)
    if speed is None or not _kickable(ball, ahead, world):
        return None
    return _goal(world, robot_id, ball + KICK_DEPTH_M * ahead, None, min(speed, KICK_CAP_MPS))


def _heading_kick_mps(world: WorldState, robot_id: int, ball: complex, ahead: complex) -> float | None:
    """How fast to kick ``ball`` along ``ahead`` (unit), or None when that way is no good kick."""
    f = world.field
    opponents = [complex(o.x_m, o.y_m) for o in world.opponents]
    reach = f.robot_radius_m + BALL_RADIUS_M + LANE_MARGIN_M
    goal_x = f.length_m / 2
    if ahead.real > 0:
        at_goal = ball + ahead * (goal_x - ball.real) / ahead.real
        mouth = abs(at_goal.imag) < f.goal_width_m / 2 - 2 * BALL_RADIUS_M
        gap = _lane_gap(ball, at_goal, opponents)
        if mouth and gap >= reach and _in_shot_range(ball, at_goal, gap):
            return SHOT_MPS
    if world.game_state == "PENALTY":
        return None  # the kicker alone: a shot or the dribble's next kick (_penalty_kick)
    for z in _pass_targets(world, robot_id, ball):
        along = (z - ball) / ahead
        if along.real > 0 and abs(along.imag) <= OPPORTUNE_PASS_M and _lane_gap(ball, z, opponents) >= reach:
            return pass_speed_mps(along.real)
    facing_cos = CLEAR_COS if ball.real < -f.length_m / 6 else FORWARD_COS
    if ahead.real > facing_cos and _stays_in(ball, ahead, f, CLEAR_RUN_M):
        return FORWARD_MPS  # on towards their goal (out of our third, any way towards theirs)
    return None


def _stays_in(ball: complex, ahead: complex, field, run_m: float) -> bool:
    """Whether a ball kicked from ``ball`` along ``ahead`` stays inside the touch lines for ``run_m``."""
    return abs((ball + run_m * ahead).imag) < field.width_m / 2 - BALL_RADIUS_M


def _in_shot_range(ball: complex, point: complex, gap_m: float) -> bool:
    """Whether a shot from ``ball`` at ``point`` of their goal mouth is near enough, or far but
    with nobody within LONG_SHOT_GAP_M of its way (``gap_m``)."""
    return abs(point - ball) <= SHOT_RANGE_M or gap_m >= LONG_SHOT_GAP_M


def pass_speed_mps(distance_m: float) -> float:
    """The kick that rolls ``distance_m`` and arrives at PASS_ARRIVAL_MPS (constant deceleration)."""
    v = math.sqrt(PASS_ARRIVAL_MPS**2 + 2 * BALL_DECEL_MPS2 * max(distance_m, 0.0))
    return min(max(v, PASS_MIN_MPS), PASS_MAX_MPS)


def _goal_mouth(field) -> list[complex]:
    half = field.goal_width_m / 2 - 2 * BALL_RADIUS_M
    x = field.length_m / 2
    return [complex(x, -half + 2 * half * k / (GOAL_POINTS - 1)) for k in range(GOAL_POINTS)]


def _pass_targets(world: WorldState, robot_id: int, ball: complex) -> list[complex]:
    """Our field players but the kicker, at least MIN_PASS_M from the ball, not in a defense area."""
    points = []
    for r in world.robots:
        z = complex(r.x_m, r.y_m)
        if r.id not in (robot_id, world.keeper_id) and abs(z - ball) >= MIN_PASS_M and not _in_an_area(z, world.field):
            points.append(z)
    return points


def _lane_gap(a: complex, b: complex, opponents: list[complex]) -> float:
    """The nearest any opponent centre comes to the segment ``a``-``b``, m (inf with none)."""
    return min((segment_distance_m(z, a, b) for z in opponents), default=math.inf)


def _kick_goal(world: WorldState, robot_id: int, ball: complex, aim: complex, speed_mps: float,
               chip: bool = False, keeper: bool = False, committed: bool = False) -> Goal:  # fmt: skip
    """Behind ``ball`` facing ``aim``, the ball at the kicker, the kick armed; a ball too near a
    line or an area to be kicked that way from the field is kicked the nearest way it can be, at
    FORWARD_MPS."""
    along = _unit(aim - ball, 1 + 0j)
    if world.game_state == "KICKOFF":  # the kicker stays in our half until it kicks: forwards only
        along = _within(along, KICKOFF_CONE_RAD)
    if not _kickable(ball, along, world, keeper):
        along, speed_mps = _nearest_kickable(ball, along, world, keeper), FORWARD_MPS
    heading = math.atan2(along.imag, along.real)
    touching = world.field.robot_radius_m + BALL_RADIUS_M
    if not _lined_up(world, robot_id, ball, along, COMMITTED_SLACK if committed else 1.0):  # first behind it
        around = _round_the_ball(world, robot_id, ball, along, touching)
        if around is not None:
            return _goal(world, robot_id, around, None)
        return _goal(world, robot_id, ball - (touching + PRE_KICK_M) * along, heading)
    spot = ball - (touching - KICK_DEPTH_M) * along
    # lined up: straight in, no heading to arrive with (a final heading near the goal had the
    # planner turn the robot away at 12 rad/s, and the line-up start over)
    return _goal(world, robot_id, spot, None, min(speed_mps, KICK_CAP_MPS), chip)


def _within(along: complex, cone_rad: float) -> complex:
    """``along`` turned (the least) into the cone of ``cone_rad`` about +x."""
    angle = math.atan2(along.imag, along.real)
    angle = min(max(angle, -cone_rad), cone_rad)
    return complex(math.cos(angle), math.sin(angle))


def _kickable(ball: complex, along: complex, world: WorldState, keeper: bool = False) -> bool:
    """Whether a robot may stand behind ``ball`` to kick it ``along``: the kick spot and the point
    the approach comes from inside the field and out of the areas (the keeper: out of theirs), as
    the planner keeps robots."""
    f = world.field
    inset = f.robot_radius_m + REGION_MARGIN_M
    for depth in (f.robot_radius_m + BALL_RADIUS_M, f.robot_radius_m + BALL_RADIUS_M + APPROACH_M):
        z = ball - depth * along
        if _in_field(z, f) != z:
            return False
        in_area = (
            abs(z.real) > f.length_m / 2 - f.defense_depth_m - inset and abs(z.imag) < f.defense_width_m / 2 + inset
        )
        if in_area and not (keeper and z.real < 0):
            return False
    return True


def _nearest_kickable(ball: complex, along: complex, world: WorldState, keeper: bool = False) -> complex:
    """``along`` turned by the least angle (steps of KICK_TURN_RAD, either way) that is kickable;
    ``along`` itself if none is."""
    for k in range(1, int(math.pi / KICK_TURN_RAD) + 1):
        for sign in (1, -1):
            turned = along * complex(math.cos(sign * k * KICK_TURN_RAD), math.sin(sign * k * KICK_TURN_RAD))
            if _kickable(ball, turned, world, keeper):
                return turned
    return along


def _round_the_ball(world: WorldState, robot_id: int, ball: complex, along: complex, touching: float):
    """A robot near the ball but not behind it (seen along ``along``) goes round it on its own
    side, ROUND_M clear of it, first sideways, then back, so it does not push the ball on (a
    step aside that a field line cuts short goes to the other side); None for a robot behind the
    ball or far from it."""
    me = next((r for r in world.robots if r.id == robot_id), None)
    if me is None:
        return None
    local = (complex(me.x_m, me.y_m) - ball) / along  # the ball at 0, the aim along +x
    if local.real < -touching or abs(local) > ROUND_NEAR_M:
        return None
    side = math.copysign(ROUND_M, local.imag if local.imag else 1.0)
    if abs(local.imag) < ROUND_M - 0.03:  # in front of the ball: step aside first
        point = ball + along * complex(max(local.real, 0.0), side)
        other = ball + along * complex(max(local.real, 0.0), -side)
        if abs(_in_field(point, world.field) - point) > ROUND_DONE_M and _in_field(other, world.field) == other:
            point = other
    else:
        point = ball + along * complex(-(touching + PRE_KICK_M), side)
    point = _in_field(point, world.field)
    # there already (the way round runs off the field): the agent's own approach along the heading
    return None if abs(point - complex(me.x_m, me.y_m)) < ROUND_DONE_M else point


def _in_field(z: complex, f) -> complex:
    """The point nearest ``z`` where the planner lets a robot's centre stand (REGION_MARGIN_M more
    than its radius inside the field lines)."""
    inset = f.robot_radius_m + REGION_MARGIN_M
    half_l, half_w = f.length_m / 2 - inset, f.width_m / 2 - inset
    return complex(min(max(z.real, -half_l), half_l), min(max(z.imag, -half_w), half_w))


def _lined_up(world: WorldState, robot_id: int, ball: complex, along: complex, slack: float = 1.0) -> bool:
    """Whether the robot faces ``along`` (within ALIGNED_RAD) with the ball on its line ahead of it
    (within ALIGNED_M): a kick fires when the ball touches the kicker, along the robot's heading."""
    me = next((r for r in world.robots if r.id == robot_id), None)
    if me is None:
        return False
    local = (ball - complex(me.x_m, me.y_m)) / along
    facing = abs(math.remainder(me.theta_rad - math.atan2(along.imag, along.real), math.tau))
    touching = world.field.robot_radius_m + BALL_RADIUS_M
    if not 0 < local.real <= touching + PRE_KICK_M + 0.05:
        return False
    driving_in = local.real < touching + PRE_KICK_M - 0.02  # nearer than the line-up point: keep going
    slack = max(slack, 2.0 if driving_in else 1.0)
    return facing <= slack * ALIGNED_RAD and abs(local.imag) <= slack * ALIGNED_M


def _receive(
    world, assignment, robot_id: int, ball: complex, ball_v: complex, barred: int | None = None
) -> Goal | None:
    """The field player that can first reach the rolling ball's way (:func:`intercepts`) meets it
    there, the dribbler on; the others keep their slots."""
    receiver = _receiver(world, assignment, ball, ball_v, barred)
    if receiver is None or receiver[0] != robot_id:
        return None
    # no heading: a goal with one is approached from behind along it, a detour the ball does not wait for
    if (speed := _one_touch_mps(world, robot_id, receiver[1], ball_v)) is not None:
        return _goal(world, robot_id, receiver[1], None, min(speed, KICK_CAP_MPS))
    return _goal(world, robot_id, receiver[1], None, dribbler=True)


def _one_touch_mps(world: WorldState, robot_id: int, meet: complex, ball_v: complex) -> float | None:
    """The kick a receiver facing the rolling ball arms to send it on at once where it meets it
    (``meet``), when its heading there is a good kick (:func:`_heading_kick_mps`), else None: the
    other team's strikers kick a ball our robot holds before it has turned with it."""
    me = next((r for r in world.robots if r.id == robot_id), None)
    if me is None:
        return None
    ahead = complex(math.cos(me.theta_rad), math.sin(me.theta_rad))
    if (-ball_v / abs(ball_v) * ahead.conjugate()).real < ONE_TOUCH_COS:
        return None  # the ball would not arrive at its kicker
    return _heading_kick_mps(world, robot_id, meet, ahead)


_last_receiver: list = [None, None, None, None]  # world, assignment, barred, their receiver: an agent process's
# robots share a frame


def _receiver(world, assignment, ball: complex, ball_v: complex, barred: int | None) -> tuple[int, complex] | None:
    """The receiving field player's id (not ``barred``) and meeting point, or None: worked out
    once per frame and assignment (every agent a process hosts asks the same; identity, not
    equality, is the key, and the memo holds both so neither id is reused)."""
    memo = _last_receiver
    if memo[0] is world and memo[1] is assignment and memo[2] == barred:
        return memo[3]
    players = [r for r in world.robots if r.id != barred and (slot := assignment.slot_of(r.id)) is not None
               and slot.role != coordination.KEEPER]  # fmt: skip
    receiver = None
    if players:
        times_s, places = intercepts(np.array([complex(r.x_m, r.y_m) for r in players]), ball, ball_v, world.field)
        first = min(range(len(players)), key=lambda k: (times_s[k], players[k].id))  # ties to the lower id
        if math.isfinite(times_s[first]):
            receiver = (players[first].id, complex(places[first]))
    memo[:] = [world, assignment, barred, receiver]
    return receiver


def ball_path(ball: complex, ball_v, t_s: np.ndarray) -> np.ndarray:
    """Where a ball at ``ball`` rolling at ``ball_v`` (a complex, or (C,) of them) is after each
    of ``t_s`` (K,) s, constant deceleration BALL_DECEL_MPS2: (K,) or (C, K) complex, m."""
    v = np.asarray(ball_v, dtype=complex)[..., None]
    speed = np.abs(v)
    t = np.minimum(t_s, speed / BALL_DECEL_MPS2)
    return ball + v / np.maximum(speed, 1e-12) * (speed * t - 0.5 * BALL_DECEL_MPS2 * t * t)


def intercepts(z: np.ndarray, ball: complex, ball_v: complex, field) -> tuple[np.ndarray, np.ndarray]:
    """The first time (s) and place (m) at which each robot at ``z`` (R,) complex can meet the
    rolling ball, out of the areas and inside the field: (R,) times, inf where none within
    RECEIVE_HORIZON_S or before the ball leaves the field, and (R,) complex places (the ball
    where none). The robot reacts after RECEIVE_REACT_S and covers RECEIVE_MPS (the planner's
    pace with its margins); the ball's way is looked along in RECEIVE_STEP_S steps."""
    times, places = intercepts_of(z, ball, np.array([ball_v]), field)
    return times[0], places[0]


def intercepts_of(z: np.ndarray, ball: complex, ball_v: np.ndarray, field, pace_mps: float = RECEIVE_MPS,
                  react_s: float = RECEIVE_REACT_S) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """:func:`intercepts` for each of the ball's velocities ``ball_v`` (C,) at once, robots that
    cover ``pace_mps`` after ``react_s``: (C, R) times, s, and places, m."""
    t = RECEIVE_STEP_S * np.arange(1, int(RECEIVE_HORIZON_S / RECEIVE_STEP_S) + 1)
    p = ball_path(ball, ball_v, t)  # (C, K)
    inset = field.robot_radius_m + REGION_MARGIN_M
    out = (np.abs(p.real) > field.length_m / 2 - inset) | (np.abs(p.imag) > field.width_m / 2 - inset)
    # from where it leaves the field nothing counts; in the areas no field player may take it
    usable = ~np.logical_or.accumulate(out, axis=1) & ~_in_an_area(p, field, AREA_REACH_M)
    touching = field.robot_radius_m + BALL_RADIUS_M
    reach = pace_mps * np.maximum(t - react_s, 0.0)
    met = (np.abs(p[:, None, :] - z[None, :, None]) - touching <= reach) & usable[:, None, :]  # (C, R, K)
    first, hit = met.argmax(axis=2), met.any(axis=2)
    at = np.take_along_axis(p, first, axis=1)  # (C, R)
    return np.where(hit, t[first], np.inf), np.where(hit, at, ball)


def _block(world: WorldState, robot_id: int, ball: complex, ball_v: complex) -> Goal | None:
    """A ball rolling into our goal mouth (its way crosses our goal line between the posts, with
    a robot's radius to spare; a cross from the side too), or along our goal line through the
    mouth (the keeper standing there had it glance off into the goal): the keeper steps onto the
    point of its way in our area nearest the keeper, KEEPER_LINE_M in front of the goal line at
    the nearest, the dribbler on (no heading: one is approached from behind); the body blocks it
    (see _receive). (The first point the keeper could reach in time drew it out to the area's
    front, where the striker behind the ball made it dodge.)"""
    f = world.field
    goal_x = -f.length_m / 2
    me = next((r for r in world.robots if r.id == robot_id), None)
    if me is None or abs(ball_v) < SLOW_BALL_MPS or world.game_state not in ("RUNNING", "PENALTY"):
        return None
    t = RECEIVE_STEP_S * np.arange(1, int(RECEIVE_HORIZON_S / RECEIVE_STEP_S) + 1)
    p = ball_path(ball, ball_v, t)
    mouth = np.abs(p.imag) < f.goal_width_m / 2 + f.robot_radius_m
    over = np.flatnonzero(p.real < goal_x)
    end = over[0] if over.size else p.size  # where it crosses our goal line, if it does
    crosses = end < p.size and mouth[end]
    along = (p.real < goal_x + KEEPER_LINE_M + f.robot_radius_m) & mouth  # by the line, in front of the mouth
    if not crosses and not along[:end].any():
        return None  # it stops short, or goes wide
    ways = np.flatnonzero(_in_an_area(p[:end], f))
    if not ways.size:
        return None
    z = complex(p[ways[np.argmin(np.abs(p[ways] - complex(me.x_m, me.y_m)))]])
    z = complex(max(z.real, goal_x + KEEPER_LINE_M), z.imag)
    goal = _goal(world, robot_id, z, None, dribbler=True)
    return Goal(**{**_fields(goal), "keeper_in_area": True})


def _clear(world: WorldState, robot_id: int, ball: complex, ball_v: complex, committed: bool) -> Goal | None:
    """A slow ball in our defense area: the keeper chips it towards the field's centre; not one
    by the area's edge that an opponent is nearer (the keeper stays in goal to block its shot: a
    striker at the area's front scored past a keeper gone out for the ball), nor one on our goal
    line in the mouth (no robot gets goal-side of it: the keeper pushed it in)."""
    f = world.field
    inside = ball.real < 0 and _in_an_area(ball, f, AREA_REACH_M)  # field players leave this one to it
    me = next((r for r in world.robots if r.id == robot_id), None)
    if not inside or world.game_state != "RUNNING" or me is None:
        return None
    holds = _at_kicker(me, ball, f)
    on_the_line = ball.real < -f.length_m / 2 + KEEPER_LINE_M and abs(ball.imag) < f.goal_width_m / 2 + f.robot_radius_m
    # a ball deeper in the area than their kicks reach is safe to clear
    reachable = coordination.our_area_depth_m(ball, f) < OPPONENT_REACH_M
    mine_m = abs(complex(me.x_m, me.y_m) - ball)
    nearer = reachable and any(abs(complex(o.x_m, o.y_m) - ball) < mine_m for o in world.opponents)
    if not holds and (on_the_line or nearer):
        return None
    if holds and math.cos(me.theta_rad) > CLEAR_COS:
        # it holds the ball facing out of our goal: chip it on now rather than carry it round
        ahead = complex(math.cos(me.theta_rad), math.sin(me.theta_rad))
        goal = _goal(world, robot_id, complex(me.x_m, me.y_m) + 0.1 * ahead, me.theta_rad, CLEAR_MPS, True)
        return Goal(**{**_fields(goal), "keeper_in_area": True})
    if abs(ball_v) > SLOW_BALL_MPS:
        return None
    at_ball = ball - complex(me.x_m, me.y_m)
    if at_ball and at_ball.real / abs(at_ball) > CLEAR_COS:
        # coming at it from our goal's side: straight through it, the chip armed (any way out will do)
        goal = _goal(world, robot_id, ball + 0.05 * at_ball / abs(at_ball), None, CLEAR_MPS, True)
    else:
        goal = _kick_goal(world, robot_id, ball, 0j, CLEAR_MPS, True, True, committed)  # round it first
    return Goal(**{**_fields(goal), "keeper_in_area": True})


def _at_kicker(robot, ball: complex, field) -> bool:
    """Whether ``ball`` touches ``robot``'s front (where the kicker and the dribbler are)."""
    gap = ball - complex(robot.x_m, robot.y_m)
    reach = field.robot_radius_m + BALL_RADIUS_M + TOUCH_GAP_M
    return abs(gap) <= reach and abs(math.remainder(math.atan2(gap.imag, gap.real) - robot.theta_rad, math.tau)) < 0.5


def _in_an_area(z, f, grow_m: float = 0.0):
    """Whether ``z`` (a complex, or an array of them: a bool array then) lies in either defense
    area grown by ``grow_m``."""
    return (abs(z.real) > f.length_m / 2 - f.defense_depth_m - grow_m) & (abs(z.imag) < f.defense_width_m / 2 + grow_m)


def _goal(world, robot_id: int, z: complex, heading: float | None, kick_mps: float | None = None, chip: bool = False,
          dribbler: bool = False) -> Goal:  # fmt: skip
    return Goal(robot_id, z.real, z.imag, heading, None, VALID_S, kick_mps, chip, dribbler, False, False,
                world.publish_time_s)  # fmt: skip


def _fields(goal: Goal) -> dict:
    return {name: getattr(goal, name) for name in Goal.__dataclass_fields__}

"""A built-in referee for a game in the simulator: goals, the ball out of the field, restarts.

What the game controller and the human referee do in an SSL match, as far as a simulated game
needs it: :func:`judge` looks at one frame of world time and returns the next :class:`Match`.

- RUNNING: the ball wholly over a goal line between the posts is a goal (we attack +x); wholly
  over a touch line, or over a goal line beside the posts, it is out. Either way the game STOPs.
- After STOP_S of STOP the referee calls the restart: PREPARE_KICKOFF for the team that
  conceded (the ball placed on the centre spot by the referee, ``Match.place_m``), or a FREE_KICK
  for the team that did not touch the ball last, 0.2 m inside the touch line where the ball
  left, or 1 m from the goal line and 0.2 m from the touch line on the side it left (the game
  controller's automatic placement positions). Their free kick's ball the referee places itself;
  ours our team places: BALL_PLACEMENT ours to that spot (the ball stopped where it lies, one out
  of the field or by its lines put back PLACEMENT_INSET_M inside them, one in their defense area
  out of it: where our robots may go; our keeper places a ball in ours), a success (the ball within
  PLACEMENT_TOLERANCE_M of the spot, still, no robot of ours within PLACEMENT_CLEAR_M) calls
  FREE_KICK ours, a placement not done in PLACEMENT_S hands the free kick to them (the rules).
- PREPARE_KICKOFF becomes KICKOFF (NORMAL_START) after PREPARE_S once the robots stand for it
  (every one in its own half, the other team's outside the centre circle: the game controller
  waits for the teams), at the latest after PREPARE_MAX_S; a kickoff or free kick ends
  when the ball has moved ``referee.BALL_IN_PLAY_M`` and is forced (FORCE_START) after
  SET_PIECE_S untaken.
- A penalty (the ball on :func:`penalty_mark_m`): PREPARE_PENALTY becomes PENALTY after PREPARE_S
  once every robot but the kicker and the defending keeper stands PENALTY_BEHIND_M behind the ball
  (the game controller's check), at the latest after PREPARE_MAX_S. The kicker may touch the ball
  as often as it likes; the penalty is over with a goal, the ball out, a defender touching it (the
  keeper's save) or SET_PIECE_S gone: then STOP and the defenders' free kick where the ball lies.
  This referee awards no penalty from play (neither team's field players enter the areas).
- No progress (the game controller's): a ball in play lying NO_PROGRESS_S within NO_PROGRESS_M of
  one spot (in a defense area nobody may play it from, by a line no robot reaches) is STOP, then
  FORCE_START with the ball placed where it lies, out of the areas.

Pure: positions in the planner's frame (m, complex ``x + 1j*y``), world time in s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from team_planner.planning.protocol import Field
from team_planner.world_model.referee import ENDS_WHEN_BALL_MOVES, Game, ball_in_play

STOP_S = 2.0  # STOP before the referee places the ball and calls the restart
PREPARE_S = 2.0  # PREPARE_KICKOFF before NORMAL_START, once every robot is in its own half ...
PREPARE_MAX_S = 10.0  # ... or after this long whatever the robots do
SET_PIECE_S = 10.0  # SSL rules: a kickoff or free kick not taken in 10 s is forced (FORCE_START)
CENTRE_CIRCLE_RADIUS_M = 0.5
PLACEMENT_S = 30.0  # SSL rules: a ball placement not done in this long failed
PLACEMENT_TOLERANCE_M = 0.15  # ... done: the ball this near the designated position, ...
PLACEMENT_STILL_MPS = 0.2  # ... this slow (TIGERs' autoref) ...
PLACEMENT_CLEAR_M = 0.05  # ... and no robot of the placing team this near it (surface to surface)
PLACEMENT_INSET_M = 0.15  # a ball out of the field is put back this far inside the lines for our placement
TOUCH_GAP_M = 0.02  # a robot this close to the ball (surface to surface) touched it
TOUCH_LINE_INSET_M = 0.2  # the free kick's spot inside the touch line
GOAL_LINE_INSET_M = 1.0  # ... and inside the goal line, for a ball out over a goal line
PENALTY_MARK_M = {"A": 8.0, "B": 6.0}  # the game controller's penalty-kick-dist-to-goal, by division
PENALTY_BEHIND_M = 1.0  # during a penalty every robot but the kicker and the keeper this far behind the ball
NO_PROGRESS_S = 10.0  # the game controller's no progress: the ball in play lying this long ...
NO_PROGRESS_M = 0.05  # ... within this of one spot: STOP, then FORCE_START with the ball placed out of the areas


_RUNNING = Game()


@dataclass(frozen=True, slots=True)
class Match:
    """The built-in referee's state: the game the team plays by, the score, who touched last.

    ``since_s``: world time the current state began; ``restart``: the game a STOP leads to, with
    its ball spot in ``restart_m``; ``place_m``: where the referee put the ball this frame (the
    caller moves the ball there), else None; ``call``: what the referee called this frame
    ("goal ours", "ball out ...", "KICKOFF ours", ...), else "".
    """

    game: Game = _RUNNING
    ours: int = 0
    theirs: int = 0
    since_s: float = 0.0
    touch: str | None = None  # "ours" or "theirs"
    lying_m: complex | None = None  # in play: where the ball has lain (NO_PROGRESS_M) since lying_s
    lying_s: float = 0.0
    restart: Game | None = None
    restart_m: complex = 0j
    place_m: complex | None = None
    call: str = ""


def judge(match: Match, t_s: float, ball_m: complex, ours_m, theirs_m, field: Field, ball_radius_m: float,
          ball_v_mps: complex = 0j) -> Match:  # fmt: skip
    """The match after world time ``t_s``: ``ball_m`` the ball now (``ball_v_mps`` its velocity),
    ``ours_m`` / ``theirs_m`` the robots' centres (iterables of complex)."""
    match = replace(match, place_m=None, call="")
    if match.game.state == "RUNNING":
        return _running(match, t_s, ball_m, ours_m, theirs_m, field, ball_radius_m)
    if match.game.state == "STOP" and match.restart is not None and t_s - match.since_s >= STOP_S:
        return _restart(match, t_s, ball_m, field)
    if match.game.state == "BALL_PLACEMENT":
        return _placing(match, t_s, ball_m, ball_v_mps, ours_m, field.robot_radius_m + ball_radius_m)
    if match.game.state == "PENALTY":
        return _penalty(match, t_s, ball_m, ours_m, theirs_m, field, ball_radius_m)
    waited = t_s - match.since_s
    if match.game.state in _PREPARED:
        stands = _PREPARED[match.game.state][1](match.game.team, ball_m, ours_m, theirs_m, field)
        if waited >= PREPARE_MAX_S or (waited >= PREPARE_S and stands):
            game = Game(_PREPARED[match.game.state][0], match.game.team, None, match.game.ball_m)
            return replace(match, game=game, since_s=t_s, call=f"{game.state} {game.team}")
    if match.game.state in ENDS_WHEN_BALL_MOVES:
        game = ball_in_play(match.game, ball_m)
        if game.state == "RUNNING":
            return replace(match, game=game, since_s=t_s, call="RUNNING")
        if t_s - match.since_s >= SET_PIECE_S:
            return replace(match, game=Game(), since_s=t_s, call="FORCE_START")
        return replace(match, game=game)  # the ball's spot, once seen
    return match


def _penalty(match: Match, t_s: float, ball_m: complex, ours_m, theirs_m, field: Field, r_ball: float) -> Match:
    """A penalty under way: a goal or the ball out as in play; over, with the defenders' free kick
    where the ball lies, once a defender touches it or SET_PIECE_S have gone."""
    kicking = match.game.team
    played = _running(replace(match, game=_RUNNING), t_s, ball_m, ours_m, theirs_m, field, r_ball)
    if played.game.state != "RUNNING":
        return played
    defending = "theirs" if kicking == "ours" else "ours"
    saved = played.touch == defending
    if not saved and t_s - match.since_s < SET_PIECE_S:
        return replace(played, game=match.game)
    spot, why = free_kick_spot(ball_m, field, False), "saved" if saved else "not scored in time"
    return replace(played, game=Game("STOP"), since_s=t_s, restart=Game("FREE_KICK", defending), restart_m=spot,
                   call=f"penalty over ({why}): FREE_KICK {defending}")  # fmt: skip


def penalty_mark_m(field: Field, team: str) -> complex:
    """Where ``team`` ("ours": we attack +x) takes a penalty: PENALTY_MARK_M from the goal line's
    centre it shoots at, on the x axis (Division A's 8 m on a 12 m field, else Division B's 6 m)."""
    distance = PENALTY_MARK_M["A" if field.length_m >= 12.0 else "B"]
    x = field.length_m / 2 - distance
    return complex(x if team == "ours" else -x, 0.0)


def _penalty_ready(team: str | None, ball_m: complex, ours_m, theirs_m, field: Field) -> bool:
    """Whether the robots stand for ``team``'s penalty (the game controller's check): every robot
    but one of the kickers and the defenders' keeper (the one nearest its goal) at least
    PENALTY_BEHIND_M behind the ball, as the kick goes."""
    ahead = 1.0 if team == "ours" else -1.0  # the way the kick goes
    kickers, defenders = (list(ours_m), list(theirs_m)) if team == "ours" else (list(theirs_m), list(ours_m))
    goal = complex(ahead * field.length_m / 2, 0.0)
    if defenders:
        defenders.remove(min(defenders, key=lambda z: abs(z - goal)))
    in_front = [z for z in kickers + defenders if (z.real - ball_m.real) * ahead > -PENALTY_BEHIND_M]
    return len(in_front) <= 1 and all(z in kickers for z in in_front)


def _restart(match: Match, t_s: float, ball_m: complex, field: Field) -> Match:
    """The restart a STOP led to: our free kick's ball placed by our team first."""
    kick = match.restart
    if kick.state == "FREE_KICK" and kick.team == "ours":
        half_l, half_w = field.length_m / 2 - PLACEMENT_INSET_M, field.width_m / 2 - PLACEMENT_INSET_M
        inside = _out_of_their_area(complex(min(max(ball_m.real, -half_l), half_l),
                                            min(max(ball_m.imag, -half_w), half_w)), field)  # fmt: skip
        game = Game("BALL_PLACEMENT", "ours", match.restart_m)
        return replace(match, game=game, since_s=t_s, restart=None, place_m=inside, call="BALL_PLACEMENT ours",
                       touch=None)  # fmt: skip
    call = "FORCE_START" if kick.state == "RUNNING" else f"{kick.state} {kick.team}"
    return replace(match, game=replace(kick, ball_m=match.restart_m), since_s=t_s, restart=None,
                   place_m=match.restart_m, call=call, touch=None, lying_m=None)  # fmt: skip


def _out_of_their_area(z: complex, field: Field) -> complex:
    """``z``, or, in (or within PLACEMENT_INSET_M of) their defense area, where our robots never go,
    the nearest point that far outside it."""
    front = field.length_m / 2 - field.defense_depth_m - PLACEMENT_INSET_M
    side = field.defense_width_m / 2 + PLACEMENT_INSET_M
    if z.real <= front or abs(z.imag) >= side:
        return z
    if z.real - front < side - abs(z.imag):
        return complex(front, z.imag)
    return complex(z.real, math.copysign(side, z.imag))


def _out_of_areas(z: complex, field: Field) -> complex:
    """``z``, or, in (or within PLACEMENT_INSET_M of) either defense area, the nearest point that
    far outside it (:func:`_out_of_their_area`, mirrored for ours)."""
    return _out_of_their_area(z, field) if z.real >= 0 else -_out_of_their_area(-z, field)


def _placing(match: Match, t_s: float, ball_m: complex, ball_v: complex, ours_m, touching_m: float) -> Match:
    """Our ball placement: done (FREE_KICK ours where the ball lies), or failed after PLACEMENT_S
    (FREE_KICK theirs, the ball placed by the referee), or still going."""
    spot = match.game.designated_m
    clear = all(abs(z - ball_m) - touching_m >= PLACEMENT_CLEAR_M for z in ours_m)
    if abs(ball_m - spot) <= PLACEMENT_TOLERANCE_M and abs(ball_v) < PLACEMENT_STILL_MPS and clear:
        return replace(match, game=Game("FREE_KICK", "ours", None, ball_m), since_s=t_s, call="FREE_KICK ours")
    if t_s - match.since_s >= PLACEMENT_S:
        return replace(match, game=Game("FREE_KICK", "theirs", None, spot), since_s=t_s, place_m=spot,
                       call="FREE_KICK theirs")  # fmt: skip
    return match


def _running(match: Match, t_s: float, ball_m: complex, ours_m, theirs_m, field: Field, r_ball: float) -> Match:
    if match.lying_m is None or abs(ball_m - match.lying_m) > NO_PROGRESS_M:
        match = replace(match, lying_m=ball_m, lying_s=t_s)
    elif t_s - match.lying_s >= NO_PROGRESS_S:  # the ball lies where nobody plays it (in an area, by a line)
        spot = _out_of_areas(ball_m, field)
        return replace(match, game=Game("STOP"), since_s=t_s, restart=Game(), restart_m=spot, lying_m=None,
                       call="no progress: FORCE_START")  # fmt: skip
    touch = _toucher(ball_m, ours_m, theirs_m, field.robot_radius_m + r_ball + TOUCH_GAP_M) or match.touch
    half_l, half_w = field.length_m / 2, field.width_m / 2
    over_goal_line = abs(ball_m.real) > half_l + r_ball
    if over_goal_line and abs(ball_m.imag) < field.goal_width_m / 2:
        scorer = "ours" if ball_m.real > 0 else "theirs"
        conceded = "theirs" if scorer == "ours" else "ours"
        score = {"ours": match.ours + (scorer == "ours"), "theirs": match.theirs + (scorer == "theirs")}
        return replace(match, **score, game=Game("STOP"), since_s=t_s, touch=touch, call=f"goal {scorer}",
                       restart=Game("PREPARE_KICKOFF", conceded), restart_m=0j)  # fmt: skip
    if over_goal_line or abs(ball_m.imag) > half_w + r_ball:
        team = ("theirs" if touch == "ours" else "ours") if touch else ("ours" if ball_m.real < 0 else "theirs")
        spot = free_kick_spot(ball_m, field, over_goal_line)
        return replace(match, game=Game("STOP"), since_s=t_s, touch=touch, restart=Game("FREE_KICK", team),
                       restart_m=spot, call=f"ball out: FREE_KICK {team}")  # fmt: skip
    return replace(match, touch=touch)


def free_kick_spot(ball_m: complex, field: Field, over_goal_line: bool) -> complex:
    """Where the free kick after the ball left the field at ``ball_m`` is taken (inside the field,
    on the side it left); for a ball still in the field, where it lies, as far inside the lines."""
    x_limit = field.length_m / 2 - GOAL_LINE_INSET_M
    y_limit = field.width_m / 2 - TOUCH_LINE_INSET_M
    if over_goal_line:  # the corner on the side it left
        return complex(_sign(ball_m.real) * x_limit, _sign(ball_m.imag) * y_limit)
    if abs(ball_m.imag) > field.width_m / 2:  # out over the touch line
        return complex(min(max(ball_m.real, -x_limit), x_limit), _sign(ball_m.imag) * y_limit)
    return complex(min(max(ball_m.real, -x_limit), x_limit), min(max(ball_m.imag, -y_limit), y_limit))


def _kickoff_ready(team: str | None, _ball_m: complex, ours_m, theirs_m, field: Field) -> bool:
    """Whether the robots stand for ``team``'s kickoff (SSL rules): every body in its team's half
    (ours at x < 0), and the other team's outside the centre circle."""
    r = field.robot_radius_m
    halves = all(z.real + r <= 0 for z in ours_m) and all(z.real - r >= 0 for z in theirs_m)
    defenders = theirs_m if team == "ours" else ours_m
    return halves and all(abs(z) - r >= CENTRE_CIRCLE_RADIUS_M for z in defenders)


_PREPARED = {"PREPARE_KICKOFF": ("KICKOFF", _kickoff_ready), "PREPARE_PENALTY": ("PENALTY", _penalty_ready)}


def _toucher(ball_m: complex, ours_m, theirs_m, reach_m: float) -> str | None:
    """The team whose robot is nearest the ball within ``reach_m`` of its centre, else None."""
    best, who = reach_m, None
    for team, points in (("ours", ours_m), ("theirs", theirs_m)):
        for z in points:
            if abs(z - ball_m) <= best:
                best, who = abs(z - ball_m), team
    return who


def _sign(v: float) -> float:
    return 1.0 if v >= 0 else -1.0


def officiate(match: Match, sim, field: Field) -> Match:
    """:func:`judge` on the simulator's state now; the ball put where the referee places it."""
    match = judge(match, float(sim.time_s), complex(sim.ball_position_m), sim.robot_positions_m,
                  sim.opponent_positions_m, field, sim.params.ball_radius_m,
                  complex(sim.ball_velocity_mps))  # fmt: skip
    if match.place_m is not None:
        sim.place_ball(match.place_m)
    return match


def score_text(match: Match) -> str:
    return f"ours {match.ours} : {match.theirs} theirs"

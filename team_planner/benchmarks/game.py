"""``team-planner bench game``: seeded games against the built-in opponents, with a score.

Each seed is a game in lockstep (:mod:`team_planner.team.local`, the built-in referee of
:mod:`team_planner.world_model.game`): the `play` scenario's opponents (two kickers, a patrolling keeper and
random walkers), a kickoff to start with (ours on even seeds, theirs on odd ones), goals, the ball
out, restarts. From the frames it reports what a league team is judged by: goals for and against,
shots, passes tried and completed, possession, our set pieces taken in time (the ball in play
before the 10 s run out), fouls (what ``sim``'s verdict counts, and every game state's rules
as :mod:`team_planner.world_model.autoref` checks them) and the rules on playing the ball: a double touch (the
kicker of a set piece touching the ball again before anyone else has), dribbling farther than
1 m, a kick faster than 6.5 m/s.
"""

from __future__ import annotations

import json
import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from team_planner.planning.protocol import caused_by_us
from team_planner.team.local import run_team
from team_planner.world_model.autoref import Autoref
from team_planner.world_model.frames import event_of, field_of
from team_planner.world_model.game import PENALTY_BEHIND_M, SET_PIECE_S, TOUCH_GAP_M, penalty_mark_m
from team_planner.world_model.scenarios import make_sim

FORCE_START_S = 10.0
KICK_JUMP_MPS = 1.0  # the ball speeding up this much in a frame, a robot of ours at it: our kick
KICK_REACH_M = 0.3  # the simulator's opponents kick a ball up to 0.26 m from their centre
MAX_KICK_MPS = 6.5  # SSL rules
MAX_DRIBBLE_M = 1.0  # SSL rules: a robot may not carry the ball farther
PASS_LANE_M = 0.5  # a kick whose line passes this near a team-mate was a pass to it
SET_PIECES = ("KICKOFF", "FREE_KICK", "PENALTY")
COUNTS = ("goals_for", "goals_against", "shots", "passes", "passes_completed", "set_pieces", "set_pieces_in_time",
          "placements", "placements_done", "fouls", "double_touch", "dribbling", "kick_too_fast")  # fmt: skip


@dataclass
class _Tally:
    """Touches and kicks as the frames go by."""

    counts: dict = field(default_factory=lambda: dict.fromkeys(COUNTS, 0))
    ours_touch_frames: int = 0
    touch_frames: int = 0
    last: tuple | None = None  # (team, robot id) of the last touch
    prev: tuple | None = None  # who touched the ball in the frame before (None: nobody)
    pass_to: int | None = None  # the team-mate our last kick went to, until the next touch
    kicker: int | None = None  # our set piece's kicker, until another robot touches the ball
    carry: tuple | None = None  # (robot id, where it started carrying the ball)
    notes: list = field(default_factory=list)
    placement_s: list = field(default_factory=list)  # our placements' durations, s (those that succeeded)


def game_of(seed: int, robots: int, opponents: int, seconds: float) -> dict:
    """One seed's game: :data:`COUNTS`, possession and the first few events worth a look."""
    matches, events, broken, autoref = [], [], [], Autoref()

    def watch(_k, world):
        broken.extend(autoref.observe(world))
        return world

    team = "ours" if seed % 2 == 0 else "theirs"
    _, log = run_team(robots, opponents, seed, 60.0, seconds, "game", "PREPARE_KICKOFF", team, on_frame=watch,
                      events=events, matches=matches)  # fmt: skip
    tally = tally_game(log, matches)
    counts = tally.counts
    counts["fouls"] = sum(caused_by_us(event_of(e, 0)) for e in events) + len(broken)
    counts["goals_for"], counts["goals_against"] = matches[-1].ours, matches[-1].theirs
    fouls = [e.text() for e in events if caused_by_us(event_of(e, 0))] + [v.text() for v in broken]
    possession = tally.ours_touch_frames / tally.touch_frames if tally.touch_frames else float("nan")
    return {"seed": seed, **counts, "possession": possession, "placement_s": tally.placement_s,
            "first": (fouls + tally.notes)[:3]}  # fmt: skip


def force_start_ball(seed: int) -> complex:
    """The seeded ball position of :func:`force_start`, m: anywhere on a Division A field but
    near the lines, the areas and their goal."""
    x, y = np.random.default_rng((seed, 29)).uniform((-3.5, -3.5), (4.0, 3.5))
    return complex(x, y)


def force_start(seed: int, robots: int = 6, seconds: float = FORCE_START_S) -> float | None:
    """Our team alone, a stationary ball at :func:`force_start_ball`, RUNNING (a force start):
    seconds to our first goal, None if none within ``seconds`` (TIGERs' acceptance: 10 s)."""
    sim = make_sim("empty", robots, 0, seed)
    sim.place_ball(force_start_ball(seed))
    matches: list = []
    run_team(robots, 0, seed, 60.0, seconds, sim=sim, matches=matches, stop=lambda: matches[-1].ours > 0)
    return len(matches) / 60.0 if matches and matches[-1].ours > 0 else None


KICKOFF_RUNNING_S = 11.0  # TIGERs' acceptance: our kickoff in RUNNING within 11 s, its first pass completed
KICKOFF_S = 16.0  # world time a kickoff run is given: RUNNING, then the pass's way


def kickoff(seed: int, scenario: str = "kickoff", robots: int = 6, opponents: int = 6,
            seconds: float = KICKOFF_S) -> dict:  # fmt: skip
    """Our kickoff (PREPARE_KICKOFF ours, the built-in referee) against ``scenario``'s opponents
    (kickoff: their keeper and random walkers in their half; game: their strikers too, at the
    centre circle): ``running_s``, seconds to the referee's RUNNING (None: not within
    ``seconds``), and ``pass``: who touched the ball first after our kick, "ours" (a team-mate:
    the pass completed), "theirs", or None (nobody in time)."""
    matches: list = []
    _, log = run_team(robots, opponents, seed, 60.0, seconds, scenario, "PREPARE_KICKOFF", "ours", matches=matches)
    running = next((k for k, m in enumerate(matches) if m.call == "RUNNING"), None)
    return {"seed": seed, "running_s": None if running is None else running / 60.0, "pass": _first_pass(log)}


PENALTY_S = 12.0  # world time a penalty run is given: the line-up, then the 10 s of the kick


def penalty(seed: int, robots: int = 6, opponents: int = 6, seconds: float = PENALTY_S) -> dict:
    """Our penalty (PREPARE_PENALTY ours, the ball on the mark, the built-in referee) against the
    ``game`` scenario's opponents (their keeper patrolling its goal mouth, the others sent behind
    the ball): ``penalty_s``, seconds from PREPARE_PENALTY to PENALTY; ``scored_s``, seconds from
    PENALTY to our goal (None: none), how it ended (the referee's call), our fouls, and
    ``behind_m``: how far behind the rules' line (PENALTY_BEHIND_M behind the ball) the nearest of
    our robots but the kicker (the one nearest the ball as the penalty starts) stood, over the
    penalty's frames."""
    sim = make_sim("game", robots, opponents, seed)
    f = field_of(sim)
    sim.place_ball(penalty_mark_m(f, "ours"))
    matches, events, broken, autoref = [], [], [], Autoref()

    def watch(_k, world):
        broken.extend(autoref.observe(world))
        return world

    def over() -> bool:
        return bool(matches) and matches[-1].game.state == "STOP"

    _, log = run_team(robots, opponents, seed, 60.0, seconds + SET_PIECE_S, "game", "PREPARE_PENALTY", "ours",
                      sim=sim, on_frame=watch, events=events, matches=matches, stop=over)  # fmt: skip
    start = next((k for k, m in enumerate(matches) if m.game.state == "PENALTY"), None)
    goal = next((k for k, m in enumerate(matches) if m.call == "goal ours"), None)
    end = next((m.call for m in matches if m.game.state == "STOP"), "still going")
    fouls = [e.text() for e in events if caused_by_us(event_of(e, 0))] + [v.text() for v in broken]
    frames = [w for w, _ in log if w.game_state == "PENALTY"]
    kicker = (
        _nearest(frames[0], complex(frames[0].ball.x_m, frames[0].ball.y_m), math.inf, ("ours",))[1] if frames else None
    )
    behind = [_behind_the_line_m(w, kicker) for w in frames]
    return {"seed": seed, "penalty_s": None if start is None else start / 60.0,
            "scored_s": None if goal is None or start is None else (goal - start) / 60.0, "end": end,
            "fouls": fouls, "behind_m": min(behind, default=math.inf)}  # fmt: skip


def _behind_the_line_m(world, kicker: int) -> float:
    """How far behind the penalty's line (PENALTY_BEHIND_M behind the ball) our robots but the
    kicker stand, the least of them, m (negative: over it)."""
    ball = complex(world.ball.x_m, world.ball.y_m)
    return min((ball.real - PENALTY_BEHIND_M - r.x_m for r in world.robots if r.id != kicker), default=math.inf)


def _first_pass(log) -> str | None:
    """After our first kick in ``log``, the team of the first robot but the kicker to touch the ball."""
    kicker = None
    for k in range(1, len(log)):
        before, world = log[k - 1][0], log[k][0]
        if world.ball is None or before.ball is None:
            continue
        ball = complex(world.ball.x_m, world.ball.y_m)
        toucher = _nearest(world, ball, world.field.robot_radius_m + 0.0215 + TOUCH_GAP_M)
        if kicker is None:
            speed, speed_before = (abs(complex(w.ball.vx_mps, w.ball.vy_mps)) for w in (world, before))
            jump = speed - speed_before
            if toucher is not None and toucher[0] == "ours" and jump > KICK_JUMP_MPS:
                kicker = toucher
        elif toucher is not None and toucher != kicker:
            return toucher[0]
    return None


def tally_game(log, matches) -> _Tally:
    """The counts :func:`game_of` reports but the score and the fouls, from the frames."""
    tally = _Tally()
    for k in range(1, len(log)):
        before, world = log[k - 1][0], log[k][0]
        if world.ball is None or before.ball is None:
            continue
        _set_piece(tally, matches, k)
        if world.game_state != "RUNNING" and not (world.game_state in SET_PIECES and world.game_team == "ours"):
            tally.kicker = None  # a stoppage or their restart ends our kicker's bar (the rules' double touch)
        _touch(tally, before, world)
    return tally


def _set_piece(tally: _Tally, matches, k: int) -> None:
    """Our set piece called in frame ``k``: counted, and in time if the ball is in play before
    SET_PIECE_S (the referee calls RUNNING, not FORCE_START; a penalty: a goal or a save, not its
    time run out)."""
    call = matches[k].call
    if call == "BALL_PLACEMENT ours":  # done when the referee calls our free kick, failed when theirs
        tally.counts["placements"] += 1
        later = next(((j, m.call) for j, m in enumerate(matches[k + 1 :], 1) if m.call), None)
        if later is not None and later[1] == "FREE_KICK ours":
            tally.counts["placements_done"] += 1
            tally.placement_s.append(later[0] / 60.0)
    if call.split()[:1] and call.split()[0] in SET_PIECES and call.endswith("ours"):
        tally.counts["set_pieces"] += 1
        later = [m.call for m in matches[k + 1 : k + 1 + int(60 * SET_PIECE_S)] if m.call]
        taken = bool(later) and (later[0] == "RUNNING" or later[0].startswith("goal") or "(saved)" in later[0])
        tally.counts["set_pieces_in_time"] += taken


def _touch(tally: _Tally, before, world) -> None:
    f = world.field
    ball = complex(world.ball.x_m, world.ball.y_m)
    reach = f.robot_radius_m + 0.0215 + TOUCH_GAP_M
    toucher = _nearest(world, ball, reach)
    v0 = abs(complex(before.ball.vx_mps, before.ball.vy_mps))
    v = complex(world.ball.vx_mps, world.ball.vy_mps)
    if toucher is None and abs(v) - v0 > KICK_JUMP_MPS:  # a kick from farther: the simulator's opponents reach
        toucher = _nearest(world, ball, KICK_REACH_M, teams=("theirs",))
    if toucher is not None:
        tally.touch_frames += 1
        tally.ours_touch_frames += toucher[0] == "ours"
    kicked = toucher is not None and toucher[0] == "ours" and abs(v) - v0 > KICK_JUMP_MPS
    if kicked:
        _our_kick(tally, world, toucher[1], ball, v)
    if toucher is not None and toucher != tally.prev:  # a touch begins
        _new_touch(tally, world, toucher)
    tally.prev = toucher
    _carrying(tally, toucher if world.game_state == "RUNNING" else None, ball)  # placing a ball is no dribbling


def _our_kick(tally: _Tally, world, robot_id: int, ball: complex, v: complex) -> None:
    tally.counts["kick_too_fast"] += abs(v) > MAX_KICK_MPS
    f = world.field
    if v.real > 0:
        y_at_goal = ball.imag + v.imag * (f.length_m / 2 - ball.real) / v.real
        tally.counts["shots"] += abs(y_at_goal) < f.goal_width_m / 2
    mates = [(r.id, complex(r.x_m, r.y_m)) for r in world.robots if r.id != robot_id]
    along = v / abs(v)
    near = [(abs(((z - ball) / along).imag), rid) for rid, z in mates if ((z - ball) / along).real > 0]
    lane, mate = min(near, default=(math.inf, None))
    if lane <= PASS_LANE_M:
        tally.counts["passes"] += 1
        tally.pass_to = mate
    if world.game_state in SET_PIECES and world.game_team == "ours":  # the rule binds the kicking team
        tally.kicker = robot_id


def _new_touch(tally: _Tally, world, toucher: tuple) -> None:
    """A touch begins: a pass received (by a team-mate) or lost; the set piece's kicker touching
    the ball again before anyone else is a double touch."""
    team, robot_id = toucher
    if tally.pass_to is not None and tally.last is not None and toucher != tally.last:
        tally.counts["passes_completed"] += team == "ours"
        tally.pass_to = None
    if tally.kicker is not None and world.game_state == "RUNNING":
        if toucher == ("ours", tally.kicker):
            tally.counts["double_touch"] += 1
            tally.notes.append(f"t={world.capture_time_s:.2f} s: double touch by robot {robot_id}")
        tally.kicker = None
    tally.last = toucher


def _carrying(tally: _Tally, toucher, ball: complex) -> None:
    """Dribbling: one robot of ours touching the ball frame after frame, farther than 1 m."""
    if toucher is None or toucher[0] != "ours":
        tally.carry = None
        return
    if tally.carry is None or tally.carry[0] != toucher[1]:
        tally.carry = (toucher[1], ball, False)
        return
    robot_id, start, counted = tally.carry
    if not counted and abs(ball - start) > MAX_DRIBBLE_M:
        tally.counts["dribbling"] += 1
        tally.notes.append(f"dribbled by robot {robot_id} from {start:.2f} to {ball:.2f}")
        tally.carry = (robot_id, start, True)


def _nearest(world, ball: complex, reach_m: float, teams=("ours", "theirs")) -> tuple | None:
    best, who = reach_m, None
    for team, robots in (("ours", world.robots), ("theirs", world.opponents)):
        if team not in teams:
            continue
        for r in robots:
            d = abs(complex(r.x_m, r.y_m) - ball)
            if d <= best:
                best, who = d, (team, r.id)
    return who


PLACEMENT_S = 20.0  # TIGERs' acceptance: a placement done within 20 s (the rules allow 30)
PLACED_M = 0.10  # ... the ball this near the spot (the rules: 0.15)
PLACER_CLEAR_M = 0.05  # ... no robot of ours this near the ball, surface to surface
INSET_M = 0.15  # the placements start this far inside the field lines


def placement_cases(field_length_m: float = 12.0, field_width_m: float = 9.0) -> list[tuple[complex, complex]]:
    """(ball, designated position), m: from the four corners, the touch lines' middles and beside
    each goal (by the defense area's corners, on the goal line), to the centre and to the
    opposite corner's free kick spot (1 m and 0.2 m inside the lines): 20 cases."""
    x, y = field_length_m / 2 - INSET_M, field_width_m / 2 - INSET_M
    starts = [complex(sx * x, sy * y) for sx in (-1, 1) for sy in (-1, 1)] + [complex(0, y), complex(0, -y)]
    starts += [complex(sx * x, sy * 2.0) for sx in (-1, 1) for sy in (-1, 1)]
    corner = complex(field_length_m / 2 - 1.0, field_width_m / 2 - 0.2)
    opposite = [complex(-corner.real if z.real >= 0 else corner.real, -corner.imag if z.imag >= 0 else corner.imag)
                for z in starts]  # fmt: skip
    return [(z, t) for z, far in zip(starts, opposite, strict=True) for t in (0j, far)]


def placement(case: int, seed: int, robots: int = 6, opponents: int = 3, seconds: float = PLACEMENT_S) -> dict:
    """Case ``case`` of :func:`placement_cases` (its ball placed at rest), BALL_PLACEMENT ours
    from the start, the `play` scenario's opponents about: seconds until the ball lies still
    within PLACED_M of the spot, no robot of ours within PLACER_CLEAR_M of it (None if not within
    ``seconds``), and where it ended."""
    start, spot = placement_cases()[case]
    sim = make_sim("play", robots, opponents, seed)
    sim.place_ball(start)
    done, events = [], []

    def placed(k, world):
        ball = complex(world.ball.x_m, world.ball.y_m)
        touching = world.field.robot_radius_m + 0.0215
        clear = all(abs(complex(r.x_m, r.y_m) - ball) - touching >= PLACER_CLEAR_M for r in world.robots)
        still = abs(complex(world.ball.vx_mps, world.ball.vy_mps)) < 0.05
        if not done and abs(ball - spot) <= PLACED_M and clear and still:
            done.append(k / 60.0)
        return world

    _, log = run_team(robots, opponents, seed, 60.0, seconds, sim=sim, game_state="BALL_PLACEMENT", game_team="ours",
                      designated_m=spot, on_frame=placed, events=events, stop=lambda: bool(done))  # fmt: skip
    ball = complex(log[-1][0].ball.x_m, log[-1][0].ball.y_m)
    fouls = sum(caused_by_us(event_of(e, 0)) for e in events)
    return {"case": case, "seed": seed, "seconds": done[0] if done else None, "off_m": abs(ball - spot), "fouls": fouls}


def _placements(args) -> int:
    cases = list(range(len(placement_cases())))
    seeds = [args.seed + k for k in cases]
    rows = _per_seed(args, placement, cases, seeds)
    print(f"our ball placement, {len(rows)} cases, 3 opponents about (play), lockstep: seconds until the ball "
          f"lies within {PLACED_M:g} m of the spot, ours {PLACER_CLEAR_M:g} m clear (of {PLACEMENT_S:g})")  # fmt: skip
    for r in rows:
        start, spot = placement_cases()[r["case"]]
        t = "FAILED" if r["seconds"] is None else f"{r['seconds']:.1f} s"
        print(f"  ({start.real:+.2f}, {start.imag:+.2f}) -> ({spot.real:+.2f}, {spot.imag:+.2f}), seed {r['seed']}: "
              f"{t}, {r['off_m']:.3f} m off, fouls {r['fouls']}")  # fmt: skip
    times = [r["seconds"] for r in rows if r["seconds"] is not None]
    median = f", median {np.median(times):.1f} s, slowest {max(times):.1f} s" if times else ""
    print(f"total: {len(times)} of {len(rows)} placed within {PLACEMENT_S:g} s{median}, fouls "
          f"{sum(r['fouls'] for r in rows)}")  # fmt: skip
    if args.json:
        print(json.dumps({"rows": rows}))
    return 0


def main(args) -> int:
    seeds = list(range(args.seed, args.seed + args.seeds))
    if args.force_start:
        return _force_starts(args, seeds)
    if args.placement:
        return _placements(args)
    if args.kickoff:
        return _kickoffs(args, seeds)
    if args.penalty:
        return _penalties(args, seeds)
    rows = _per_seed(args, game_of, seeds, args.robots, args.opponents, args.seconds)
    print(f"{args.robots} v {args.opponents}, games of {args.seconds:g} s against the built-in opponents (play), "
          "lockstep, the built-in referee:")  # fmt: skip
    for r in rows:
        print(f"  seed {r['seed']:>3}: {r['goals_for']}:{r['goals_against']}  shots {r['shots']}  passes "
              f"{r['passes_completed']}/{r['passes']}  possession {100 * r['possession']:.0f}%  set pieces "
              f"{r['set_pieces_in_time']}/{r['set_pieces']} in time  placements {r['placements_done']}/"
              f"{r['placements']}  fouls {r['fouls']}  rule events "
              f"{r['double_touch'] + r['dribbling'] + r['kick_too_fast']}  {'; '.join(r['first'])}")  # fmt: skip
    total = {c: int(sum(r[c] for r in rows)) for c in COUNTS}
    won = sum(r["goals_for"] > r["goals_against"] for r in rows)
    possession = float(np.nanmean([r["possession"] for r in rows]))
    times = [t for r in rows for t in r["placement_s"]]
    placed = f"median {np.median(times):.1f} s, slowest {max(times):.1f} s" if times else "none done"
    print(f"total: goals {total['goals_for']}:{total['goals_against']} ({won} of {len(rows)} games won), shots "
          f"{total['shots']}, passes {total['passes_completed']}/{total['passes']} completed, possession "
          f"{100 * possession:.0f}%, our set pieces {total['set_pieces_in_time']}/{total['set_pieces']} taken in "
          f"time, our placements {total['placements_done']}/{total['placements']} done ({placed}), fouls "
          f"{total['fouls']}, double touches {total['double_touch']}, dribbling over 1 m "
          f"{total['dribbling']}, kicks over 6.5 m/s {total['kick_too_fast']}")  # fmt: skip
    if args.json:
        print(json.dumps({"rows": rows, "total": total, "won": won, "possession": possession}))
    return 0


def _per_seed(args, run, first: list, *rest) -> list:
    """``run(first[k], *rest)`` for every k, in ``args.jobs`` worker processes, in order; each of
    ``rest`` is a list as long as ``first`` or one value for every run."""
    columns = [r if isinstance(r, list) else [r] * len(first) for r in rest]
    with ProcessPoolExecutor(max(args.jobs, 1)) as pool:
        return list(pool.map(run, first, *columns))


def _kickoffs(args, seeds) -> int:
    rows = _per_seed(args, kickoff, seeds, args.kickoff, args.robots, args.opponents)
    print(f"our kickoff, {args.robots} v {args.opponents} ({args.kickoff} scenario's opponents), lockstep: seconds to "
          f"RUNNING (of {KICKOFF_RUNNING_S:g}) and who touched the ball first after our kick")  # fmt: skip
    for r in rows:
        running = "not in time" if r["running_s"] is None else f"RUNNING after {r['running_s']:.2f} s"
        print(f"  seed {r['seed']:>3}: {running}, first touch after the kick: {r['pass'] or 'nobody'}")
    done = [r for r in rows if r["running_s"] is not None and r["running_s"] <= KICKOFF_RUNNING_S]
    print(f"total: {len(done)} of {len(rows)} in RUNNING within {KICKOFF_RUNNING_S:g} s, first pass completed in "
          f"{sum(r['pass'] == 'ours' for r in done)} of them")  # fmt: skip
    if args.json:
        print(json.dumps({"rows": rows}))
    return 0


def _penalties(args, seeds) -> int:
    rows = _per_seed(args, penalty, seeds, args.robots, args.opponents)
    print(f"our penalty, {args.robots} v {args.opponents} (the game scenario's keeper, the others behind the ball), "
          f"lockstep: seconds to PENALTY and from it to our goal (of {SET_PIECE_S:g})")  # fmt: skip
    for r in rows:
        started = "not started" if r["penalty_s"] is None else f"PENALTY after {r['penalty_s']:.2f} s"
        scored = "no goal" if r["scored_s"] is None else f"goal {r['scored_s']:.2f} s later"
        print(f"  seed {r['seed']:>3}: {started}, {scored} ({r['end']}); the others {r['behind_m']:.2f} m behind "
              f"the line at the least; fouls {len(r['fouls'])} {'; '.join(r['fouls'][:2])}")  # fmt: skip
    scored = [r["scored_s"] for r in rows if r["scored_s"] is not None and r["scored_s"] <= SET_PIECE_S]
    median = f", median {np.median(scored):.2f} s" if scored else ""
    print(f"total: {len(scored)} of {len(rows)} scored within {SET_PIECE_S:g} s{median}, the others "
          f"{min(r['behind_m'] for r in rows):.2f} m behind the line at the least, fouls "
          f"{sum(len(r['fouls']) for r in rows)}")  # fmt: skip
    if args.json:
        print(json.dumps({"rows": rows}))
    return 0


def _force_starts(args, seeds) -> int:
    times = _per_seed(args, force_start, seeds, args.robots)
    print(f"{args.robots} of ours alone, a stationary ball, force start: seconds to the first goal (of "
          f"{FORCE_START_S:g})")  # fmt: skip
    for seed, t in zip(seeds, times, strict=True):
        z = force_start_ball(seed)
        print(f"  seed {seed:>3}: ball ({z.real:+.2f}, {z.imag:+.2f}) m  " + ("no goal" if t is None else f"{t:.2f} s"))
    scored = [t for t in times if t is not None]
    median = f", median {np.median(scored):.2f} s" if scored else ""
    print(f"total: {len(scored)} of {len(seeds)} scored within {FORCE_START_S:g} s{median}")
    if args.json:
        print(json.dumps({"seeds": seeds, "seconds_to_goal": times}))
    return 0

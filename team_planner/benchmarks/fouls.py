"""``team-planner bench fouls``: how often the team fouls in a scenario, seed by seed, and what it
still achieves meanwhile.

The team in lockstep (:mod:`team_planner.team.local`: the simulator and every agent in one process, each agent
answering every frame at once), so a seed's run is the same on any machine and the figure is the
planner's and the coordination's, not the CPU's: ``sim`` over Zenoh adds latency and skipped
frames on top. A foul is what ``sim``'s verdict holds against the team
(:func:`team_planner.planning.protocol.caused_by_us`), or a game state's rule broken
(:mod:`team_planner.world_model.autoref`, each of its own kind). So that nobody gets to zero fouls by standing
still, each seed also reports the field players' mean speed, the mean distance from each robot to
its assigned target and the mean distance from our closest robot to the ball. Seeds run in
``--jobs`` worker processes.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from team_planner.agents.core import DODGING
from team_planner.planning.protocol import OPPONENT_ID_OFFSET, caused_by_us
from team_planner.team.local import run_team
from team_planner.world_model.autoref import Autoref
from team_planner.world_model.frames import event_of
from team_planner.world_model.process import game_of

SHOWN = 3  # fouls named per seed
METRICS = ("speed_mps", "target_m", "ball_m", "jumps_per_min", "swings_per_min")  # means over the run
JUMP_M = 0.2  # a robot's target moving this much from one frame to the next jumped
DODGE = "stepping out of"  # the reason of a command whose target is a dodge (team_planner.agents.core)
SWING_RADPS = 6.0  # a yaw rate this fast one frame and as fast the other way the next: the robot swings
PLAY_FIRST_S = 5.0  # a game state other than RUNNING begins after this much play


def placement_target(seed: int) -> complex:
    """The other team's ball placement target for ``seed`` when none is given, m: a seeded point
    of the middle of a Division A field."""
    x, y = np.random.default_rng((seed, 0xB1ACE)).uniform((-4.0, -3.0), (4.0, 3.0))
    return complex(x, y)


def fouls_of(scenario: str, seed: int, robots: int, opponents: int, seconds: float, game_state: str = "RUNNING",
             game_team: str | None = None, designated: complex | None = None,
             play_first_s: float = PLAY_FIRST_S, latency_s: float = 0.0) -> dict:  # fmt: skip
    """One seed's run: its fouls (text, first :data:`SHOWN`), by kind, every event, and the means
    of :data:`METRICS`. A ``game_state`` other than RUNNING begins after ``play_first_s`` of play,
    the ball stopped where play left it and the robots wherever they were going. ``latency_s``:
    from a frame's capture to its commands taking effect (vision, transport, radio), the agents
    told of it as the shells tell them of what they measure."""
    if game_state == "BALL_PLACEMENT" and designated is None:
        designated = placement_target(seed)
    events: list = []
    autoref, broken, slots = Autoref(), [], []

    def watch(_k, world):
        broken.extend(autoref.observe(world))
        return world

    _, log = run_team(robots, opponents, seed, 60.0, seconds, scenario, game_state, game_team, designated,
                      on_frame=watch, events=events, state_from_s=play_first_s, slots=slots, latency_s=latency_s,
                      delay_s=latency_s)  # fmt: skip
    fouls = [(e.time_s, e.text(), _kind(e)) for e in events if caused_by_us(event_of(e, 0))]
    fouls += [(v.time_s, v.text(), v.kind) for v in broken]
    fouls.sort(key=lambda f: f[0])
    kinds: dict[str, int] = {}
    for _, _, kind in fouls:
        kinds[kind] = kinds.get(kind, 0) + 1
    shown = [f"t={t:.2f} s: {text}" for t, text, _ in fouls[:SHOWN]]
    return {"seed": seed, "fouls": len(fouls), "by_kind": kinds, "first": shown, "events": len(events),
            **achieved(log, slots)}  # fmt: skip


def _kind(event) -> str:
    ours_only = max(event.robot_ids) < OPPONENT_ID_OFFSET
    return "team-mate contact" if event.kind == "contact_robot_robot" and ours_only else event.kind


def achieved(log, slots) -> dict[str, float]:
    """What the team achieved over ``log`` (:func:`run_team`'s, ``slots`` its assigned targets per
    frame): the field players' mean speed, m/s; the mean distance from each robot to its assigned
    target (its formation slot), m; the mean over frames of our closest robot's distance to the
    ball, m; and how often a robot's target (where its planner drives, a dodge aside) jumped by
    JUMP_M or more from one frame to the next, and how often its yaw rate swung from SWING_RADPS
    one way to as much the other, per robot and minute. The slot, not the planner's target: a
    dodge's aim or a target moved out of a shape is where the robot goes meanwhile, not where the
    team wants it."""
    speeds, targets, ball = [], [], []
    jumps, last, swings, yaw = 0, {}, 0, {}
    for (world, commands), slot in zip(log, slots, strict=True):
        for rid, c in commands.items():
            w = c.yaw_rate_radps
            swings += abs(w) >= SWING_RADPS and abs(yaw.get(rid, 0.0)) >= SWING_RADPS and w * yaw[rid] < 0
            yaw[rid] = w
        for rid, c in commands.items():  # a dodge's aim comes and goes by design: not a jump
            dodge = c.reason.startswith(DODGE) or c.reason.endswith(DODGING)
            goal = complex(c.target_x_m, c.target_y_m) if c.role and not dodge else None
            jumps += goal is not None and last.get(rid) is not None and abs(goal - last[rid]) >= JUMP_M
            last[rid] = goal
        for r in world.robots:
            if r.id != world.keeper_id:
                speeds.append(float(np.hypot(r.vx_mps, r.vy_mps)))
            if r.id in slot:
                targets.append(abs(complex(r.x_m, r.y_m) - slot[r.id]))
        if world.ball is not None and world.robots:
            ball.append(min(float(np.hypot(r.x_m - world.ball.x_m, r.y_m - world.ball.y_m)) for r in world.robots))
    mean = lambda values: float(np.mean(values)) if values else float("nan")  # noqa: E731
    minutes = sum(len(commands) for _, commands in log) / 60.0 / 60.0  # robot-frames at 60 Hz
    per_minute = (jumps / minutes, swings / minutes) if minutes else (float("nan"),) * 2
    return dict(zip(METRICS, (mean(speeds), mean(targets), mean(ball), *per_minute), strict=True))


def main(args) -> int:
    seeds = range(args.seed, args.seed + args.seeds)
    placement = args.game_state == "BALL_PLACEMENT" and args.designated is None
    try:  # a seeded target stands in for a missing --designated: check the rest as `sim` does
        game = game_of(args) if not placement else game_of(argparse.Namespace(**{**vars(args), "designated": "0,0"}))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    game = (game.state, game.team, None if placement else game.designated_m)
    run = (args.robots, args.opponents, args.seconds, *game, args.play_first, args.latency)
    jobs = [(args.scenario, s, *run) for s in seeds]
    with ProcessPoolExecutor(max(args.jobs, 1)) as pool:
        rows = list(pool.map(fouls_of, *zip(*jobs, strict=True)))
    total = sum(r["fouls"] for r in rows)
    kinds: dict[str, int] = {}
    for r in rows:
        for kind, n in r["by_kind"].items():
            kinds[kind] = kinds.get(kind, 0) + n
    state = args.game_state + (f" ({args.game_team})" if args.game_team else "")
    if args.game_state != "RUNNING":
        state += f" after {args.play_first:g} s of play"
    if args.latency:
        state += f", {args.latency * 1e3:g} ms from capture to effect"
    print(f"{args.robots} v {args.opponents}, {args.scenario}, {state}, {args.seconds:g} s of world time per seed, "
          "lockstep:")  # fmt: skip
    for r in rows:
        means = f"{r['speed_mps']:.2f} m/s {r['target_m']:.2f} m {r['ball_m']:.2f} m"
        means += f" {r['jumps_per_min']:.1f}/min {r['swings_per_min']:.1f}/min"
        fouled = f"{r['fouls']:>2} foul{'s' * (r['fouls'] != 1)}"
        print(f"  seed {r['seed']:>3}: {fouled}  [{means}]  {'; '.join(r['first'])}")
    played = args.seconds * len(rows)
    per = f"one per {played / total:.0f} s of play" if total else "none"
    by = ", ".join(f"{k} {v}" for k, v in sorted(kinds.items(), key=lambda kv: -kv[1])) or "-"
    clean = sum(r["fouls"] == 0 for r in rows)
    print(f"total: {total} fouls in {played:g} s ({per}; {by}); {clean} of {len(rows)} seeds clean")
    means = {m: float(np.mean([r[m] for r in rows])) for m in METRICS}
    print(
        f"achieved: field players' mean speed {means['speed_mps']:.3f} m/s, mean distance to its assigned target "
        f"{means['target_m']:.3f} m, closest robot to the ball {means['ball_m']:.3f} m, target jumps "
        f"{means['jumps_per_min']:.1f} and yaw swings {means['swings_per_min']:.1f} per robot and minute "
        "(means over seeds)"
    )
    if args.json:
        print(json.dumps({"rows": rows, "total": total, "by_kind": kinds, "seconds": played, "clean_seeds": clean,
                          "achieved": means}))  # fmt: skip
    return 0

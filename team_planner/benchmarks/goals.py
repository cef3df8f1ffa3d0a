"""``team-planner bench goals``: how well the agents follow a strategy's goals among moving opponents.

One robot of ours (a field player) is sent to seeded random goals one after another, half of them
with a heading to arrive with, while the rest of the team plays its formation and the opponents
of the ``play`` scenario move about (:mod:`team_planner.team.local`, lockstep: the same figures on any
machine). A goal is reached when the robot stands within :data:`REACHED_M` of it (and
:data:`FACING_RAD` of its heading) at rest; the next goal follows at once. Each goal's time is
compared with the bang-bang bound of the straight distance (:func:`generate.bang_bang_s`: no
turn, no obstacle), and every foul of the team meanwhile is counted as ``bench fouls`` counts
them. Seeds run in ``--jobs`` worker processes, each its own run of ``--goals / --seeds`` goals.
"""

from __future__ import annotations

import json
import math
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from team_planner.planning.generate import bang_bang_s
from team_planner.planning.planner import wrap_angle
from team_planner.planning.protocol import Goal, caused_by_us
from team_planner.team.local import run_team
from team_planner.world_model.autoref import Autoref
from team_planner.world_model.frames import event_of

REACHED_M = 0.05  # stricter than the 0.07 m: the robot must stand there, not pass by
FACING_RAD = 0.05
STILL_MPS = 0.05  # and be at rest
GIVE_UP_S = 15.0  # a goal not reached in this long counts as missed, and the next one follows
ROBOT = 1  # the robot that takes the goals (the keeper is 0)


def random_goals(seed: int, count: int) -> list[Goal]:
    """``count`` seeded goals over a Division A field outside both defense areas' margins, every
    other one with a heading."""
    rng = np.random.default_rng((seed, 0x60A1))
    goals = []
    while len(goals) < count:
        x, y = rng.uniform(-5.6, 5.6), rng.uniform(-4.1, 4.1)
        if abs(x) > 6.0 - 1.8 - 0.3 and abs(y) < 1.8 + 0.3:
            continue  # in or by a defense area: the goal would be moved, not reached
        heading = float(rng.uniform(-math.pi, math.pi)) if len(goals) % 2 else None
        goals.append(Goal(ROBOT, float(x), float(y), heading, None, 1.0, None, False, False, False, False, 0.0))
    return goals


def goals_of(seed: int, count: int) -> dict:
    """One seed's run: each goal's outcome (reached, time, bang-bang bound, heading error) and the fouls."""
    goals = random_goals(seed, count)
    state = {"index": 0, "since": 0, "results": []}
    autoref, broken, events = Autoref(), [], []

    def current(k, world):
        broken.extend(autoref.observe(world))
        i = state["index"]
        if i >= len(goals):
            return {}
        goal = goals[i]
        me = next(r for r in world.robots if r.id == ROBOT)
        gap = math.hypot(me.x_m - goal.x_m, me.y_m - goal.y_m)
        off = 0.0 if goal.heading_rad is None else abs(wrap_angle(me.theta_rad - goal.heading_rad))
        still = math.hypot(me.vx_mps, me.vy_mps) < STILL_MPS
        took = (k - state["since"]) / 60.0
        if (gap <= REACHED_M and off <= FACING_RAD and still) or took >= GIVE_UP_S:
            reached = took < GIVE_UP_S
            start = complex(goals[max(i - 1, 0)].x_m, goals[max(i - 1, 0)].y_m)  # the first is not timed
            bound = bang_bang_s(abs(complex(goal.x_m, goal.y_m) - start))
            state["results"].append({"reached": reached, "time_s": took, "bound_s": bound, "heading": off,
                                     "with_heading": goal.heading_rad is not None, "timed": i > 0})  # fmt: skip
            state["index"], state["since"] = i + 1, k
            return {ROBOT: goals[i + 1]} if i + 1 < len(goals) else {}
        return {ROBOT: goal}

    seconds = count * GIVE_UP_S  # an upper bound: the run stops once every goal is done
    run_team(6, 6, seed, 60.0, seconds, "play", events=events, goals=current, stop=lambda: state["index"] >= count)
    fouls = [e.text() for e in events if caused_by_us(event_of(e, 0))] + [v.text() for v in broken]
    return {"seed": seed, "results": state["results"], "fouls": len(fouls), "first_fouls": fouls[:3]}


def main(args) -> int:
    per_seed = max(1, math.ceil(args.goals / args.seeds))
    seeds = list(range(args.seed, args.seed + args.seeds))
    with ProcessPoolExecutor(max(args.jobs, 1)) as pool:
        rows = list(pool.map(goals_of, seeds, [per_seed] * len(seeds)))
    results = [r for row in rows for r in row["results"]]
    reached = [r for r in results if r["reached"]]
    timed = [r["time_s"] / r["bound_s"] for r in reached if r["timed"] and r["bound_s"] > 0.2]
    headings = [r["heading"] for r in reached if r["with_heading"]]
    fouls = sum(row["fouls"] for row in rows)
    print(f"{len(results)} goals ({sum(r['with_heading'] for r in results)} with a heading) for robot {ROBOT} in "
          f"6 v 6 play, seeds {seeds[0]}-{seeds[-1]}, lockstep:")  # fmt: skip
    for row in rows:
        done = sum(r["reached"] for r in row["results"])
        print(f"  seed {row['seed']:>3}: {done}/{len(row['results'])} reached, {row['fouls']} fouls  "
              f"{'; '.join(row['first_fouls'])}")  # fmt: skip
    share = len(reached) / len(results) if results else float("nan")
    summary = {
        "goals": len(results),
        "reached_share": share,
        "fouls": fouls,
        "over_bang_bang_median": float(np.median(timed)) if timed else None,
        "over_bang_bang_p90": float(np.percentile(timed, 90)) if timed else None,
        "heading_error_max_rad": max(headings) if headings else None,
    }
    print(f"reached {len(reached)}/{len(results)} ({100 * share:.1f}%) within {REACHED_M} m at rest "
          f"(and {FACING_RAD} rad of a heading); fouls {fouls}; time / bang-bang bound median "
          f"{summary['over_bang_bang_median']:.3f}, p90 {summary['over_bang_bang_p90']:.2f}; "
          f"worst heading error {summary['heading_error_max_rad'] or 0:.3f} rad")  # fmt: skip
    if args.json:
        print(json.dumps({"rows": rows, **summary}))
    return 0

"""``team-planner bench fouls``: how often the team fouls in a scenario, seed by seed.

The team in lockstep (:mod:`team.local`: the simulator and every agent in one process, each agent
answering every frame at once), so a seed's run is the same on any machine and the figure is the
planner's and the coordination's, not the CPU's: ``sim`` over Zenoh adds latency and skipped
frames on top. A foul is what ``sim``'s verdict holds against the team
(:func:`team_planner.protocol.caused_by_us`). Seeds run in ``--jobs`` worker processes.
"""

from __future__ import annotations

import json
from concurrent.futures import ProcessPoolExecutor

from team.local import run_team
from team_planner.protocol import OPPONENT_ID_OFFSET, caused_by_us
from world_model.frames import event_of

SHOWN = 3  # fouls named per seed


def fouls_of(scenario: str, seed: int, robots: int, opponents: int, seconds: float) -> dict:
    """One seed's run: its fouls (text, first :data:`SHOWN`), by kind, and every contact."""
    events: list = []
    run_team(robots, opponents, seed, 60.0, seconds, scenario, events=events)
    fouls = [e for e in events if caused_by_us(event_of(e, 0))]
    kinds: dict[str, int] = {}
    for e in fouls:
        ours_only = max(e.robot_ids) < OPPONENT_ID_OFFSET
        kind = "team-mate contact" if e.kind == "contact_robot_robot" and ours_only else e.kind
        kinds[kind] = kinds.get(kind, 0) + 1
    shown = [f"t={e.time_s:.2f} s: {e.text()}" for e in fouls[:SHOWN]]
    return {"seed": seed, "fouls": len(fouls), "by_kind": kinds, "first": shown, "events": len(events)}


def main(args) -> int:
    seeds = range(args.seed, args.seed + args.seeds)
    jobs = [(args.scenario, s, args.robots, args.opponents, args.seconds) for s in seeds]
    with ProcessPoolExecutor(max(args.jobs, 1)) as pool:
        rows = list(pool.map(fouls_of, *zip(*jobs, strict=True)))
    total = sum(r["fouls"] for r in rows)
    kinds: dict[str, int] = {}
    for r in rows:
        for kind, n in r["by_kind"].items():
            kinds[kind] = kinds.get(kind, 0) + n
    print(f"{args.robots} v {args.opponents}, {args.scenario}, {args.seconds:g} s of world time per seed, lockstep:")
    for r in rows:
        print(f"  seed {r['seed']:>3}: {r['fouls']:>2} foul{'s' * (r['fouls'] != 1)}  {'; '.join(r['first'])}")
    played = args.seconds * len(rows)
    per = f"one per {played / total:.0f} s of play" if total else "none"
    by = ", ".join(f"{k} {v}" for k, v in sorted(kinds.items(), key=lambda kv: -kv[1])) or "-"
    clean = sum(r["fouls"] == 0 for r in rows)
    print(f"total: {total} fouls in {played:g} s ({per}; {by}); {clean} of {len(rows)} seeds clean")
    if args.json:
        print(json.dumps({"rows": rows, "total": total, "by_kind": kinds, "seconds": played, "clean_seeds": clean}))
    return 0

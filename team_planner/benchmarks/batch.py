"""``team-planner bench batch``: both planner modes over a seeded batch of random scenarios."""

from __future__ import annotations

import json
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from team_planner.benchmarks.measure import machine_line, progress
from team_planner.planning.generate import bang_bang_s, random_moving_scenario, random_scenario
from team_planner.planning.grid import free_cells, grid_path
from team_planner.planning.robust import reachable_target
from team_planner.planning.scenario import MODES, parse_scenario, run, summarize


def scenario_dict(seed: int, index: int, moving: bool = False) -> dict:
    """Scenario ``index`` of batch ``seed``: reproducible on its own, in any order."""
    rng = np.random.default_rng([seed, index])
    return (
        random_moving_scenario(rng, f"moving-{seed}-{index}")
        if moving
        else random_scenario(rng, f"random-{seed}-{index}")
    )


def evaluate(seed: int, index: int, modes=MODES, moving: bool = False) -> dict:
    """Run one scenario in each mode; the metrics, compute time, whether it is reachable (among the
    obstacles at t = 0) and its bang-bang time, the bound no arrival beats."""
    scenario = parse_scenario(scenario_dict(seed, index, moving))
    params = scenario.robust_params()
    bound = bang_bang_s(abs(scenario.targets[-1] - scenario.start_z), params.flow.V_mps, params.max_accel_mps2,
                        params.max_decel_mps2)  # fmt: skip
    out = {"index": index, "name": scenario.name, "reachable": reachable(scenario), "bang_bang_s": bound}
    for mode in modes:
        started = time.perf_counter()
        traj = run(scenario, mode=mode)
        elapsed = time.perf_counter() - started
        metrics = summarize(scenario, traj).to_dict()
        metrics["compute_us_per_step"] = 1e6 * elapsed / len(traj.z)
        out[mode] = metrics
    return out


def reachable(scenario) -> bool:
    """Whether a grid path joins the start to the (reachable) goal outside every soft shape."""
    model = scenario.safety_model(scenario.robust_params().margin_m)
    goal = complex(reachable_target(scenario.targets[-1:], model)[0][0])
    soft = model.soft

    def is_free(points):
        return free_cells(
            points, soft.center, soft.a_m, soft.b_m, soft.turn, model.field_half, model.defense, model.margin_m
        )

    extent = model.field_half or complex(8.0, 6.0)
    return grid_path(complex(scenario.start_z), goal, is_free, extent, 0.1) is not None


def run_batch(seed: int, count: int, jobs: int, modes=MODES, moving: bool = False, quiet: bool = True) -> list[dict]:
    """Evaluate scenarios ``0 .. count-1`` of batch ``seed`` on ``jobs`` processes, in order
    (with a progress bar on a terminal unless ``quiet``)."""
    what = "moving scenarios" if moving else "scenarios"
    if jobs <= 1:
        return [evaluate(seed, i, modes, moving) for i in progress(range(count), count, what, quiet)]
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        done = pool.map(evaluate, [seed] * count, range(count), [modes] * count, [moving] * count, chunksize=8)
        return list(progress(done, count, what, quiet))


def summary(results: list[dict], mode: str) -> dict:
    """Success, safety and cost figures of one mode over a batch."""
    rows = [r[mode] for r in results]
    reachable_rows = [r[mode] for r in results if r["reachable"]]
    reached = [m for m in rows if m["reached"]]
    ratio = [m["path_length_m"] / max(m["straight_line_m"], 1e-9) for m in reached]
    # a robot that starts in contact (pushed) is clear by a hair just after it gets out
    clearances = [m["physical_clearance_m"] for m in rows if m["physical_clearance_m"] is not None
                  and not m["started_in_contact"]]  # fmt: skip
    over_bound = [r[mode]["time_to_goal_s"] / r["bang_bang_s"] for r in results
                  if r[mode]["reached"] and r["bang_bang_s"] > 0.2]  # fmt: skip
    return {
        "mode": mode,
        "scenarios": len(rows),
        "reachable": len(reachable_rows),
        "reached_of_reachable": sum(m["reached"] for m in reachable_rows),
        "reached_pct": 100.0 * sum(m["reached"] for m in reachable_rows) / max(len(reachable_rows), 1),
        "with_collision": sum(m["collisions"] > 0 for m in rows),
        "left_field": sum(m["field_violations"] > 0 for m in rows),
        "in_defense_area": sum(m["defense_violations"] > 0 for m in rows),
        "path_ratio_median": float(np.median(ratio)) if ratio else None,
        "path_ratio_p95": float(np.percentile(ratio, 95)) if ratio else None,
        "min_physical_clearance_m": float(min(clearances)) if clearances else None,
        "time_to_goal_median_s": float(np.median([m["time_to_goal_s"] for m in reached])) if reached else None,
        "over_bang_bang_median": float(np.median(over_bound)) if over_bound else None,
        "over_bang_bang_p90": float(np.percentile(over_bound, 90)) if over_bound else None,
        "with_contact": sum(m["contacts"] > 0 for m in rows),
        "with_contact_at_fault": sum(m["contacts_at_fault"] > 0 for m in rows),
        "with_contact_by_faster": sum(m["contacts_with_faster"] > 0 for m in rows),
        "compute_us_per_step_median": float(np.median([m["compute_us_per_step"] for m in rows])),
    }


COLUMNS = [
    ("mode", "mode", "{}"),
    ("reached_pct", "reached % of reachable", "{:.2f}"),
    ("reached_of_reachable", "reached", "{}"),
    ("reachable", "reachable", "{}"),
    ("with_collision", "runs with a collision", "{}"),
    ("left_field", "left the field", "{}"),
    ("in_defense_area", "entered a defense area", "{}"),
    ("path_ratio_median", "path/straight median", "{:.3f}"),
    ("path_ratio_p95", "path/straight p95", "{:.3f}"),
    ("min_physical_clearance_m", "min clearance m (starts in contact excluded)", "{:.4f}"),
    ("time_to_goal_median_s", "time to goal median s", "{:.2f}"),
    ("over_bang_bang_median", "time / bang-bang median", "{:.3f}"),
    ("over_bang_bang_p90", "time / bang-bang p90", "{:.3f}"),
    ("compute_us_per_step_median", "us/step median", "{:.0f}"),
]


MOVING_COLUMNS = [
    ("mode", "mode", "{}"),
    ("reached_pct", "reached % of reachable", "{:.2f}"),
    ("with_contact", "runs with a contact", "{}"),
    ("with_contact_at_fault", "of which we drove into it (> 0.2 m/s)", "{}"),
    ("with_contact_by_faster", "of which by an opponent faster than us", "{}"),
    ("left_field", "left the field", "{}"),
    ("in_defense_area", "entered a defense area", "{}"),
    ("over_bang_bang_median", "time / bang-bang median", "{:.3f}"),
    ("over_bang_bang_p90", "time / bang-bang p90", "{:.3f}"),
    ("compute_us_per_step_median", "us/step median", "{:.0f}"),
]


def format_table(summaries: list[dict], columns=COLUMNS) -> str:
    """A Markdown table, one row per mode."""
    head = "| " + " | ".join(title for _, title, _ in columns) + " |"
    rule = "| " + " | ".join("---" for _ in columns) + " |"
    body = [
        "| " + " | ".join("-" if s[k] is None else fmt.format(s[k]) for k, _, fmt in columns) + " |" for s in summaries
    ]
    return "\n".join([head, rule, *body])


def main(args) -> int:
    started = time.perf_counter()
    moving = getattr(args, "moving", False)
    results = run_batch(args.seed, args.count, args.jobs, moving=moving, quiet=args.quiet)
    summaries = [summary(results, mode) for mode in MODES]
    print(machine_line())
    what = "moving-opponent" if moving else "random"
    print(f"{args.count} {what} Division A scenarios, seed {args.seed}, {time.perf_counter() - started:.0f} s")
    print(format_table(summaries, MOVING_COLUMNS if moving else COLUMNS))
    failed = [r["index"] for r in results if r["reachable"] and not r["robust"]["reached"]]
    unsafe = [r["index"] for r in results if r["robust"]["collisions"] or r["robust"]["contacts"]
              or r["robust"]["field_violations"] or r["robust"]["defense_violations"]]  # fmt: skip
    print(f"robust: unreached reachable scenarios {failed[:20]}; unsafe {unsafe[:20]}")
    if args.json:
        print(json.dumps({"machine": machine_line(), "summaries": summaries, "robust_failed": failed,
                          "robust_unsafe": unsafe}))  # fmt: skip
    return 0

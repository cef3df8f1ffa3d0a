"""A seeded slice of the random Division A batch: the robust mode's acceptance in the suite.

The full batch (1000 scenarios, both modes side by side) is `team-planner bench batch`.
"""

from __future__ import annotations

from team_planner.benchmarks.batch import evaluate, run_batch, summary

SEED, COUNT = 11, 200


def test_robust_mode_is_safe_and_arrives_on_a_random_batch():
    results = run_batch(SEED, COUNT, jobs=2, modes=("robust",))
    unsafe = [r["index"] for r in results if r["robust"]["collisions"] or r["robust"]["field_violations"]
              or r["robust"]["defense_violations"]]  # fmt: skip
    assert unsafe == []
    s = summary(results, "robust")
    assert s["reachable"] >= 0.95 * COUNT
    assert s["reached_pct"] >= 99.5, [r["index"] for r in results if r["reachable"] and not r["robust"]["reached"]]


def test_the_batch_is_reproducible_and_mixes_the_hard_cases():
    first = evaluate(SEED, 3, modes=("paper",))
    again = evaluate(SEED, 3, modes=("paper",))
    assert first == {**again, "paper": {**again["paper"], "compute_us_per_step": first["paper"]["compute_us_per_step"]}}
    from team_planner.benchmarks.batch import scenario_dict

    scenarios = [scenario_dict(SEED, i) for i in range(60)]
    assert len({len(s["obstacles"]) for s in scenarios}) > 3
    kinds = {("plate" if o["semi_axes"][1] == 0 else "circle" if o["semi_axes"][0] == o["semi_axes"][1] else "ellipse")
             for s in scenarios for o in s["obstacles"]}  # fmt: skip
    assert kinds == {"plate", "circle", "ellipse"}

"""``team-planner bench planner``: median compute time of planner steps on this machine."""

from __future__ import annotations

from functools import partial

import numpy as np

from team_planner.benchmarks.measure import print_rows, progress, timings_us
from team_planner.planning import coordination, jit_paper, robust
from team_planner.planning.generate import random_obstacles, random_points
from team_planner.planning.obstacles import DEFAULT_ROBOT_RADIUS_M, Obstacles, circles
from team_planner.planning.planner import FlowParams, step, team_step
from team_planner.planning.protocol import Field
from team_planner.planning.robust import (
    RobustParams,
    _grid_aim,
    compiled_step,
    initial_state,
    obstacle_sets,
    safety_model,
)
from team_planner.planning.robust import step as robust_step

OBSTACLE_COUNTS = (1, 8, 32, 128)
TEAM_SIZE = 11
TEAM_OBSTACLES = 32


def bench_planner(args) -> int:
    robust.warm_up()  # no compilation inside a row
    rng = np.random.default_rng(args.seed)
    params = FlowParams()
    team_calls = max(args.calls // 4, 50)
    steps = [  # in this order: each draws from the one seeded rng
        *(partial(_single_row, rng, params, m, args.calls) for m in OBSTACLE_COUNTS),
        partial(_team_rows, rng, params, team_calls),
        *(partial(_robust_row, rng, m, args.calls) for m in OBSTACLE_COUNTS),
        partial(_robust_team_row, rng, team_calls),
        partial(_assignment_row, rng, args.calls),
        partial(_robust_row, rng, 32, max(args.calls // 10, 20), search=True),
    ]
    rows = []
    for case in progress(steps, len(steps), "planner cases", args.quiet):
        row = case()
        rows += row if isinstance(row, list) else [row]
    print_rows(
        f"{'case':<22} {'call':<30} {'us/call':>9} {'us/robot':>9} {'numpy us/call':>14}",
        rows,
        lambda r: (
            f"{r['case']:<22} {r['call']:<30} {r['median_us_per_call']:>9.1f} {r['median_us_per_robot']:>9.1f} "
            + ("" if r["numpy_us_per_call"] is None else f"{r['numpy_us_per_call']:>14.1f}")
        ),
        args.json,
    )
    return 0


def _row(case: str, call: str, us: float, robots: int, numpy_us: float | None = None) -> dict:
    """One row: the compiled call's median and, beside it, the numpy reference's."""
    return {
        "case": case,
        "call": call,
        "median_us_per_call": us,
        "median_us_per_robot": us / robots,
        "numpy_us_per_call": numpy_us,
    }


def _single_row(rng, params, m: int, calls: int) -> dict:
    """One robot among ``m`` random inflated obstacles, a fresh random pose each call."""
    obstacles = _inflated(random_obstacles(rng, m))
    z, target = random_points(rng, calls), random_points(rng, calls)
    theta = rng.uniform(-np.pi, np.pi, calls)
    fast = _median_us(lambda i: jit_paper.step(z[i], theta[i], target[i], obstacles, params), calls)
    reference = _median_us(lambda i: step(z[i], theta[i], target[i], obstacles, params), calls)
    return _row(f"1 robot, M = {m}", "paper step", fast, 1, reference)


def _team_rows(rng, params, calls):
    """A team among 32 obstacles: one batched call against a plain loop of per-robot calls."""
    static = _inflated(random_obstacles(rng, TEAM_OBSTACLES))
    z = random_points(rng, (calls, TEAM_SIZE))
    target = random_points(rng, (calls, TEAM_SIZE))
    theta = rng.uniform(-np.pi, np.pi, (calls, TEAM_SIZE))
    radius = DEFAULT_ROBOT_RADIUS_M

    def looped(i):
        for k in range(TEAM_SIZE):
            others = circles(np.delete(z[i], k), 2 * radius)
            step(z[i, k], theta[i, k], target[i, k], Obstacles.concat(static, others), params)

    case = f"{TEAM_SIZE} robots, M = {TEAM_OBSTACLES}"
    fast = _median_us(lambda i: jit_paper.team_step(z[i], theta[i], target[i], static, radius, params), calls)
    batched = _median_us(lambda i: team_step(z[i], theta[i], target[i], static, radius, params), calls)
    return [
        _row(case, "paper team_step (one call)", fast, TEAM_SIZE, batched),
        _row(case, "numpy step per robot (loop)", _median_us(looped, calls), TEAM_SIZE),
    ]


def _robust_row(rng, m: int, calls: int, search: bool = False) -> dict:
    """One robust step of one robot among ``m`` random obstacles (shapes built beforehand), from
    a state one step on (its grid guide fresh, as in a running planner); ``search``: from a new
    state instead, so each step whose goal is hidden searches the grid for its guide."""
    params = RobustParams()
    model = safety_model(random_obstacles(rng, m), DEFAULT_ROBOT_RADIUS_M, params.margin_m)
    z, goal = random_points(rng, calls), random_points(rng, calls)
    theta = rng.uniform(-np.pi, np.pi, calls)
    sets = model.static_sets
    states = [initial_state(z[i], theta[i], 2.0) for i in range(calls)]
    if not search:
        states = [compiled_step(states[i], goal[i : i + 1], sets, model, params)[0] for i in range(calls)]
    fast = _median_us(lambda i: compiled_step(states[i], goal[i : i + 1], sets, model, params), calls)
    reference = _median_us(lambda i: robust_step(states[i], goal[i : i + 1], sets, model, params), calls)
    hidden = sum(not _clear(z[i], goal[i], model) for i in range(calls))
    call = f"step + grid search ({hidden}/{calls} hid)" if search else "robust step"
    return _row(f"1 robot, M = {m}", call, fast, 1, reference)


def _clear(z: complex, goal: complex, model) -> bool:
    """Whether the straight way is free of the soft shapes (no grid search for a guide)."""
    return _grid_aim(complex(z), complex(goal), (model.soft.center, model.soft.a_m, model.soft.b_m, model.soft.turn),
                     model) == complex(goal)  # fmt: skip


def _robust_team_row(rng, calls: int) -> dict:
    """A robust step of 11 robots among 32 obstacles in one call, teammates as circles."""
    params = RobustParams()
    model = safety_model(random_obstacles(rng, TEAM_OBSTACLES), DEFAULT_ROBOT_RADIUS_M, params.margin_m)
    z = random_points(rng, (calls, TEAM_SIZE))
    goal = random_points(rng, (calls, TEAM_SIZE))
    theta = rng.uniform(-np.pi, np.pi, (calls, TEAM_SIZE))
    sets = [obstacle_sets(model, z[i]) for i in range(calls)]
    states = [initial_state(z[i], theta[i], 2.0) for i in range(calls)]
    states = [compiled_step(states[i], goal[i], sets[i], model, params)[0] for i in range(calls)]  # guides fresh
    fast = _median_us(lambda i: compiled_step(states[i], goal[i], sets[i], model, params), calls)
    reference = _median_us(lambda i: robust_step(states[i], goal[i], sets[i], model, params), calls)
    return _row(f"{TEAM_SIZE} robots, M = {TEAM_OBSTACLES}", "robust step (one call)", fast, TEAM_SIZE, reference)


def _assignment_row(rng, calls: int) -> dict:
    """The team assignment (formation and matching, coordination.assign) of 11 robots: each call a
    world a little on from the last (robots and ball 5 cm apart), the last answer as ``previous``."""
    coordination.warm_up()
    field = Field.division_a()
    ids = list(range(TEAM_SIZE))
    start, ball0 = random_points(rng, TEAM_SIZE), complex(*rng.uniform(-3.0, 3.0, 2))
    drift = np.cumsum(0.05 * (rng.normal(size=(calls, TEAM_SIZE)) + 1j * rng.normal(size=(calls, TEAM_SIZE))), axis=0)
    where = [(start + drift[i]).tolist() for i in range(calls)]
    balls = (ball0 + np.cumsum(0.05 * (rng.normal(size=calls) + 1j * rng.normal(size=calls)))).tolist()
    previous = [None]

    def assign(i):
        previous[0] = coordination.assign(ids, where[i], balls[i], field, 0, None, previous[0])

    return _row(f"{TEAM_SIZE} robots", "team assignment", _median_us(assign, calls), TEAM_SIZE)


def _inflated(obstacles: Obstacles) -> Obstacles:
    return obstacles.inflated(DEFAULT_ROBOT_RADIUS_M)


def _median_us(call, count: int) -> float:
    return float(np.median(timings_us(call, count)))

"""Moving obstacles: the scenario format, the metrics judged against the moving shapes, the
time-aware shapes the robust mode plans against, and a seeded slice of the moving batch."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from team_planner.benchmarks.batch import evaluate
from team_planner.planning import moving
from team_planner.planning.generate import bang_bang_s, random_moving_scenario
from team_planner.planning.obstacles import circles, signed_distance
from team_planner.planning.scenario import ScenarioError, parse_scenario, run, summarize


def crossing(speed_mps: float = 2.0, **extra) -> dict:
    """A robot going from (-2, 0) to (2, 0); an opponent crossing its path at x = 0, timed to meet it."""
    when = bang_bang_s(2.0)
    return {
        "start": {"x": -2.0, "y": 0.0, "theta": 0.0},
        "targets": [{"x": 2.0, "y": 0.0}],
        "obstacles": [{"center": [0.0, -speed_mps * when], "semi_axes": [0.09, 0.09], "velocity": [0.0, speed_mps]}],
        "field": {"length": 12.0, "width": 9.0},
        "params": {"V": 3.0, "rate_hz": 128},
        "max_time": 8.0,
        **extra,
    }


def test_an_obstacle_may_move_and_a_bad_velocity_is_named():
    scenario = parse_scenario(crossing())
    assert scenario.moving and scenario.velocities_mps[0] == 2j
    assert scenario.obstacles_at(1.5).center[0] == pytest.approx(scenario.obstacles.center[0] + 3j)
    assert scenario.obstacles_at(np.array([0.0, 1.0])).center.shape == (2, 1)
    assert not parse_scenario({**crossing(), "obstacles": [{"center": [1, 1], "semi_axes": [0.1, 0.1]}]}).moving
    for bad, words in [([math.nan, 0.0], "finite"), ([1.0], "pair"), ("fast", "pair"), ([1.0, math.inf], "finite")]:
        data = crossing()
        data["obstacles"][0]["velocity"] = bad
        with pytest.raises(ScenarioError, match=rf"obstacles\[0\]\.velocity.*{words}"):
            parse_scenario(data)


def test_contacts_are_scored_against_where_the_obstacle_is_and_judged_by_who_moved():
    """The paper's mode drives straight into the crosser's path (it plans against a still disc):
    a contact there is judged against the moving disc, and who drove into whom is told apart."""
    scenario = parse_scenario(crossing())
    traj = run(scenario, mode="paper")
    metrics = summarize(scenario, traj)
    physical = scenario.obstacles_at(traj.t_s)
    gaps = signed_distance(traj.z[:, None], physical)[:, 0] - 0.09
    assert metrics.collisions == int((gaps < -1e-9).sum())
    assert metrics.contacts >= (1 if (gaps < 0).any() else 0)
    # a robot standing still, hit by an obstacle: a contact, not ours
    still = {**crossing(), "targets": [{"x": -2.0, "y": 0.0}], "max_time": 3.0, "goal_tolerance": 0.05,
             "obstacles": [{"center": [-2.0, -3.0], "semi_axes": [0.09, 0.09], "velocity": [0.0, 2.0]}]}  # fmt: skip
    s2 = parse_scenario(still)
    t = np.arange(0, 3.0, 1 / 128)
    from team_planner.planning.scenario import Trajectory

    standing = Trajectory(t, np.full(t.size, -2 + 0j), np.zeros(t.size), np.zeros(t.size, complex), np.zeros(t.size),
                          np.zeros(t.size, int), False)  # fmt: skip
    m2 = summarize(s2, standing)
    assert (m2.contacts, m2.contacts_at_fault) == (1, 0)
    driving = Trajectory(t, -2 - 3j + 2j * t + 0.5, np.zeros(t.size), np.full(t.size, 2j), np.zeros(t.size),
                         np.zeros(t.size, int), False)  # fmt: skip
    assert summarize(s2, driving).contacts == 0, "beside it all the way"


def held(swept, centre) -> bool:
    """Whether the obstacle's disc (radius 0.09) at ``centre`` lies inside the swept shape."""
    edge = centre + 0.09 * np.exp(1j * np.linspace(0, 2 * np.pi, 16))
    return bool((signed_distance(edge[:, None], swept)[:, 0] <= 1e-6).all())


@given(
    z=st.complex_numbers(max_magnitude=3),
    v=st.complex_numbers(max_magnitude=3),
    c=st.complex_numbers(max_magnitude=5),
    w=st.complex_numbers(min_magnitude=0.1, max_magnitude=3),
)
def test_a_sweep_holds_the_obstacle_where_a_robot_on_its_course_would_meet_it(z, v, c, w):
    """The swept shape always holds the next MIN_HORIZON_S of the obstacle's motion, and the place
    where a robot keeping its velocity would come within reach of it (within MAX_HORIZON_S); one
    coming over the robot where it stands covers the robot."""
    (h,) = moving.horizons(z, v, np.array([c]), np.array([0.09]), np.array([w]), 0.15)
    assert moving.MIN_HORIZON_S <= h <= moving.MAX_HORIZON_S
    swept = moving.predicted(circles(np.array([c]), 0.09), np.array([w]), z, v, 0.15)
    assert all(held(swept, c + w * t) for t in np.linspace(0, moving.MIN_HORIZON_S, 7))
    rel = (z - c) * (w / abs(w)).conjugate()
    if moving._coming_over(np.array([rel]), np.array([abs(w)]), np.array([0.24]))[0]:
        assert signed_distance(z, swept)[0] <= 0.09 + 1e-6, "the robot is in the sweep: it will step out"
        return
    t = np.linspace(0, moving.MAX_HORIZON_S, 301)
    near = np.abs(c + w * t - (z + v * t)) < 0.24 - 1e-3
    if near.any():
        assert held(swept, c + w * t[near][0]), t[near][0]


def test_still_obstacles_keep_their_shapes():
    obstacles = circles(np.array([1 + 1j, -1 + 0j]), np.array([0.3, 0.2]))
    same = moving.predicted(obstacles, np.array([0j, 0j]), 0j, 1 + 0j, 0.15)
    assert same is obstacles
    one = moving.predicted(obstacles, np.array([0j, 1j]), 0j, 0j, 0.15)
    assert one.center[0] == 1 + 1j and one.a_m[0] == 0.3 and one.a_m[1] > 0.2


def test_the_robust_mode_avoids_a_crosser_timed_to_meet_it():
    scenario = parse_scenario(crossing(2.0))
    metrics = summarize(scenario, run(scenario, mode="robust"))
    assert metrics.reached and metrics.contacts == 0 and metrics.physical_clearance_m > 0


SLICE = 100


@pytest.mark.parametrize("chunk", range(4))
def test_a_slice_of_the_moving_batch_is_safe(chunk):
    """100 seeded moving-opponent scenarios (the batch of `bench batch --moving`, seed 1): the
    robust mode never drives into an opponent, contacts of any kind stay rare, targets are reached."""
    results = [evaluate(1, i, ("robust",), moving=True) for i in range(chunk, SLICE, 4)]
    robust = [r["robust"] for r in results]
    assert sum(m["contacts_at_fault"] for m in robust) == 0, [
        r["name"] for r in results if r["robust"]["contacts_at_fault"]
    ]
    assert sum(m["field_violations"] + m["defense_violations"] for m in robust) == 0
    assert sum(m["contacts"] > 0 for m in robust) <= 1
    assert sum(not m["reached"] for r, m in zip(results, robust, strict=True) if r["reachable"]) <= 1


def test_every_kind_of_mover_is_generated_and_reproducible():
    names = {random_moving_scenario(np.random.default_rng([3, i]), "s")["name"].split("-", 1)[1] for i in range(40)}
    assert names == set(moving_kinds())
    one = random_moving_scenario(np.random.default_rng([3, 5]), "s")
    assert one == random_moving_scenario(np.random.default_rng([3, 5]), "s")


def moving_kinds():
    from team_planner.planning.generate import MOVING_KINDS

    return MOVING_KINDS


def numpy_screen(z, v, goal, centers, radii, velocities, clearance):
    """The reference of jit_moving.screen: moving.concerns and dodge's first threat, in numpy."""
    concerned = moving.concerns(centers, radii, velocities, z, v, clearance, goal, 3.0)
    speed = np.abs(velocities)
    rel = (z - centers) * (velocities / np.where(speed > 0, speed, 1)).conjugate()
    threat = moving._coming_over(rel, np.where(speed > 0, speed, 1), radii + clearance) & (speed > moving.STILL_MPS)
    arrival = np.where(threat, rel.real / np.where(speed > 0, speed, 1), np.inf)
    return concerned, int(np.argmin(arrival)) if threat.any() else -1


@given(
    seed=st.integers(0, 2**32 - 1),
    count=st.integers(1, 11),
)
def test_the_compiled_screen_agrees_with_the_numpy_reference(seed, count):
    from team_planner.planning import jit_moving

    rng = np.random.default_rng(seed)
    z, v, goal = (complex(*rng.uniform(-3, 3, 2)) for _ in range(3))
    centers = rng.uniform(-4, 4, count) + 1j * rng.uniform(-4, 4, count)
    velocities = (rng.uniform(-3, 3, count) + 1j * rng.uniform(-3, 3, count)) * (rng.uniform(size=count) > 0.2)
    radii = np.full(count, 0.09)
    got = jit_moving.screen(z, v, goal, 3.0, centers, radii, velocities, 0.16, moving.STILL_MPS,
                            moving.MIN_HORIZON_S, moving.MAX_HORIZON_S)  # fmt: skip
    assert got == numpy_screen(z, v, goal, centers, radii, velocities, 0.16)


def test_a_standing_robot_steps_aside_to_its_side_or_across_when_a_defense_area_is_behind_it():
    from team_planner.planning.robust import region_model

    region = region_model(0.09, 0.05, (12.0, 9.0), [(complex(-6, 0), 1.8, 3.6), (complex(6, 0), 1.8, 3.6)])
    clearance = 0.14
    # an opponent 2 m below, coming up at 2 m/s, our robot 3 cm to its left (x < 0): step left
    aim = moving.dodge(0.0 - 0.03 + 0j, 1 + 0j, np.array([-2j]), np.array([0.09]), np.array([2j]), clearance, region)
    assert aim.real < -0.09 - clearance and abs(aim.imag) < 1e-9
    # a defender on the defense area's front face, the opponent patrolling along it: across, in time
    face = -6 + 1.8 + 0.09 + 0.05 + 0.001
    aim = moving.dodge(complex(face, 0), complex(face, 0), np.array([complex(face + 0.03, -2.5)]), np.array([0.09]),
                       np.array([2j]), clearance, region)  # fmt: skip
    assert aim.real > face + 0.03 + 0.09 + clearance, "the defense area is no way out: the far side"
    # no threat: the goal itself
    assert (
        moving.dodge(0j, 1 + 1j, np.array([5 + 5j]), np.array([0.09]), np.array([1 + 0j]), clearance, region) == 1 + 1j
    )


def test_the_team_is_not_rammed_in_the_crossing_scenario():
    """The simulator's `crossing`: an opponent patrols at 2 m/s along our defense area, where the
    defenders stand. Before time-aware avoidance: 6 robot-robot contacts in 10 s."""
    from team_planner.team.local import run_team

    sim, _ = run_team(robots=6, opponents=6, seed=0, seconds=10.0, scenario="crossing")
    assert sim.totals["contact_robot_robot"] == 0, sim.totals

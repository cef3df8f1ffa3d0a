"""Robust mode: safety, traps, arrival, frame-rate independence, curvature handle, moving obstacles."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from team_planner.planning import robust
from team_planner.planning.generate import bang_bang_s
from team_planner.planning.moving import yields_guide
from team_planner.planning.obstacles import circles, ellipses, signed_distance
from team_planner.planning.offset import swept_ellipse
from team_planner.planning.planner import FlowParams, wrap_angle
from team_planner.planning.robust import (
    ARRIVED,
    DETOUR,
    ESCAPING,
    RobustParams,
    evolve,
    initial_state,
    plan_interval,
    reachable_target,
    safety_model,
)
from team_planner.planning.scenario import parse_scenario, run, summarize, unicycle
from tests.test_scenario import base

R = 0.09


def field_scenario(**overrides) -> dict:
    data = base(
        field={"length": 12.0, "width": 9.0},
        defense_areas=[
            {"center": [-6.0, 0.0], "depth": 1.8, "width": 3.6},
            {"center": [6.0, 0.0], "depth": 1.8, "width": 3.6},
        ],
        params={"V": 3.0},
        max_time=12.0,
    )
    data.update(overrides)
    return data


def robust_run(data: dict, frame_rate_hz=None):
    scenario = parse_scenario(data)
    traj = run(scenario, mode="robust", frame_rate_hz=frame_rate_hz)
    return scenario, traj, summarize(scenario, traj)


def assert_safe(metrics):
    assert metrics.collisions == 0 and metrics.field_violations == 0 and metrics.defense_violations == 0


def test_params_reject_a_step_longer_than_the_margin():
    with pytest.raises(ValueError, match="shorter than the margin"):
        RobustParams(flow=FlowParams(V_mps=3.5, rate_hz=60), margin_m=0.05)
    with pytest.raises(ValueError, match="cruise speed"):
        RobustParams(flow=FlowParams(V_mps=None))
    with pytest.raises(ValueError, match="approach_speed"):
        RobustParams(approach_speed_mps=1.0)
    with pytest.raises(ValueError, match="margin_m"):
        RobustParams(margin_m=-0.1)


def test_scenario_robust_section_is_parsed_and_checked():
    sc = parse_scenario(base(robust={"margin": 0.08, "max_yaw_rate": 5.0, "final_heading": 1.0}))
    params = sc.robust_params()
    assert (params.margin_m, params.max_yaw_rate_radps, params.final_heading_rad) == (0.08, 5.0, 1.0)
    assert params.flow.weighting == "confocal"
    with pytest.raises(ValueError, match="unknown robust key"):
        parse_scenario(base(robust={"margn": 0.1}))


def test_soft_shapes_keep_the_margin_beyond_the_hard_ones():
    physical = ellipses(np.array([0j, 2 + 1j]), [1.0, 0.4], [0.0, 0.2], [0.3, -1.0])
    model = safety_model(physical, R, 0.05)
    t = np.linspace(0, 2 * np.pi, 4000)
    for k in range(2):
        outline = model.soft.center[k] + model.soft.turn[k] * (
            model.soft.a_m[k] * np.cos(t) + 1j * model.soft.b_m[k] * np.sin(t)
        )
        to_hard = signed_distance(
            outline[:, None],
            ellipses(model.hard.center[k : k + 1], model.hard.a_m[k], model.hard.b_m[k], model.hard.angle_rad[k]),
        )
        to_physical = signed_distance(
            outline[:, None],
            ellipses(physical.center[k : k + 1], physical.a_m[k], physical.b_m[k], physical.angle_rad[k]),
        )
        assert to_hard.min() >= 0.05 - 1e-6 and to_physical.min() >= R + 0.05 - 1e-6


def test_target_inside_an_obstacle_moves_to_the_nearest_reachable_point_and_is_reached():
    data = field_scenario(
        obstacles=[{"center": [1.0, 0.0], "semi_axes": [0.5, 0.3], "angle": 0.0}], targets=[{"x": 1.1, "y": 0.05}]
    )
    scenario, traj, metrics = robust_run(data)
    model = scenario.safety_model(0.05)
    goal = traj.goal[-1]
    assert metrics.goal_adjusted and metrics.reached and abs(traj.z[-1] - goal) <= 0.05
    assert signed_distance(np.array([goal])[:, None], model.soft)[0, 0] >= 0
    # nearest: no point of the soft outline is much closer to the requested target
    t = np.linspace(0, 2 * np.pi, 20000)
    s = model.soft
    outline = s.center[0] + s.turn[0] * (s.a_m[0] * np.cos(t) + 1j * s.b_m[0] * np.sin(t))
    assert abs(goal - (1.1 + 0.05j)) <= np.abs(outline - (1.1 + 0.05j)).min() + 2e-3
    assert_safe(metrics)


def test_targets_off_the_field_or_in_a_defense_area_are_pulled_out():
    model = safety_model(circles(np.array([0j]), 0.1), R, 0.05, (12.0, 9.0), [(6 + 0j, 1.8, 3.6)])
    goal, adjusted = reachable_target(np.array([7.0 + 0j, 5.5 + 0.2j, 0.0 + 6.0j, 2.0 + 2.0j]), model)
    assert adjusted.tolist() == [True, True, True, False]
    assert goal[3] == 2 + 2j
    assert np.all(np.abs(goal.real) <= 6 - R - 0.05) and np.all(np.abs(goal.imag) <= 4.5 - R - 0.05)
    assert np.all(~((goal.real > 6 - 1.8 - R - 0.05) & (np.abs(goal.imag) < 1.8 + R + 0.05)))


def test_start_inside_an_obstacle_leaves_by_the_shortest_way():
    data = field_scenario(
        obstacles=[{"center": [0.0, 0.0], "semi_axes": [0.8, 0.2], "angle": 0.0}],
        start={"x": 0.1, "y": 0.1, "theta": 0.0},
        targets=[{"x": 0.0, "y": 3.0}],
    )
    _, traj, metrics = robust_run(data)
    assert metrics.started_in_contact and metrics.reached
    gaps = signed_distance(traj.z[:, None], ellipses(np.array([0j]), 0.8, 0.2)) - R
    first_clear = int(np.argmax(gaps >= 0))
    exit_move = traj.z[first_clear] - traj.z[0]
    assert abs(exit_move.real) < 0.3 * abs(exit_move.imag)  # out across the thin side, not along the long one
    assert traj.t_s[first_clear] < 1.0
    assert_safe(metrics)


@pytest.mark.parametrize("start", [{"x": 0.0, "y": 4.48, "theta": 1.2}, {"x": 5.0, "y": 0.5, "theta": 0.0}])
def test_robot_off_the_field_or_in_a_defense_area_returns_to_the_legal_side(start):
    data = field_scenario(obstacles=[], start=start, targets=[{"x": -1.0, "y": -1.0}])
    scenario, traj, metrics = robust_run(data)
    assert metrics.reached and metrics.field_violations == 0 and metrics.defense_violations == 0
    legal = int(np.argmax(~_outside(scenario, traj.z)))
    way_out = 0.14 if start["y"] > 4 else 5.0 - (6 - 1.8 - R)  # to the field line / the area's front
    params = scenario.robust_params()  # out of a limit at the slower of the two escape speeds
    assert traj.t_s[legal] < way_out / min(params.escape_speed_mps, params.limit_escape_speed_mps) + 0.5


def _outside(scenario, z):
    from team_planner.planning.scenario import defense_violations, field_violations

    return field_violations(scenario, z) | defense_violations(scenario, z)


def test_heading_exactly_away_from_the_goal_turns_and_arrives():
    data = field_scenario(
        obstacles=[], start={"x": -1.0, "y": 0.0, "theta": np.pi}, targets=[{"x": 3.0, "y": 0.0}],
        robust={"reverse": False},
    )  # fmt: skip
    _, traj, metrics = robust_run(data)
    assert metrics.reached and metrics.path_length_m < 1.3 * metrics.straight_line_m
    assert abs(wrap_angle(traj.theta_rad[-1])) < 0.2  # it turned round
    paper = summarize(parse_scenario(data), run(parse_scenario(data), mode="paper"))
    assert not paper.reached or paper.path_length_m > 2 * metrics.path_length_m  # ERRATA 8: it runs away


@pytest.mark.parametrize("behind_rad", [np.pi, 2.2, -2.2])
def test_a_goal_behind_a_robot_at_rest_is_driven_to_backwards(behind_rad):
    """No half turn first: the robot backs straight to a goal 3 m away ``behind_rad`` off its
    heading, its orientation unchanged, as fast as the straight-line bang-bang bound allows."""
    goal = 1.0 + 0.5j + 3.0 * np.exp(1j * behind_rad)
    data = field_scenario(
        obstacles=[], start={"x": 1.0, "y": 0.5, "theta": 0.0}, targets=[{"x": goal.real, "y": goal.imag}]
    )
    _, traj, metrics = robust_run(data)
    assert metrics.reached and metrics.path_length_m < 1.01 * metrics.straight_line_m
    turn = abs(wrap_angle(behind_rad - np.pi))  # what the tail must turn to point at the goal
    assert np.abs(wrap_angle(traj.theta_rad)).max() < turn + 0.1  # no half turn (the plates bend the flow a bit)
    forward = (traj.velocity_mps * np.exp(-1j * traj.theta_rad)).real
    assert forward.min() < -2.5 and forward.max() <= 1e-9  # backwards all the way, at speed
    assert metrics.time_to_goal_s < bang_bang_s(3.0) + 0.1


def test_a_goal_less_than_110_degrees_off_is_driven_to_forwards():
    goal = 2.5 * np.exp(1j * np.radians(100.0))
    data = field_scenario(
        obstacles=[], start={"x": 0.0, "y": 0.0, "theta": 0.0}, targets=[{"x": goal.real, "y": goal.imag}]
    )
    _, traj, metrics = robust_run(data)
    forward = (traj.velocity_mps * np.exp(-1j * traj.theta_rad)).real
    assert metrics.reached and forward.min() >= -1e-9 and forward.max() > 2.0


def test_arriving_backwards_then_turns_to_the_final_heading():
    """Reversed on the way, the robot still ends up facing the final heading (an orientation)."""
    model = safety_model(circles(np.array([4.0 + 3.0j]), 0.2), R, 0.05, (12.0, 9.0))
    params = RobustParams(final_heading_rad=0.5)
    state = initial_state(np.array([0j]), np.array([0.0]))
    goal = np.array([-2.0 + 0j])
    backwards = []
    for k in range(400):
        state, command = plan_interval(state, goal, model, params, (k + 1) / 128)
        backwards.append(command.forward_speed_mps[0] < -0.1)
    assert any(backwards) and abs(state.z[0] - goal[0]) < 0.03
    assert abs(wrap_angle(state.theta_rad[0] - 0.5)) < 1e-3 and abs(state.speed_mps[0]) < 1e-9


def test_head_on_symmetric_approach_breaks_symmetry_and_arrives():
    data = field_scenario(
        obstacles=[{"center": [0.0, 0.0], "semi_axes": [0.3, 0.3], "angle": 0.0}],
        start={"x": -2.0, "y": 0.0, "theta": 0.0},
        targets=[{"x": 2.0, "y": 0.0}],
    )
    _, _traj, metrics = robust_run(data)
    assert metrics.reached
    assert_safe(metrics)
    assert metrics.physical_clearance_m > 0.0


def test_concave_trap_is_left_by_a_detour_without_endless_dithering():
    """A U of plates open away from the goal: the flow's stagnation pocket would hold the robot."""
    cup = [
        {"center": [0.6, 0.0], "semi_axes": [1.0, 0.0], "angle": np.pi / 2},
        {"center": [0.0, 1.0], "semi_axes": [0.6, 0.0], "angle": 0.0},
        {"center": [0.0, -1.0], "semi_axes": [0.6, 0.0], "angle": 0.0},
    ]
    data = field_scenario(
        obstacles=cup, start={"x": -0.1, "y": 0.0, "theta": 0.0}, targets=[{"x": 3.0, "y": 0.0}], max_time=20.0
    )
    _, traj, metrics = robust_run(data)
    assert metrics.reached
    assert_safe(metrics)
    assert (traj.mode == DETOUR).any()


def test_arrival_brakes_smoothly_stops_within_tolerance_and_holds():
    data = field_scenario(
        obstacles=[],
        start={"x": -3.0, "y": 0.0, "theta": 0.0},
        targets=[{"x": 2.0, "y": 0.5}],
        robust={"max_decel": 2.0, "final_heading": 1.0},
    )
    scenario, traj, metrics = robust_run(data)
    params = scenario.robust_params()
    model = scenario.safety_model(params.margin_m)
    assert metrics.reached and abs(traj.z[-1] - (2 + 0.5j)) <= 0.05
    speed = np.abs(traj.velocity_mps)
    assert np.all(np.diff(speed) >= -params.max_decel_mps2 * params.flow.step_s - 1e-9)  # never brakes harder
    target = 2 + 0.5j
    first_in = int(np.argmax(np.abs(traj.z - target) <= 0.05))
    assert np.abs(traj.z[first_in:] - target).max() <= 0.05  # no overshoot out of the tolerance
    # hold: two more seconds from the final state stay put, turned to the final heading
    state = initial_state(traj.z[-1], traj.theta_rad[-1], 0.0)
    for k in range(256):
        state, _command = plan_interval(state, target, model, params, (k + 1) * params.flow.step_s, teammates=False)
    assert abs(state.z[0] - traj.z[-1]) < 0.01 and state.speed_mps[0] == 0.0
    assert abs(wrap_angle(state.theta_rad[0] - 1.0)) < np.deg2rad(2)


def path_gap(a, b):
    """Largest distance from a point of path a to the polyline b (sampled densely), m."""
    t = np.linspace(0, 1, 8)[:-1]
    dense = (b[:-1, None] + (b[1:] - b[:-1])[:, None] * t).ravel()
    return max(np.abs(dense - p).min() for p in a)


def test_same_path_at_30_60_and_128_hz_world_frames():
    data = field_scenario(
        obstacles=[
            {"center": [0.0, 0.3], "semi_axes": [0.5, 0.25], "angle": 0.4},
            {"center": [1.8, -0.6], "semi_axes": [0.2, 0.2], "angle": 0.0},
        ],
        start={"x": -3.0, "y": -0.5, "theta": 0.8},
        targets=[{"x": 3.0, "y": 0.4}],
    )
    paths = {hz: robust_run(data, hz)[1].z for hz in (30, 60, 128)}
    for hz in (30, 60):
        assert path_gap(paths[hz], paths[128]) < 0.04 and path_gap(paths[128], paths[hz]) < 0.04
    paper = {hz: run(parse_scenario({**data, "params": {"V": 3.0, "rate_hz": hz}}), mode="paper").z for hz in (30, 128)}
    assert path_gap(paper[30], paper[128]) > 0.1  # the paper's path depends on the step (ERRATA 7)


@pytest.mark.parametrize("limit", [3.0, 8.0])
def test_yaw_rate_never_exceeds_the_curvature_handle(limit):
    data = field_scenario(
        obstacles=[{"center": [0.0, 0.0], "semi_axes": [0.4, 0.2], "angle": 1.0}],
        start={"x": -2.0, "y": 0.3, "theta": 2.5},
        targets=[{"x": 2.0, "y": -1.0}],
        robust={"max_yaw_rate": limit},
    )
    scenario, traj, metrics = robust_run(data)
    h = scenario.robust_params().flow.step_s
    per_step = np.abs(wrap_angle(np.diff(traj.theta_rad))) / h
    assert metrics.reached and per_step.max() <= limit + 1e-9
    assert np.abs(traj.yaw_rate_radps).max() <= limit + 1e-9


def crossing_contacts(swept: bool, seed: int) -> int:
    """Rows in contact with opponents crossing the robot's path, planning with circles or swept ellipses."""
    rng = np.random.default_rng(seed)
    params = RobustParams(flow=FlowParams(V_mps=2.5, weighting="confocal"))
    unguided = replace(params, guide=False)
    frame = 1 / 60
    count = 6
    xs = np.linspace(-2.0, 2.0, count) + rng.uniform(-0.2, 0.2, count)
    speed = rng.uniform(1.5, 3.0, count) * rng.choice([-1, 1], count)
    pos = xs + 1j * (-speed * rng.uniform(0.4, 1.4, count))  # each crosses y = 0 at a random time
    vel = 1j * speed
    z, theta = -3.5 + 0j, 0.0
    state = initial_state(z, theta, 0.0)
    contacts = 0
    for k in range(int(6.0 / frame)):
        physical = swept_ellipse(pos, R, vel, 0.6) if swept else circles(pos, R)
        model = safety_model(physical, R, params.margin_m, (12.0, 9.0))
        state = evolve(state, z=np.array([z]), theta_rad=np.array([theta]))
        planning = unguided if yields_guide(z, pos, vel) else params  # as scenario.run and the agents do
        state, command = plan_interval(state, 3.5 + 0j, model, planning, (k + 1) * frame, teammates=False)
        z, theta = unicycle(z, theta, command.forward_speed_mps[0], command.yaw_rate_radps[0], frame)
        pos = pos + vel * frame
        contacts += int(np.any(np.abs(pos - z) < 2 * R))
        if abs(z - 3.5) < 0.05:
            break
    return contacts


def test_swept_ellipses_for_moving_opponents_give_fewer_contacts_than_circles():
    static = sum(crossing_contacts(False, seed) for seed in range(3))
    swept = sum(crossing_contacts(True, seed) for seed in range(3))
    assert static > 0 and swept < static


def test_escaping_towards_a_defense_area_can_always_stop_before_it():
    """Pushed into an obstacle whose shortest way out leads to a defense area, the robot keeps a
    speed it can brake from at ``max_decel`` before the area: a refused step is no brake for a
    real robot, which cannot stop within one step."""
    params = RobustParams()
    model = safety_model(circles(np.array([-3.9 + 0j]), 0.1), R, params.margin_m, (12.0, 9.0), [(-6 + 0j, 1.8, 3.6)])
    front = -6.0 + 1.8 + R  # the robot's centre must stay at x > front (hard limit)
    state = initial_state(np.array([-4.0 + 0.01j]), np.array([np.pi]), 0.5)
    for _ in range(128):
        state, command = plan_interval(state, np.array([-3.0 + 0j]), model, params, float(state.t_s[0]) + 1 / 128)
        toward = -np.cos(state.theta_rad[0]) * np.sign(state.speed_mps[0])  # share of the motion towards -x
        ahead = (state.z[0].real - front) / toward if toward > 0 else np.inf  # to the area along the heading
        assert state.z[0].real > front
        assert state.speed_mps[0] ** 2 <= 2 * params.max_decel_mps2 * ahead + 1e-9
    assert command.mode[0] != ESCAPING and abs(state.z[0] - (-3.0)) < abs(-4.0 - (-3.0)), "it got out and on"


def test_skipping_the_region_brake_far_from_limits_changes_nothing(monkeypatch):
    """plan_interval skips the field/defense-area brake for robots out of braking reach: the
    plans are the same as with the brake evaluated every step."""

    rng = np.random.default_rng(7)
    params = RobustParams()
    model = safety_model(circles(np.array([0.5 + 0.5j]), 0.2), R, params.margin_m, (12.0, 9.0),
                         [(-6 + 0j, 1.8, 3.6), (6 + 0j, 1.8, 3.6)])  # fmt: skip
    skipped = 0
    for _ in range(200):
        z = complex(rng.uniform(-5.8, 5.8), rng.uniform(-4.3, 4.3))
        state = initial_state(np.array([z]), np.array([rng.uniform(-np.pi, np.pi)]), rng.uniform(0.0, 3.0))
        target = np.array([complex(rng.uniform(-5, 5), rng.uniform(-4, 4))])
        until = float(state.t_s[0]) + rng.choice([1 / 30, 1 / 60, 1 / 128])
        skipped += not robust._near_limits(state, model, params, 4)
        fast, _ = plan_interval(state, target, model, params, until)
        with monkeypatch.context() as m:
            m.setattr(robust, "_near_limits", lambda *_: True)
            full, _ = plan_interval(state, target, model, params, until)
        assert fast.z[0] == full.z[0] and fast.speed_mps[0] == full.speed_mps[0]
    assert skipped > 20, "the shortcut is taken"


@pytest.mark.parametrize("index", [444, 928])
def test_a_robot_pushed_into_overlapping_shapes_leaves_through_the_others(index):
    """Batch scenarios (seed 1) that start in contact where the way out crosses a neighbouring
    shape: refusing every step into another shape left the robot stuck inside for good."""
    from team_planner.benchmarks.batch import evaluate

    metrics = evaluate(1, index, ("robust",))["robust"]
    assert metrics["started_in_contact"] and metrics["reached"]
    assert metrics["collisions"] == 0 and metrics["defense_violations"] == 0 == metrics["field_violations"]


def test_a_step_into_a_hard_shape_is_refused_in_a_team_step_too():
    """In a team step every robot is a circle for the others, not for itself: its own circle
    once made it count as 'inside a hard shape already', so no step of a team was ever refused."""
    from team_planner.planning.robust import _refused, obstacle_sets

    model = safety_model(circles(np.array([1.0 + 0j]), 0.2), R, RobustParams().margin_m)
    z, z_next = np.array([0.705 + 0j, -2.0 + 0j]), np.array([0.72 + 0j, -2.01 + 0j])  # robot 0 steps in
    sets = obstacle_sets(model, z)
    assert _refused(z, z_next, sets.hard, model, sets.active).tolist() == [True, False]
    alone = obstacle_sets(model, z[:1])
    assert _refused(z[:1], z_next[:1], alone.hard, model, alone.active).tolist() == [True]


def test_the_band_back_out_choice_holds_between_frames():
    """In a band the way out 1.95 rad off the heading: a robot at rest backs out, one driving
    forward turns, one backing out keeps backing until the way lies well ahead of the side (the
    choice flip-flopped each frame in the crossing scenario, a jitter of 0.17 rad in the
    predicted heading round a single threshold)."""
    error = np.array([1.95, 1.95, 1.95, 1.45, 1.20])
    speed = np.array([0.0, 0.5, -0.5, -0.5, -0.5])
    band = np.ones(5, dtype=bool)
    _, _, _, reverse = robust._steer(np.zeros(5), error, error, band, band, np.zeros(5, dtype=bool),
                                     RobustParams(), speed)  # fmt: skip
    assert reverse.tolist() == [True, False, True, True, False]


@pytest.mark.parametrize("compiled", [True, False])
def test_a_detour_whose_waypoint_is_the_goal_ends_at_the_goal(compiled):
    """bench goals, seed 6: a robot detouring to a waypoint that was its goal stood 0.016 m from it
    in DETOUR for 10 s, never turning to its final heading: reaching the waypoint started the next
    detour, to the same point, every step. At the goal a reached waypoint ends the detour."""
    params = RobustParams(final_heading_rad=np.pi / 2)
    model = safety_model(circles(np.array([2.0 + 2.0j]), 0.1), R, params.margin_m, (12.0, 9.0), [])
    goal = 0.016 + 0j
    start = initial_state(np.array([0j]), np.array([0.0]))
    state = evolve(start, goal=np.array([goal]), detour_left_s=np.array([1.5]), detour_target=np.array([goal]),
                   best_distance_m=np.array([0.016]))  # fmt: skip
    for k in range(64):
        state, command = plan_interval(state, np.array([goal]), model, params, (k + 1) / 128, compiled=compiled)
    assert command.mode[0] == ARRIVED
    assert abs(wrap_angle(state.theta_rad[0] - np.pi / 2)) < 0.05, "turned to its heading at the goal"


def test_a_robot_a_hair_past_the_goal_line_plate_heads_into_the_field_not_along_the_line():
    """The region's band begins on the field's flow plates: a robot 10 um past our goal-line
    plate beside our area stands on its far side, where the plate's flow runs along it to its end.
    Reading it there, a defender drove 2.4 m along our goal line into the corner (11 v 11 seed 7);
    read 2 cm inside (jit.INSIDE_M) the robot turns into the field."""
    data = field_scenario(obstacles=[], start={"x": -5.86001, "y": -2.3, "theta": -np.pi / 2},
                          targets=[{"x": -3.4, "y": -0.7}], max_time=3.0)  # fmt: skip
    _, traj, metrics = robust_run(data)
    first_second = traj.z[:128]
    assert first_second.imag.min() > -2.4, "slid along the goal line"
    assert traj.z[128].real > -5.6 and metrics.reached
    assert_safe(metrics)

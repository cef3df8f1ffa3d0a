"""Algorithm 1: weights, regulation, the following source, batching, and invariants."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from team_planner.planning.generate import random_obstacles, random_points
from team_planner.planning.obstacles import DIVISION_A, Obstacles, circles, ellipses, signed_distance
from team_planner.planning.planner import (
    FlowParams,
    obstacle_weights,
    step,
    team_obstacles,
    team_step,
    weight_distances,
    wrap_angle,
)

R = 0.09


def integrate(z, theta, target, obstacles, params, steps):
    """Positions (steps + 1,) and headings of a robot following the planner."""
    zs, ths = [z], [theta]
    for _ in range(steps):
        s = step(zs[-1], ths[-1], target, obstacles, params)
        zs.append(complex(s.z[0]))
        ths.append(float(s.theta_rad[0]))
    return np.array(zs), np.array(ths)


def test_params_reject_invalid_values():
    for kwargs, message in [
        ({"Qe": 1.0}, "Qe"),
        ({"Qs_over_Qe": -0.1}, "Qs_over_Qe"),
        ({"d_m": 0.0}, "d"),
        ({"V_mps": -1.0}, "V"),
        ({"V_mps": np.nan}, "V"),
        ({"rate_hz": 0.0}, "rate_hz"),
        ({"weighting": "nearest"}, "weighting"),
        ({"velocity_map": "eq7"}, "velocity_map"),
    ]:
        with pytest.raises(ValueError, match=message):
            FlowParams(**kwargs)
    assert FlowParams().Qs == pytest.approx(0.15) and FlowParams().step_s == 1 / 128
    assert not FlowParams(V_mps=None).regulated and not FlowParams(V_mps=0.0).regulated


def test_step_rejects_non_finite_pose():
    with pytest.raises(ValueError, match="position must be finite"):
        step(complex(np.nan, 0), 0.0, 1 + 0j, ellipses(np.array([0j]), 0.3, 0.3), FlowParams())
    with pytest.raises(ValueError, match="heading must be finite"):
        step(0j, np.inf, 1 + 0j, ellipses(np.array([3j]), 0.3, 0.3), FlowParams())


def test_weights_eq15_properties(rng):
    d = rng.uniform(0.01, 5, (50, 6))
    alpha = obstacle_weights(d)
    assert np.all((alpha >= 0) & (alpha <= 1))
    two = obstacle_weights(d[:, :2])
    np.testing.assert_allclose(two.sum(axis=1), 1.0, rtol=1e-14)  # d2^4/(d1^4+d2^4) + d1^4/(...)
    np.testing.assert_allclose(obstacle_weights(d[:, :1]), 1.0)
    nearest = np.argmin(d, axis=1)
    assert np.all(np.argmax(alpha, axis=1) == nearest)  # monotonically decreasing in distance
    on_boundary = d.copy()
    on_boundary[:, 2] = 0.0
    alpha0 = obstacle_weights(on_boundary)
    np.testing.assert_allclose(alpha0[:, 2], 1.0)
    np.testing.assert_allclose(np.delete(alpha0, 2, axis=1), 0.0, atol=1e-24)  # (1e-9 m / 0.01 m)^4


def test_inactive_obstacles_take_no_part(rng):
    d = rng.uniform(0.1, 3, (20, 5))
    active = np.ones_like(d, dtype=bool)
    active[:, 3] = False
    alpha = obstacle_weights(d, active)
    assert np.all(alpha[:, 3] == 0)
    np.testing.assert_allclose(np.delete(alpha, 3, axis=1), obstacle_weights(np.delete(d, 3, axis=1)), rtol=1e-14)


def test_boundary_weight_tends_to_one_at_a_long_plate_but_centre_weight_does_not():
    """ERRATA 4: with the centre distance a 12 m boundary plate 2 cm away gets a small weight."""
    obs = Obstacles.concat(DIVISION_A.boundary(R), circles(np.array([4 + 3.3j, -2 - 1j]), 2 * R))
    z = np.array([4.0 + (4.41 - 0.02) * 1j])
    boundary = obstacle_weights(weight_distances(z, obs, "boundary"))[0]
    centre = obstacle_weights(weight_distances(z, obs, "center"))[0]
    top = int(np.argmin(np.abs(obs.center - 4.41j)))
    assert boundary[top] > 0.999
    assert centre[top] < 0.3


def scenario_obstacles():
    return Obstacles.concat(
        ellipses(
            np.array([0.5 + 0.3j, -1.0 - 1.2j, 2.0 - 0.5j]), [0.6, 0.3, 0.8], [0.25, 0.3, 0.0], [0.4, 0.0, 1.2]
        ).inflated(R),
        DIVISION_A.boundary(R),
    )


def test_regulated_speed_is_exactly_v_every_step():
    params = FlowParams(V_mps=2.5)
    zs, _ = integrate(-3.0 + 0.2j, 0.3, 3.5 + 0.1j, scenario_obstacles(), params, 300)
    speeds = np.abs(np.diff(zs)) / params.step_s
    np.testing.assert_allclose(speeds, 2.5, rtol=1e-12)


@pytest.mark.parametrize("theta0", np.deg2rad([0.0, 30.0, 90.0, 200.0, 270.0]))
def test_source_keeps_the_initial_heading_and_no_source_turns_at_once(theta0):
    """Figs. 3-4: with the source the first motion leaves along the heading; without it, not.

    At the robot the source adds ``Qs / (2 pi d)`` along the heading, so the first direction
    deviates by at most ``asin(|v_rest| / (Qs / (2 pi d)))`` (ERRATA 6: it scales with d).
    """
    obstacle = ellipses(np.array([0j]), 0.5, 0.2, 0.3).inflated(R)
    start, target = -2.0 - 0.5j, 2.0 + 0.5j
    source = FlowParams(Qs_over_Qe=0.15, V_mps=None)
    with_source = step(start, theta0, target, obstacle, source)
    without = step(start, theta0, target, obstacle, FlowParams(Qs_over_Qe=0.0, V_mps=None))
    first_turn = abs(wrap_angle(np.angle(with_source.velocity_mps[0]) - theta0))
    source_speed = source.Qs / (2 * np.pi * source.d_m)
    assert first_turn <= np.arcsin(abs(without.velocity_mps[0]) / source_speed) + 1e-3
    assert np.degrees(first_turn) < 3.0
    goal_direction = np.angle(without.velocity_mps[0])
    assert abs(wrap_angle(goal_direction - np.angle(target - start))) < np.deg2rad(25)
    if abs(wrap_angle(theta0 - np.angle(target - start))) > np.deg2rad(45):
        assert abs(wrap_angle(goal_direction - theta0)) > np.deg2rad(20)  # an abrupt turn at t = 0


def test_eq6_and_exact_maps_give_the_same_single_obstacle_regulated_path():
    obstacle = ellipses(np.array([0.2 + 0.1j]), 0.7, 0.3, 0.5).inflated(R)
    paths = [
        integrate(-2.5 - 0.3j, 0.4, 2.5 + 0.2j, obstacle, FlowParams(velocity_map=m), 250)[0] for m in ("eq6", "exact")
    ]
    assert np.abs(paths[0] - paths[1]).max() < 1e-9


def test_eq6_and_exact_maps_differ_with_several_obstacles():
    obstacles = scenario_obstacles()
    paths = [
        integrate(-3.0 + 0.2j, 0.3, 3.5 + 0.1j, obstacles, FlowParams(velocity_map=m), 300)[0] for m in ("eq6", "exact")
    ]
    assert np.abs(paths[0] - paths[1]).max() > 1e-4


def test_target_may_change_at_any_step():
    """Fig. 7: the sink moves; the robot heads for the new target from the next step."""
    params = FlowParams()
    obs = scenario_obstacles()
    z, th = -3.0 + 0.0j, 0.0
    for _ in range(40):
        s = step(z, th, 3.0 + 2.0j, obs, params)
        z, th = complex(s.z[0]), float(s.theta_rad[0])
    before = np.angle(step(z, th, 3.0 + 2.0j, obs, params).velocity_mps[0])
    after = step(z, th, -3.0 - 3.0j, obs, params)
    # the heading is continuous (the source) but now turns towards the new target
    turn_new = wrap_angle(np.angle(after.velocity_mps[0]) - th)
    assert abs(turn_new) < np.deg2rad(30)
    assert np.sign(turn_new) != np.sign(wrap_angle(before - th)) or abs(turn_new) > abs(wrap_angle(before - th))


def test_team_step_equals_single_robot_steps(rng):
    """The batched team call equals per-robot calls with explicit obstacle sets, to 1e-12."""
    static = Obstacles.concat(
        random_obstacles(rng, 12).inflated(R), DIVISION_A.boundary(R), DIVISION_A.defense_areas(R)
    )
    for params in (FlowParams(), FlowParams(velocity_map="exact", weighting="center", V_mps=None)):
        z = random_points(rng, 7)
        theta = rng.uniform(-np.pi, np.pi, 7)
        target = random_points(rng, 7)
        team = team_step(z, theta, target, static, R, params)
        for k in range(7):
            others = circles(np.delete(z, k), 2 * R)
            single = step(z[k], theta[k], target[k], Obstacles.concat(static, others), params)
            for field in ("z", "theta_rad", "velocity_mps", "yaw_rate_radps"):
                np.testing.assert_allclose(getattr(team, field)[k], getattr(single, field)[0], rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(np.delete(team.weights[k], len(static) + k), single.weights[0], atol=1e-12)


def test_team_mask_hides_each_robot_from_itself():
    z = np.array([0j, 1 + 0j, 2j])
    obstacles, active = team_obstacles(z, DIVISION_A.boundary(R), R)
    assert obstacles.center.shape == (3, 7)
    assert not active[0, 4] and not active[1, 5] and not active[2, 6] and active.sum() == 3 * 6
    np.testing.assert_allclose(obstacles.a_m[:, 4:], 2 * R)


def test_a_teammate_ahead_deflects_the_robot():
    """Robot 0 drives at a parked teammate: its step turns away, unlike with the teammate absent."""
    z = np.array([-0.25 + 0.05j, 0.0 + 0j])
    theta = np.array([0.0, np.pi / 2])
    target = np.array([2.0 + 0j, 0.0 + 3j])
    boundary = DIVISION_A.boundary(R)
    params = FlowParams(Qs_over_Qe=0.0)
    with_mate = team_step(z, theta, target, boundary, R, params)
    alone = step(z[0], theta[0], target[0], boundary, params)
    assert abs(np.angle(alone.velocity_mps[0])) < np.deg2rad(2)
    assert np.angle(with_mate.velocity_mps[0]) > np.deg2rad(5)  # passes on the +y side it is offset to


obstacle_sets = st.lists(
    st.tuples(st.floats(-5, 5), st.floats(-4, 4), st.floats(0.05, 1.5), st.floats(0, 1), st.floats(-4, 4)),
    min_size=0,
    max_size=6,
)
finite = st.floats(-20, 20)


@given(
    obstacle_sets,
    finite,
    finite,
    st.floats(-10, 10),
    finite,
    finite,
    st.sampled_from(["eq6", "exact"]),
    st.sampled_from(["boundary", "center"]),
    st.floats(0.1, 4),
)
def test_velocity_finite_and_speed_v_for_any_pose(items, x, y, theta, tx, ty, velocity_map, weighting, speed):
    params = FlowParams(velocity_map=velocity_map, weighting=weighting, V_mps=speed)
    if items:
        cx, cy, a, ratio, ang = (np.array(col) for col in zip(*items, strict=True))
        obs = ellipses(cx + 1j * cy, a, a * ratio, ang).inflated(R)
    else:
        obs = Obstacles.concat()
    s = step(complex(x, y), theta, complex(tx, ty), obs, params)
    assert np.all(np.isfinite(s.velocity_mps)) and np.all(np.isfinite(s.z)) and np.isfinite(s.theta_rad).all()
    assert abs(s.forward_speed_mps[0] - speed) <= 1e-9 * speed
    assert abs(s.z[0] - complex(x, y) - params.step_s * s.velocity_mps[0]) < 1e-12


@given(obstacle_sets, finite, finite, st.floats(-10, 10))
def test_unregulated_velocity_is_finite_even_on_singular_points(items, x, y, theta):
    params = FlowParams(V_mps=None)
    obs = Obstacles.concat(*(ellipses(complex(cx, cy), a, a * r, g) for cx, cy, a, r, g in items))
    for target in (complex(x, y), complex(x, y) + 1.0):  # on the sink itself, and away from it
        s = step(complex(x, y), theta, target, obs, params)
        assert np.all(np.isfinite(s.velocity_mps)) and np.isfinite(s.theta_rad).all()


def test_singular_point_keeps_heading():
    """On the sink the direction is undefined: the regulated robot keeps its heading at V."""
    s = step(1 + 1j, 0.7, 1 + 1j, ellipses(np.array([3j]), 0.3, 0.3), FlowParams())
    assert s.theta_rad[0] == pytest.approx(0.7) and s.forward_speed_mps[0] == pytest.approx(3.0)


def test_robot_on_the_inflated_boundary_moves_along_it():
    """On an obstacle's inflated outline the flow is tangent: the first step stays (nearly) on it."""
    obs = ellipses(np.array([0j]), 0.8, 0.4, 0.0).inflated(R)
    z0 = 1j * (0.4 + R)
    s = step(z0, 0.0, 3 + 0.0j, obs, FlowParams(Qs_over_Qe=0.0))
    assert abs(signed_distance(s.z, obs)[0]) < 5e-3

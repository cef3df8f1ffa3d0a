"""Scenario parsing (bad input gets a clear error), integration semantics and metrics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from team_planner.planning.obstacles import plates
from team_planner.planning.scenario import ScenarioError, parse_scenario, plate_crossings, run, summarize


def base(**overrides) -> dict:
    data = {
        "name": "base",
        "start": {"x": -2.0, "y": 0.1, "theta": 0.0},
        "targets": [{"x": 2.0, "y": 0.0, "at": 0.0}],
        "obstacles": [{"center": [0.0, 0.0], "semi_axes": [0.4, 0.2], "angle": 0.2}],
        "robot_radius": 0.09,
        "params": {"Qe": -1.0, "Qs_over_Qe": 0.15, "d": 0.03, "V": 2.0, "rate_hz": 128},
        "max_time": 6.0,
        "goal_tolerance": 0.05,
    }
    data.update(overrides)
    return data


@pytest.mark.parametrize(
    "overrides,message",
    [
        ({"start": None}, "start must be a dict"),
        ({"targets": []}, "at least one target"),
        ({"targets": [{"x": 1.0}]}, r"targets\[0\].y is required"),
        ({"targets": [{"x": 1, "y": 0, "at": 1.0}]}, "targets\\[0\\].at must be <= 0"),
        (
            {"targets": [{"x": 1, "y": 0, "at": 0}, {"x": 2, "y": 0, "at": 3}, {"x": 3, "y": 0, "at": 2}]},
            "non-decreasing",
        ),
        ({"obstacles": [{"center": [0, 0], "semi_axes": [-1, 0]}]}, r"obstacles\[0\].*semi-axis"),
        ({"obstacles": [{"center": [0, 0], "semi_axes": [0.1, 0.3]}]}, r"obstacles\[0\].*a >= b"),
        ({"obstacles": [{"center": [0], "semi_axes": [0.1, 0.1]}]}, "pair"),
        ({"obstacles": [{"centre": [0, 0], "semi_axes": [0.1, 0.1]}]}, r"obstacles\[0\] must be an object"),
        ({"params": {"Qe": 1.0}}, "Qe"),
        ({"params": {"V": "fast"}}, "params.V must be a number"),
        ({"params": {"speed": 3}}, "unknown params key"),
        ({"params": {"weighting": "nearest"}}, "weighting"),
        ({"max_time": -1}, "max_time must be > 0"),
        ({"robot_radius": float("nan")}, "robot_radius must be a finite number"),
        ({"field": {"length": 12}}, "field.width is required"),
        ({"defense_areas": [{"center": [0, 0], "depth": 1, "width": 2}]}, "goal line"),
        ({"advance_on_reach": "yes"}, "advance_on_reach must be true or false"),
        ({"obstcles": []}, "unknown scenario key"),
        ({"name": "../evil"}, "file name"),
    ],
)
def test_bad_scenarios_raise_a_clear_error(overrides, message):
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(base(**overrides))


def test_not_an_object():
    with pytest.raises(ScenarioError, match="JSON object"):
        parse_scenario([1, 2])


def test_defaults_and_null_v():
    data = base(params={"V": None})
    del data["max_time"], data["goal_tolerance"], data["robot_radius"]
    sc = parse_scenario(data)
    assert sc.params.V_mps is None and sc.params.Qs_over_Qe == 0.15
    assert (sc.max_time_s, sc.goal_tolerance_m, sc.robot_radius_m) == (10.0, 0.05, 0.09)


def test_run_reaches_goal_and_metrics_are_consistent():
    sc = parse_scenario(base())
    traj = run(sc)
    m = summarize(sc, traj)
    assert m.reached and m.inflated_violations == 0 and m.min_clearance_m > 0
    h = sc.params.step_s
    np.testing.assert_allclose(traj.t_s, np.arange(len(traj.t_s)) * h)
    assert m.time_to_goal_s == pytest.approx(m.steps * h)
    assert m.path_length_m == pytest.approx(m.steps * h * 2.0)  # regulated: V h per step
    assert abs(traj.z[-1] - 2.0) <= 0.05 < abs(traj.z[-2] - 2.0)  # stops at the first row within tolerance
    assert m.final_distance_m <= 0.05


def test_run_stops_at_max_time():
    sc = parse_scenario(base(max_time=0.5, targets=[{"x": 5.0, "y": 3.0, "at": 0.0}]))
    traj = run(sc)
    assert not traj.reached and len(traj.z) == math.ceil(0.5 * 128) + 1
    assert summarize(sc, traj).time_to_goal_s is None


def test_time_based_targets_switch_at_their_time():
    targets = [{"x": 2.0, "y": 2.0, "at": 0.0}, {"x": -1.0, "y": -2.0, "at": 0.5}]
    traj = run(parse_scenario(base(targets=targets, obstacles=[])))
    switch = int(np.argmax(traj.target_index == 1))
    assert traj.t_s[switch] == pytest.approx(0.5) and np.all(traj.target_index[switch:] == 1)
    assert traj.reached and abs(traj.z[-1] - (-1 - 2j)) <= 0.05


def test_checkpoints_advance_on_reach():
    targets = [{"x": 0.0, "y": 1.5}, {"x": 1.5, "y": -1.0}, {"x": -1.0, "y": -1.0}]
    traj = run(parse_scenario(base(targets=targets, obstacles=[], advance_on_reach=True, max_time=10.0)))
    assert traj.reached and list(np.unique(traj.target_index)) == [0, 1, 2]
    for k in (1, 2):  # each checkpoint was reached before the next became active
        first = int(np.argmax(traj.target_index == k))
        previous = complex(targets[k - 1]["x"], targets[k - 1]["y"])
        assert abs(traj.z[first] - previous) <= 0.05


def test_plate_crossings_detects_a_step_through_a_plate_and_not_a_near_miss():
    plate = plates(np.array([0 - 1j]), np.array([0 + 1j]))
    z = np.array([-0.1 + 0j, 0.1 + 0j, 0.2 + 1.5j, -0.2 + 1.5j, -0.01 + 0.5j, -0.001 + 0.5j])
    crossed = plate_crossings(z, plate)[:, 0]
    assert crossed.tolist() == [True, False, False, False, False]


def test_violations_are_counted_when_a_path_enters_an_obstacle():
    sc = parse_scenario(base(obstacles=[{"center": [0.0, 0.1], "semi_axes": [0.3, 0.3], "angle": 0}]))
    traj = run(sc)
    straight = traj.__class__(
        traj.t_s[:3],
        np.array([-0.5 + 0.1j, 0.0 + 0.1j, 0.5 + 0.1j]),
        traj.theta_rad[:3],
        traj.velocity_mps[:3],
        traj.yaw_rate_radps[:3],
        traj.target_index[:3],
        False,
    )
    m = summarize(sc, straight)
    assert m.inflated_violations == 1 and m.min_clearance_m == pytest.approx(-0.39)

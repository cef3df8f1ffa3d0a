"""The shipped scenarios that mirror the paper's figures behave as the paper says."""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from team_planner.planning.planner import wrap_angle
from team_planner.planning.scenario import parse_scenario, run, summarize

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
NAMES = sorted(p.stem for p in EXAMPLES.glob("*.json"))


@cache
def outcome(name: str):
    scenario = parse_scenario(json.loads((EXAMPLES / f"{name}.json").read_text()))
    traj = run(scenario, mode="paper")  # the figures are the paper's
    return scenario, traj, summarize(scenario, traj)


def test_every_figure_has_an_example_and_all_jsonl_matches():
    for fig in ("fig3a", "fig3b", "fig5", "fig7a", "fig7b", "fig8a", "fig8b", "fig9", "fig11", "fig12"):
        assert any(n.startswith(fig) for n in NAMES), fig
    lines = [json.loads(line) for line in (EXAMPLES / "all.jsonl").read_text().splitlines() if line.strip()]
    assert sorted(d["name"] for d in lines) == NAMES
    for d in lines:
        assert d == json.loads((EXAMPLES / f"{d['name']}.json").read_text())


@pytest.mark.parametrize("name", NAMES)
def test_example_reaches_its_goal_without_entering_an_inflated_obstacle(name):
    _, _, metrics = outcome(name)
    assert metrics.reached and metrics.inflated_violations == 0 and metrics.min_clearance_m > 0


def test_fig3_source_removes_the_turn_at_the_start():
    assert outcome("fig3a_no_source")[2].heading_jump_start_deg > 90
    assert outcome("fig3b_source")[2].heading_jump_start_deg < 2.0
    assert outcome("fig5_regulated")[2].heading_jump_start_deg < 2.0


def test_fig5_regulated_moves_at_v_and_is_faster_than_unregulated():
    _, traj, metrics = outcome("fig5_regulated")
    np.testing.assert_allclose(np.abs(np.diff(traj.z)) * 128, 3.0, rtol=1e-12)
    assert metrics.time_to_goal_s < outcome("fig3b_source")[2].time_to_goal_s


def switch_turns_deg(name: str) -> np.ndarray:
    """Heading change over the step at which each checkpoint switch takes effect."""
    _, traj, _ = outcome(name)
    switches = np.flatnonzero(np.diff(traj.target_index)) + 1
    return np.degrees(np.abs(wrap_angle(traj.theta_rad[switches + 1] - traj.theta_rad[switches])))


def test_fig7_source_keeps_heading_continuous_at_checkpoints():
    without, with_source = switch_turns_deg("fig7a_checkpoints_no_source"), switch_turns_deg("fig7b_checkpoints_source")
    assert len(without) == len(with_source) == 2
    assert np.all(without > 45) and np.all(with_source < 10)


def path_y_at(traj, x: float) -> float:
    k = int(np.argmax(traj.z.real >= x))
    return float(traj.z[k].imag)


def min_turning_radius_m(traj) -> float:
    yaw = np.abs(traj.yaw_rate_radps[:-1])
    return float((np.abs(traj.velocity_mps[:-1]) / np.maximum(yaw, 1e-12)).min())


def test_fig8_ratio_020_passes_below_and_050_goes_round_with_larger_radius():
    scenario, low, _ = outcome("fig8a_ratio_020")
    _, high, _ = outcome("fig8b_ratio_050")
    centre = scenario.obstacles.center[0]
    assert path_y_at(low, centre.real) < centre.imag < path_y_at(high, centre.real)
    assert min_turning_radius_m(high) > 1.5 * min_turning_radius_m(low)


def test_fig11_goal_square_constraint_keeps_the_robot_out():
    constrained, traj, _ = outcome("fig11_goal_square")
    _, free, _ = outcome("fig11_goal_square_unconstrained")
    ((centre, depth, width),) = constrained.defense_areas

    def inside(z):
        return (z.real > centre.real - depth) & (np.abs(z.imag - centre.imag) < width / 2)

    assert not inside(traj.z).any() and inside(free.z).any()


def test_eq6_and_exact_give_the_same_single_obstacle_path_on_fig5():
    data = json.loads((EXAMPLES / "fig5_regulated.json").read_text())
    paths = []
    for velocity_map in ("eq6", "exact"):
        data["params"]["velocity_map"] = velocity_map
        paths.append(run(parse_scenario(data), mode="paper").z)
    assert len(paths[0]) == len(paths[1]) and np.abs(paths[0] - paths[1]).max() < 1e-9


def test_paper_mode_is_pinned():
    """The faithful reference must not drift when the robust mode changes (figures of fig12)."""
    _, traj, metrics = outcome("fig12_robocup")
    assert metrics.steps == 419 and metrics.time_to_goal_s == 419 / 128
    assert metrics.min_clearance_m == pytest.approx(0.17035060895247, rel=1e-10)
    assert traj.z[-1] == pytest.approx(complex(3.4666350200273275, 2.9691270331994026), abs=1e-9)

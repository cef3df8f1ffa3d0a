"""The measured relation between Qs/Qe, d, V, the step h and the path's yaw rate and turning radius.

Runs go through the core (``parse_scenario``, ``run``, ``planner.step``) on small turning scenarios in the
paper's faithful mode; the last test drives ``team-planner bench curvature --quick`` through its parser.
"""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from team_planner.benchmarks import curvature
from team_planner.cli import build_parser
from team_planner.planning.obstacles import EMPTY
from team_planner.planning.planner import FlowParams, step
from team_planner.planning.scenario import parse_scenario, run


def turn(angle_deg=90.0, distance_m=1.0, obstacle=False, **params) -> dict:
    """A robot at the origin heading +x, its target ``angle_deg`` to its left at ``distance_m``."""
    target = distance_m * np.exp(1j * np.radians(angle_deg))
    data = {
        "name": "turn",
        "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
        "targets": [{"x": target.real, "y": target.imag}],
        "params": {"Qs_over_Qe": 0.15, "d": 0.03, "V": 3.0, "rate_hz": 128, **params},
        "max_time": 10.0,
    }
    if obstacle:  # a robot-sized circle between start and target, 0.1 m off the line away from the start heading
        c = target / 2 + 0.1 * 1j * np.exp(1j * np.radians(angle_deg))
        data["obstacles"] = [{"center": [c.real, c.imag], "semi_axes": [0.09, 0.09]}]
    return data


def turning(**kwargs) -> tuple[float, float]:
    """Max |yaw rate| and min turning radius over the driven steps after the first, and check the goal."""
    traj = run(parse_scenario(turn(**kwargs)))
    assert traj.reached
    yaw = np.abs(traj.yaw_rate_radps[1:-1])
    speed = np.abs(traj.velocity_mps[1:-1])
    assert yaw.max() > 0
    return float(yaw.max()), float((speed[yaw > 0] / yaw[yaw > 0]).min())


@pytest.mark.parametrize("obstacle", [False, True])
def test_more_source_means_gentler_turns(obstacle):
    ratios = (0.1, 0.15, 0.2, 0.3, 0.5)
    yaw, radius = zip(*(turning(obstacle=obstacle, Qs_over_Qe=q) for q in ratios), strict=True)
    assert all(a > b for a, b in itertools.pairwise(yaw)), yaw
    assert all(a < b for a, b in itertools.pairwise(radius)), radius
    assert yaw[0] > 3 * yaw[-1]  # a factor 5 in Qs/Qe is a large factor in yaw rate, not a nuance


def test_errata7_law_holds_for_small_steps_and_short_turns():
    """yaw = d / ((Qs/Qe) D h) at 90 degrees, radius = (Qs/Qe) V h D / d, within a few per cent."""
    for q, d, v, rate, distance in [
        (0.15, 0.03, 3.0, 128, 2.0),
        (0.3, 0.03, 3.0, 128, 2.0),
        (0.15, 0.03, 2.0, 256, 4.0),
    ]:
        yaw, radius = turning(distance_m=distance, Qs_over_Qe=q, d=d, V=v, rate_hz=rate)
        assert yaw == pytest.approx(d * rate / (q * distance), rel=0.03)
        assert radius == pytest.approx(q * v * distance / (rate * d), rel=0.03)


def test_law_fails_when_the_turn_outlasts_the_approach():
    """Lambda = (Qs/Qe) V h / d = 0.78: the robot overshoots and turns hardest on arrival, above the law."""
    traj = run(parse_scenario(turn(Qs_over_Qe=0.5, rate_hz=64)))
    yaw = np.abs(traj.yaw_rate_radps[1:-1])
    peak = 1 + int(np.argmax(yaw))
    assert yaw.max() > 3 * (0.03 * 64 / 0.5)  # the law says 3.84 rad/s
    assert abs(traj.z[peak] - 1j) < 0.1  # within 0.1 m of the goal
    assert np.abs(np.diff(traj.z)).sum() > 2.0  # twice the straight distance


def test_yaw_rate_grows_with_d_and_ignores_the_speed():
    yaw_by_d = [turning(d=d)[0] for d in (0.015, 0.03, 0.06)]
    assert yaw_by_d[0] < yaw_by_d[1] < yaw_by_d[2]
    by_speed = [turning(V=v) for v in (1.0, 2.0, 3.0)]
    yaws = [y for y, _ in by_speed]
    assert max(yaws) / min(yaws) < 1.02  # the heading turns per step, whatever the step's length
    for v, (_, radius) in zip((1.0, 2.0, 3.0), by_speed, strict=True):
        assert radius / v == pytest.approx(by_speed[0][1] / 1.0, rel=0.03)


def test_with_the_source_the_yaw_rate_scales_with_the_rate():
    yaw = [turning(rate_hz=rate)[0] for rate in (64, 128, 256)]
    assert yaw[1] / yaw[0] == pytest.approx(2.0, rel=0.05)
    assert yaw[2] / yaw[1] == pytest.approx(2.0, rel=0.05)


def test_without_the_source_the_yaw_rate_converges_with_h():
    """Round an obstacle the no-source path follows a streamline: refining h changes it less and less."""
    plain = [turning(obstacle=True, Qs_over_Qe=0.0, rate_hz=rate)[0] for rate in (128, 256, 512)]
    assert abs(plain[2] - plain[1]) < 0.75 * abs(plain[1] - plain[0])
    assert abs(plain[2] - plain[1]) < 0.05 * plain[2]
    sourced = [turning(obstacle=True, rate_hz=rate)[0] for rate in (256, 512)]
    assert sourced[1] / sourced[0] > 1.8  # the same refinement doubles it with the source
    assert sourced[1] > 3 * plain[2]


def test_free_space_step_matches_the_exact_formula_and_its_bound():
    """One planner step without obstacles turns by atan2(d sin phi, (Qs/Qe) D + d cos phi), at most asin."""
    rng = np.random.default_rng(7)
    n = 200
    ratio = rng.uniform(0.05, 0.6, n)
    distance = rng.uniform(0.3, 5.0, n)
    phi = rng.uniform(-np.pi, np.pi, n)
    theta = rng.uniform(-np.pi, np.pi, n)
    for q, dist, ph, th in zip(ratio, distance, phi, theta, strict=True):
        params = FlowParams(Qs_over_Qe=float(q), d_m=0.03, V_mps=3.0, rate_hz=128)
        target = dist * np.exp(1j * (th + ph))  # the robot at the origin heading th sees its goal at th + ph
        s = step(0j, th, target, EMPTY, params)
        expected = curvature.free_space_yaw_rate(0.03, ph, q, dist, params.step_s)
        assert s.yaw_rate_radps[0] == pytest.approx(expected, abs=1e-9)
        if q * dist > 0.03:
            assert abs(s.yaw_rate_radps[0]) <= curvature.yaw_bound(0.03, q, dist, params.step_s) + 1e-9
    bound = curvature.yaw_bound(0.03, 0.15, 1.0, 1 / 128)
    assert bound == pytest.approx(128 * np.arcsin(0.2))
    assert curvature.ratio_for_yaw(bound, 0.03, 1.0, 128) == pytest.approx(0.15)
    assert curvature.yaw_bound(0.03, 0.15, 0.1, 1 / 128) == float("inf")  # inside d/(Qs/Qe) anything goes


def test_bench_curvature_quick_prints_tables_and_one_json_line(capsys):
    args = build_parser().parse_args(["bench", "curvature", "--quick", "--json", "--jobs", "1"])
    assert args.run(args) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert any(line.startswith("Qs/Qe x rate: max yaw rate") for line in out)
    report = json.loads(out[-1])
    assert report["command"] == "team-planner bench curvature --quick"
    assert report["unplanned_runs"] == 0  # the grid's task list covers every table
    at_128 = sorted((r for r in report["ratio_by_rate"] if r["rate_hz"] == 128 and r["Qs_over_Qe"] > 0),
                    key=lambda r: r["Qs_over_Qe"])  # fmt: skip
    yaw = [r["max_yaw_radps"] for r in at_128]
    assert len(yaw) == 3 and yaw == sorted(yaw, reverse=True)
    assert all(r["reached"] == r["runs"] for r in at_128)
    fit = report["law"]["fit_regime"]
    assert fit is None or abs(fit["law_prefactor"] - 1) < 0.1
    assert "all_runs" not in report

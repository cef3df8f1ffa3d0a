"""The compiled kernels (team_planner.planning.jit) against their numpy references, to 1e-9.

Every comparison runs the same inputs through ``robust.plan_interval(..., compiled=False)`` (the
numpy steps) and the default compiled path, state after state, so a difference anywhere in the
step (flow, escape, brakes, refusals, progress and detours) shows as a drift in the poses.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from team_planner.planning import grid, jit, offset, robust, scenario
from team_planner.planning.generate import random_obstacles, random_points, random_scenario
from team_planner.planning.obstacles import DIVISION_A, Obstacles, circles
from team_planner.planning.planner import FlowParams
from team_planner.planning.robust import RobustParams, initial_state, plan_interval

TOL_M = 1e-9
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
HALF = DIVISION_A.field_length_m / 2
AREAS = [(complex(x, 0.0), DIVISION_A.defense_depth_m, DIVISION_A.defense_width_m) for x in (-HALF, HALF)]
FIELD = (DIVISION_A.field_length_m, DIVISION_A.field_width_m)


def _model(rng, count, field=True):
    physical = random_obstacles(rng, count)
    return robust.safety_model(physical, 0.09, 0.05, FIELD if field else None, AREAS if field else ())


def _same_state(a: robust.RobotState, b: robust.RobotState):
    assert np.abs(a.z - b.z).max() <= TOL_M
    assert np.abs(np.exp(1j * a.theta_rad) - np.exp(1j * b.theta_rad)).max() <= TOL_M
    assert np.abs(a.speed_mps - b.speed_mps).max() <= TOL_M
    np.testing.assert_allclose(a.t_s, b.t_s, atol=1e-12)
    np.testing.assert_allclose(a.detour_left_s, b.detour_left_s, atol=1e-9)
    np.testing.assert_array_equal(a.detours, b.detours)
    np.testing.assert_array_equal(a.reversed, b.reversed)


def _same_command(a: robust.Command, b: robust.Command):
    np.testing.assert_array_equal(a.mode, b.mode)
    np.testing.assert_array_equal(a.goal_adjusted, b.goal_adjusted)
    assert a.steps == b.steps
    for name in ("forward_speed_mps", "yaw_rate_radps", "velocity_mps", "goal"):
        assert np.abs(getattr(a, name) - getattr(b, name)).max() <= 1e-7, name  # /h of 1e-9 m


def _drive_both(state, target, model, params, frames, rate_hz, teammates):
    """Replan every frame from each version's own state; returns the modes seen."""
    reference = compiled = state
    modes = set()
    for k in range(frames):
        until = float(state.t_s.max()) + (k + 1) / rate_hz
        reference, c_ref = plan_interval(reference, target, model, params, until, teammates, compiled=False)
        compiled, c_jit = plan_interval(compiled, target, model, params, until, teammates)
        _same_state(reference, compiled)
        _same_command(c_ref, c_jit)
        modes.update(c_ref.mode.tolist())
    return modes


@pytest.mark.parametrize("seed", range(6))
def test_team_intervals_match_numpy(seed):
    """Teams of 1-8 among random obstacles, each robot an obstacle for the others."""
    rng = np.random.default_rng(seed)
    model = _model(rng, int(rng.integers(2, 14)))
    n = int(rng.integers(1, 9))
    state = initial_state(random_points(rng, n), rng.uniform(-np.pi, np.pi, n))
    rate = (60.0, 75.0, 128.0)[seed % 3]
    _drive_both(state, random_points(rng, n), model, RobustParams(), 120, rate, teammates=True)


def test_every_mode_and_the_detour_match_numpy():
    """Robots pushed into shapes, in bands, arriving, stalled in a trap (grid detour) all match;
    the scenario is chosen so each of those happens."""
    # a U of plates open away from the goal (tests/test_robust.py's trap)
    cup = Obstacles(np.array([0.6 + 0j, 1j, -1j]), np.array([1.0, 0.6, 0.6]), 0.0, np.array([np.pi / 2, 0.0, 0.0]))
    model = robust.safety_model(cup, 0.09, 0.05, FIELD, AREAS)
    # in the trap, inside the wall's margin band, in a defense area, next to its target
    z = np.array([-0.1 + 0j, 0.62 - 0.5j, -HALF + 1.2 + 0.3j, -3.0 + 2.0j])
    state = initial_state(z, np.zeros(4))
    targets = np.array([3.0 + 0j, 2.0 - 2.0j, -2.0 + 0.3j, -2.95 + 2.0j])
    modes = _drive_both(state, targets, model, RobustParams(), 240, 60.0, teammates=True)
    assert {robust.NORMAL, robust.ESCAPING, robust.ARRIVED, robust.DETOUR} <= modes


def test_single_robot_options_match_numpy():
    """Without a field, the exact velocity map, all weights, a final heading, a target inside a
    shape (moved out by reachable_target) and a robot exactly on its target."""
    rng = np.random.default_rng(11)
    flow = FlowParams(weighting="confocal", velocity_map="exact")
    cases = [
        (RobustParams(), True),
        (RobustParams(flow=flow), True),
        (RobustParams(nearest_k=None, final_heading_rad=1.0), True),
        (RobustParams(nearest_k=2), False),
        (RobustParams(reverse=False), True),
    ]
    for params, field in cases:
        model = _model(rng, 10, field)
        target = complex(model.soft.center[0])  # inside a soft shape: moved out
        state = initial_state(np.array([target + 1.5]), np.array([0.0]))  # facing away: it reverses
        _drive_both(state, np.array([target]), model, params, 90, 60.0, teammates=False)
        on_target = initial_state(np.array([1.0 + 1.0j]), np.array([0.3]))
        _drive_both(on_target, np.array([1.0 + 1.0j]), model, params, 5, 60.0, teammates=False)


def test_no_obstacles_at_all_match_numpy():
    model = robust.safety_model(Obstacles(np.zeros(0, complex), np.zeros(0), np.zeros(0), np.zeros(0)), 0.09, 0.05)
    state = initial_state(np.array([0j, 1 + 1j]), np.array([0.0, 1.0]))
    _drive_both(state, np.array([2 + 0j, -1 + 0j]), model, RobustParams(), 60, 60.0, teammates=True)


@settings(max_examples=60)
@given(
    seed=st.integers(0, 2**31 - 1),
    count=st.integers(0, 24),
    robots=st.integers(1, 6),
    speed=st.floats(0.0, 3.0),
    teammates=st.booleans(),
)
def test_random_states_match_numpy(seed, count, robots, speed, teammates):
    """Any pose, heading and speed (in bands, inside shapes, off the field), one frame of steps."""
    rng = np.random.default_rng(seed)
    model = _model(rng, count) if count else _model(rng, 1)
    z = random_points(rng, robots, margin_m=-0.2)
    state = initial_state(z, rng.uniform(-np.pi, np.pi, robots), speed)
    _drive_both(state, random_points(rng, robots), model, RobustParams(), 3, 60.0, teammates)


@pytest.mark.parametrize("mode", ["robust", "paper"])
def test_random_scenarios_match_numpy(mode):
    """Whole scenario runs (the batch's generator), compiled and numpy: the same trajectories."""
    rng = np.random.default_rng(5)
    for k in range(12):
        s = scenario.parse_scenario(random_scenario(rng, f"s{k}"))
        fast, slow = scenario.run(s, mode=mode), scenario.run(s, mode=mode, compiled=False)
        assert len(slow.z) == len(fast.z)
        assert np.abs(slow.z - fast.z).max() <= TOL_M
        if mode == "robust":
            np.testing.assert_array_equal(slow.mode, fast.mode)


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.json")), ids=lambda p: p.stem)
def test_paper_examples_match_numpy(path):
    """The paper's figures in the paper mode: the compiled step stays within 1e-9 m of numpy."""
    s = scenario.parse_scenario(json.loads(path.read_text()))
    fast, slow = scenario.run(s, mode="paper"), scenario.run(s, mode="paper", compiled=False)
    assert len(slow.z) == len(fast.z) and fast.reached == slow.reached
    assert np.abs(slow.z - fast.z).max() <= TOL_M


def test_offset_growth_matches_numpy():
    """The compiled growth does the numpy version's arithmetic: the same numbers, bit for bit."""
    rng = np.random.default_rng(3)
    a = rng.uniform(0.05, 6.0, 4000)
    b = a * rng.uniform(0.0, 1.0, 4000)
    b[::7] = 0.0  # plates
    delta = rng.uniform(0.0, 1.0, 4000)
    delta[::11] = 0.0
    np.testing.assert_array_equal(offset._compiled_growth_m(a, b, delta), offset._ellipse_growth_m(a, b, delta))


def test_near_limits_matches_numpy():
    rng = np.random.default_rng(8)
    model = _model(rng, 4)
    _, region, _ = model.compiled
    params = RobustParams()
    for _ in range(300):
        n = int(rng.integers(1, 5))
        state = initial_state(random_points(rng, n, margin_m=-0.1), np.zeros(n), rng.uniform(0, 3))
        steps = int(rng.integers(1, 4))
        expected = robust._near_limits(state, model, params, steps)
        assert jit.near_limits(state.z, state.speed_mps, *region[:4], robust.packed_params(params), steps) == expected


def test_teammate_sets_pack_each_robots_own_row():
    """A team's obstacle sets are (N, M): every robot reads its own row, with itself masked."""
    rng = np.random.default_rng(2)
    model = _model(rng, 3)
    z = random_points(rng, 4)
    sets = robust.obstacle_sets(model, z)
    flow_c, _, hard_c, _, active, has_active = sets.compiled
    assert has_active and active.shape == flow_c.shape[1:] == (4, len(model.soft) + 4 + len(model.plates))
    assert hard_c.shape == (2, 4, len(model.hard) + 4)
    np.testing.assert_array_equal(hard_c[0, 1, len(model.hard) :], circles(z, 0.18).center)


def test_warm_up_compiles_every_kernel():
    robust.warm_up()
    assert all(f.signatures for f in (jit.interval, jit.scene))  # what robust calls from Python per frame


@pytest.mark.parametrize("teammates", [False, True])
def test_compiled_step_matches_numpy_step(teammates):
    """robust.compiled_step (what bench planner times) gives robust.step's state and diagnostics."""
    rng = np.random.default_rng(21)
    model = _model(rng, 16)
    params = RobustParams()
    for _ in range(40):
        n = 5 if teammates else 1
        state = initial_state(random_points(rng, n, margin_m=-0.1), rng.uniform(-np.pi, np.pi, n), rng.uniform(0, 3))
        goal, _ = robust.reachable_target(random_points(rng, n), model)
        sets = robust.obstacle_sets(model, state.z, teammates)
        ref_state, ref = robust.step(state, goal, sets, model, params)
        new_state, new = robust.compiled_step(state, goal, sets, model, params)
        _same_state(ref_state, new_state)
        np.testing.assert_array_equal(ref.mode, new.mode)
        np.testing.assert_array_equal(ref.blocked, new.blocked)
        assert np.abs(ref.velocity_mps - new.velocity_mps).max() <= 1e-7
        assert np.abs(ref.yaw_rate_radps - new.yaw_rate_radps).max() <= 1e-6
        both = np.isfinite(ref.clearance_m)
        np.testing.assert_array_equal(both, np.isfinite(new.clearance_m))
        assert np.abs(ref.clearance_m[both] - new.clearance_m[both]).max(initial=0) <= TOL_M


@pytest.mark.parametrize("cached", [False, True])
def test_compiled_scene_matches_numpy(cached):
    """with_obstacles' compiled path builds the same shapes, flow constants and packed arrays."""
    rng = np.random.default_rng(31)
    region = robust.region_model(0.11, 0.05, FIELD, AREAS)
    for count in (1, 5, 16, 40):
        physical = random_obstacles(rng, count)
        cache = {} if cached else None
        ref = robust.with_obstacles(region, physical, cache, compiled=False)
        new = robust.with_obstacles(region, physical, {} if cached else None)
        for name in ("hard", "soft"):
            a, b = getattr(ref, name), getattr(new, name)
            for f in ("center", "a_m", "b_m", "angle_rad", "r_m", "lam_m", "turn"):
                np.testing.assert_allclose(getattr(b, f), getattr(a, f), rtol=0, atol=1e-12)
        p_ref, p_new = ref.static_sets.prepared, new.static_sets.prepared
        for f in ("rot", "crot", "four_lam2", "lam2", "r", "r2", "turn"):
            np.testing.assert_allclose(getattr(p_new, f), getattr(p_ref, f), rtol=0, atol=1e-12)
        for x, y in zip(new.static_sets.compiled[:4], ref.static_sets.compiled[:4], strict=True):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)
        for x, y in zip(new.compiled[0], ref.compiled[0], strict=True):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)


def test_compiled_growth_table_gives_the_shapes_of_the_dict_cache():
    """jit.growth_table is filled by the compiled scene and then answers it: the same rounded shapes
    as with a plain dict (solved each time) and as the numpy path given the table."""
    rng = np.random.default_rng(32)
    region = robust.region_model(0.11, 0.05, FIELD, AREAS)
    table = jit.growth_table()
    for count in (3, 16, 40):
        physical = random_obstacles(rng, count)
        solved = robust.with_obstacles(region, physical, {})
        first = robust.with_obstacles(region, physical, table)
        filled = table.keys.copy()
        again = robust.with_obstacles(region, physical, table)  # every non-circle a hit now
        np.testing.assert_array_equal(table.keys, filled)  # nothing new solved or stored
        assert (~np.isnan(filled[:, 0])).sum() > 0
        numpy_ = robust.with_obstacles(region, physical, table, compiled=False)
        for model in (first, again, numpy_):
            for name in ("hard", "soft"):
                for f in ("a_m", "b_m"):
                    expected = getattr(getattr(solved, name), f)
                    np.testing.assert_allclose(getattr(getattr(model, name), f), expected, rtol=0, atol=1e-12)


def test_a_full_growth_table_overwrites_and_stays_right():
    """A table far smaller than the shapes it meets keeps answering with each shape's own growth."""
    rng = np.random.default_rng(33)
    region = robust.region_model(0.11, 0.05, FIELD, AREAS)
    table = jit.GrowthTable(np.full((4, 3), np.nan), np.zeros(4))
    for _ in range(5):
        physical = random_obstacles(rng, 12)
        got = robust.with_obstacles(region, physical, table)
        expected = robust.with_obstacles(region, physical, {})
        np.testing.assert_allclose(got.soft.a_m, expected.soft.a_m, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.hard.b_m, expected.hard.b_m, rtol=0, atol=1e-12)
    assert not np.isnan(table.keys).any()  # every slot used


@settings(max_examples=200)
@given(
    half=st.floats(0.05, 7.0),
    step=st.sampled_from([0.1, 0.05, 0.25, 0.3]),
)
def test_grid_axis_is_numpys_arange_value_for_value(half, step):
    np.testing.assert_array_equal(jit._arange(-half, half + 1e-9, step), np.arange(-half, half + 1e-9, step))


@pytest.mark.parametrize("field", [True, False])
def test_free_grid_is_free_cells(field):
    """The compiled grid's free cells (each ellipse tested near itself only) are grid.free_cells'."""
    rng = np.random.default_rng(43)
    for _ in range(6):
        model = _model(rng, int(rng.integers(1, 40)), field)
        soft = model.soft
        xs, ys = np.arange(-6.2, 6.2 + 1e-9, 0.1), np.arange(-4.7, 4.7 + 1e-9, 0.1)
        centres = xs[:, None] + 1j * ys[None, :]
        expected = grid.free_cells(centres, soft.center, soft.a_m, soft.b_m, soft.turn, model.field_half,
                                   model.defense, model.margin_m)  # fmt: skip
        packed = np.array([soft.center, soft.a_m, soft.b_m, soft.turn], dtype=complex)
        np.testing.assert_array_equal(jit._free_grid(xs, ys, packed, model.compiled[1]), expected)


def _detour_pair(state, i, goal, sets, model, params):
    flow_c, flow_f, *_, active, has_active = sets.compiled
    shapes = (flow_c[3], flow_f[4], flow_f[5], flow_c[4])
    _, region, _ = model.compiled
    z, detours = complex(state.z[i]), float(state.detours[i])
    compiled = jit._detour_target(
        z, goal, i, detours, shapes, sets.n_soft, active, has_active, region, robust.packed_params(params)
    )
    return robust._detour_target(state, i, goal, sets, model, params), compiled


@pytest.mark.parametrize("field", [True, False])
def test_detour_targets_match_numpy(field):
    """The compiled grid detour (Dijkstra) picks robust._detour_target's point (the numpy sweeps)
    for robots anywhere — in bands, behind walls, with no way through (the reached point nearest
    the goal; the side step when nothing is free) — and each robot of a team reads only its own
    obstacles."""
    rng = np.random.default_rng(41 if field else 42)
    params = RobustParams()
    kinds = set()
    for case in range(40):
        model = _model(rng, int(rng.integers(4, 30)), field)
        n = int(rng.integers(1, 4))
        state = initial_state(random_points(rng, n, margin_m=-0.1), np.zeros(n))
        state = robust.evolve(state, detours=rng.integers(0, 3, n))
        sets = robust.obstacle_sets(model, state.z, teammates=case % 2 == 0)
        for i in range(n):
            goal = complex(random_points(rng, 1)[0])
            expected, got = _detour_pair(state, i, goal, sets, model, params)
            assert abs(expected - got) <= TOL_M, (case, i)
            kinds.add("goal" if expected == goal else "detour")
    wall = Obstacles(np.array([0j]), np.array([5.9 if field else 30.0]), 0.0, np.array([np.pi / 2]))  # no way past
    model = robust.safety_model(wall, 0.09, 0.05, FIELD if field else None, AREAS if field else ())
    state = initial_state(np.array([-1.0 + 0j]), np.zeros(1))
    sets = model.static_sets
    expected, got = _detour_pair(state, 0, 1.0 + 0j, sets, model, params)
    assert abs(expected - got) <= TOL_M and -1.0 < got.real < 0 and abs(got.imag) <= 0.1  # nearer, at the wall
    everywhere = Obstacles(np.array([0j]), np.array([40.0]), 40.0, np.array([0.0]))  # no cell free: the side step
    model = robust.safety_model(everywhere, 0.09, 0.05, FIELD if field else None, AREAS if field else ())
    expected, got = _detour_pair(state, 0, 1.0 + 0j, model.static_sets, model, params)
    assert abs(expected - got) <= TOL_M and abs(abs(got + 1.0) - params.detour_distance_m) < 1e-9
    assert kinds == {"goal", "detour"}


@settings(max_examples=80)
@given(seed=st.integers(0, 2**31 - 1), density=st.floats(0.0, 0.6))
def test_dijkstra_distances_are_the_wavefronts(seed, density):
    """Every cell cheaper than the start, all the path read-out can pick, has the same distance."""
    rng = np.random.default_rng(seed)
    free = rng.random((int(rng.integers(2, 30)), int(rng.integers(2, 30)))) >= density
    start, goal = (tuple(int(rng.integers(0, d)) for d in free.shape) for _ in range(2))
    free[start] = free[goal] = True
    reference = grid._wavefront(free, goal, start)
    compiled = jit._distances(free, *goal, *start)
    settled = reference < reference[start]
    np.testing.assert_array_equal(compiled[settled], reference[settled])
    assert compiled[start] == reference[start] or not np.isfinite(reference[start])


@pytest.mark.parametrize("field", [True, False])
def test_reachable_targets_match_numpy(field):
    """Targets inside soft shapes (overlapping ones too), off the field, in a defense area or
    clear: moved where robust.reachable_target moves them, and flagged alike."""
    rng = np.random.default_rng(51 if field else 52)
    moved = 0
    for _ in range(60):
        model = _model(rng, int(rng.integers(1, 30)), field)
        targets = np.concatenate([random_points(rng, 6, margin_m=-0.3), model.soft.center[:3]])
        targets[-1] += 0.05  # off a centre: the nearest outline point is one point
        soft, region, _ = model.compiled
        goal, adjusted = jit.reachable_targets(targets, *soft, *region)
        ref_goal, ref_adjusted = robust.reachable_target(targets, model, compiled=False)
        assert np.abs(goal - ref_goal).max() <= TOL_M
        np.testing.assert_array_equal(adjusted, ref_adjusted)
        moved += int(adjusted.sum())
    assert moved > 100


@settings(max_examples=200)
@given(seed=st.integers(0, 2**31 - 1), count=st.integers(0, 12))
def test_guide_visibility_is_exact_and_matches_numpy(seed, count):
    """robust._visible (and the compiled one): a segment is blocked iff a dense sampling of it
    finds a point inside a soft shape or a band that its start is not in already."""
    from team_planner.planning.robust import _soft_of, _visible

    rng = np.random.default_rng(seed)
    model = _model(rng, count) if count else _model(rng, 1)
    sets = model.static_sets
    fc, ff, _, _, active, has_active = sets.compiled
    region = (True, model.field_half.real, model.field_half.imag, np.ascontiguousarray(model.defense), model.margin_m)
    z, point = random_points(rng, 2, margin_m=-0.1)
    soft = _soft_of(sets, 0)
    exact = _visible(complex(z), complex(point), soft, model)
    shapes = (fc[3], ff[4], ff[5], fc[4])
    assert jit._visible_row(complex(z), complex(point), 0, shapes, sets.n_soft, active, has_active, region) == exact
    samples = z + (point - z) * np.linspace(0.0, 1.0, 20001)
    centre, a, b, turn = soft
    local = (samples[:, None] - centre) / turn
    inside = ((local.real / a) ** 2 + (local.imag / b) ** 2) < 1.0
    start_in = inside[0]
    hx, hy, m = model.field_half.real - model.margin_m, model.field_half.imag - model.margin_m, model.margin_m
    off = (np.abs(samples.real) > hx) | (np.abs(samples.imag) > hy)
    rects = [(samples.real > x0 - m) & (samples.real < x1 + m) & (samples.imag > y0 - m) & (samples.imag < y1 + m)
             for x0, x1, y0, y1 in model.defense]  # fmt: skip
    blocked = (inside[:, ~start_in].any() or (off.any() and not off[0])
               or any(r.any() and not r[0] for r in rects))  # fmt: skip
    if blocked != (not exact):  # only a graze thinner than the sampling may differ
        scaled = local[:, ~start_in].real / a[~start_in] + 1j * local[:, ~start_in].imag / b[~start_in]
        assert scaled.size and abs(np.abs(scaled).min() - 1.0) < 1e-3, (exact, blocked)

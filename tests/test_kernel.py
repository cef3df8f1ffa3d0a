"""The fused flow kernel against the reference planner functions, and eq. 15's truncation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from team_planner.planning import kernel
from team_planner.planning.generate import random_obstacles, random_points
from team_planner.planning.obstacles import DIVISION_A, Obstacles, circles
from team_planner.planning.planner import FlowParams, obstacle_flows, obstacle_weights, weight_distances

R = 0.09


def reference(z, heading, target, obstacles, params, active=None):
    """Eq. 14 from the paper-mode building blocks (planner.py), masked like the robust mode."""
    source = z - params.d_m * heading
    with np.errstate(all="ignore"):  # a robot's own (masked) circle is singular
        sink, src, zc = obstacle_flows(z, source, target, obstacles, params)
        distance = weight_distances(z, obstacles, params.weighting, zc)
    alpha = obstacle_weights(distance, active)
    if active is not None:
        sink, src = np.where(active, sink, 0.0), np.where(active, src, 0.0)
        distance = np.where(active, distance, np.inf)
    sink_sum = np.sum(alpha * sink, axis=-1)
    return sink_sum + np.sum(alpha * src, axis=-1), sink_sum, distance


def scene(seed: int, robots: int, count: int):
    rng = np.random.default_rng(seed)
    obstacles = Obstacles.concat(random_obstacles(rng, count).inflated(R), DIVISION_A.boundary(R))
    z = random_points(rng, robots)
    target = random_points(rng, robots)
    heading = np.exp(1j * rng.uniform(-np.pi, np.pi, robots))
    return obstacles, z, heading, target


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # a random pose may sit inside an obstacle
@given(
    seed=st.integers(0, 10_000),
    robots=st.integers(1, 4),
    count=st.integers(1, 12),
    weighting=st.sampled_from(("confocal", "center", "boundary")),
    velocity_map=st.sampled_from(("eq6", "exact")),
)
def test_fused_flow_equals_the_reference(seed, robots, count, weighting, velocity_map):
    obstacles, z, heading, target = scene(seed, robots, count)
    params = FlowParams(weighting=weighting, velocity_map=velocity_map)
    total, sink, distance = kernel.flow(z, heading, target, kernel.prepare(obstacles), params)
    ref_total, ref_sink, ref_distance = reference(z, heading, target, obstacles, params)
    ok = np.isfinite(ref_total) & (ref_distance.min(axis=-1) > 1e-3)
    np.testing.assert_allclose(total[ok], ref_total[ok], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(sink[ok], ref_sink[ok], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(distance, ref_distance, rtol=1e-9, atol=1e-12)


def test_parked_entries_act_like_masked_ones():
    """A team's own circles are parked far away instead of masked: the same flow to 1e-12."""
    obstacles, z, heading, target = scene(3, 6, 10)
    team = circles(np.broadcast_to(z, (6, 6)), 2 * R)
    both = Obstacles.concat(obstacles, team)
    active = np.ones(both.center.shape, dtype=bool)
    active[np.arange(6), len(obstacles) + np.arange(6)] = False
    params = FlowParams(weighting="confocal")
    total, sink, distance = kernel.flow(z, heading, target, kernel.prepare(both, active), params)
    ref_total, ref_sink, ref_distance = reference(z, heading, target, both, params, active)
    np.testing.assert_allclose(total, ref_total, rtol=1e-12)
    np.testing.assert_allclose(sink, ref_sink, rtol=1e-12)
    assert np.all(distance[~active] > 1e5) and np.allclose(distance[active], ref_distance[active], rtol=1e-12)


def test_weights_equal_eq15(rng):
    d = rng.uniform(0.01, 5, (40, 9))
    np.testing.assert_allclose(kernel.weights(d), obstacle_weights(d), rtol=1e-12)
    np.testing.assert_allclose(kernel.weights(d, nearest_k=9), obstacle_weights(d), rtol=1e-12)
    inside = d.copy()
    inside[:, 0] = -0.2  # a robot inside obstacle 0: it dominates, as in the reference
    np.testing.assert_allclose(kernel.weights(inside), obstacle_weights(inside), rtol=1e-12)


@given(seed=st.integers(0, 10_000), k=st.integers(1, 12))
def test_truncated_weights_keep_the_nearest_exact_and_drop_a_bounded_share(seed, k):
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.05, 6.0, (8, 24))
    full = obstacle_weights(d)
    cut = kernel.weights(d, nearest_k=k)
    nearest = np.argsort(d, axis=-1)[:, :k]
    rows = np.arange(8)[:, None]
    np.testing.assert_allclose(cut[rows, nearest], full[rows, nearest], rtol=1e-12)
    assert np.count_nonzero(cut, axis=-1).max() <= k
    # the weight dropped, relative to the nearest obstacle's, stays within the documented bound
    dropped = (full.sum(axis=-1) - full[rows, nearest].sum(axis=-1)) / full[rows, nearest[:, :1]][:, 0]
    assert np.all(dropped <= kernel.truncation_bound(d, k) * (1 + 1e-9) + 1e-300)


def test_truncation_changes_the_direction_little_on_division_a_scenes():
    """Heading error of k = 8 over 300 random scenes of 36 obstacles: measured max 1e-6 degrees."""
    errors = []
    for seed in range(300):
        obstacles, z, heading, target = scene(seed, 1, 32)
        prep = kernel.prepare(obstacles)
        params = FlowParams(weighting="confocal")
        full = kernel.flow(z, heading, target, prep, params)[0]
        cut = kernel.flow(z, heading, target, prep, params, nearest_k=8)[0]
        ok = np.isfinite(full) & np.isfinite(cut)
        errors.extend(np.abs(np.angle(cut[ok] / full[ok])))
    errors_deg = np.degrees(errors)
    assert np.max(errors_deg) < 1e-4

"""Containing ellipses of true offsets (ERRATA 10) and swept discs of moving obstacles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from team_planner.planning.obstacles import Obstacles, circles, ellipses, plates, signed_distance
from team_planner.planning.offset import CACHE_QUANTUM_M, growth_factor, offset_containing, swept_ellipse

DENSE = 10000  # points per family on the true offset curve: 20000 in all, against 64 polygon vertices


def offset_curve(a: float, b: float, delta: float, n: int = DENSE) -> np.ndarray:
    """Points of the true ``delta``-offset curve of the ellipse or plate ``(a, b)``, local frame.

    Two independent samplings of ``n`` points each: by normal angle (support point + delta *
    normal: dense on the end caps) and, for an ellipse, by its parameter (dense on the flat sides);
    for a plate, the stadium's straight sides instead.
    """
    theta = (np.arange(n) + 0.5) / n * 2 * np.pi
    c, s = np.cos(theta), np.sin(theta)
    h = np.sqrt((a * c) ** 2 + (b * s) ** 2)
    parts = [(a * a * c / h + delta * c) + 1j * (b * b * s / h + delta * s)]
    if b > 0:
        normal = b * c + 1j * a * s
        parts.append(a * c + 1j * b * s + delta * normal / np.abs(normal))
    else:
        x = np.linspace(-a, a, n // 2)
        parts += [x + 1j * delta, x - 1j * delta]
    return np.concatenate(parts)


def ellipse_level(z_local, big_a, big_b):
    """``(x/A)^2 + (y/B)^2``: <= 1 inside the ellipse ``(A, B)``."""
    return (z_local.real / big_a) ** 2 + (z_local.imag / big_b) ** 2


def world(obstacles: Obstacles, i: int, z_local):
    return obstacles.center[i] + obstacles.turn[i] * z_local


def local(obstacles: Obstacles, i: int, z_world):
    return (z_world - obstacles.center[i]) / obstacles.turn[i]


def boundary(big_a: float, big_b: float, n: int = DENSE) -> np.ndarray:
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return big_a * np.cos(t) + 1j * big_b * np.sin(t)


shape_kind = st.sampled_from(["circle", "ellipse", "thin", "plate"])


@settings(max_examples=60)
@given(
    kinds=st.lists(shape_kind, min_size=1, max_size=4),
    a=st.floats(0.01, 6.0),
    ratio=st.floats(0.0, 1.0),
    delta=st.floats(0.001, 1.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_true_offset_curve_lies_inside_the_returned_ellipse(kinds, a, ratio, delta, seed):
    rng = np.random.default_rng(seed)
    m = len(kinds)
    a_m = a * rng.uniform(0.2, 1.0, m)
    fraction = {"circle": 1.0, "ellipse": max(ratio, 0.05), "thin": 1e-3 * ratio, "plate": 0.0}
    b_m = a_m * np.array([fraction[k] for k in kinds])
    obs = ellipses(rng.normal(0, 3, m) + 1j * rng.normal(0, 3, m), a_m, b_m, rng.uniform(-np.pi, np.pi, m))
    offsets = delta * rng.uniform(0.5, 1.0, m)
    grown = offset_containing(obs, offsets)
    assert np.all(grown.a_m >= grown.b_m)
    for i in range(m):
        z = world(obs, i, offset_curve(a_m[i], b_m[i], offsets[i]))  # world frame, then the result's frame
        assert ellipse_level(local(grown, i, z), grown.a_m[i], grown.b_m[i]).max() <= 1.0 + 1e-12
    # the same statement as a distance: every offset point is inside (or on) the returned ellipse
    z = world(obs, 0, offset_curve(a_m[0], b_m[0], offsets[0], 200))
    assert signed_distance(z[:, None], grown, iterations=12)[:, 0].max() <= 1e-9


@settings(max_examples=50)
@given(radius=st.floats(0.01, 3.0), delta=st.floats(0.0, 2.0), angle=st.floats(-np.pi, np.pi))
def test_circles_are_exact(radius, delta, angle):
    obs = ellipses(np.array([1 - 2j]), radius, radius, angle)
    grown = offset_containing(obs, delta)
    assert abs(grown.a_m[0] - (radius + delta)) <= 1e-12
    assert abs(grown.b_m[0] - (radius + delta)) <= 1e-12
    assert grown.center[0] == obs.center[0] and grown.angle_rad[0] == obs.angle_rad[0]


def test_zero_offset_keeps_the_shape_and_growth_is_at_least_the_offset():
    obs = ellipses(np.array([0j, 1j, 2j]), [1.0, 0.5, 2.0], [0.0, 0.2, 2.0], [0.3, -1.0, 0.0])
    same = offset_containing(obs, 0.0)
    np.testing.assert_array_equal(same.a_m, obs.a_m)
    np.testing.assert_array_equal(same.b_m, obs.b_m)
    grown = offset_containing(obs, np.array([0.1, 0.2, 0.3]))
    assert np.all(grown.b_m - obs.b_m >= np.array([0.1, 0.2, 0.3]) - 1e-15)
    np.testing.assert_allclose(grown.a_m - obs.a_m, grown.b_m - obs.b_m, atol=1e-15)  # the same growth on both axes


@settings(max_examples=60)
@given(half=st.floats(0.01, 1.0), delta=st.floats(0.09, 0.2), angle=st.floats(-np.pi, np.pi))
def test_plate_tightness(half, delta, angle):
    """Clearance to the physical plate never below the offset, and not much more than needed.

    Measured (module docstring): for half-lengths up to 1 m and offsets 0.09-0.2 m the area ratio
    peaks at 1.690 (1 m, 0.09 m) and the largest gap at the vertices is ``(s - 1) * delta``.
    """
    direction = np.exp(1j * angle)
    plate = plates(np.array([0.3 - half * direction]), np.array([0.3 + half * direction]))
    grown = offset_containing(plate, delta)
    big_a, big_b = grown.a_m[0], grown.b_m[0]
    clearance = signed_distance(world(grown, 0, boundary(big_a, big_b, 4000)), plate)
    assert clearance.min() >= delta - 1e-9
    region_area = 4 * half * delta + math.pi * delta**2
    assert math.pi * big_a * big_b / region_area <= 1.70
    s = big_b / delta  # a plate: the growth is the minor semi-axis
    assert 1.0 <= s <= 1.96
    np.testing.assert_allclose(clearance.max() - delta, (s - 1) * delta, atol=1e-9)  # both vertices


def test_ellipse_clearance_is_at_least_the_offset(rng):
    for _ in range(20):
        a = rng.uniform(0.1, 3.0)
        obs = ellipses(np.array([rng.normal() + 1j * rng.normal()]), a, a * rng.uniform(0.1, 1.0), rng.uniform(-3, 3))
        delta = rng.uniform(0.05, 0.5)
        grown = offset_containing(obs, delta)
        z = world(grown, 0, boundary(grown.a_m[0], grown.b_m[0], 4000))
        assert signed_distance(z, obs, iterations=10).min() >= delta - 1e-7


def test_naive_inflation_misses_the_plate_tips_errata_10():
    plate = plates(np.array([-1 + 0j]), np.array([1 + 0j]))
    naive = plate.inflated(0.09)
    clearance = signed_distance(boundary(naive.a_m[0], naive.b_m[0]), plate).min()
    assert clearance == pytest.approx(0.0352, abs=5e-4)  # a robot centre gets within ~3.5 cm
    level = ellipse_level(offset_curve(1.0, 0.0, 0.09), naive.a_m[0], naive.b_m[0])
    assert level.max() > 1.1  # the end caps stick out
    grown = offset_containing(plate, 0.09)
    assert ellipse_level(offset_curve(1.0, 0.0, 0.09), grown.a_m[0], grown.b_m[0]).max() <= 1.0
    assert signed_distance(boundary(grown.a_m[0], grown.b_m[0]), plate).min() >= 0.09 - 1e-9


def test_naive_inflation_also_misses_the_bulge_of_an_ellipse():
    naive = ellipses(np.array([0j]), 1.0 + 0.2, 0.3 + 0.2)
    level = ellipse_level(offset_curve(1.0, 0.3, 0.2), naive.a_m[0], naive.b_m[0])
    assert level.max() > 1.0 + 1e-3
    assert growth_factor(1.0, 0.3, 0.2) > 1.01


def test_batch_matches_one_by_one_and_keeps_the_shape(rng):
    m = 32
    a = rng.uniform(0.05, 6.0, m)
    b = a * np.where(rng.uniform(size=m) < 0.3, 0.0, rng.uniform(0, 1, m))
    obs = ellipses(rng.normal(size=m) + 1j * rng.normal(size=m), a, b, rng.uniform(-3, 3, m))
    delta = rng.uniform(0.05, 0.3, m)
    batch = offset_containing(obs, delta)
    single = [
        offset_containing(ellipses(obs.center[i : i + 1], a[i], b[i], obs.angle_rad[i]), delta[i]) for i in range(m)
    ]
    np.testing.assert_array_equal(batch.a_m, [g.a_m[0] for g in single])
    np.testing.assert_array_equal(batch.b_m, [g.b_m[0] for g in single])
    table = Obstacles(
        np.tile(obs.center, (3, 1)), np.tile(a, (3, 1)), np.tile(b, (3, 1)), np.tile(obs.angle_rad, (3, 1))
    )
    grown = offset_containing(table, delta)
    assert grown.a_m.shape == (3, m)
    np.testing.assert_array_equal(grown.a_m[1], batch.a_m)


@settings(max_examples=60)
@given(
    radius=st.floats(0.05, 0.3),
    speed=st.floats(0.0, 6.0),
    heading=st.floats(-np.pi, np.pi),
    horizon=st.floats(0.0, 2.0),
)
def test_swept_ellipse_contains_the_disc_along_its_path(radius, speed, heading, horizon):
    c, v = np.array([0.5 - 1j]), np.array([speed * np.exp(1j * heading)])
    swept = swept_ellipse(c, radius, v, horizon)
    rim = radius * np.exp(1j * np.linspace(0, 2 * np.pi, 720, endpoint=False))
    for tau in np.linspace(0.0, 1.0, 41):
        disc = c[0] + v[0] * horizon * tau + rim
        assert ellipse_level(swept.to_local(disc[:, None])[:, 0], swept.a_m[0], swept.b_m[0]).max() <= 1.0 + 1e-12
    assert swept.center[0] == pytest.approx(c[0] + 0.5 * v[0] * horizon, abs=1e-12)
    if speed * horizon > 1e-6:
        assert abs(np.exp(1j * swept.angle_rad[0]) - np.exp(1j * heading)) < 1e-9  # along the velocity
        assert swept.a_m[0] > swept.b_m[0]


def test_swept_ellipse_at_rest_is_the_circle():
    c = np.array([1 + 1j, -2 + 0.5j, 0j])
    swept = swept_ellipse(c, np.array([0.09, 0.1, 0.2]), np.array([0j, 2 + 0j, 1e-12 + 0j]), np.array([1.0, 0.0, 1.0]))
    np.testing.assert_array_equal(swept.a_m[:2], [0.09, 0.1])  # exactly the circle at rest
    np.testing.assert_array_equal(swept.b_m[:2], [0.09, 0.1])
    np.testing.assert_array_equal(swept.center[:2], c[:2])
    # a sweep far below a micrometre: the circle grown by half the sweep, about its midpoint
    assert swept.a_m[2] == swept.b_m[2] == 0.2 + 0.5e-12
    assert swept.center[2] == c[2] + 0.5e-12


def test_swept_ellipse_is_the_offset_of_the_path_plate():
    c, v = np.array([0j, 1 + 1j]), np.array([3 + 0j, -1 + 2j])
    swept = swept_ellipse(c, 0.09, v, 0.5)
    path = plates(c, c + 0.5 * v)
    expected = offset_containing(path, 0.09)
    np.testing.assert_allclose(swept.a_m, expected.a_m, rtol=1e-12)
    np.testing.assert_allclose(swept.b_m, expected.b_m, rtol=1e-12)
    np.testing.assert_allclose(swept.angle_rad, np.angle(v))


@pytest.mark.parametrize(
    "offset,message",
    [(np.nan, "offset must be finite"), (np.inf, "offset must be finite"), (-0.01, "offset must be >= 0")],
)
def test_invalid_offsets_raise(offset, message):
    obs = circles(np.array([0j, 1j]), 0.1)
    with pytest.raises(ValueError, match=message):
        offset_containing(obs, offset)
    with pytest.raises(ValueError, match=message):
        offset_containing(obs, np.array([0.1, offset]))


def test_offset_of_the_wrong_shape_raises():
    with pytest.raises(ValueError, match="does not broadcast"):
        offset_containing(circles(np.array([0j, 1j]), 0.1), np.array([0.1, 0.2, 0.3]))


@pytest.mark.parametrize(
    "center,radius,velocity,horizon,message",
    [
        (complex(np.nan, 0), 0.1, 1j, 1.0, "center must be finite"),
        (0j, np.nan, 1j, 1.0, "radius must be finite"),
        (0j, 0.0, 1j, 1.0, "radius must be > 0"),
        (0j, -0.1, 1j, 1.0, "radius must be > 0"),
        (0j, 0.1, complex(np.inf, 0), 1.0, "velocity must be finite"),
        (0j, 0.1, 1j, np.nan, "horizon must be finite"),
        (0j, 0.1, 1j, -0.5, "horizon must be >= 0"),
    ],
)
def test_invalid_swept_inputs_raise(center, radius, velocity, horizon, message):
    with pytest.raises(ValueError, match=message):
        swept_ellipse(np.array([center]), radius, np.array([velocity]), horizon)


@settings(max_examples=40)
@given(a=st.floats(0.05, 2.0), ratio=st.floats(0.0, 0.99), delta=st.floats(0.01, 0.3), seed=st.integers(0, 2**32 - 1))
def test_cached_offsets_contain_the_true_offset_and_cost_at_most_the_quantum(a, ratio, delta, seed):
    rng = np.random.default_rng(seed)
    obs = ellipses(rng.normal(0, 3, 3) + 0j, a * np.array([1.0, 0.8, 0.6]), a * ratio * np.array([1.0, 0.8, 0.6]), 0.3)
    cache: dict = {}
    cached = offset_containing(obs, delta, cache)
    exact = offset_containing(obs, delta)
    # a rounder rounded shape may need less growth: both contain the offset, within the quantum
    assert np.allclose(cached.a_m, exact.a_m, rtol=0, atol=2 * CACHE_QUANTUM_M)
    assert np.allclose(cached.b_m, exact.b_m, rtol=0, atol=2 * CACHE_QUANTUM_M)
    for i in range(3):
        z = world(obs, i, offset_curve(obs.a_m[i], obs.b_m[i], delta, 2000))
        assert ellipse_level(local(cached, i, z), cached.a_m[i], cached.b_m[i]).max() <= 1.0 + 1e-12
    solved = len(cache)
    again = offset_containing(obs, delta, cache)  # a hit: the same shapes, nothing solved anew
    assert len(cache) == solved and np.array_equal(again.a_m, cached.a_m)
    assert np.array_equal(offset_containing(circles(np.array([1j]), a), delta, cache).a_m, [a + delta])

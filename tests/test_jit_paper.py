"""The compiled PAPER-mode step (jit_paper) against the numpy reference (planner.step)."""

from __future__ import annotations

import json
import math
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from team_planner.planning import jit_paper, planner, scenario
from team_planner.planning.flows import joukowsky_inverse
from team_planner.planning.generate import random_obstacles, random_points
from team_planner.planning.obstacles import EMPTY, Obstacles, circles, ellipses, plates
from team_planner.planning.planner import FlowParams, wrap_angle

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
TOL = 1e-9  # m in position; relative (where large) in the other outputs
R = 0.09


def assert_steps_match(ref: planner.Step, got: planner.Step, h_s: float) -> None:
    """Every Step field within TOL; headings and yaw rates compared modulo a turn (atan2's cut at pi)."""
    for f in fields(planner.Step):
        a, b = getattr(ref, f.name), getattr(got, f.name)
        assert a.shape == b.shape and a.dtype == b.dtype, f.name
    for name in ("z", "velocity_mps", "forward_speed_mps"):
        a, b = getattr(ref, name), getattr(got, name)
        assert np.all(np.abs(a - b) <= TOL * np.maximum(1.0, np.abs(a))), (name, a, b)
    assert np.all(np.abs(wrap_angle(ref.theta_rad - got.theta_rad)) <= TOL), (ref.theta_rad, got.theta_rad)
    yaw_gap = wrap_angle((ref.yaw_rate_radps - got.yaw_rate_radps) * h_s) / h_s
    assert np.all(np.abs(yaw_gap) <= TOL * np.maximum(1.0, np.abs(ref.yaw_rate_radps))), (ref.yaw_rate_radps, got)
    np.testing.assert_allclose(got.weights, ref.weights, rtol=TOL, atol=TOL, equal_nan=True)


def both_steps(z, theta, target, obstacles, params, active=None):
    ref = planner.step(z, theta, target, obstacles, params, active)
    got = jit_paper.step(z, theta, target, obstacles, params, active)
    assert_steps_match(ref, got, params.step_s)
    return ref, got


# ---------------------------------------------------------------- numpy's arithmetic, reproduced

SPECIAL = [0.0, -0.0, 1.0, -1.0, 2.5, -3.0, 1e-200, -1e-200, 1e200, 0.3]


def special_complex() -> np.ndarray:
    """Every pair of SPECIAL real/imaginary parts (signed zeros, axes, tiny and huge) plus random ones."""
    parts = np.array(SPECIAL)
    grid = np.array([complex(x, y) for x in parts for y in parts])
    grid.real, grid.imag = np.repeat(parts, parts.size), np.tile(parts, parts.size)  # keep -0.0 exactly
    rng = np.random.default_rng(5)
    random = rng.normal(size=300) * 10 ** rng.uniform(-6, 6, 300) + 1j * rng.normal(size=300) * 10 ** rng.uniform(
        -6, 6, 300
    )
    return np.concatenate([grid, random])


def same_bits_or_nan(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal values with equal signs of zero, nan where nan (a nan's sign is the hardware's)."""
    a, b = np.asarray(a), np.asarray(b)
    nan = np.isnan(a)
    return bool(
        np.array_equal(nan, np.isnan(b))
        and np.all(a[~nan] == b[~nan])
        and np.all(np.signbit(a[~nan]) == np.signbit(b[~nan]))
    )


def test_complex_division_is_numpys_bit_for_bit_and_never_raises():
    values = special_complex()
    x, y = np.repeat(values[::7], 20), np.tile(values[::20], values[::7].size)[: values[::7].size * 20]
    with np.errstate(all="ignore"):
        expected = x / y
    got = np.array([jit_paper._cdiv(complex(p), complex(q)) for p, q in zip(x, y, strict=True)])
    assert same_bits_or_nan(got.real, expected.real) and same_bits_or_nan(got.imag, expected.imag)
    assert np.isinf(jit_paper._cdiv(-1.0 + 0j, 0j).real)  # numba's own complex division would raise here


def test_complex_sqrt_takes_numpys_branch_and_signed_zeros():
    values = special_complex()
    values = values[np.abs(values) < 1e300]
    expected = np.sqrt(values)
    got = np.array([jit_paper._csqrt(complex(v)) for v in values])
    for part in ("real", "imag"):
        a, b = getattr(expected, part), getattr(got, part)
        assert np.all(np.signbit(a) == np.signbit(b)), part
        np.testing.assert_array_max_ulp(a, b, maxulp=2)
    assert jit_paper._csqrt(complex(-4.0, 0.0)) == 2j
    neg = jit_paper._csqrt(complex(-4.0, -0.0))
    assert neg.imag == -2.0 and neg.real == 0.0


def test_inverse_joukowsky_matches_flows_on_both_axes_and_cuts():
    values = special_complex()
    values = values[np.abs(values) < 1e100]
    for lam in (0.0, 0.2, 1.0):
        expected = joukowsky_inverse(values, lam)
        got = np.array([jit_paper._joukowsky_inverse(complex(v), lam) for v in values])
        np.testing.assert_allclose(got, expected, rtol=1e-14, atol=1e-300)
        exact_zero = (expected.real == 0) | (expected.imag == 0)
        assert np.all(np.signbit(got.real[exact_zero]) == np.signbit(expected.real[exact_zero]))


def test_abs_and_wrap_angle_match_numpy():
    values = np.concatenate([special_complex(), [complex(np.inf, np.nan), complex(np.nan, 1.0), complex(-np.inf, 0.0)]])
    expected = np.abs(values)
    got = np.array([jit_paper._cabs(complex(v)) for v in values])
    assert np.array_equal(np.isnan(expected), np.isnan(got))
    np.testing.assert_array_max_ulp(got[~np.isnan(got)], expected[~np.isnan(expected)], maxulp=2)
    angles = np.concatenate([np.linspace(-20, 20, 401), [np.pi, -np.pi, 0.0, -0.0, 2 * np.pi, 3 * np.pi]])
    got = np.array([jit_paper._wrap_angle(float(a)) for a in angles])
    assert same_bits_or_nan(got, wrap_angle(angles))


def test_sum_over_obstacles_is_numpys_pairwise_sum():
    rng = np.random.default_rng(3)
    for count in [*range(0, 140), 200, 257, 300, 513]:
        terms = rng.normal(size=count) * 10 ** rng.uniform(-8, 8, count) + 1j * rng.normal(size=count)
        expected = np.sum(terms[None, :], axis=-1)[0]
        got = jit_paper._pairwise_sum(terms, count, jit_paper._sum_stack())
        assert (got.real, got.imag) == (expected.real, expected.imag), count


# ---------------------------------------------------------------- the step against the reference

PARAMS = st.builds(
    FlowParams,
    Qe=st.sampled_from([-1.0, -2.5]),
    Qs_over_Qe=st.sampled_from([0.0, 0.15, 0.5]),
    d_m=st.sampled_from([0.03, 0.1]),
    V_mps=st.sampled_from([3.0, 1.0, None, 0.0]),
    rate_hz=st.sampled_from([128.0, 60.0]),
    weighting=st.sampled_from(planner.WEIGHTINGS),
    velocity_map=st.sampled_from(["eq6", "exact"]),
)
SNAPS = ("none", "on_target", "on_center", "on_axis", "on_outline", "near_target")


def random_set(rng, shape) -> Obstacles:
    """Circles, ellipses and plates (a third each), inflated by R or not, of any shape."""
    count = int(np.prod(shape))
    base = random_obstacles(rng, count)
    if rng.uniform() < 0.7:
        base = base.inflated(R)
    return Obstacles(*(np.reshape(getattr(base, f), shape) for f in ("center", "a_m", "b_m", "angle_rad")))


def snap(rng, kind, z, target, obstacles):
    """Put robot 0 on a special point: its target, an obstacle's centre, axis or outline."""
    z, target = z.copy(), target.copy()
    flat = lambda name: np.ravel(getattr(obstacles, name))  # noqa: E731
    if kind == "on_target":
        z[0] = target[0]
    elif kind == "near_target":  # the flow's condition number is ~|z| / |z - target|: 5e4 here
        z[0] = target[0] + 1e-4 * np.exp(1j * rng.uniform(-np.pi, np.pi))
    elif flat("center").size and kind != "none":
        k = int(rng.integers(flat("center").size))
        c, turn, a, b = flat("center")[k], flat("turn")[k], flat("a_m")[k], flat("b_m")[k]
        if kind == "on_center":
            z[0] = c
        elif kind == "on_axis":
            z[0] = c + turn * rng.uniform(-3, 3) * a
        else:
            t = rng.uniform(-np.pi, np.pi)
            z[0] = c + turn * complex(a * np.cos(t), b * np.sin(t))
    return z, target


@st.composite
def scenes(draw, max_obstacles: int = 64):
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    n = draw(st.integers(1, 4))
    m = draw(st.integers(0, max_obstacles))
    per_robot = draw(st.booleans())
    obstacles = random_set(rng, (n, m) if per_robot else (m,))
    mask = draw(st.sampled_from([None, "NM", "1M", "M"]))
    active = None
    if mask is not None and m:
        shape = {"NM": (n, m), "1M": (1, m), "M": (m,)}[mask]
        active = rng.uniform(size=shape) < 0.7
    z, target = random_points(rng, n), random_points(rng, n)
    if draw(st.booleans()):  # targets close by, where the flows turn sharply
        target = z + 0.5 * np.exp(1j * rng.uniform(-np.pi, np.pi, n))
    z, target = snap(rng, draw(st.sampled_from(SNAPS)), z, target, obstacles)
    theta = rng.uniform(-np.pi, np.pi, n)
    return z, theta, target, obstacles, active


@given(scene=scenes(), params=PARAMS)
def test_step_matches_the_numpy_reference(scene, params):
    both_steps(*scene[:4], params, scene[4])


@given(scene=scenes(max_obstacles=8), params=PARAMS)
def test_one_robot_given_as_scalars_matches(scene, params):
    z, theta, target, obstacles, _ = scene
    if obstacles.center.ndim == 2:
        obstacles = Obstacles(obstacles.center[0], obstacles.a_m[0], obstacles.b_m[0], obstacles.angle_rad[0])
    both_steps(complex(z[0]), float(theta[0]), complex(target[0]), obstacles, params)
    both_steps(np.complex128(z[0]), np.float64(theta[0]), np.complex128(target[0]), obstacles, params)


@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 11),
    m=st.integers(0, 40),
    per_robot=st.booleans(),
    params=PARAMS,
)
def test_team_step_matches_the_numpy_reference(seed, n, m, per_robot, params):
    rng = np.random.default_rng(seed)
    static = random_set(rng, (n, m) if per_robot else (m,))
    z = random_points(rng, n)
    if n > 1 and rng.uniform() < 0.3:  # two robots touching
        z[1] = z[0] + 2 * R * np.exp(1j * rng.uniform(-np.pi, np.pi))
    theta, target = rng.uniform(-np.pi, np.pi, n), random_points(rng, n)
    ref = planner.team_step(z, theta, target, static, R, params)
    got = jit_paper.team_step(z, theta, target, static, R, params)
    assert_steps_match(ref, got, params.step_s)


def test_team_step_equals_step_with_the_team_obstacles(rng):
    static = random_obstacles(rng, 12).inflated(R)
    z, theta, target = random_points(rng, 6), rng.uniform(-3, 3, 6), random_points(rng, 6)
    obstacles, active = planner.team_obstacles(z, static, R)
    team = jit_paper.team_step(z, theta, target, static, R, FlowParams())
    _, got = both_steps(z, theta, target, obstacles, FlowParams(), active)
    assert_steps_match(team, got, FlowParams().step_s)


# ---------------------------------------------------------------- the vectorized passes against the scalar ones


def flows_both_ways(packed, z, source, target, params, robots=None, active=None):
    """The flow table by the vectorized pass and by the scalar one, and the vector pass's flag."""
    robots = np.zeros(0, complex) if robots is None else robots
    m = packed.shape[1] + robots.size
    lanes = np.empty((jit_paper.LANE_ROWS, m))
    jit_paper._fill_lanes(lanes, packed, 0, np.ascontiguousarray(robots), 2 * R)
    act = np.ones(m, dtype=bool) if active is None else active
    qe, qs, code = (
        params.Qe / (2 * np.pi),
        params.Qs / (2 * np.pi),
        float(jit_paper.VELOCITY_MAP_CODES[params.velocity_map]),
    )
    vector, scalar = np.empty((jit_paper.FLOW_ROWS, m)), np.empty((jit_paper.FLOW_ROWS, m))
    special = jit_paper._flow_lanes(lanes, vector, act, complex(z), complex(source), complex(target), qe, qs, code)
    jit_paper._flow_scalar(lanes, scalar, complex(z), complex(source), complex(target), qe, qs, code)
    return vector, scalar, special


@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 40), params=PARAMS)
def test_vectorized_flows_are_the_scalar_path_bit_for_bit(seed, m, params):
    rng = np.random.default_rng(seed)
    packed = jit_paper.pack_obstacles(random_set(rng, (m,)))
    z, source, target = random_points(rng, 3)
    vector, scalar, special = flows_both_ways(packed, z, source, target, params, random_points(rng, 3))
    assert not special
    assert np.array_equal(vector.view(np.uint64), scalar.view(np.uint64))


def test_a_zero_coordinate_sends_the_robot_to_the_scalar_path():
    """On an obstacle's axis exactly (angle 0, same y) the local y is a signed zero: glibc's branch."""
    packed = jit_paper.pack_obstacles(ellipses(np.array([2.0 + 1j, -3.0 - 2j]), [0.5, 0.4], [0.2, 0.4], 0.0))
    params = FlowParams()
    vector, scalar, special = flows_both_ways(packed, 0.0 + 1j, -0.03 + 1j, 4.0 - 1j, params)
    assert special
    np.testing.assert_array_equal(vector[:, 1], scalar[:, 1])  # the other obstacle is unaffected
    _, _, special = flows_both_ways(packed, 0.0 + 1j, -0.03 + 1j, 4.0 - 1j, params, active=np.array([False, True]))
    assert not special  # an inactive obstacle's lane does not count
    obstacles = ellipses(np.array([2.0 + 1j, -3.0 - 2j]), [0.5, 0.4], [0.2, 0.4], 0.0)
    for theta in (0.0, -0.0, np.pi):
        both_steps(0.0 + 1j, theta, 4.0 - 1j, obstacles, params)
        both_steps(0.0 + 1j, theta, 4.0 + 1j, obstacles, FlowParams(weighting="confocal", velocity_map="exact"))


def test_vectorized_ellipse_feet_are_the_scalar_iteration_bit_for_bit():
    rng = np.random.default_rng(7)
    count = 37
    a = rng.uniform(0.1, 2.0, count)
    feet = np.zeros((12, count))
    feet[0], feet[1], feet[2], feet[3] = (
        rng.uniform(0, 5, count),
        rng.uniform(0, 5, count),
        a,
        a * rng.uniform(0.05, 0.99, count),
    )
    for far in (False, True):  # a point 1e150 m away squares out of range: everything is redone
        if far:
            feet[0, 5] = 1e150
        jit_paper._ellipse_feet(feet, count)
        expected = np.array([jit_paper._ellipse_foot(*feet[:4, k]) for k in range(count)]).T
        assert np.array_equal(feet[4:6].view(np.uint64), expected.view(np.uint64))


# ---------------------------------------------------------------- singular points


@pytest.mark.parametrize("V", [3.0, None])
@pytest.mark.parametrize("weighting", planner.WEIGHTINGS)
def test_singular_points_keep_the_heading_or_stand_still(V, weighting):
    """On the target, on an obstacle's centre, at a stagnation point: inf/nan/0 flow, no exception."""
    params = FlowParams(V_mps=V, weighting=weighting)
    theta = np.array([0.4, -2.0, 1.0, 3.0])
    target = np.array([1.0 + 1j, 2.0 + 0j, -1.0 + 0j, 4.0 + 4j])
    obstacles = Obstacles.concat(circles(np.array([-2.0 + 2j]), 0.3), ellipses(np.array([3.0 - 2j]), 0.5, 0.2, 0.4))
    plate = plates(np.array([-3.0 - 3j]), np.array([-2.0 - 2.5j]))
    cases = [
        (target, EMPTY, True),  # on the target, free space
        (target, obstacles, True),  # on the target next to obstacles
        (np.array([-2.0 + 2j, 3.0 - 2j, 0j, 0j]), Obstacles.concat(obstacles, plate), True),  # on centres
        # on a plate's centre: z_c = i lam, on the circle, a finite flow
        (np.array([-2.5 - 2.75j, 5.0 + 5j, 0j, 1j]), Obstacles.concat(obstacles, plate), False),
    ]
    for z, obs, any_singular in cases:
        _, got = both_steps(z, theta, target, obs, params)
        with np.errstate(all="ignore"):
            singular = ~np.isfinite(planner.flow_velocity(z, theta, target, obs, params)[0])
        assert singular.any() == any_singular
        assert np.all(np.isfinite(got.z)) and np.all(np.isfinite(got.velocity_mps))
        if V:
            np.testing.assert_allclose(got.velocity_mps[singular], V * np.exp(1j * theta[singular]), rtol=1e-15)
        else:
            assert np.all(got.velocity_mps[singular] == 0) and np.all(got.z[singular] == z[singular])
        np.testing.assert_allclose(got.theta_rad[singular], theta[singular], rtol=0, atol=1e-15)  # atan2(V e^(i theta))


@pytest.mark.parametrize("V", [3.0, None])
def test_exact_stagnation_point(V):
    """Sink at -1, source 0.25 m behind a robot at 0 heading away, Qs/Qe = 0.25: the flow is exactly 0."""
    params = FlowParams(Qe=-1.0, Qs_over_Qe=0.25, d_m=0.25, V_mps=V)
    with np.errstate(all="ignore"):
        assert planner.flow_velocity(np.array([0j]), np.array([0.0]), np.array([-1 + 0j]), EMPTY, params)[0][0] == 0
    _, got = both_steps(0j, 0.0, -1.0 + 0j, EMPTY, params)
    assert got.velocity_mps[0] == (3.0 if V else 0.0) and got.theta_rad[0] == 0.0
    active = np.zeros(2, dtype=bool)  # every obstacle inactive: the sum is 0 too
    both_steps(0.3j, 1.0, 2.0 + 0j, circles(np.array([1.0 + 0j, 3j]), 0.3), params, active)


# ---------------------------------------------------------------- the wrapper's semantics


def test_invalid_input_raises_the_references_errors():
    obstacles = circles(np.array([3j]), 0.3)
    for z, theta, target in [(complex(np.nan, 0), 0.0, 1 + 0j), (0j, np.inf, 1 + 0j), (0j, 0.0, complex(0, np.inf))]:
        with pytest.raises(ValueError) as ref:
            planner.step(z, theta, target, obstacles, FlowParams())
        with pytest.raises(ValueError) as got:
            jit_paper.step(z, theta, target, obstacles, FlowParams())
        assert str(got.value) == str(ref.value)
    for radius in (0.0, -0.1, np.nan):
        with pytest.raises(ValueError) as ref:
            planner.team_step(np.array([0j, 1j]), np.zeros(2), np.array([1 + 0j, 2j]), obstacles, radius, FlowParams())
        with pytest.raises(ValueError) as got:
            jit_paper.team_step(
                np.array([0j, 1j]), np.zeros(2), np.array([1 + 0j, 2j]), obstacles, radius, FlowParams()
            )
        assert str(got.value) == str(ref.value)
    two_rows = random_set(np.random.default_rng(1), (2, 3))
    with pytest.raises(ValueError):
        planner.step(np.zeros(3, complex), np.zeros(3), np.ones(3, complex), two_rows, FlowParams())
    with pytest.raises(ValueError):
        jit_paper.step(np.zeros(3, complex), np.zeros(3), np.ones(3, complex), two_rows, FlowParams())


def test_broadcast_and_odd_layouts_behave_as_the_reference(rng):
    obstacles = random_obstacles(rng, 5).inflated(R)
    both_steps(0.5 + 0.5j, np.array([0.0, 1.0, 2.0]), np.array([3 + 0j, 3j, -3 + 0j]), obstacles, FlowParams())
    z = random_points(rng, 8).reshape(2, 4)
    both_steps(z, np.zeros((2, 4)), np.ones((2, 4), complex), obstacles, FlowParams())
    strided = random_points(rng, 12)[::3]
    both_steps(strided, np.arange(4.0), strided[::-1] + 1, obstacles, FlowParams())
    both_steps(0j, 0, 1, circles(1.0 + 1j, 0.3), FlowParams())  # integer pose, a scalar obstacle
    both_steps(0j, 0.0, 1 + 0j, obstacles, FlowParams(), active=np.ones((1, 1), bool))


def test_an_obstacle_set_is_packed_once_and_repacked_when_it_changes(rng):
    first, second = random_obstacles(rng, 4), random_obstacles(rng, 4)
    assert jit_paper.pack_obstacles(first) is jit_paper.pack_obstacles(first)
    packed = jit_paper.pack_obstacles(second)
    assert packed.shape == (1, 4, jit_paper.PACK_WIDTH) and packed.flags.c_contiguous
    np.testing.assert_array_equal(packed[0, :, 0] + 1j * packed[0, :, 1], second.center)
    np.testing.assert_array_equal(packed[0, :, 7], second.lam_m)


def test_warm_up_compiles_the_kernels():
    jit_paper.warm_up()
    assert jit_paper.paper_step_kernel.signatures


# ---------------------------------------------------------------- the paper's scenarios, integrated

EXAMPLE_NAMES = sorted(p.stem for p in EXAMPLES.glob("*.json"))
STEPS = 400


@pytest.mark.parametrize("name", EXAMPLE_NAMES)
def test_example_trajectories_match(name, monkeypatch):
    """STEPS steps of scenario.run with the compiled step in place of the reference's."""
    loaded = scenario.parse_scenario(json.loads((EXAMPLES / f"{name}.json").read_text()))
    loaded = replace(loaded, max_time_s=STEPS * loaded.params.step_s)
    obstacles = loaded.planning_obstacles()
    ref = scenario.run(loaded, obstacles)
    monkeypatch.setattr(scenario, "step", jit_paper.step)
    got = scenario.run(loaded, obstacles)
    assert got.reached == ref.reached and np.array_equal(got.target_index, ref.target_index)
    assert len(got.z) == len(ref.z) > min(STEPS, 100)
    assert np.max(np.abs(got.z - ref.z)) <= TOL
    assert np.max(np.abs(wrap_angle(got.theta_rad - ref.theta_rad))) <= TOL
    assert np.max(np.abs(got.velocity_mps - ref.velocity_mps)) <= TOL * max(1.0, np.max(np.abs(ref.velocity_mps)))
    h = loaded.params.step_s
    assert np.max(np.abs(wrap_angle((got.yaw_rate_radps - ref.yaw_rate_radps) * h) / h)) <= TOL * math.pi / h


def test_a_robot_on_the_centre_of_its_only_circle_weighs_it_fully():
    """Found by hypothesis 6.175 in CI: one obstacle, the robot exactly on its centre (a nan
    confocal distance). numpy's eq. 15 has no other factor there, so the weight is 1."""
    circle = Obstacles(np.array([4.71032125 - 3.43663539j]), 0.19484835, 0.19484835, -2.32619888)
    params = FlowParams(Qs_over_Qe=0.0, weighting="confocal")
    z = complex(circle.center[0])
    both_steps(z, -1.41177635, 0.12984625 + 1.3678808j, circle, params)

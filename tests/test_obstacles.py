"""The obstacle model: validation, builders, SSL presets and the boundary distance."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from team_planner.planning.obstacles import (
    DIVISION_A,
    DIVISION_B,
    Obstacles,
    as_complex,
    circles,
    defense_area,
    ellipses,
    field_boundary,
    plates,
    signed_distance,
)


@pytest.mark.parametrize(
    "a,b,angle,message",
    [
        (-1.0, 0.0, 0.0, "semi-axis a must be > 0, got -1.0"),
        (1.0, -0.1, 0.0, "semi-axis b must be >= 0"),
        (0.0, 0.0, 0.0, "semi-axis a must be > 0"),
        (0.3, 0.5, 0.0, "a >= b"),
        (np.nan, 0.1, 0.0, "semi-axis a must be finite"),
        (1.0, np.inf, 0.0, "semi-axis b must be finite"),
        (1.0, 0.5, np.nan, "angle must be finite"),
    ],
)
def test_invalid_shapes_raise_clear_errors(a, b, angle, message):
    with pytest.raises(ValueError, match=message):
        ellipses(np.array([0j]), a, b, angle)


def test_invalid_centre_and_points():
    with pytest.raises(ValueError, match="center must be finite"):
        circles(np.array([complex(np.nan, 0)]), 0.1)
    with pytest.raises(ValueError, match="last axis of length 2"):
        as_complex(np.zeros((3, 3)))
    np.testing.assert_array_equal(as_complex([[1.0, 2.0], [3.0, -4.0]]), [1 + 2j, 3 - 4j])


def test_shapes_radius_and_lambda():
    obs = Obstacles.concat(circles(np.array([0j]), 0.5), ellipses(np.array([1j]), 0.5, 0.3), plates(0j, 2 + 0j))
    r, lam = obs.r_m, obs.lam_m
    np.testing.assert_allclose(r, [0.5, 0.4, 0.5])
    np.testing.assert_allclose(lam, [0.0, 0.2, 0.5])  # plate: lam = r, half-length 4r/2
    np.testing.assert_allclose(r + lam**2 / r, obs.a_m)  # paper eq. 5
    np.testing.assert_allclose(r - lam**2 / r, obs.b_m, atol=1e-15)


def test_plate_from_segment():
    p = plates(np.array([1 + 1j]), np.array([1 + 3j]))
    assert p.center[0] == 1 + 2j and p.a_m[0] == 1.0 and p.b_m[0] == 0.0
    assert p.angle_rad[0] == pytest.approx(np.pi / 2)


def test_inflation_grows_both_axes_and_rejects_negative():
    e = ellipses(np.array([0j]), 0.5, 0.0, 0.2).inflated(0.09)
    assert (e.a_m[0], e.b_m[0]) == pytest.approx((0.59, 0.09))
    with pytest.raises(ValueError, match="inflation"):
        e.inflated(-0.1)


def test_field_boundary_is_shrunk_by_robot_radius():
    plates_ = field_boundary(12.0, 9.0, 0.09)
    ends = np.concatenate(
        [
            plates_.center + plates_.a_m * np.exp(1j * plates_.angle_rad),
            plates_.center - plates_.a_m * np.exp(1j * plates_.angle_rad),
        ]
    )
    corners = {complex(round(e.real, 9), round(e.imag, 9)) for e in ends}
    assert corners == {sx * 5.91 + 1j * sy * 4.41 for sx in (-1, 1) for sy in (-1, 1)}
    assert np.all(plates_.b_m == 0)
    with pytest.raises(ValueError, match="no room"):
        field_boundary(0.1, 9.0, 0.09)


def test_defense_area_plates_grown_by_robot_radius():
    area = defense_area(6 + 0j, 1.8, 3.6, 0.09)
    assert len(area) == 3 and np.all(area.b_m == 0)
    ends = area.center[:, None] + np.array([-1, 1]) * area.a_m[:, None] * np.exp(1j * area.angle_rad)[:, None]
    xs, ys = ends.real.round(9), ends.imag.round(9)
    assert xs.min() == pytest.approx(6 - 1.89) and xs.max() == pytest.approx(6.0)
    assert ys.min() == pytest.approx(-1.89) and ys.max() == pytest.approx(1.89)
    left = defense_area(-6 + 0j, 1.8, 3.6, 0.09)
    assert left.center.real.max() == pytest.approx(-6 + 1.89)  # the front plate faces x = 0
    with pytest.raises(ValueError, match="goal line"):
        defense_area(0j, 1.0, 2.0, 0.09)


def test_division_presets():
    assert (DIVISION_A.field_length_m, DIVISION_A.field_width_m) == (12.0, 9.0)
    assert (DIVISION_A.defense_width_m, DIVISION_A.defense_depth_m) == (3.6, 1.8)
    assert (DIVISION_B.field_length_m, DIVISION_B.field_width_m) == (9.0, 6.0)
    assert (DIVISION_B.defense_width_m, DIVISION_B.defense_depth_m) == (2.0, 1.0)
    areas = DIVISION_B.defense_areas(0.09)
    assert len(areas) == 6 and np.all(np.abs(areas.center.real) <= 4.5)
    assert len(DIVISION_B.boundary(0.09)) == 4


def brute_distance(z, a, b, angle, center, n=200_001):
    t = np.linspace(0, 2 * np.pi, n)
    outline = center + np.exp(1j * angle) * (a * np.cos(t) + 1j * b * np.sin(t))
    return np.abs(outline - z).min()


@given(
    a=st.floats(0.1, 6),
    ratio=st.floats(0, 1),
    angle=st.floats(-np.pi, np.pi),
    x=st.floats(-8, 8),
    y=st.floats(-8, 8),
)
def test_signed_distance_matches_dense_sampling(a, ratio, angle, x, y):
    b = 0.0 if ratio < 0.05 else max(a * ratio, 0.09)
    a = max(a, b)
    obs = ellipses(np.array([0.3 - 0.2j]), a, b, angle)
    z = complex(x, y)
    d = signed_distance(z, obs)[0]
    expected = brute_distance(z, a, b, angle, 0.3 - 0.2j)
    assert abs(abs(d) - expected) < 1e-6 * a + 1e-9  # sampling resolution ~3e-5 a, squared
    local = obs.to_local(z)[0]
    inside = b > 0 and (local.real / a) ** 2 + (local.imag / b) ** 2 < 1
    assert (d < 0) == inside


def test_signed_distance_of_circles_and_plates_is_closed_form():
    z = np.array([0j, 2 + 0j, 0.5j, 3 + 4j])
    np.testing.assert_allclose(signed_distance(z[:, None], circles(np.array([0j]), 1.0))[:, 0], [-1, 1, -0.5, 4])
    seg = plates(np.array([-1 + 0j]), np.array([1 + 0j]))
    np.testing.assert_allclose(signed_distance(z[:, None], seg)[:, 0], [0, 1, 0.5, np.hypot(2, 4)])

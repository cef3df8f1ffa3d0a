"""Elementary flows: circle theorem, Joukowsky map and its inverse, velocity maps."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from team_planner.planning.flows import (
    ellipse_radius_lambda,
    joukowsky,
    joukowsky_derivative,
    joukowsky_inverse,
    point_dwdz,
    point_potential,
    velocity_eq6,
    velocity_exact,
)
from team_planner.planning.obstacles import ellipses
from team_planner.planning.planner import FlowParams, obstacle_velocities

coord = st.floats(-5, 5)


def spread_mod(psi, q):
    """Largest deviation of psi from its first value, modulo q (the log's branch), relative to |q|."""
    dev = np.angle(np.exp(2j * np.pi * (psi - psi[0]) / q)) / (2 * np.pi)
    return np.abs(dev).max()


def ellipse_psi(z_e, at_e, q, a, b):
    """Streamfunction of a source/sink next to the ellipse (a, b) centred at 0, via the C plane."""
    r, lam = ellipse_radius_lambda(a, b)
    return point_potential(joukowsky_inverse(z_e, lam), joukowsky_inverse(at_e, lam), q, 0j, r).imag


@given(
    bx=coord,
    by=coord,
    r=st.floats(0.05, 2),
    q=st.floats(-3, 3).filter(lambda v: abs(v) > 1e-3),
    dist=st.floats(1.01, 20),
    phi=st.floats(-np.pi, np.pi),
)
def test_streamfunction_constant_on_circle(bx, by, r, q, dist, phi):
    b = complex(bx, by)
    c = b + dist * r * np.exp(1j * phi)  # anywhere outside
    boundary = b + r * np.exp(1j * np.linspace(0, 2 * np.pi, 721))
    assert spread_mod(point_potential(boundary, c, q, b, r).imag, q) < 1e-9


def test_printed_eq9_without_conjugates_crosses_the_circle():
    """ERRATA 1: dropping the conjugates leaves psi non-constant on the boundary when b - c is not real."""
    b, c, r, q = 0.3 + 0.2j, 1.5 + 1.0j, 0.5, -1.0
    boundary = b + r * np.exp(1j * np.linspace(0, 2 * np.pi, 721))
    printed = q / (2 * np.pi) * (np.log(boundary - c) + np.log(r**2 / (boundary - b) + b - c))
    assert spread_mod(printed.imag, q) > 1e-3
    assert spread_mod(point_potential(boundary, c, q, b, r).imag, q) < 1e-12


@given(
    a=st.floats(0.1, 3),
    ratio=st.one_of(st.just(0.0), st.floats(0.01, 1)),  # thinner ellipses lose digits at their tips
    q=st.floats(-3, 3).filter(lambda v: abs(v) > 1e-3),
    dist=st.floats(1.05, 10),
    phi=st.floats(-np.pi, np.pi),
)
def test_streamfunction_constant_on_ellipse(a, ratio, q, dist, phi):
    b = a * ratio
    at = dist * (a * np.cos(phi) + 1j * max(b, 0.05 * a) * np.sin(phi)) * 1.02
    t = np.linspace(0, 2 * np.pi, 721)
    if b == 0:  # both faces of the plate, just off the cut, away from the tips
        t = t[np.abs(np.sin(t)) > 0.05]
    boundary = a * np.cos(t) + 1j * b * np.sin(t)
    if b == 0:
        boundary = boundary + 1j * np.sign(np.sin(t)) * 1e-13
    assert spread_mod(ellipse_psi(boundary, at, q, a, b), q) < 1e-9


def boundary_normals(a, b, angle, center, t):
    """World boundary points and outward unit normals of the ellipse at parameters t."""
    turn = np.exp(1j * angle)
    points = center + turn * (a * np.cos(t) + 1j * b * np.sin(t))
    normals = turn * (b * np.cos(t) + 1j * a * np.sin(t))
    return points, normals / np.abs(normals)


@pytest.mark.parametrize("velocity_map", ["eq6", "exact"])
@pytest.mark.parametrize("a,b", [(0.5, 0.5), (0.8, 0.3), (1.0, 0.02)])
def test_velocity_tangent_on_boundary(velocity_map, a, b):
    params = FlowParams(velocity_map=velocity_map)
    obstacle = ellipses(0.4 - 0.3j, a, b, 0.7)
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False) + 0.01
    z, normal = boundary_normals(a, b, 0.7, 0.4 - 0.3j, t)
    source = np.full_like(z, 2.5 + 1.7j)
    target = np.full_like(z, -3.0 + 0.4j)
    vel = obstacle_velocities(z, source, target, obstacle, params)[:, 0]
    normal_part = np.abs((vel * np.conj(normal)).real)
    assert np.all(np.isfinite(vel))
    assert np.all(normal_part <= 1e-9 * np.abs(vel) + 1e-12)


def test_lambda_zero_reproduces_circle(rng):
    z = rng.uniform(-4, 4, 200) + 1j * rng.uniform(-4, 4, 200)
    z = z[np.abs(z - 0.2) > 0.6]
    params = FlowParams()
    source, target = np.full_like(z, 1.3 + 2.0j), np.full_like(z, -2.2 - 1.5j)
    as_ellipse = obstacle_velocities(z, source, target, ellipses(0.2 + 0j, 0.5, 0.5, 1.1), params)[:, 0]
    direct = np.conj(
        point_dwdz(z - 0.2, target - 0.2, params.Qe, 0.5) + point_dwdz(z - 0.2, source - 0.2, params.Qs, 0.5)
    )
    np.testing.assert_allclose(as_ellipse, direct, rtol=1e-12, atol=1e-14)
    nearly = obstacle_velocities(z, source, target, ellipses(0.2 + 0j, 0.5, 0.5 * (1 - 1e-9), 1.1), params)[:, 0]
    np.testing.assert_allclose(nearly, direct, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("velocity_map", ["eq6", "exact"])
def test_plate_velocities_finite_away_from_tips(velocity_map):
    params = FlowParams(velocity_map=velocity_map)
    plate = ellipses(0j, 1.0, 0.0, 0.3)
    x = np.linspace(-0.99, 0.99, 199)
    local = np.concatenate([x + 1e-12j, x - 1e-12j, x + 0.01j, 1.01 + 0.3 * x * 1j, -1.01 + 0.3 * x * 1j])
    z = local * np.exp(0.3j)
    vel = obstacle_velocities(z, np.full_like(z, 2 + 2j), np.full_like(z, -3 - 1j), plate, params)[:, 0]
    assert np.all(np.isfinite(vel))
    on_faces = vel[: 2 * len(x)] * np.exp(-0.3j)
    assert np.all(np.abs(on_faces.imag) <= 1e-6 * np.abs(on_faces) + 1e-12)  # along the plate


def exterior_grid(a, b, n=241):
    """A dense grid over [-3a, 3a]^2 holding both axes, the foci and their neighbourhood."""
    _, lam = ellipse_radius_lambda(a, b)
    foci = 2 * lam
    xs = np.unique(
        np.concatenate([np.linspace(-3 * a, 3 * a, n), [0.0, foci, -foci], foci + np.linspace(-1e-3, 1e-3, 9)])
    )
    ys = np.unique(np.concatenate([np.linspace(-3 * a, 3 * a, n), [0.0, 1e-12, -1e-12], np.linspace(-1e-3, 1e-3, 9)]))
    z = (xs[:, None] + 1j * ys[None, :]).ravel()
    return z


@pytest.mark.parametrize("a,b", [(1.0, 1.0), (1.0, 0.6), (1.0, 0.1), (1.0, 0.0), (0.3, 0.01)])
def test_inverse_joukowsky_roundtrip_and_branch(a, b):
    r, lam = ellipse_radius_lambda(a, b)
    z = exterior_grid(a, b)
    zc = joukowsky_inverse(z, lam)
    ok = np.abs(zc) > 1e-9  # J is singular at 0 (only reached by z = 0 for a circle)
    np.testing.assert_allclose(joukowsky(zc[ok], lam), z[ok], rtol=0, atol=1e-12 * a)
    outside = (z.real / a) ** 2 + (z.imag / max(b, 1e-300)) ** 2 >= 1 if b > 0 else np.ones(z.shape, bool)
    assert np.all(np.abs(zc[outside]) >= r * (1 - 1e-12))
    assert np.all(np.abs(zc) >= lam * (1 - 1e-12))


@pytest.mark.parametrize("a,b", [(1.0, 0.6), (1.0, 0.0), (2.0, 0.1)])
@pytest.mark.parametrize("scale", [1.0001, 1.1, 3.0])
def test_inverse_joukowsky_continuous_along_loops(a, b, scale):
    _, lam = ellipse_radius_lambda(a, b)
    t = np.linspace(0, 2 * np.pi, 200_001)
    minor = b + (scale - 1) * a + (0.01 if b == 0 else 0.0)  # a loop just outside the shape
    loop = scale * a * np.cos(t) + 1j * minor * np.sin(t)
    zc = joukowsky_inverse(loop, lam)
    assert np.abs(np.diff(zc)).max() < 1e-3 * a
    assert abs(zc[-1] - zc[0]) < 1e-9


def test_fixed_plus_root_of_eq7_is_wrong_on_half_the_plane():
    """ERRATA 2: the principal sqrt(z^2 - 4 lam^2) picks the inner root left of the imaginary axis."""
    a, b = 1.0, 0.5
    r, lam = ellipse_radius_lambda(a, b)
    z = -2.0 + 0.5j
    naive = z / 2 + np.sqrt(z * z - 4 * lam**2) / 2
    assert abs(naive) < r
    assert abs(joukowsky_inverse(z, lam)) >= r


def numerical_dwdz(w, z, q, h=1e-6):
    """Central difference of w along x, with the log's branch jump (q) removed."""
    diff = w(z + h) - w(z - h)
    jump = np.round(diff.imag / q)
    return (diff - 1j * q * jump) / (2 * h)


def test_dwdz_matches_numerical_derivative(rng):
    z = rng.uniform(-3, 3, 400) + 1j * rng.uniform(-3, 3, 400)
    c, q, r = 1.7 - 0.9j, -1.3, 0.6
    z = z[(np.abs(z) > r + 0.05) & (np.abs(z - c) > 0.05) & (np.abs(z - r**2 / np.conj(c)) > 0.05)]
    numeric = numerical_dwdz(lambda p: point_potential(p, c, q, 0j, r), z, q)
    np.testing.assert_allclose(point_dwdz(z, c, q, r), numeric, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("a,b", [(1.0, 0.4), (1.0, 0.0)])
def test_exact_velocity_map_is_the_conformal_derivative(rng, a, b):
    """conj(dw/dz_e) of w_c(J^-1(z_e)) equals velocity_exact; eq. 6 differs by |J'|^2 > 0."""
    r, lam = ellipse_radius_lambda(a, b)
    z = rng.uniform(-3, 3, 400) + 1j * rng.uniform(-3, 3, 400)
    z = z[(z.real / a) ** 2 + (z.imag / (b + 0.1)) ** 2 > 1.2]
    at, q = 2.2 + 1.1j, -1.0
    zc, cc = joukowsky_inverse(z, lam), joukowsky_inverse(at, lam)
    vel_c = np.conj(point_dwdz(zc, cc, q, r))
    numeric = np.conj(numerical_dwdz(lambda p: point_potential(joukowsky_inverse(p, lam), cc, q, 0j, r), z, q))
    keep = np.abs(z - at) > 0.1
    np.testing.assert_allclose(velocity_exact(vel_c, zc, lam)[keep], numeric[keep], rtol=1e-5, atol=1e-8)
    ratio = velocity_eq6(vel_c, zc, lam) / velocity_exact(vel_c, zc, lam)
    np.testing.assert_allclose(ratio, np.abs(joukowsky_derivative(zc, lam)) ** 2, rtol=1e-12)

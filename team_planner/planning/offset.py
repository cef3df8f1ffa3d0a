"""Ellipses that contain the true offset of an obstacle, and swept discs of moving obstacles.

The planner only knows ellipses, but a robot of radius ``R`` must keep ``R`` from the *physical*
obstacle: the region ``{z : dist(z, obstacle) <= R}``. Growing both semi-axes by ``R``
(:meth:`Obstacles.inflated`) is not that region (ERRATA 10): the offset curve bulges outside the
``(a + R, b + R)`` ellipse between the vertices, and for a plate that ellipse misses the end caps.

:func:`offset_containing` returns, per obstacle, the ellipse ``(a + g, b + g)``, ``g = s * R``,
with (to within the small over-estimate measured below) the smallest ``s >= 1`` whose interior
contains the offset region. Growing both axes by the
same amount makes the extra clearance at the two vertices equal, ``g - R``: it minimises the larger
of the two, the clearance a robot gives away there.

Method (vectorised over obstacles, a fixed number of steps):

1. The offset region is convex, with support function ``H(theta) = sqrt(a^2 cos^2 + b^2 sin^2) + R``
   (plates included: ``b = 0``). Its support lines at the normal angles ``theta_i = i pi / (2K)``,
   ``i = 0..K``, ``K = 64`` (both axes included), bound a circumscribed polygon; by symmetry the
   first quadrant suffices. The polygon's vertices (where neighbouring support lines meet) come
   from a half-angle formula without cancellation.
2. An ellipse containing every vertex contains the polygon (both are convex) and hence the offset
   region: unlike points sampled on the offset curve, the vertices cannot under-estimate ``g``, so
   containment is exact, not statistical. A bisection on ``g`` per obstacle (18 steps over a
   bracket narrower than ``0.42 (a + R)``, returning its containing end) finds the smallest such
   ``g`` to ``1.6e-6 (a + R)``; a margin of ``1e-9 g + 1e-12 a`` covers rounding.
3. Circles (``a == b``) are exact, ``g = R``; a zero offset returns the shape unchanged.

Measured against the exact minimum growth (bisection over 200 000 points of the true offset
curve, 600 random shapes with semi-axes 0.05-6 m and offsets 5 mm-1 m), the result over-estimates
``g`` by at most 0.023 mm for plates with ``R <= 0.2 m`` (0.08 mm up to 1 m), 0.42 mm for ellipses
with ``R >= 1 cm`` (1.0 mm for a 5.8 m x 0.38 m ellipse and ``R = 5 mm``); circles are exact.

Tightness for plates with ``R`` = 0.09-0.2 m (first value for 0.09 m): the area ratio is the
ellipse's area over the offset region's ``4 a R + pi R^2``; the gap, the largest distance from the
ellipse to the offset curve (the clearance given away), is ``g - R``, reached at both vertices:

=============  =========  ==========  ===========  =====================================
half-length a  s = g / R  area ratio  gap g - R    naive ``(a + R, R)``: closest approach
=============  =========  ==========  ===========  =====================================
0.2 m          1.35-1.19  1.26-1.15   3.2-3.8 cm   6.2-16.3 cm (instead of 9-20 cm)
0.5 m          1.64-1.38  1.46-1.28   5.8-7.6 cm   4.6-13.3 cm
1 m            1.96-1.60  1.69-1.43   8.6-12 cm    3.5-10.7 cm
2 m            2.38-1.90  2.00-1.65   12-18 cm     2.6-8.2 cm
6 m            3.32-2.60  2.71-2.16   21-32 cm     1.5-5.0 cm
=============  =========  ==========  ===========  =====================================

A different growth per axis buys area, not clearance: the minimum-*area* containing ellipse has
area ratio 1.47 (1 m plate, ``R = 0.09 m``) to 1.55 (6 m) but reaches 0.34 m (1 m) to 2.4 m (6 m)
past each tip, where a robot needs to pass.

Cost: ~0.7 ms of CPU for 32 obstacles (0.17 ms for the vertices, 0.03 ms per bisection step, on a
shared 2-core machine); :func:`offset_containing` adds the construction of the result.

:func:`swept_ellipse` models a moving opponent (the paper's future work): the disc swept along its
motion over a horizon is a stadium, a plate along the path offset by the radius.
"""

from __future__ import annotations

import math

import numpy as np

from team_planner.planning import jit
from team_planner.planning.obstacles import Obstacles

_NORMALS = 64  # support lines per quadrant, at uniform normal angles
_BISECTIONS = 18  # on the growth: the bracket (< 0.42 (a + offset) wide) ends below 1.6e-6 (a + offset)
_SAFETY = 1e-9  # relative margin on the growth, against rounding (plus 1e-12 a)
_SQRT2 = math.sqrt(2.0)
_STILL_M = 1e-9  # m: a swept segment shorter than twice this is a circle
_FLOOR = 1e-9  # smallest offset used, relative to a (m/m); below the bisection's resolution


def offset_containing(obstacles: Obstacles, offset_m, cache: dict | None = None) -> Obstacles:
    """An ellipse per obstacle, same centre and angle, containing every point within ``offset_m``.

    ``offset_m`` (m, finite, >= 0) is a scalar or broadcasts with the obstacles' shape S. The
    result has semi-axes ``(a + g, b + g)``, ``g = s * offset_m`` with ``s >= 1`` the smallest
    growth factor that contains the offset region of the physical shape (module docstring);
    circles come out exact, ``g = offset_m``. Shape S, like the input.

    ``cache``: a dict the caller keeps between calls (an agent, frame after frame). Non-circles
    are then first rounded up to whole :data:`CACHE_QUANTUM_M` in ``a`` and ``b``, a larger shape
    whose containing ellipse also contains this one's offset, so each rounded shape is solved once;
    the result is at most that quantum larger.
    """
    a, b = obstacles.a_m, obstacles.b_m
    delta = _offsets(offset_m, a.shape)
    if cache is not None:
        a, b, grow = _cached_growth_m(a, b, delta, cache)
    else:
        grow = _growth_m(a, b, delta)
    # a + g >= b + g >= 0 hold by construction; centre, angle and turn are the input's
    return Obstacles._trusted(obstacles.center, a + grow, b + grow, obstacles.angle_rad, turn=obstacles.turn)


CACHE_QUANTUM_M = 1e-3


def _cached_growth_m(a, b, delta, cache: dict):
    """Rounded-up semi-axes of the non-circles and the growth of every shape, from ``cache``."""
    odd = a != b
    if not odd.any():
        return a, b, delta.copy()
    qa, qb = np.ceil(a[odd] / CACHE_QUANTUM_M), np.ceil(b[odd] / CACHE_QUANTUM_M)
    keys = list(zip(qa.tolist(), qb.tolist(), delta[odd].tolist(), strict=True))
    missing = [k for k in dict.fromkeys(keys) if k not in cache]
    if missing:
        ka, kb, kd = (np.array(v) for v in zip(*missing, strict=True))
        solved = _growth_m(ka * CACHE_QUANTUM_M, kb * CACHE_QUANTUM_M, kd)
        cache.update(zip(missing, solved.tolist(), strict=True))
    a, b, grow = a.copy(), b.copy(), delta.copy()
    a[odd], b[odd] = qa * CACHE_QUANTUM_M, qb * CACHE_QUANTUM_M
    grow[odd] = [cache[k] for k in keys]
    return a, b, grow


def swept_rows(center, radius_m, velocity_mps, horizon_s, cache: dict | None = None) -> tuple[np.ndarray, ...]:
    """A bounding ellipse of a moving disc: its sweep from now to ``horizon_s`` seconds ahead.

    An opponent of radius ``radius_m`` (m, > 0) at ``center`` (complex, m) moving at
    ``velocity_mps`` (complex, m/s) covers the stadium around the segment ``center ->
    center + velocity_mps * horizon_s`` (``horizon_s`` s, >= 0). The result is the plate along that
    segment passed through :func:`offset_containing`, so it contains the stadium; it is centred at
    the segment's midpoint with its major axis along the velocity. A segment shorter than 2e-9 m
    gives a circle of radius ``radius_m`` plus half its length (exactly ``radius_m`` at rest).
    Arguments broadcast to one shape S (``(M,)``). ``cache`` as in :func:`offset_containing`.
    Returns the ellipses' ``(center, a_m, b_m, angle_rad)``, each S (a caller making rows of
    them skips :class:`Obstacles`' derived values; :func:`swept_ellipse` builds one).
    """
    c, r, v, h = np.broadcast_arrays(
        np.atleast_1d(np.asarray(center, dtype=complex)),
        np.asarray(radius_m, dtype=float),
        np.asarray(velocity_mps, dtype=complex),
        np.asarray(horizon_s, dtype=float),
    )
    for name, value in (("center", c), ("radius", r), ("velocity", v), ("horizon", h)):
        if not np.isfinite(value).all():
            raise ValueError(f"swept obstacle {name} must be finite, got {value[~np.isfinite(value)].ravel()[0]!r}")
    if (r <= 0).any():
        raise ValueError(f"swept obstacle radius must be > 0, got {r[r <= 0].ravel()[0]!r}")
    if (h < 0).any():
        raise ValueError(f"prediction horizon must be >= 0, got {h[h < 0].ravel()[0]!r}")
    path = v * h
    half = 0.5 * np.abs(path)
    still = half < _STILL_M
    plate_half = np.where(still, r, half)  # a harmless stand-in for the still ones, replaced below
    if cache is None:
        grow = _growth_m(plate_half, np.zeros_like(r), r)
    else:
        plate_half, _, grow = _cached_growth_m(plate_half, np.zeros_like(r), r, cache)
    return (
        c + 0.5 * path,
        np.where(still, r + half, plate_half + grow),
        np.where(still, r + half, grow),
        np.where(still, 0.0, np.angle(path)),
    )


def swept_ellipse(center, radius_m, velocity_mps, horizon_s, cache: dict | None = None) -> Obstacles:
    """:func:`swept_rows` as :class:`Obstacles`."""
    return Obstacles(*swept_rows(center, radius_m, velocity_mps, horizon_s, cache))


def growth_factor(a_m, b_m, offset_m):
    """The factor ``s = g / offset >= 1`` of :func:`offset_containing` (1 for circles), for offsets > 0."""
    a, b, delta = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (a_m, b_m, offset_m)))
    return _growth_m(a, b, delta) / delta


def _growth_m(a, b, delta):
    """The growth ``g`` of both semi-axes, m: exactly ``delta`` for circles, 0 for no offset."""
    a, b, delta = np.broadcast_arrays(a, b, delta)
    shape = a.shape
    a, b, delta = a.ravel(), b.ravel(), delta.ravel()
    grow = delta.copy()  # circles grow by exactly the offset; only the others need the polygon
    odd = a != b
    if odd.any():
        grow[odd] = _compiled_growth_m(a[odd], b[odd], delta[odd])
    return grow.reshape(shape)


def _angle_tables():
    """The normals' and mid-angles' tables of :func:`_polygon_vertices`, computed as it does."""
    theta = np.linspace(0.0, 0.5 * math.pi, _NORMALS + 1)
    cos2, sin2 = np.cos(theta) ** 2, np.sin(theta) ** 2
    cos2[-1], sin2[-1] = 0.0, 1.0
    half = 0.5 * theta[1]
    mid = theta[:-1] + half
    return cos2, sin2, 0.5 / math.cos(half), -math.cos(half), np.sin(2.0 * mid), np.cos(mid), np.sin(mid)


_TABLES = _angle_tables()
GROWTH_ARGS = (_FLOOR, *_TABLES, _BISECTIONS, _SAFETY)  # what jit.ellipse_growth_m takes after a, b, delta


def _compiled_growth_m(a, b, delta):
    """:func:`_ellipse_growth_m` in :func:`jit.ellipse_growth_m` (the same arithmetic, compiled)."""
    a, b, delta = (np.ascontiguousarray(v, dtype=float) for v in (a, b, delta))
    return jit.ellipse_growth_m(a, b, delta, *GROWTH_ARGS)


def _ellipse_growth_m(a, b, delta):
    """:func:`_growth_m` of non-circles, (n,) arrays."""
    # a larger offset region contains the true one; the floor keeps A / B finite for tiny offsets
    d = np.maximum(delta, _FLOOR * a)
    x, y = _polygon_vertices(a, b, d)  # (K, n): the reductions run over the first axis
    x2, y2 = x * x, y * y
    # a vertex needs a + g >= x and b + g >= y; a + g >= sqrt(2) x and b + g >= sqrt(2) y suffice
    lo = np.maximum(np.maximum(x - a, y - b).max(axis=0), d)
    hi = np.maximum(np.maximum(_SQRT2 * x - a, _SQRT2 * y - b).max(axis=0), lo)
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        big_a = a + mid
        # x^2 / A^2 + y^2 / B^2 <= 1 for every vertex, multiplied through by A^2
        inside = (x2 + y2 * (big_a / (b + mid)) ** 2).max(axis=0) <= big_a * big_a
        np.copyto(hi, mid, where=inside)
        np.copyto(lo, mid, where=~inside)
    grow = np.maximum(hi * (1.0 + _SAFETY) + _SAFETY * 1e-3 * a, delta)  # and vertex rounding, ~1e-16 a
    return np.where(delta > 0, grow, 0.0)


def _polygon_vertices(a, b, delta):
    """First-quadrant vertices ``(x, y)``, shape ``(K, n)``, of a polygon circumscribing the offset region.

    Neighbouring support lines ``u_i . z = H_i`` (unit normals ``u_i`` at angles ``theta_i``,
    half-step ``d``) meet at ``radial * u_m + tangential * u_m'``, ``u_m`` the mid-angle normal:
    ``radial = (H_i + H_i+1) / (2 cos d)`` and ``tangential = (H_i+1 - H_i) / (2 sin d)
    = -(a^2 - b^2) sin(2 theta_m) cos(d) / (h_i + h_i+1)``, free of cancellation.
    """
    column = (-1, 1)
    theta = np.linspace(0.0, 0.5 * math.pi, _NORMALS + 1)
    cos2, sin2 = np.cos(theta) ** 2, np.sin(theta) ** 2
    cos2[-1], sin2[-1] = 0.0, 1.0
    half = 0.5 * theta[1]
    mid = theta[:-1] + half
    h = np.sqrt((a * a) * cos2.reshape(column) + (b * b) * sin2.reshape(column))
    hsum = h[:-1] + h[1:]  # > 0: only h at pi/2 can vanish (a plate)
    radial = (hsum + 2.0 * delta) * (0.5 / math.cos(half))
    tangential = (-math.cos(half) * (a * a - b * b)) * (np.sin(2.0 * mid).reshape(column) / hsum)
    cos_m, sin_m = np.cos(mid).reshape(column), np.sin(mid).reshape(column)
    return radial * cos_m - tangential * sin_m, radial * sin_m + tangential * cos_m


def _offsets(offset_m, shape) -> np.ndarray:
    delta = np.asarray(offset_m, dtype=float)
    if not np.isfinite(delta).all():
        raise ValueError(f"offset must be finite, got {delta[~np.isfinite(delta)].ravel()[0]!r}")
    if (delta < 0).any():
        raise ValueError(f"offset must be >= 0, got {delta[delta < 0].ravel()[0]!r}")
    try:
        return np.broadcast_to(delta, shape)
    except ValueError:
        raise ValueError(f"offset of shape {delta.shape} does not broadcast with obstacles of shape {shape}") from None

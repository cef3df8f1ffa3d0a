"""Compiled (numba) PAPER-mode planner step: :func:`planner.step` and :func:`planner.team_step` as loops.

Same maths as :mod:`planner` (Algorithm 1: following source, circle theorem per obstacle through
the exterior-branch inverse Joukowsky map, eq. 14/15/16) as loops over robots and obstacles, so a
step costs microseconds instead of a thousand numpy calls. The numpy code stays the reference;
tests/test_jit_paper.py holds the two together (1e-9; measured ~1e-14).

How close to the reference, and why:

* numpy's own algorithms are reproduced where they decide a branch or a singularity: complex
  division is numpy's Smith's method, bit for bit (``x / 0`` gives inf/nan, never numba's
  ZeroDivisionError); the complex square root takes glibc's ``csqrt`` branches and signed zeros
  (what ``np.sqrt`` calls), so the inverse Joukowsky map takes numpy's root everywhere, cut
  included (ERRATA 2); a real times a complex is numpy's promoted ``(s + 0j) * w``; the sum over
  obstacles is numpy's pairwise sum, bit for bit.
* Elsewhere the results differ by rounding only: numpy fuses complex products and ``|w|`` with
  FMA, eq. 15 here is ``f_ii / prod_j (1 + d_i^4 d_j^-4)`` (numpy: ``prod(1 / (1 + (d_i/d_j)**4))``
  with ``pow``), moduli are ``sqrt(x^2 + y^2)`` where that cannot over- or underflow (libm's
  hypot otherwise), the ellipse-foot iteration multiplies where the reference divides or calls
  ``pow``, and a circle's boundary distance is ``|p| - a`` in closed form.
* Singular points behave as in the reference: on its target, on a circle's centre or at a
  stagnation point the flow is inf/nan/0 and the regulated robot keeps its heading at V, the
  unregulated one stands still.

Speed: the flows (:func:`_flow_lanes`), the ellipse feet and eq. 15 are branch-free loops over
obstacles that LLVM vectorizes (AVX2: 4 at a time); an input that needs one of numpy's special
branches (a zero coordinate, a zero divisor) sends that robot's flows through the scalar path,
which the vector one equals bit for bit elsewhere. The wrappers validate the poses inside the
kernel (numpy's :func:`planner._as_robots` costs ~14 us here); a failure, or an unusual shape,
goes to the reference, which raises its own error or computes the result. An :class:`Obstacles`
is packed once into a C array and remembered by identity (it is a frozen dataclass; mutating its
arrays in place is not supported), a :class:`FlowParams` likewise.

Shapes: N robots, M obstacles; positions complex ``x + 1j*y`` (m), world frame.
"""

from __future__ import annotations

import math
from dataclasses import fields

import numba
import numpy as np

from team_planner.planning import planner
from team_planner.planning.flows import TWO_PI
from team_planner.planning.obstacles import Obstacles
from team_planner.planning.planner import MIN_WEIGHT_DISTANCE_M, FlowParams, Step

WEIGHTING_CODES = {"boundary": 0, "center": 1, "confocal": 2}
VELOCITY_MAP_CODES = {"eq6": 0, "exact": 1}
ELLIPSE_ITERATIONS = 8  # obstacles.signed_distance's default, which planner.weight_distances uses
PLATE_RATIO = 1e-9  # b <= 1e-9 a is a plate, as in obstacles._nearest
DBL_MIN = 2.2250738585072014e-308
PI = math.pi
SQRT_HALF = math.sqrt(0.5)
# one obstacle's packed row: centre x, y; turn = exp(1j angle) x, y; a, b, r, lam
PACK_WIDTH = 8

_jit = numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=False)
# inlined by numba itself: LLVM leaves a call to a function of this size in the loop of
# _flow_lanes, and a call stops the vectorizer
_jit_inline = numba.njit(cache=True, nogil=True, error_model="numpy", fastmath=False, inline="always")


# ---------------------------------------------------------------- complex arithmetic as numpy does it


@_jit
def _cmul(x, y):
    """``x * y`` written out (numpy's signed zeros and nan; numpy's FMA makes it ~1 ulp apart)."""
    return complex(x.real * y.real - x.imag * y.imag, x.real * y.imag + x.imag * y.real)


@_jit
def _rmul(s, y):
    """Real ``s`` times complex ``y`` the numpy way: ``s`` promoted to ``s + 0j`` (0 * inf = nan)."""
    return complex(s * y.real - 0.0 * y.imag, s * y.imag + 0.0 * y.real)


@_jit
def _cdiv(x, y):
    """numpy's complex quotient (Smith's method), bit for bit; ``x / 0`` is inf/nan, no exception."""
    xr, xi, yr, yi = x.real, x.imag, y.real, y.imag
    abs_r, abs_i = abs(yr), abs(yi)
    if abs_r == 0.0 and abs_i == 0.0:
        return complex(xr / abs_r, xi / abs_r)
    if abs_r >= abs_i:
        rat = yi / yr
        scl = 1.0 / (yr + yi * rat)
        return complex((xr + xi * rat) * scl, (xi - xr * rat) * scl)
    rat = yr / yi
    scl = 1.0 / (yi + yr * rat)
    return complex((xr * rat + xi) * scl, (xi * rat - xr) * scl)


@_jit
def _smith_divisor(y):
    """The part of :func:`_cdiv` that depends on a nonzero divisor alone: ``(real_major, rat, scl)``."""
    if abs(y.real) >= abs(y.imag):
        rat = y.imag / y.real
        return True, rat, 1.0 / (y.real + y.imag * rat)
    rat = y.real / y.imag
    return False, rat, 1.0 / (y.imag + y.real * rat)


@_jit
def _div_by(x, real_major, rat, scl):
    """``x / y`` with ``y``'s :func:`_smith_divisor`: :func:`_cdiv` bit for bit, two divisions saved."""
    if real_major:
        return complex((x.real + x.imag * rat) * scl, (x.imag - x.real * rat) * scl)
    return complex((x.real * rat + x.imag) * scl, (x.imag * rat - x.real) * scl)


@_jit
def _rdiv(s, y):
    """Real ``s`` over complex ``y`` (numpy promotes ``s`` to ``s + 0j``)."""
    return _cdiv(complex(s, 0.0), y)


@_jit
def _hypot(x, y):
    """``hypot(x, y)``: ``sqrt(x^2 + y^2)`` where that cannot overflow or underflow, else libm's.

    libm's call costs ~23 ns, the square root ~4 ns; both are within an ulp.
    """
    s = x * x + y * y
    if 1e-290 < s < 1e290:
        return math.sqrt(s)
    return math.hypot(x, y)


@_jit
def _csqrt(x):
    """Principal square root by glibc's ``csqrt`` (what ``np.sqrt`` calls), for finite ``x``.

    Same branches and signed zeros: ``sqrt(-4 + 0j) = 2j`` but ``sqrt(-4 - 0j) = -2j``, so the
    inverse Joukowsky map takes numpy's root everywhere. Values agree to an ulp (glibc takes the
    modulus with libm's hypot, bit for bit the same with ``math.hypot`` here, 5x slower); the
    rescaling glibc applies beyond 4e307 and below 4e-308 is left out.
    """
    re, im = x.real, x.imag
    if im == 0.0:
        if re < 0.0:
            return complex(0.0, math.copysign(math.sqrt(-re), im))
        return complex(abs(math.sqrt(re)), math.copysign(0.0, im))
    if re == 0.0:
        half = 0.5 * abs(im)
        r = math.sqrt(half) if abs(im) >= 2.0 * DBL_MIN else 0.5 * math.sqrt(2.0 * abs(im))
        return complex(r, math.copysign(r, im))
    # glibc's two branches are one computation on |re|; written as a select, the sign of re does
    # not cost a mispredicted branch
    t = math.sqrt(0.5 * (_hypot(re, im) + abs(re)))
    u = 0.5 * (im / t)
    return complex(t, u) if re > 0.0 else complex(abs(u), math.copysign(t, im))


@_jit
def _cabs(x):
    """``|x|``: ``sqrt(re^2 + im^2)`` where safe, else numpy's ``big * sqrt(1 + (small/big)^2)``.

    Within 2 ulp of numpy's ``np.abs`` (each is within an ulp of the true modulus); inf beats nan
    as there.
    """
    re, im = abs(x.real), abs(x.imag)
    s = re * re + im * im
    if 1e-290 < s < 1e290:
        return math.sqrt(s)
    if re == math.inf or im == math.inf:
        return math.inf
    if re != re or im != im:
        return math.nan
    big, small = max(re, im), min(re, im)
    if big == 0.0:
        return 0.0
    ratio = small / big
    return math.sqrt(ratio * ratio + 1.0) * big


@_jit
def _is_finite(x):
    return math.isfinite(x.real) and math.isfinite(x.imag)


@_jit
def _block_sum(terms, start, count):
    """numpy's pairwise leaf, ``count <= 64`` complex: 4 accumulators, then the rest in order."""
    if count < 4:
        re, im = -0.0, -0.0
        for k in range(start, start + count):
            re += terms[k].real
            im += terms[k].imag
        return complex(re, im)
    acc0, acc1, acc2, acc3 = terms[start], terms[start + 1], terms[start + 2], terms[start + 3]
    k = 4
    while k < count - count % 4:
        acc0 += terms[start + k]
        acc1 += terms[start + k + 1]
        acc2 += terms[start + k + 2]
        acc3 += terms[start + k + 3]
        k += 4
    total = (acc0 + acc1) + (acc2 + acc3)
    for q in range(k, count):
        total += terms[start + q]
    return total


@_jit
def _sum_stack():
    """The buffers :func:`_pairwise_sum` needs above 64 terms."""
    return np.zeros((3, 64), np.int64), np.zeros(64, np.complex128)


@_jit
def _pairwise_sum(terms, count, stack):
    """``terms[:count].sum()`` in numpy's order: halves split at a multiple of 8 doubles, leaves of 64.

    numpy recurses; here an explicit stack does, because numba's on-disk cache cannot hold a
    recursive function (numba issue 6061: the cached copy segfaults). ``stack``: (3, 64) int
    (start, count, is-right-half) and (64,) complex (left sums) buffers, depth log2(count / 64).
    """
    if count <= 64:
        return _block_sum(terms, 0, count)
    (starts, counts, right), lefts = stack
    top, starts[0], counts[0] = 0, 0, count
    while True:
        if counts[top] > 64:  # descend into the left half
            half = (counts[top] - counts[top] % 8) // 2
            starts[top + 1], counts[top + 1], right[top + 1] = starts[top], half, 0
            top += 1
            continue
        value = _block_sum(terms, starts[top], counts[top])
        while True:  # hand the value up: a left half waits for its right, a right half completes
            top -= 1
            if top < 0:
                return value
            if right[top + 1] == 0:
                lefts[top] = value
                half = (counts[top] - counts[top] % 8) // 2
                starts[top + 1], counts[top + 1], right[top + 1] = starts[top] + half, counts[top] - half, 1
                top += 1
                break
            value = lefts[top] + value


# ---------------------------------------------------------------- the flows (flows.py, planner.obstacle_flows)


@_jit
def _joukowsky_inverse(z_e, lam):
    """Exterior branch ``(z + sqrt(z - 2 lam) sqrt(z + 2 lam)) / 2`` (flows.joukowsky_inverse)."""
    two_lam = 2.0 * lam
    # z - (2 lam + 0j) keeps the sign of a zero imaginary part, z + (2 lam + 0j) turns -0 into +0
    below = complex(z_e.real - two_lam, z_e.imag - 0.0)
    above = complex(z_e.real + two_lam, z_e.imag + 0.0)
    return _rmul(0.5, z_e + _cmul(_csqrt(below), _csqrt(above)))


@_jit
def _joukowsky(z_c, lam):
    return z_c + _rdiv(lam * lam, z_c)


@_jit
def _point_velocity(z_c, at, strength_over_2pi, r2):
    """``conj(dw/dz)`` of a source/sink at ``at`` next to the circle ``|z| = r`` (flows.point_dwdz)."""
    t = _cmul(at.conjugate(), z_c)
    image = _rdiv(r2, _cmul(z_c, complex(r2 - t.real, 0.0 - t.imag)))
    return _rmul(strength_over_2pi, _rdiv(1.0, z_c - at) - image).conjugate()


@_jit
def _to_world(vel_c, j_prime, velocity_map):
    """Circle plane to ellipse plane: eq. 6 ``vel * J'`` (0) or exact ``vel / conj(J')`` (1)."""
    if velocity_map == 0:
        return _cmul(vel_c, j_prime)
    return _cdiv(vel_c, j_prime.conjugate())


@_jit
def _obstacle_velocity(z_c, source_c, target_c, turn, r, lam, qe_2pi, qs_2pi, velocity_map):
    """Sink plus source velocity about one obstacle alone, world frame (planner.obstacle_velocities).

    A circle (``lam = 0``) has ``J' = 1 - 0/z^2``, 1 but for the sign of a zero imaginary part,
    and both maps are then the identity but for signed zeros and inf/nan in a non-finite velocity:
    differences the sum and :func:`_regulate` cannot see, so the map is skipped (a third of the
    divisions of a robot's circle).
    """
    r2 = r * r
    sink = _point_velocity(z_c, target_c, qe_2pi, r2)
    source = _point_velocity(z_c, source_c, qs_2pi, r2) if qs_2pi != 0.0 else complex(0.0, 0.0)
    if lam != 0.0:
        q = _rdiv(lam * lam, _cmul(z_c, z_c))
        j_prime = complex(1.0 - q.real, 0.0 - q.imag)
        sink = _to_world(sink, j_prime, velocity_map)
        source = _to_world(source, j_prime, velocity_map)
    vel = _cmul(sink, turn)
    if qs_2pi != 0.0:
        vel = vel + _cmul(source, turn)
    return vel


@_jit
def _free_velocity(z, source, target, qe, qs):
    """Source + sink with no obstacle (planner.free_velocity)."""
    dwdz = _rdiv(qe, _rmul(TWO_PI, z - target))
    if qs != 0.0:
        dwdz = dwdz + _rdiv(qs, _rmul(TWO_PI, z - source))
    return dwdz.conjugate()


# ---------------------------------------------------------------- eq. 15 distances (planner.weight_distances)


@_jit
def _ellipse_foot(px, py, a, b):
    """Nearest outline point ``(a tx, b ty)`` to a first-quadrant point (obstacles._ellipse_foot).

    The reference's iteration, step for step, with multiplications where it divides by ``a``,
    ``b`` and the norm, and cubes without ``pow``: the same fixed point to ~1e-16 m. libm's
    hypot where a square could over- or underflow; :func:`_ellipse_feet` is the fast version.
    """
    tx = ty = SQRT_HALF
    inv_a, inv_b = 1.0 / a, 1.0 / b
    ca, cb = (a * a - b * b) / a, (a * a - b * b) / b
    for _ in range(ELLIPSE_ITERATIONS):
        ex, ey = ca * (tx * tx * tx), -cb * (ty * ty * ty)  # centre of curvature at (a tx, b ty)
        qx, qy = px - ex, py - ey
        scale = _hypot(a * tx - ex, b * ty - ey) / max(_hypot(qx, qy), 1e-300)
        tx = min(max((qx * scale + ex) * inv_a, 1e-300), 1.0)
        ty = min(max((qy * scale + ey) * inv_b, 1e-300), 1.0)
        inv_norm = 1.0 / _hypot(tx, ty)
        tx, ty = tx * inv_norm, ty * inv_norm
    return a * tx, b * ty


@_jit_inline
def _foot_step(tx, ty, px, py, a, b, ca, cb, inv_a, inv_b):
    """One iteration of :func:`_ellipse_foot` with plain square roots; flags a square out of range."""
    ex, ey = ca * (tx * tx * tx), -cb * (ty * ty * ty)
    qx, qy = px - ex, py - ey
    rx, ry = a * tx - ex, b * ty - ey
    r2, q2 = rx * rx + ry * ry, qx * qx + qy * qy
    scale = math.sqrt(r2) / max(math.sqrt(q2), 1e-300)
    tx = min(max((qx * scale + ex) * inv_a, 1e-300), 1.0)
    ty = min(max((qy * scale + ey) * inv_b, 1e-300), 1.0)
    n2 = tx * tx + ty * ty
    inv_norm = 1.0 / math.sqrt(n2)
    unsafe = not (1e-290 < q2 < 1e290 and 1e-290 < r2 < 1e290 and n2 > 1e-290)
    return tx * inv_norm, ty * inv_norm, unsafe


@_jit
def _ellipse_feet(feet, count):
    """:func:`_ellipse_foot` of ``count`` points at once, in place in ``feet`` (12, M).

    Rows px, py, a, b in; fx, fy out; then tx, ty, 1/a, 1/b, ca, cb of the iteration. The
    iteration is the outer loop and the ellipses the inner one, branch-free: every ellipse's step
    is independent, so LLVM vectorizes it (4 per AVX2 instruction) and nothing waits on one
    ellipse's chain of square roots (60-100 ns a foot instead of ~360 here). Bit for bit
    :func:`_ellipse_foot` where no square leaves [1e-290, 1e290]; if one does, all are redone.
    """
    px, py, a, b, fx, fy, tx, ty = feet[0], feet[1], feet[2], feet[3], feet[4], feet[5], feet[6], feet[7]
    inv_a, inv_b, ca, cb = feet[8], feet[9], feet[10], feet[11]
    for k in range(count):
        tx[k], ty[k], inv_a[k], inv_b[k] = SQRT_HALF, SQRT_HALF, 1.0 / a[k], 1.0 / b[k]
        ca[k], cb[k] = (a[k] * a[k] - b[k] * b[k]) / a[k], (a[k] * a[k] - b[k] * b[k]) / b[k]
    unsafe = False
    for _ in range(ELLIPSE_ITERATIONS):
        for k in range(count):
            tx[k], ty[k], u = _foot_step(tx[k], ty[k], px[k], py[k], a[k], b[k], ca[k], cb[k], inv_a[k], inv_b[k])
            unsafe |= u
    for k in range(count):
        fx[k], fy[k] = a[k] * tx[k], b[k] * ty[k]
    if unsafe:
        for k in range(count):
            fx[k], fy[k] = _ellipse_foot(px[k], py[k], a[k], b[k])


@_jit
def _needs_foot(a, b):
    """Whether the boundary distance to (a, b) needs the iteration (neither plate nor circle)."""
    return not (b <= PLATE_RATIO * a or a == b)


@_jit
def _closed_form_distance(local, a, b):
    """Signed distance to a plate (no inside) or a circle (the foot is radial; -a at the centre), m."""
    px, py = abs(local.real), abs(local.imag)
    if b <= PLATE_RATIO * a:
        return _cabs(complex(px - min(px, a), py))
    return _cabs(complex(px, py)) - a


@_jit
def _foot_distance(px, py, a, b, fx, fy):
    """Signed distance from first-quadrant ``(px, py)`` to the ellipse by its foot ``(fx, fy)``, m."""
    unsigned = _cabs(complex(px - fx, py - fy))
    inside = (px / a) * (px / a) + (py / b) * (py / b) < 1.0
    return -unsigned if inside else unsigned


@_jit
def _signed_distance(local, a, b):
    """Signed distance from an obstacle-frame point to the outline, m (obstacles.signed_distance)."""
    if not _needs_foot(a, b):
        return _closed_form_distance(local, a, b)
    px, py = abs(local.real), abs(local.imag)
    fx, fy = _ellipse_foot(px, py, a, b)
    return _foot_distance(px, py, a, b, fx, fy)


@_jit
def _confocal_distance(local, z_c, r, lam):
    """Distance to where the confocal hyperbola through the robot meets the outline."""
    radius = _cabs(z_c)
    foot = _joukowsky(_cdiv(_rmul(r, z_c), complex(radius, 0.0)), lam)
    d = _cabs(local - foot)
    return -d if radius < r else d


@_jit
def _distance(weighting, z, center, local, z_c, a, b, r, lam):
    """Eq. 15's distance; for "boundary" ellipses nan, to be filled in by :func:`_ellipse_feet`."""
    if weighting == 1:
        return _cabs(z - center)
    if weighting == 2:
        return _confocal_distance(local, z_c, r, lam)
    if _needs_foot(a, b):
        return math.nan
    return _closed_form_distance(local, a, b)


@_jit
def _weights(dist, active, alpha):
    """Eq. 15 in place: ``dist`` (M,) distances, m, becomes ``d^4``; ``alpha`` (M,) the weights.

    ``alpha_i = 1 / prod_{j != i} (1 + d_i^4 d_j^-4)``. An inactive obstacle (``active`` False)
    has ``d_j^-4 = 0``, a factor 1 for the others, and weight 0; a nan distance makes every
    weight nan, as in planner.obstacle_weights. ``d`` in [1e-9, 1e77] m keeps ``d^4`` finite.
    The i loop is innermost, branch-free and over all i, so it vectorizes (2 us at M = 128); the
    diagonal factor it includes is divided out at the end (an ulp).
    """
    m = dist.shape[0]
    for i in range(m):
        d2 = dist[i] * dist[i]
        dist[i] = d2 * d2
        alpha[i] = 1.0
    for j in range(m):
        inv = 1.0 / dist[j] if active[j] else 0.0
        for i in range(m):
            alpha[i] *= 1.0 + dist[i] * inv
    for i in range(m):
        own = 1.0 + dist[i] * (1.0 / dist[i] if active[i] else 0.0)  # the factor j = i, as in the loop
        alpha[i] = own / alpha[i] if active[i] else 0.0
    if m == 1 and active[0]:  # no other factor: 1 even for a nan distance (a robot on a circle's centre)
        alpha[0] = 1.0


# ---------------------------------------------------------------- one robot, the team loop


# one robot's obstacles as rows of a (11, M) table, filled once per call (per robot for per-robot sets)
CX, CY, MAJOR, RAT, SCL, TURN_X, TURN_Y, A, B, RADIUS, LAM = range(11)
LANE_ROWS = 11
# the flows of one robot, (6, M): velocity, obstacle-frame position and circle-plane position
VEL_X, VEL_Y, LOCAL_X, LOCAL_Y, ZC_X, ZC_Y = range(6)
FLOW_ROWS = 6


@_jit
def _fill_lanes(lanes, packed, row, z, robot_a):
    """The obstacles of ``packed[row]``, then (team_step) every robot as a circle of ``a = 2 R``.

    Each turn's :func:`_smith_divisor` is taken here, once, instead of three times per robot.
    """
    m_static = packed.shape[1]
    for j in range(lanes.shape[1]):
        if j < m_static:
            o = packed[row, j]
            center, turn, a, b, r, lam = complex(o[0], o[1]), complex(o[2], o[3]), o[4], o[5], o[6], o[7]
        else:  # as planner.team_obstacles builds it: circles(z, 2 R), angle 0
            center, turn, a, b = z[j - m_static], complex(1.0, 0.0), robot_a, robot_a
            r, lam = 0.5 * (a + b), 0.5 * math.sqrt(max(a * a - b * b, 0.0))
        major, rat, scl = _smith_divisor(turn)
        lanes[CX, j], lanes[CY, j], lanes[MAJOR, j], lanes[RAT, j], lanes[SCL, j] = (
            center.real,
            center.imag,
            1.0 if major else 0.0,
            rat,
            scl,
        )
        lanes[TURN_X, j], lanes[TURN_Y, j], lanes[A, j], lanes[B, j], lanes[RADIUS, j], lanes[LAM, j] = (
            turn.real,
            turn.imag,
            a,
            b,
            r,
            lam,
        )


@_jit
def _lane_obstacle(lanes, j):
    """Centre, turn, its divisor (real_major, rat, scl), r and lam of obstacle ``j``."""
    center, turn = complex(lanes[CX, j], lanes[CY, j]), complex(lanes[TURN_X, j], lanes[TURN_Y, j])
    return center, turn, lanes[MAJOR, j] != 0.0, lanes[RAT, j], lanes[SCL, j], lanes[RADIUS, j], lanes[LAM, j]


@_jit
def _store_flow(flow, j, vel, local, z_c):
    flow[VEL_X, j], flow[VEL_Y, j], flow[LOCAL_X, j], flow[LOCAL_Y, j] = vel.real, vel.imag, local.real, local.imag
    flow[ZC_X, j], flow[ZC_Y, j] = z_c.real, z_c.imag


@_jit
def _flow_scalar(lanes, flow, z, source, target, qe_2pi, qs_2pi, velocity_map):
    """Every obstacle's velocity, local and circle-plane position into ``flow``: the reference path."""
    for j in range(flow.shape[1]):
        center, turn, major, rat, scl, r, lam = _lane_obstacle(lanes, j)
        local = _div_by(z - center, major, rat, scl)
        z_c = _joukowsky_inverse(local, lam)
        source_c = _joukowsky_inverse(_div_by(source - center, major, rat, scl), lam) if qs_2pi != 0.0 else source
        target_c = _joukowsky_inverse(_div_by(target - center, major, rat, scl), lam)
        vel = _obstacle_velocity(z_c, source_c, target_c, turn, r, lam, qe_2pi, qs_2pi, velocity_map)
        _store_flow(flow, j, vel, local, z_c)


@_jit_inline
def _csqrt_lane(x):
    """:func:`_csqrt` without branches, bit for bit, and whether ``x`` needs the real one.

    That is a zero part (glibc's special branches, signed zeros) or a square out of range.
    """
    re, im = x.real, x.imag
    s = re * re + im * im
    t = math.sqrt(0.5 * (math.sqrt(s) + abs(re)))
    u = 0.5 * (im / t)
    root = complex(t, u) if re > 0.0 else complex(abs(u), math.copysign(t, im))
    return root, (re == 0.0) | (im == 0.0) | (s <= 1e-290) | (s >= 1e290) | (s != s)


@_jit_inline
def _cdiv_lane(x, y):
    """:func:`_cdiv` with Smith's branches as selects, bit for bit, and whether ``y`` is zero."""
    xr, xi, yr, yi = x.real, x.imag, y.real, y.imag
    major = abs(yr) >= abs(yi)
    big, small = (yr, yi) if major else (yi, yr)
    rat = small / big
    scl = 1.0 / (big + small * rat)
    re = (xr + xi * rat) if major else (xr * rat + xi)
    im = (xi - xr * rat) if major else (xi * rat - xr)
    return complex(re * scl, im * scl), (yr == 0.0) & (yi == 0.0)


@_jit_inline
def _joukowsky_inverse_lane(z_e, lam):
    """:func:`_joukowsky_inverse` from :func:`_csqrt_lane`; flags a point that needs the real one."""
    two_lam = 2.0 * lam
    below, s1 = _csqrt_lane(complex(z_e.real - two_lam, z_e.imag - 0.0))
    above, s2 = _csqrt_lane(complex(z_e.real + two_lam, z_e.imag + 0.0))
    return _rmul(0.5, z_e + _cmul(below, above)), s1 | s2


@_jit_inline
def _point_velocity_lane(z_c, at, strength_over_2pi, r2):
    """:func:`_point_velocity` from :func:`_cdiv_lane`, and its flag."""
    t = _cmul(at.conjugate(), z_c)
    image, s1 = _cdiv_lane(complex(r2, 0.0), _cmul(z_c, complex(r2 - t.real, 0.0 - t.imag)))
    inverse, s2 = _cdiv_lane(complex(1.0, 0.0), z_c - at)
    return _rmul(strength_over_2pi, inverse - image).conjugate(), s1 | s2


@_jit_inline
def _to_world_lane(vel_c, j_prime, exact):
    """:func:`_to_world` with both maps computed and one selected (a branch would stop LLVM)."""
    pushed = _cmul(vel_c, j_prime)
    conformal, special = _cdiv_lane(vel_c, j_prime.conjugate())
    return (conformal, special) if exact else (pushed, False)


@_jit
def _flow_lanes(lanes, flow, act, z, source, target, qe_2pi, qs_2pi, velocity_map):
    """:func:`_flow_scalar` vectorized over obstacles (4 per AVX2 instruction, ~2x faster here).

    The scalar path's arithmetic, operation for operation, with branches as selects, so the
    results are bit for bit the same wherever no flag is raised; what the scalar path skips (the
    source without Qs, the map of a circle) is computed anyway and its flags ignored. Returns True
    when an active obstacle raised a flag: then ``flow`` must be redone by :func:`_flow_scalar`
    (inactive ones are masked out later, whatever their values).
    """
    exact, has_source = velocity_map != 0, qs_2pi != 0.0
    special = False
    for j in range(flow.shape[1]):
        center, turn, major, rat, scl, r, lam = _lane_obstacle(lanes, j)
        local = _div_by(z - center, major, rat, scl)
        z_c, s_z = _joukowsky_inverse_lane(local, lam)
        target_c, s_t = _joukowsky_inverse_lane(_div_by(target - center, major, rat, scl), lam)
        source_c, s_s = _joukowsky_inverse_lane(_div_by(source - center, major, rat, scl), lam)
        r2 = r * r
        sink, s_sink = _point_velocity_lane(z_c, target_c, qe_2pi, r2)
        src, s_src = _point_velocity_lane(z_c, source_c, qs_2pi, r2)
        q, s_q = _cdiv_lane(complex(lam * lam, 0.0), _cmul(z_c, z_c))
        j_prime = complex(1.0 - q.real, 0.0 - q.imag)
        sink_map, s_sink_map = _to_world_lane(sink, j_prime, exact)
        src_map, s_src_map = _to_world_lane(src, j_prime, exact)
        mapped = lam != 0.0  # (bool flags combine with & and |: ~True is -2)
        sink, src = (sink_map, src_map) if mapped else (sink, src)
        vel = _cmul(sink, turn)
        vel = vel + _cmul(src, turn) if has_source else vel
        _store_flow(flow, j, vel, local, z_c)
        source_flags = (s_s | s_src | (s_src_map & mapped)) & has_source
        special |= (s_z | s_t | s_sink | source_flags | ((s_q | s_sink_map) & mapped)) & act[j]
    return special


@_jit
def _is_active(active, i, j, m_static):
    """The mask ((1 or N, 1 or M), broadcast) for the given obstacles; a robot is not its own."""
    if j >= m_static:
        return j - m_static != i
    return active[i if active.shape[0] > 1 else 0, j if active.shape[1] > 1 else 0]


@_jit
def _robot_velocity(i, z, source, target, packed, active, robot_a, params, scratch, alpha):
    """Eq. 14 for robot ``i``: fills ``alpha`` (M,), returns the unregulated velocity.

    ``scratch``: the kernel's buffers, distances (M,), terms (M,) complex, mask (M,) bool, ellipse
    indices (M,) int, :func:`_ellipse_feet`'s (12, M), the obstacle table (11, M) of
    :func:`_fill_lanes`, the flows (6, M) and :func:`_sum_stack`.
    """
    dist, terms, act, queued, feet, lanes, flow, stack = scratch
    qe_2pi, qs_2pi, weighting, velocity_map = params[0] / TWO_PI, params[1] / TWO_PI, params[6], params[7]
    m, m_static = alpha.shape[0], packed.shape[1]
    if packed.shape[0] > 1:  # one obstacle set per robot
        _fill_lanes(lanes, packed, i, z, robot_a)
    for j in range(m):
        act[j] = _is_active(active, i, j, m_static)
    if _flow_lanes(lanes, flow, act, z[i], source, target, qe_2pi, qs_2pi, velocity_map):
        _flow_scalar(lanes, flow, z[i], source, target, qe_2pi, qs_2pi, velocity_map)
    count = 0
    for j in range(m):
        terms[j] = complex(flow[VEL_X, j], flow[VEL_Y, j])
        local, z_c = complex(flow[LOCAL_X, j], flow[LOCAL_Y, j]), complex(flow[ZC_X, j], flow[ZC_Y, j])
        a, b, r, lam = lanes[A, j], lanes[B, j], lanes[RADIUS, j], lanes[LAM, j]
        dist[j] = _distance(weighting, z[i], complex(lanes[CX, j], lanes[CY, j]), local, z_c, a, b, r, lam)
        if weighting == 0 and _needs_foot(a, b):  # queued for the vectorized iteration
            queued[count] = j
            feet[0, count], feet[1, count], feet[2, count], feet[3, count] = abs(local.real), abs(local.imag), a, b
            count += 1
    _ellipse_feet(feet, count)
    for k in range(count):
        dist[queued[k]] = _foot_distance(feet[0, k], feet[1, k], feet[2, k], feet[3, k], feet[4, k], feet[5, k])
    for j in range(m):
        d = dist[j]
        dist[j] = d if (d >= MIN_WEIGHT_DISTANCE_M or d != d) else MIN_WEIGHT_DISTANCE_M  # np.maximum keeps nan
    _weights(dist, act, alpha)
    for j in range(m):
        terms[j] = _rmul(alpha[j], terms[j]) if act[j] else complex(0.0, 0.0)
    return 0.0 + _pairwise_sum(terms, m, stack)


@_jit
def _regulate(vel, heading, v_mps):
    """Eq. 16; at a singular or stagnant point keep the heading at V (or stand still)."""
    speed = _cabs(vel)
    ok = _is_finite(vel) and speed > 1e-300
    if v_mps == 0.0:
        return vel if ok else complex(0.0, 0.0)
    return _rmul(v_mps, _cdiv(vel, complex(speed, 0.0)) if ok else heading)


@_jit
def _wrap_angle(angle):
    """``(angle + pi) % (2 pi) - pi`` (planner.wrap_angle): numba's float ``%`` is CPython's, fmod
    then the sign of the divisor, which is numpy's remainder too."""
    return (angle + PI) % (2.0 * PI) - PI


@_jit
def _poses_finite(z, theta, target):
    for i in range(z.shape[0]):  # noqa: SIM110 (a plain loop: numba compiles it, not all() of a generator)
        if not (_is_finite(z[i]) and math.isfinite(theta[i]) and _is_finite(target[i])):
            return False
    return True


@_jit
def paper_step_kernel(z, theta, target, packed, active, robot_radius_m, params, out_c, out_f, alpha):
    """Algorithm 1 for N robots, results written into the outputs; False if a pose is not finite.

    Args:
        z, theta, target: (N,) complex, (N,) float rad, (N,) complex.
        packed: (1 or N, M_s, 8) float obstacles, rows ``[cx, cy, turn_x, turn_y, a, b, r, lam]``.
        active: (1 or N, 1 or M_s) bool mask of the packed obstacles, broadcast.
        robot_radius_m: > 0 adds every robot as a circle of ``2 R`` (team_step), each inactive
            for itself; otherwise ``alpha`` must have ``M_s`` columns.
        params: (8,) float ``[Qe, Qs, d, V (0: unregulated), h, unused, weighting, velocity map]``.
        out_c: (2, N) complex, written ``[z_next, velocity]``.
        out_f: (3, N) float, written ``[theta_next, forward speed, yaw rate]``.
        alpha: (N, M) eq. 15 weights, written; ``M = M_s`` or ``M_s + N``.
    """
    if not _poses_finite(z, theta, target):
        return False
    qe, qs, d_m, v_mps, h_s = params[0], params[1], params[2], params[3], params[4]
    m = alpha.shape[1]
    robot_a = 2.0 * robot_radius_m
    lanes = np.empty((LANE_ROWS, m))
    if packed.shape[0] == 1:  # one obstacle set for every robot
        _fill_lanes(lanes, packed, 0, z, robot_a)
    buffers = (np.empty(m), np.empty(m, np.complex128), np.empty(m, np.bool_), np.empty(m, np.int64), np.empty((12, m)))
    scratch = (*buffers, lanes, np.empty((FLOW_ROWS, m)), _sum_stack())
    for i in range(z.shape[0]):
        heading = complex(math.cos(theta[i]), math.sin(theta[i]))  # np.exp(1j theta), bit for bit
        source = z[i] - _rmul(d_m, heading)
        if m == 0:
            raw = _free_velocity(z[i], source, target[i], qe, qs)
        else:
            raw = _robot_velocity(i, z, source, target[i], packed, active, robot_a, params, scratch, alpha[i])
        vel = _regulate(raw, heading, v_mps)
        theta_next = math.atan2(vel.imag, vel.real) if (vel.real != 0.0 or vel.imag != 0.0) else theta[i]
        out_c[0, i] = z[i] + _rmul(h_s, vel)
        out_c[1, i] = vel
        out_f[0, i] = theta_next
        out_f[1, i] = _cabs(vel)
        out_f[2, i] = _wrap_angle(theta_next - theta[i]) / h_s
    return True


@_jit
def paper_step_kernel_one(z, theta, target, packed, active, params, out_c, out_f, alpha):
    """:func:`paper_step_kernel` for one robot given as scalars (complex, float rad, complex).

    Saves the wrapper three numpy conversions (~1.5 us here): the (1,) arrays are made in here.
    """
    zs, thetas, targets = np.empty(1, np.complex128), np.empty(1), np.empty(1, np.complex128)
    zs[0], thetas[0], targets[0] = z, theta, target
    return paper_step_kernel(zs, thetas, targets, packed, active, 0.0, params, out_c, out_f, alpha)


# ---------------------------------------------------------------- Python wrappers

_ALL_ACTIVE = np.ones((1, 1), dtype=np.bool_)
_POINT_SCALARS = (complex, float, int, np.number)  # what numpy turns into one complex position
_ANGLE_SCALARS = (float, int, np.floating, np.integer)
# Step's fields set through its slots: the frozen dataclass's __init__ goes through
# object.__setattr__ for each field, 2.5 us a Step here against 1 us this way
_STEP_SETTERS = tuple(getattr(Step, f.name).__set__ for f in fields(Step))
_last_packed: tuple = (None, None)
_last_params: tuple = (None, None)


def pack_obstacles(obstacles: Obstacles) -> np.ndarray | None:
    """The kernel's (1 or N, M, 8) C array of an obstacle set ((M,) or (N, M)); None for other shapes.

    The last set packed is remembered by identity, so a set used for many steps is packed once.
    """
    global _last_packed
    last = _last_packed
    if last[0] is obstacles:
        return last[1]
    center = obstacles.center
    if center.ndim not in (1, 2):
        return None
    lead = center.shape if center.ndim == 2 else (1, center.shape[0])
    packed = np.empty((*lead, PACK_WIDTH))
    as_complex = packed.view(np.complex128)  # (.., M, 4): centre and turn are its columns 0 and 1
    as_complex[..., 0] = center
    as_complex[..., 1] = obstacles.turn
    for k, name in ((4, "a_m"), (5, "b_m"), (6, "r_m"), (7, "lam_m")):
        packed[..., k] = getattr(obstacles, name)
    _last_packed = (obstacles, packed)
    return packed


def pack_params(params: FlowParams) -> np.ndarray:
    """The kernel's (8,) parameter vector (see :func:`paper_step_kernel`), remembered by identity."""
    global _last_params
    last = _last_params
    if last[0] is params:
        return last[1]
    v_mps = params.V_mps if params.regulated else 0.0
    packed = np.array(
        [
            params.Qe,
            params.Qs,
            params.d_m,
            v_mps,
            params.step_s,
            0.0,
            WEIGHTING_CODES[params.weighting],
            VELOCITY_MAP_CODES[params.velocity_map],
        ]
    )
    _last_params = (params, packed)
    return packed


def step(z, theta_rad, target, obstacles: Obstacles, params: FlowParams, active=None) -> Step:
    """:func:`planner.step`, compiled: same arguments, same :class:`planner.Step`, same errors."""
    packed = pack_obstacles(obstacles)
    one = isinstance(z, _POINT_SCALARS) and isinstance(theta_rad, _ANGLE_SCALARS) and isinstance(target, _POINT_SCALARS)
    if one and packed is not None:
        mask = _mask(active, 1, packed)
        result = None if mask is None else _run_one(complex(z), float(theta_rad), complex(target), packed, mask, params)
        return planner.step(z, theta_rad, target, obstacles, params, active) if result is None else result
    poses = _poses(z, theta_rad, target)
    mask = None if poses is None or packed is None else _mask(active, poses[0].shape[0], packed)
    if mask is None:
        return planner.step(z, theta_rad, target, obstacles, params, active)
    result = _run(poses, packed, mask, 0.0, params, packed.shape[1])
    return planner.step(z, theta_rad, target, obstacles, params, active) if result is None else result


def team_step(z, theta_rad, target, static: Obstacles, robot_radius_m: float, params: FlowParams) -> Step:
    """:func:`planner.team_step`, compiled: every robot avoids the others (circles of ``2 R``)."""
    poses = _poses(z, theta_rad, target)
    packed = pack_obstacles(static)
    ok_radius = math.isfinite(2.0 * robot_radius_m) and robot_radius_m > 0.0
    if poses is None or packed is None or not ok_radius or packed.shape[0] not in (1, poses[0].shape[0]):
        return planner.team_step(z, theta_rad, target, static, robot_radius_m, params)
    result = _run(poses, packed, _ALL_ACTIVE, float(robot_radius_m), params, packed.shape[1] + poses[0].shape[0])
    if result is None:
        return planner.team_step(z, theta_rad, target, static, robot_radius_m, params)
    return result


def _poses(z, theta_rad, target):
    """(N,) C arrays of the poses, or None where the reference must broadcast them."""
    z = np.ascontiguousarray(z, dtype=np.complex128)
    theta_rad = np.ascontiguousarray(theta_rad, dtype=np.float64)
    target = np.ascontiguousarray(target, dtype=np.complex128)
    if z.ndim != 1 or not (z.shape == theta_rad.shape == target.shape):
        return None
    return z, theta_rad, target


def _mask(active, n: int, packed):
    """The active mask as a (1 or N, 1 or M) C bool array; None where the kernel cannot broadcast.

    Also None when the obstacles' rows do not match the robots (the reference raises there).
    """
    if packed.shape[0] not in (1, n):
        return None
    if active is None:
        return _ALL_ACTIVE
    mask = np.ascontiguousarray(active, dtype=np.bool_)
    if mask.ndim == 1:
        mask = mask.reshape(1, -1)
    if mask.ndim != 2 or mask.shape[0] not in (1, n) or mask.shape[1] not in (1, packed.shape[1]):
        return None
    return mask


def _run(poses, packed, mask, robot_radius_m: float, params: FlowParams, m: int) -> Step | None:
    """Call the kernel; None if a pose is not finite (the caller lets the reference raise)."""
    z, theta_rad, target = poses
    n = z.shape[0]
    out_c, out_f, alpha = np.empty((2, n), np.complex128), np.empty((3, n)), np.empty((n, m))
    if not paper_step_kernel(
        z, theta_rad, target, packed, mask, robot_radius_m, pack_params(params), out_c, out_f, alpha
    ):
        return None
    return _make_step(out_c, out_f, alpha)


def _run_one(z: complex, theta_rad: float, target: complex, packed, mask, params: FlowParams) -> Step | None:
    """:func:`_run` for one robot given as scalars."""
    out_c, out_f, alpha = np.empty((2, 1), np.complex128), np.empty((3, 1)), np.empty((1, packed.shape[1]))
    if not paper_step_kernel_one(z, theta_rad, target, packed, mask, pack_params(params), out_c, out_f, alpha):
        return None
    return _make_step(out_c, out_f, alpha)


def _make_step(out_c, out_f, alpha) -> Step:
    """The Step of the kernel's outputs: views of ``out_c`` (2, N) and ``out_f`` (3, N), and ``alpha``."""
    result = object.__new__(Step)
    values = (out_c[0], out_f[0], out_c[1], out_f[1], out_f[2], alpha)
    for setter, value in zip(_STEP_SETTERS, values, strict=True):
        setter(result, value)
    return result


def warm_up() -> None:
    """Compile (or load from numba's on-disk cache) the kernel for every signature the wrappers use.

    Weightings and velocity maps are runtime codes, so one signature covers them; the tiny
    calls below still run every branch once.
    """
    obstacles = Obstacles(np.array([2.0 + 0.5j, -1.0 + 0j, 1.0 - 2j]), [0.4, 0.3, 0.5], [0.2, 0.3, 0.0], 0.3)
    for weighting in WEIGHTING_CODES:
        for velocity_map in VELOCITY_MAP_CODES:
            params = FlowParams(weighting=weighting, velocity_map=velocity_map)
            step(0j, 0.0, 3.0 + 0j, obstacles, params, active=np.array([True, False, True]))
            step(np.array([0j]), np.zeros(1), np.array([3.0 + 0j]), obstacles, params)
            team_step(np.array([0j, 1j]), np.zeros(2), np.array([3.0 + 0j, 3j]), obstacles, 0.09, params)
    step(0j, 0.0, 3.0 + 0j, Obstacles.concat(), FlowParams(V_mps=None))

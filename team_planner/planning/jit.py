"""Compiled (numba) kernels of the robust planner's hot path; :mod:`robust` stays the reference.

:func:`plan_steps` runs the robust steps of one world-frame interval for N robots in one call,
with scalar loops over robots and obstacles instead of ~150 numpy calls per step: the flow of
:mod:`kernel` (circle theorem, exterior-branch inverse Joukowsky, eq. 15 on the k nearest), the
margin-band escape, arrival, turning and acceleration limits, both brakes and the refusal of
steps into a hard limit, each written after its numpy function in :mod:`robust` (named in the
comments) and tested against it to 1e-9 (``tests/test_jit.py``).

A robot that stalls takes a grid detour here too (:func:`_detour_target`, after
:func:`robust._detour_target`): Dijkstra on the same grid instead of :mod:`grid`'s repeated
sweeps, the same distances, a millisecond instead of tens. Batch-level choices of the numpy step (run the
escape for every robot when any one is in a band, refuse steps only then, brake for the region
only when any robot may reach it) are kept, so both give the same numbers for a whole team.

Complex divisions are written with real arithmetic (:func:`_div`): numba raises
ZeroDivisionError on a complex division by zero even with ``error_model="numpy"`` (a robot
exactly on its target), where numpy gives a non-finite value that the step then replaces.

Shapes: N robots; obstacle arrays are ``(L, M)`` with ``L`` 1 (shared by all robots) or N.
"""

from __future__ import annotations

import heapq
import math
from typing import NamedTuple

import numba
import numpy as np

from team_planner.planning.flows import TWO_PI
from team_planner.planning.grid import NEIGHBOURS as GRID_NEIGHBOURS
from team_planner.planning.grid import RESOLUTION_M
from team_planner.planning.planner import MIN_WEIGHT_DISTANCE_M

JIT = {"cache": True, "nogil": True, "error_model": "numpy"}
# robust's step modes (robust.MODE_NAMES) and constants, defined here because robust imports this module
NORMAL, ESCAPING, DETOUR, ARRIVED = 0, 1, 2, 3
HEADING_AWAY_RAD = math.radians(172.0)  # the source keeps a robot this far off its goal going away
REVERSE_RAD = math.radians(110.0)  # a goal this far behind a robot at rest: drive there backwards
REST_MPS = 0.05  # at rest, for choosing the way to drive
BACK_OUT_RAD = 0.3  # in a band, at rest: back out once the way out is this far behind the side (robust._back_out_rad)
ARRIVAL_DECEL_SHARE = 0.85  # of max_decel the arrival profile plans with: the rest absorbs late commands
GUIDE_PERIOD_S = 0.125  # a hidden goal's grid path is searched again this often (robust._guides)
GUIDE_NEAR_M = 0.3  # or when the robot is this close to the guide (the next corner comes into view)
GUIDE_MIN_S = 0.03  # but never more often than this
# past a field or area plate (in the region's band) a robot reads the flow this far inside it: on the plate's far
# side the flow runs along the plate to its end (a robot on our goal line drove 2.4 m along it into the corner)
INSIDE_M = 0.02
WAYPOINT_M = 0.15  # a detour's waypoint this close is reached; one this close when the detour is chosen: no detour
SIDES = np.array([-1.0 + 0j, 1.0 + 0j, -1j, 1j])  # the outward directions of a rectangle's four sides
EXIT_SAMPLES = np.linspace(0.1, 1.0, 8)  # robust._exit_blocked's points along a way out

# the float parameters, in this order (see pack_params)
(
    H,
    V,
    QE,
    QS,
    D,
    MAX_ACCEL,
    MAX_DECEL,
    MAX_YAW,
    STOP_RADIUS,
    ESCAPE_SPEED,
    APPROACH_SPEED,
    STALL_TIME,
    FINAL_HEADING,
    DETOUR_DISTANCE,
    REVERSE,
    GUIDE,
    LIMIT_ESCAPE_SPEED,
) = range(17)


def pack_params(params) -> np.ndarray:
    """A :class:`robust.RobustParams` as the float array the kernels read (nan: no final heading)."""
    f = params.flow
    final = np.nan if params.final_heading_rad is None else params.final_heading_rad
    return np.array(
        [
            f.step_s,
            f.V_mps,
            f.Qe,
            f.Qs,
            f.d_m,
            params.max_accel_mps2,
            params.max_decel_mps2,
            params.max_yaw_rate_radps,
            params.stop_radius_m,
            params.escape_speed_mps,
            params.approach_speed_mps,
            params.stall_time_s,
            final,
            params.detour_distance_m,
            float(params.reverse),
            float(params.guide),
            min(params.escape_speed_mps, params.limit_escape_speed_mps),
        ]
    )


# -- scalar helpers with numpy's semantics ---------------------------------------------------------


@numba.njit(**JIT)
def _div(a, b):
    """``a / b`` for complex numbers, inf or nan instead of an exception when ``b`` is 0."""
    den = b.real * b.real + b.imag * b.imag
    return complex((a.real * b.real + a.imag * b.imag) / den, (a.imag * b.real - a.real * b.imag) / den)


@numba.njit(**JIT)
def _maximum(a, b):
    """np.maximum: nan if either is nan."""
    if a != a or b != b:
        return math.nan
    return a if a >= b else b


@numba.njit(**JIT)
def _minimum(a, b):
    """np.minimum: nan if either is nan."""
    if a != a or b != b:
        return math.nan
    return a if a <= b else b


@numba.njit(**JIT)
def _fmin(a, b):
    """np.fmin: the other one if one is nan."""
    if a != a:
        return b
    if b != b:
        return a
    return a if a <= b else b


@numba.njit(**JIT)
def _fmax(a, b):
    """np.fmax: the other one if one is nan."""
    if a != a:
        return b
    if b != b:
        return a
    return a if a >= b else b


@numba.njit(**JIT)
def _sign(x):
    """np.sign of a float (nan stays nan)."""
    if x > 0:
        return 1.0
    if x < 0:
        return -1.0
    return x  # 0.0, -0.0 or nan


@numba.njit(**JIT)
def _wrap(angle):
    """planner.wrap_angle: to [-pi, pi)."""
    return (angle + math.pi) % TWO_PI - math.pi


@numba.njit(**JIT)
def _angle(w):
    return math.atan2(w.imag, w.real)


@numba.njit(**JIT)
def _unit(velocity, heading):
    """robust._unit: unit vector along ``velocity``; ``heading`` where it is zero or not finite."""
    speed = abs(velocity)
    if math.isfinite(speed) and speed > 1e-300:
        return _div(velocity, complex(speed, 0.0))
    return heading


# -- the flow (kernel.flow) ------------------------------------------------------------------------


@numba.njit(**JIT)
def _flow_row(z, heading, target, row, prep, qe, qs, d_m, eq6, nearest_k, work, cwork, chosen):
    """kernel.flow for one robot with the confocal weighting: the (total, sink) velocities; the
    eq. 15 distances (M,) are left in ``work[0]``.

    ``prep``: the (L, M) arrays (rot, crot, four_lam2, lam2, r, r2, turn) of kernel.Prepared;
    ``work`` (3, M), ``cwork`` (2, M) complex and ``chosen`` (k,) int: scratch.
    """
    rot, crot, four_lam2, lam2, r, r2, turn = prep
    m_count = rot.shape[1]
    dist, p, alpha = work[0], work[1], work[2]
    terms_src, terms_sink = cwork[0], cwork[1]
    source = z - d_m * heading
    total_src = 0j
    total_sink = 0j
    for m in range(m_count):
        ro, cr, rr, rr2, fl = rot[row, m], crot[row, m], r[row, m], r2[row, m], four_lam2[row, m]
        lz, ls, lt = z * ro - cr, source * ro - cr, target * ro - cr
        zc, sc, tc = _exterior(lz, fl), _exterior(ls, fl), _exterior(lt, fl)
        c2 = complex(rr2, 0.0)
        d_src = _div(1.0 + 0j, zc - sc) - _div(c2, zc * (c2 - sc.conjugate() * zc))
        d_sink = _div(1.0 + 0j, zc - tc) - _div(c2, zc * (c2 - tc.conjugate() * zc))
        radius = abs(zc)
        foot = zc * (rr / radius)
        if fl == 0.0:  # a circle: J is the identity (lam2 / z = 0 exactly in the general form)
            to_world = turn[row, m]
            dist[m] = math.copysign(abs(lz - foot), radius - rr)
        else:
            l2 = complex(lam2[row, m], 0.0)
            jprime = 1.0 - _div(l2, zc * zc)
            to_world = (jprime if eq6 else _div(1.0 + 0j, jprime.conjugate())) * turn[row, m]
            dist[m] = math.copysign(abs(lz - (foot + _div(l2, foot))), radius - rr)
        terms_src[m] = to_world * d_src.conjugate()
        terms_sink[m] = to_world * d_sink.conjugate()
    _weights(dist, nearest_k, p, alpha, chosen)
    for m in range(m_count):
        total_src += alpha[m] * terms_src[m]
        total_sink += alpha[m] * terms_sink[m]
    sink = qe * (total_sink / TWO_PI)
    total = sink + qs * (total_src / TWO_PI) if qs != 0.0 else sink
    return total, sink


@numba.njit(**JIT)
def _exterior(local, four_lam2):
    """The exterior branch of the inverse Joukowsky map (the principal root's cut is the focal
    segment); a circle's is the identity, taken as such except at its centre, where the general
    form's 0/0 is what numpy gives."""
    if four_lam2 == 0.0 and (local.real != 0.0 or local.imag != 0.0):
        return local
    return local * (0.5 + 0.5 * np.sqrt(1.0 - _div(complex(four_lam2, 0.0), local * local)))


@numba.njit(**JIT)
def _weights(dist, nearest_k, p, alpha, chosen):
    """kernel.weights into ``alpha`` (M,): eq. 15 for the k nearest (k <= 0: all), each exact."""
    m_count = dist.shape[0]
    for m in range(m_count):
        d = _maximum(dist[m], MIN_WEIGHT_DISTANCE_M)
        p[m] = (d * d) * (d * d)
        alpha[m] = 0.0
    if nearest_k <= 0 or nearest_k >= m_count:
        for i in range(m_count):
            alpha[i] = 2.0 * _product(p, p[i])
        return
    _k_smallest(p, nearest_k, chosen)
    for c in range(nearest_k):
        alpha[chosen[c]] = 2.0 * _product(p, p[chosen[c]])


@numba.njit(**JIT)
def _k_smallest(p, k, chosen):
    """Indices of the ``k`` smallest of ``p`` into ``chosen`` (an insertion sort of k slots; nan
    counts as largest, as in np.argpartition)."""
    count = 0
    for m in range(p.shape[0]):
        value = p[m] if p[m] == p[m] else np.inf
        if count == k and not value < _key(p, chosen[k - 1]):
            continue
        slot = count if count < k else k - 1
        while slot > 0 and value < _key(p, chosen[slot - 1]):
            chosen[slot] = chosen[slot - 1]
            slot -= 1
        chosen[slot] = m
        count = min(count + 1, k)


@numba.njit(**JIT)
def _key(p, i):
    return p[i] if p[i] == p[i] else np.inf


@numba.njit(**JIT)
def _product(p, p_i):
    prod = 1.0
    for j in range(p.shape[0]):
        prod *= p[j] / (p_i + p[j])
    return prod


@numba.njit(**JIT)
def _free_flow(z, heading, target, qe, qs, d_m):
    """robust._flow with no obstacle: planner.free_velocity with and without the source."""
    sink = (_div(complex(qe, 0.0), TWO_PI * (z - target))).conjugate()
    if qs == 0.0:
        return sink, sink
    source = z - d_m * heading
    return (
        _div(complex(qe, 0.0), TWO_PI * (z - target)) + _div(complex(qs, 0.0), TWO_PI * (z - source))
    ).conjugate(), sink


# -- regions (robust._off_field, _in_defense, _defense_exits) ------------------------------------------


@numba.njit(**JIT)
def _off_field(z, hx, hy, margin):
    return abs(z.real) > hx - margin or abs(z.imag) > hy - margin


@numba.njit(**JIT)
def _in_rect(z, rect, grow):
    x, y = z.real, z.imag
    return x > rect[0] - grow and x < rect[1] + grow and y > rect[2] - grow and y < rect[3] + grow


@numba.njit(**JIT)
def _in_region_band(z, has_field, hx, hy, defense, margin):
    """robust._in_region_band for one robot."""
    if has_field and _off_field(z, hx, hy, margin):
        return True
    for k in range(defense.shape[0]):  # noqa: SIM110 (no generators in nopython mode)
        if _in_rect(z, defense[k], margin):
            return True
    return False


@numba.njit(**JIT)
def _defense_exits(z, rect, grow, exits):
    """robust._defense_exits for one robot into ``exits`` (4,); returns whether it is inside."""
    x0, x1, y0, y1 = rect[0], rect[1], rect[2], rect[3]
    exits[0] = z.real - (x0 - grow)
    exits[1] = (x1 + grow) - z.real
    exits[2] = z.imag - (y0 - grow)
    exits[3] = (y1 + grow) - z.imag
    inside = exits[0] > 0 and exits[1] > 0 and exits[2] > 0 and exits[3] > 0
    exits[1 if abs(x1) > abs(x0) else 0] = np.inf  # the goal-line side is no way out
    return inside


@numba.njit(**JIT)
def _implicit(z, center, a, b, turn):
    """``(x/a)^2 + (y/b)^2`` of ``z`` in one ellipse's frame: < 1 inside."""
    local = _div(z - center, turn)
    return (local.real / a) ** 2 + (local.imag / b) ** 2


# -- the escape (robust._escape, _exit_blocked, _blend_escape) -----------------------------------------


@numba.njit(**JIT)
def _escape(z, i, shapes, n_soft, active, has_active, hard, has_field, hx, hy, defense, margin):
    """robust._escape for robot ``i``: the unit way out of every band it is in, and the depth.

    ``shapes``: the flow set's (center, a, b, turn), soft ellipses first; ``hard``: likewise.
    """
    center, a, b, turn = shapes
    row = i if center.shape[0] > 1 else 0
    arow = i if active.shape[0] > 1 else 0
    depth = 0.0
    push = 0j
    for m in range(n_soft):
        if has_active and not active[arow, m]:
            continue
        tu = turn[row, m]
        local = _div(z - center[row, m], tu)
        am, bm = a[row, m], b[row, m]
        f = (local.real / am) ** 2 + (local.imag / bm) ** 2
        if f < 1.0:
            d = (1.0 - math.sqrt(f)) * bm + 1e-9
            grad = complex(local.real / am**2, local.imag / bm**2) * tu
            norm = abs(grad)
            outward = _div(grad, complex(norm, 0.0)) if norm > 0 else 1.0 + 0j
            push += d * outward
            depth = max(depth, d)
    limits = np.zeros(2 + defense.shape[0], dtype=np.complex128)  # the region limits' outward normals (0: none)
    if has_field:
        over_x, over_y = abs(z.real) - (hx - margin), abs(z.imag) - (hy - margin)
        push -= _sign(z.real) * max(over_x, 0.0) + 1j * _sign(z.imag) * max(over_y, 0.0)
        depth = _maximum(depth, _maximum(over_x, over_y))
        if over_x > 0:
            limits[0] = -_sign(z.real)
        if over_y > 0:
            limits[1] = -1j * _sign(z.imag)
    exits = np.empty(4)
    for k in range(defense.shape[0]):
        if not _defense_exits(z, defense[k], margin, exits):
            continue
        nearest = 0
        for s in range(1, 4):
            if exits[s] < exits[nearest]:
                nearest = s
        limits[2 + k] = SIDES[nearest]
        if exits[nearest] <= margin:  # in the band outside the area: out by the side it is on
            push += exits[nearest] * SIDES[nearest]
            depth = _maximum(depth, exits[nearest])
            continue
        deeper, other = _exit_blocked(z, i, exits, hard)
        for pass_ in range(2):  # a side with nothing in the way, then one that leads out of the shape
            free = np.empty(4)
            any_free = False
            for s in range(4):
                blocked = deeper[s] or other[s] if pass_ == 0 else deeper[s]
                free[s] = np.inf if blocked else exits[s]
                any_free = any_free or math.isfinite(free[s])
            if any_free:
                exits[:] = free
        best = 0
        for s in range(1, 4):
            if exits[s] < exits[best]:
                best = s
        d = exits[best]
        push += d * SIDES[best]
        depth = _maximum(depth, d)
        limits[2 + k] = SIDES[best]
    for k in range(limits.shape[0]):  # never into a field line or a defense area: slide along it instead
        along = push.real * limits[k].real + push.imag * limits[k].imag
        if along < 0:
            push -= along * limits[k]
    norm = abs(push)
    return (_div(push, complex(norm, 0.0)) if norm > 0 else 0j), depth


@numba.njit(**JIT)
def _exit_blocked(z, i, exits, hard):
    """robust._exit_blocked for robot ``i``: whether each side's way out goes deeper into a hard
    shape it is in, and whether it runs into another; two (4,) bool arrays."""
    center, a, b, turn = hard
    deeper = np.zeros(4, dtype=np.bool_)
    other = np.zeros(4, dtype=np.bool_)
    row = i if center.shape[0] > 1 else 0
    for m in range(center.shape[1]):
        c, am, bm, tu = center[row, m], a[row, m], b[row, m], turn[row, m]
        now = _implicit(z, c, am, bm, tu)
        for s in range(4):
            reach = exits[s] if math.isfinite(exits[s]) else 0.0
            for t in EXIT_SAMPLES:
                f = _implicit(z + (SIDES[s] * reach) * t, c, am, bm, tu)
                if now < 1.0 and f < now - 1e-9:
                    deeper[s] = True
                if now >= 1.0 and f < 1.0:
                    other[s] = True
    return deeper, other


@numba.njit(**JIT)
def _blend_escape(direction, escape, depth, margin):
    """robust._blend_escape for one robot."""
    if not depth > 0:
        return direction
    along = direction * escape.conjugate()
    inward = min(along.real, 0.0)
    slide = direction - inward * escape
    if abs(slide) < 0.5:
        slide = escape * (1j if along.imag >= 0 else -1j)
    w = min(max(depth / margin, 0.0), 1.0)
    blended = (1.0 - w) * slide + w * escape
    norm = abs(blended)
    return _div(blended, complex(norm, 0.0)) if norm > 1e-12 else escape


# -- speed (robust._steer, _wanted_speed, _accelerate, _brake_ahead, _brake_for_region) -----------------


@numba.njit(**JIT)
def _steer(theta, heading_error, goal_error, in_band, special, arrived, speed, prm):
    """robust._steer for one robot: (turn, heading_error, turn_error, reverse)."""
    if not math.isfinite(heading_error):
        heading_error = 0.0
    if not math.isfinite(goal_error):
        goal_error = 0.0
    if goal_error > HEADING_AWAY_RAD and not special:
        heading_error = math.pi / 2  # break the symmetry: turn left
    if arrived:
        final = prm[FINAL_HEADING]
        heading_error = 0.0 if final != final else _wrap(final - theta)
    reverse = in_band and abs(heading_error) > math.pi / 2 + _back_out_rad(speed)
    if reverse:
        heading_error = _wrap(heading_error + math.pi)
    size = abs(heading_error)
    if size > math.pi - 0.15:
        heading_error = size  # no flip-flop
    limit = prm[MAX_YAW] * prm[H]
    turn = min(max(heading_error, -limit), limit)
    turn_error = size if special else max(goal_error, size)
    return turn, heading_error, turn_error, reverse


@numba.njit(**JIT)
def _back_out_rad(speed):
    """robust._back_out_rad for one robot."""
    if speed < -REST_MPS:
        return -BACK_OUT_RAD
    return BACK_OUT_RAD if speed <= REST_MPS else 3.0 * BACK_OUT_RAD


@numba.njit(**JIT)
def _reverses(z, travel, speed, goal, busy, distance, prm):
    """robust._reverses for one robot."""
    if abs(speed) > REST_MPS or busy or not distance > prm[STOP_RADIUS]:
        return False
    return abs(_angle((goal - z) * complex(math.cos(travel), -math.sin(travel)))) > REVERSE_RAD


@numba.njit(**JIT)
def _wanted_speed(distance, heading_error, turn_error, in_band, arrived, escape, prm):
    """robust._wanted_speed for one robot."""
    if arrived:
        return 0.0
    arrival = math.sqrt(2.0 * ARRIVAL_DECEL_SHARE * prm[MAX_DECEL] * max(distance - prm[STOP_RADIUS], 0.0))
    turning = prm[V] * max(math.cos(turn_error), 0.0)
    wanted = min(min(prm[V], arrival), turning)
    if in_band:
        wanted = min(wanted, escape * max(math.cos(heading_error), 0.0))
    return wanted


@numba.njit(**JIT)
def _accelerate(speed, wanted, prm):
    """robust._accelerate for one robot."""
    h = prm[H]
    up = (prm[MAX_ACCEL] if speed >= 0 else prm[MAX_DECEL]) * h
    down = (prm[MAX_DECEL] if speed > 0 else prm[MAX_ACCEL]) * h
    return speed + min(max(wanted - speed, -down), up)


@numba.njit(**JIT)
def _brake_ahead(speed, previous, clearance, closing, prm):
    """robust._brake_ahead for one robot."""
    if not closing > 1e-6:
        return speed
    stoppable = math.sqrt(2.0 * prm[MAX_DECEL] * max(clearance, 0.0) + prm[APPROACH_SPEED] ** 2)
    previous = abs(previous)
    cap = _maximum(stoppable * previous / closing, previous - prm[MAX_DECEL] * prm[H])
    return _sign(speed) * _minimum(abs(speed), cap)


@numba.njit(**JIT)
def _brake_for_region(z, theta, speed, previous, has_field, hx, hy, defense, prm):
    """robust._brake_for_region for one robot."""
    ahead = complex(math.cos(theta), math.sin(theta)) * (-1.0 if speed < 0 else 1.0)
    x, y = z.real, z.imag
    per_x = 1.0 / ahead.real if ahead.real != 0.0 else math.copysign(np.inf, ahead.real)
    per_y = 1.0 / ahead.imag if ahead.imag != 0.0 else math.copysign(np.inf, ahead.imag)
    distance = np.inf
    if has_field:  # leaving the field rectangle from inside
        exits = _fmin((math.copysign(hx, per_x) - x) * per_x, (math.copysign(hy, per_y) - y) * per_y)
        distance = _maximum(exits, 0.0)
    for k in range(defense.shape[0]):  # entering a rectangle from outside (slab method)
        tx0, tx1 = (defense[k, 0] - x) * per_x, (defense[k, 1] - x) * per_x
        ty0, ty1 = (defense[k, 2] - y) * per_y, (defense[k, 3] - y) * per_y
        near = _maximum(_fmin(tx0, tx1), _fmin(ty0, ty1))
        far = _minimum(_fmax(tx0, tx1), _fmax(ty0, ty1))
        if near >= 0 and near <= far:
            distance = _minimum(distance, near)
    brake = prm[MAX_DECEL] * prm[H]
    cap = math.sqrt(brake * brake + 2.0 * prm[MAX_DECEL] * distance) - brake if distance == distance else math.nan
    cap = _maximum(cap, abs(previous) - brake)
    return _sign(speed) * _minimum(abs(speed), cap)


@numba.njit(**JIT)
def near_limits(z, speed, has_field, hx, hy, defense, prm, steps):
    """robust._near_limits: whether any robot may come within braking reach of the field edge or a
    defense area in the next ``steps`` steps."""
    if not has_field and defense.shape[0] == 0:
        return False
    h = prm[H]
    for i in range(z.shape[0]):
        top = _minimum(abs(speed[i]) + prm[MAX_ACCEL] * h * steps, prm[V])
        reach = top * h * (steps + 1) + top * top / (2.0 * prm[MAX_DECEL])
        x, y = z[i].real, z[i].imag
        distance = np.inf
        if has_field:
            distance = _minimum(hx - abs(x), hy - abs(y))
        for k in range(defense.shape[0]):
            dx = _maximum(_maximum(defense[k, 0] - x, x - defense[k, 1]), 0.0)
            dy = _maximum(_maximum(defense[k, 2] - y, y - defense[k, 3]), 0.0)
            distance = _minimum(distance, math.hypot(dx, dy))
        if distance < reach:
            return True
    return False


@numba.njit(**JIT)
def _refused(z, z_next, i, hard, active, has_active, has_field, hx, hy, defense):
    """robust._refused for robot ``i``: the step breaks a hard limit it was not breaking."""
    center, a, b, turn = hard
    row = i if center.shape[0] > 1 else 0
    arow = i if active.shape[0] > 1 else 0
    now_in = False
    after_in = False
    for m in range(center.shape[1]):
        if has_active and not active[arow, m]:
            continue
        now_in = now_in or _implicit(z, center[row, m], a[row, m], b[row, m], turn[row, m]) < 1.0
        after_in = after_in or _implicit(z_next, center[row, m], a[row, m], b[row, m], turn[row, m]) < 1.0
    if after_in and not now_in:
        return True
    if has_field and _off_field(z_next, hx, hy, 0.0) and not _off_field(z, hx, hy, 0.0):
        return True
    for k in range(defense.shape[0]):  # noqa: SIM110 (no generators in nopython mode)
        if _in_rect(z_next, defense[k], 0.0) and not _in_rect(z, defense[k], 0.0):
            return True
    return False


# -- the detour (robust._detour_target, grid.grid_path, grid.farthest_visible) ----------------------

LINE_SAMPLES = np.linspace(0.0, 1.0, 32)  # robust._detour_target's look along the straight way
VISIBLE_SAMPLES = np.linspace(0.0, 1.0, 24)  # grid.farthest_visible's samples of each segment
NEIGHBOURS = np.array([(di, dj) for di, dj, _ in GRID_NEIGHBOURS], dtype=np.int64)
NEIGHBOUR_STEPS = np.array([w for _, _, w in GRID_NEIGHBOURS])


@numba.njit(**JIT)
def _live_soft(i, shapes, n_soft, active, has_active):
    """Robot ``i``'s soft ellipses (the ones its detour must go around): (4, S) complex rows
    centre, a, b, turn."""
    center, a, b, turn = shapes
    row = i if center.shape[0] > 1 else 0
    arow = i if active.shape[0] > 1 else 0
    live = np.empty((4, n_soft), dtype=np.complex128)
    count = 0
    for m in range(n_soft):
        if has_active and not active[arow, m]:
            continue
        live[0, count], live[1, count] = center[row, m], a[row, m]
        live[2, count], live[3, count] = b[row, m], turn[row, m]
        count += 1
    return live[:, :count]


@numba.njit(**JIT)
def _free(p, soft, region):
    """grid.free_cells for one point: outside every soft shape, the field band and the areas.

    ``region``: ``(has_field, hx, hy, defense, margin)`` as :func:`plan_steps` takes them."""
    for m in range(soft.shape[1]):
        if _implicit(p, soft[0, m], soft[1, m].real, soft[2, m].real, soft[3, m]) < 1.0:
            return False
    return not _in_region_band(p, *region)


@numba.njit(**JIT)
def _arange(start, stop, step):
    """np.arange(start, stop, step) for floats, value for value: numpy fills ``start + i * delta``
    with ``delta = (start + step) - start``, not ``step``."""
    n = max(math.ceil((stop - start) / step), 0)
    out = np.empty(n)
    delta = (start + step) - start
    for i in range(n):
        out[i] = start if i == 0 else start + i * delta
    return out


@numba.njit(**JIT)
def _cell(v, axis):
    """grid._cell along one axis."""
    return int(min(max(np.rint((v - axis[0]) / (axis[1] - axis[0])), 0.0), axis.shape[0] - 1))


@numba.njit(**JIT)
def _free_grid(xs, ys, soft, region):
    """grid.free_cells at every cell centre ``xs[i] + 1j ys[j]``: (X, Y) bool.

    Each ellipse is tested only on the cells of the square of half side ``a`` (+ a cell) around
    it: every cell outside lies farther than ``a`` from the centre, outside the ellipse. That is
    a few hundred tests per obstacle instead of one per cell of the field.
    """
    none = np.zeros((4, 0), dtype=np.complex128)
    free = np.empty((xs.shape[0], ys.shape[0]), dtype=np.bool_)
    for i in range(xs.shape[0]):
        for j in range(ys.shape[0]):
            free[i, j] = _free(complex(xs[i], ys[j]), none, region)
    step_x, step_y = xs[1] - xs[0], ys[1] - ys[0]
    for m in range(soft.shape[1]):
        c, a = soft[0, m], soft[1, m].real
        i0 = max(math.floor((c.real - a - xs[0]) / step_x) - 1, 0)
        i1 = min(math.ceil((c.real + a - xs[0]) / step_x) + 1, xs.shape[0] - 1)
        j0 = max(math.floor((c.imag - a - ys[0]) / step_y) - 1, 0)
        j1 = min(math.ceil((c.imag + a - ys[0]) / step_y) + 1, ys.shape[0] - 1)
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                if free[i, j] and _implicit(complex(xs[i], ys[j]), c, a, soft[2, m].real, soft[3, m]) < 1.0:
                    free[i, j] = False
    return free


@numba.njit(**JIT)
def _nearest_free(ci, cj, free, xs, ys):
    """grid._nearest_free: the cell itself when free, else the free cell closest to its centre
    (the first in row-major order on a tie); (-1, -1) when no cell is free."""
    if free[ci, cj]:
        return ci, cj
    best, bi, bj = np.inf, -1, -1
    here = complex(xs[ci], ys[cj])
    for i in range(free.shape[0]):
        for j in range(free.shape[1]):
            if free[i, j]:
                d = abs(complex(xs[i], ys[j]) - here)
                if d < best:
                    best, bi, bj = d, i, j
    return bi, bj


@numba.njit(**JIT)
def _distances(free, gi, gj, si, sj):
    """grid._wavefront's cell distances to the goal, by Dijkstra instead of repeated sweeps.

    Both solve ``cost = min over neighbours (cost + step)`` in the same floating-point sums, so
    the values are the same; Dijkstra stops once the start is settled: every cell cheaper than
    the start (all the read-out can pick) is final by then.
    """
    nx, ny = free.shape
    cost = np.full((nx, ny), np.inf)
    done = np.zeros((nx, ny), dtype=np.bool_)
    cost[gi, gj] = 0.0
    heap = [(0.0, gi * ny + gj)]
    while heap:
        c, index = heapq.heappop(heap)
        i, j = index // ny, index % ny
        if done[i, j]:
            continue
        done[i, j] = True
        if i == si and j == sj:
            break
        for k in range(NEIGHBOURS.shape[0]):
            ni, nj = i + NEIGHBOURS[k, 0], j + NEIGHBOURS[k, 1]
            if 0 <= ni < nx and 0 <= nj < ny and free[ni, nj] and not done[ni, nj]:
                candidate = c + NEIGHBOUR_STEPS[k]
                if candidate < cost[ni, nj]:
                    cost[ni, nj] = candidate
                    heapq.heappush(heap, (candidate, ni * ny + nj))
    return cost


@numba.njit(**JIT)
def _grid_path(z, goal, ex, ey, soft, region, nearest):
    """grid.grid_path on the rectangle of half size ``ex, ey``: (P,) complex cell centres from
    near ``z`` to ``goal`` (``nearest``: or to the reached cell nearest it); empty when there is
    no path."""
    xs = _arange(-ex, ex + 1e-9, RESOLUTION_M)
    ys = _arange(-ey, ey + 1e-9, RESOLUTION_M)
    free = _free_grid(xs, ys, soft, region)
    none = np.empty(0, dtype=np.complex128)
    si, sj = _nearest_free(_cell(z.real, xs), _cell(z.imag, ys), free, xs, ys)
    gi, gj = _nearest_free(_cell(goal.real, xs), _cell(goal.imag, ys), free, xs, ys)
    if si < 0 or gi < 0:
        return none
    cost = _distances(free, gi, gj, si, sj)
    if not math.isfinite(cost[si, sj]):
        if not nearest:
            return none
        gi, gj = _nearest_reached(_distances(free, si, sj, -1, -1), goal, xs, ys)
        cost = _distances(free, gi, gj, si, sj)
    path = np.empty(free.size, dtype=np.complex128)
    path[0] = complex(xs[si], ys[sj])
    length, i, j = 1, si, sj
    while not (i == gi and j == gj) and length < free.size:
        bi, bj, best = -1, -1, cost[i, j]
        for k in range(NEIGHBOURS.shape[0]):
            ni, nj = i + NEIGHBOURS[k, 0], j + NEIGHBOURS[k, 1]
            if 0 <= ni < free.shape[0] and 0 <= nj < free.shape[1] and cost[ni, nj] < best:
                bi, bj, best = ni, nj, cost[ni, nj]
        if bi < 0:
            return none
        i, j = bi, bj
        path[length] = complex(xs[i], ys[j])
        length += 1
    return path[:length]


@numba.njit(**JIT)
def _nearest_reached(cost, goal, xs, ys):
    """The cell of finite ``cost`` whose centre is nearest ``goal`` (the first in row-major order
    on a tie, as np.argmin)."""
    best, bi, bj = np.inf, -1, -1
    for i in range(cost.shape[0]):
        for j in range(cost.shape[1]):
            if math.isfinite(cost[i, j]):
                d = abs(complex(xs[i], ys[j]) - goal)
                if d < best:
                    best, bi, bj = d, i, j
    return bi, bj


@numba.njit(**JIT)
def _farthest_visible(path, soft, region):
    """grid.farthest_visible from the path's first point: the farthest point in plain sight."""
    z = path[0]
    for p in range(path.shape[0] - 1, -1, -1):
        visible = True
        for t in VISIBLE_SAMPLES[1:]:  # the robot's own cell may be in a band
            if not _free(z + (path[p] - z) * t, soft, region):
                visible = False
                break
        if visible:
            return path[p]
    return path[min(path.shape[0] - 1, 3)]


@numba.njit(**JIT)
def _detour_target(z, goal, i, detours, shapes, n_soft, active, has_active, region, prm):
    """robust._detour_target for robot ``i``: the farthest visible point of a grid path to the
    goal (or to the reached cell nearest it), the goal itself when the way is clear, a side step
    when the robot reaches no free cell."""
    aim, found = _grid_aim(z, goal, _live_soft(i, shapes, n_soft, active, has_active), region, True)
    if found:
        return aim
    side = 1j if detours % 2 == 0 else -1j
    angle = _angle(goal - z)
    return z + prm[DETOUR_DISTANCE] * side * complex(math.cos(angle), math.sin(angle))


@numba.njit(**JIT)
def _grid_aim(z, goal, soft, region, nearest):
    """robust._grid_aim: ``(point, found)``, the goal when the way is clear, else the farthest
    visible point of a grid path to it (``nearest``: or to the reached cell nearest it); found
    False when there is no path."""
    has_field, hx, hy = region[0], region[1], region[2]
    clear = True
    for t in LINE_SAMPLES:
        if not _free(z + (goal - z) * t, soft, region):
            clear = False
            break
    if clear:
        return goal, True
    if has_field:
        ex, ey = hx, hy
    else:
        ex, ey = max(abs(z.real), abs(goal.real)) + 2.0, max(abs(z.imag), abs(goal.imag)) + 2.0
    path = _grid_path(z, goal, ex, ey, soft, region, nearest)
    if path.shape[0] < 2:
        return (path[0], True) if nearest and path.shape[0] == 1 else (goal, False)
    return _farthest_visible(path, soft, region), True


@numba.njit(**JIT)
def _visible_row(z, point, i, shapes, n_soft, active, has_active, region):
    """robust._visible for robot ``i``: the segment from ``z`` to ``point`` meets none of its soft
    ellipses (read in place, no :func:`_live_soft` copy) and no band (those ``z`` is in left out)."""
    center, a, b, turn = shapes
    row = i if center.shape[0] > 1 else 0
    arow = i if active.shape[0] > 1 else 0
    for m in range(n_soft):
        if has_active and not active[arow, m]:
            continue
        if _blocks(z, point, center[row, m], a[row, m], b[row, m], turn[row, m]):
            return False
    return _region_visible(z, point, region)


@numba.njit(**JIT)
def _blocks(z, point, c, a, b, turn):
    """Whether the segment from ``z`` (outside the ellipse) to ``point`` enters the ellipse."""
    local0, local1 = _div(z - c, turn), _div(point - c, turn)
    q0 = complex(local0.real / a, local0.imag / b)  # the ellipse's frame scaled to a unit circle
    q1 = complex(local1.real / a, local1.imag / b)
    d = q1 - q0
    length2 = d.real * d.real + d.imag * d.imag
    t = -(q0.real * d.real + q0.imag * d.imag) / (length2 if length2 > 0 else 1.0)
    t = min(max(t, 0.0), 1.0)
    return abs(q0 + t * d) < 1.0 and abs(q0) >= 1.0


@numba.njit(**JIT)
def _region_visible(z, point, region):
    """The field-band and defense-area part of :func:`_visible_row`."""
    has_field, hx, hy, defense, margin = region
    if has_field:
        lx, ly = hx - margin, hy - margin
        inside = abs(z.real) <= lx and abs(z.imag) <= ly
        if inside and not (abs(point.real) <= lx and abs(point.imag) <= ly):
            return False
    for k in range(defense.shape[0]):
        r = defense[k]
        if _crosses_rect(z, point, r[0] - margin, r[1] + margin, r[2] - margin, r[3] + margin):
            return False
    return True


@numba.njit(**JIT)
def _crosses_rect(z, point, x0, x1, y0, y1):
    """robust._crosses_rect."""
    if x0 < z.real < x1 and y0 < z.imag < y1:
        return False
    low, high = 0.0, 1.0
    for axis in range(2):
        start = z.real if axis == 0 else z.imag
        step = (point.real if axis == 0 else point.imag) - start
        lo, hi = (x0, x1) if axis == 0 else (y0, y1)
        if step == 0.0:
            if not lo < start < hi:
                return False
            continue
        t0, t1 = (lo - start) / step, (hi - start) / step
        if t0 > t1:
            t0, t1 = t1, t0
        low, high = max(low, t0), min(high, t1)
    return low < high


@numba.njit(**JIT)
def _guide(z, goal, guide, age, previous_goal, due, i, shapes, n_soft, active, has_active, region):
    """robust._guides for robot ``i``, not detouring: ``(guide, age)`` after this step (the age
    already advanced by h; ``due``: a check is due on this step)."""
    if abs(guide) < np.inf and not due:
        return guide, age
    if _visible_row(z, goal, i, shapes, n_soft, active, has_active, region):
        return goal, age
    stale = age >= GUIDE_PERIOD_S or not (abs(guide) < np.inf) or guide == previous_goal
    stale = stale or abs(guide - z) < GUIDE_NEAR_M
    stale = stale or not _visible_row(z, guide, i, shapes, n_soft, active, has_active, region)
    if stale and age >= GUIDE_MIN_S:
        aim, found = _grid_aim(z, goal, _live_soft(i, shapes, n_soft, active, has_active), region, False)
        return (aim if found else goal), 0.0
    if not (abs(guide) < np.inf):
        return goal, age
    return guide, age


# -- the interval (robust.step, robust.plan_interval) ----------------------------------------------


@numba.njit(**JIT)
def plan_steps(
    sc,
    sf,
    goal,
    fc,
    ff,
    hc,
    hf,
    n_soft,
    active,
    has_active,
    has_field,
    hx,
    hy,
    defense,
    margin,
    prm,
    nearest_k,
    eq6,
    near,
    count,
    oc,
    of,
    mode_out,
    blocked_out,
):
    """``count`` robust steps of N robots (robust.step, repeated as robust.plan_interval does).

    Arguments are few flat arrays, because numba types each argument on every call and a tuple
    costs far more there than an array:

    * ``sc`` (4, N) complex: z, goal, detour target, guide; ``sf`` (10, N): theta, speed, t, best
      distance, time since progress, detour time left, clearance, detours, reversed, guide age
      (robust.RobotState's rows). Updated in place.
    * ``goal`` (N,): the reachable goals of this interval.
    * ``fc`` (5, L, M) complex: kernel.Prepared's rot, crot, turn (parked), the flow set's centre and
      turn; ``ff`` (6, L, M): four_lam2, lam2, r, r2, and the flow set's a and b. Soft shapes first
      (``n_soft``), then plates. ``hc`` (2, Lh, Mh): hard centres and turns; ``hf``: a and b.
    * ``active`` (L, M) bool, read when ``has_active``: which shapes count for each robot.
    * the region: field half extents ``hx, hy`` (when ``has_field``), ``defense`` (K, 4), ``margin``.
    * ``prm``: :func:`pack_params`; ``near``: whether the region brake applies (robust._near_limits).
    * ``oc`` (N,) complex: the last step's velocity; ``of`` (2, N): travelled distance and turned
      angle (accumulated); ``mode_out`` (N,) int and ``blocked_out`` (N,) bool: the last step's
      mode and whether it was refused.
    """
    z, state_goal, detour_target, guide = sc[0], sc[1], sc[2], sc[3]
    theta, speed, t, best, since, detour_left, clearance = sf[0], sf[1], sf[2], sf[3], sf[4], sf[5], sf[6]
    reversed_, guide_age = sf[8], sf[9]
    region = (has_field, hx, hy, defense, margin)
    prep = (fc[0], fc[1], ff[0], ff[1], ff[2], ff[3], fc[2])
    shapes = (fc[3], ff[4], ff[5], fc[4])
    hard = (hc[0], hf[0], hf[1], hc[1])
    travelled, turned, velocity_out = of[0], of[1], oc
    n = z.shape[0]
    m_count = fc.shape[2]
    h = prm[H]
    work = np.empty((3, max(m_count, 1)))
    cwork = np.empty((2, max(m_count, 1)), dtype=np.complex128)
    chosen = np.empty(max(nearest_k, 1), dtype=np.int64)
    wanted = np.empty(n, dtype=np.complex128)
    sink = np.empty(n, dtype=np.complex128)
    clear = np.empty(n)
    distance = np.empty(n)
    in_band = np.empty(n, dtype=np.bool_)
    at_limit = np.empty(n, dtype=np.bool_)
    new_best = np.empty(n)
    new_since = np.empty(n)
    new_left = np.empty(n)
    travel = np.empty(n)  # the heading of travel: theta, or theta + pi when reversed
    for _ in range(count):
        # progress and detours (robust._track_progress)
        for i in range(n):
            distance[i] = abs(goal[i] - z[i])
            new_goal = not (abs(goal[i] - state_goal[i]) <= 1e-9)
            b = distance[i] if new_goal else best[i]
            improved = distance[i] < b - 0.05
            new_best[i] = distance[i] if improved else b
            new_since[i] = 0.0 if (new_goal or improved) else since[i] + h
            left = detour_left[i]
            reached = False
            if left > 0:
                if new_goal:
                    left = 0.0
                reached = left > 0 and abs(detour_target[i] - z[i]) < WAYPOINT_M
                if reached:
                    left = 0.0
            new_left[i] = left
            far = distance[i] > 2 * prm[STOP_RADIUS] + 0.05
            stalled = new_since[i] > prm[STALL_TIME] and far and left <= 0
            if stalled or (reached and far):  # stuck, or at a detour's waypoint: the next one, if still needed
                target = _detour_target(z[i], goal[i], i, sf[7, i], shapes, n_soft, active, has_active, region, prm)
                new_best[i], new_since[i] = distance[i], 0.0
                # a waypoint reached already (the nearest the robot can get): it waits under its flow
                waits = abs(target - z[i]) < WAYPOINT_M
                new_left[i] = 0.0 if waits else 2.0 * abs(target - z[i]) / prm[ESCAPE_SPEED] + 1.0
                detour_target[i] = target
                sf[7, i] += 1.0
            if prm[GUIDE] <= 0:  # where the flow's sink goes (robust._guides)
                guide[i], guide_age[i] = goal[i], 0.0
            elif new_left[i] > 0:
                guide_age[i] += h
            else:
                due = math.floor((t[i] + h) / GUIDE_MIN_S) != math.floor(t[i] / GUIDE_MIN_S)
                guide[i], guide_age[i] = _guide(z[i], goal[i], guide[i], guide_age[i] + h, state_goal[i], due, i,
                                                shapes, n_soft, active, has_active, region)  # fmt: skip
        for i in range(n):  # which way each robot drives (robust._reverses)
            travel[i] = theta[i] + (math.pi if reversed_[i] > 0 else 0.0)
            banded = clearance[i] < 0 or _in_region_band(z[i], *region)
            if prm[REVERSE] > 0 and _reverses(z[i], travel[i], speed[i], goal[i], new_left[i] > 0 or banded,
                                              distance[i], prm):  # fmt: skip
                reversed_[i] = 0.0 if reversed_[i] > 0 else 1.0
                travel[i] += math.pi
                speed[i] = -speed[i]  # the same motion, seen the other way
        any_detour = False
        any_band = False
        for i in range(n):  # the flow (robust._flow) and who is in a band
            heading = complex(math.cos(travel[i]), math.sin(travel[i]))
            detouring = new_left[i] > 0
            any_detour = any_detour or detouring
            target = detour_target[i] if detouring else guide[i]
            if m_count:
                row = i if fc.shape[1] > 1 else 0
                wanted[i], sink[i] = _flow_row(
                    z[i], heading, target, row, prep, prm[QE], prm[QS], prm[D], eq6, nearest_k, work, cwork, chosen
                )
                c = np.inf
                for m in range(n_soft):
                    c = _minimum(c, work[0, m])
                clear[i] = c
            else:
                wanted[i], sink[i] = _free_flow(z[i], heading, target, prm[QE], prm[QS], prm[D])
                clear[i] = np.inf
            if detouring:  # a detour waypoint is in plain sight: head straight at it
                wanted[i] = detour_target[i] - z[i]
            at_limit[i] = _in_region_band(z[i], has_field, hx, hy, defense, margin)
            in_band[i] = clear[i] < 0 or at_limit[i]
            any_band = any_band or in_band[i]
        for i in range(n):
            zi, th = z[i], theta[i]
            heading = complex(math.cos(travel[i]), math.sin(travel[i]))
            detouring = new_left[i] > 0
            w = wanted[i]
            if any_band:
                escape, depth = _escape(
                    zi, i, shapes, n_soft, active, has_active, hard, has_field, hx, hy, defense, margin
                )
                if at_limit[i] and not detouring:  # robust.step: the flow just inside the plate
                    inside = zi + escape * (depth + INSIDE_M)
                    target = guide[i]
                    if m_count:
                        row = i if fc.shape[1] > 1 else 0
                        sink[i] = _flow_row(inside, heading, target, row, prep, prm[QE], prm[QS], prm[D], eq6,
                                            nearest_k, work, cwork, chosen)[1]  # fmt: skip
                    else:
                        sink[i] = _free_flow(inside, heading, target, prm[QE], prm[QS], prm[D])[1]
                along = w if detouring else sink[i]  # robust.step: no source in a band
                w = _blend_escape(_unit(along, heading), escape, depth, margin)
            heading_error = _angle(w * heading.conjugate())
            goal_error = abs(_angle(sink[i] * heading.conjugate()))  # the source only delays this turn
            closing = (clearance[i] - clear[i]) / h
            arrived = distance[i] <= prm[STOP_RADIUS] and not detouring
            special = in_band[i] or detouring
            steering = min(speed[i], 0.0) if detouring else speed[i]  # robust.step's steering_mps
            turn, heading_error, turn_error, reverse = _steer(
                th, heading_error, goal_error, in_band[i], special, arrived, steering, prm
            )
            theta_next = travel[i] + turn
            escape = prm[LIMIT_ESCAPE_SPEED] if at_limit[i] else prm[ESCAPE_SPEED]
            wanted_speed = _wanted_speed(distance[i], heading_error, turn_error, in_band[i], arrived, escape, prm)
            if reverse:
                wanted_speed = -wanted_speed
            v = _brake_ahead(_accelerate(speed[i], wanted_speed, prm), speed[i], clear[i], closing, prm)
            if near:
                v = _brake_for_region(zi, theta_next, v, speed[i], has_field, hx, hy, defense, prm)
            velocity = v * complex(math.cos(theta_next), math.sin(theta_next))
            z_next = zi + h * velocity
            blocked = False
            if any_band:  # only near a hard shape can a step of V h < margin reach one
                blocked = _refused(zi, z_next, i, hard, active, has_active, has_field, hx, hy, defense)
                if blocked:
                    z_next, v, velocity = zi, 0.0, 0j
            mode = ARRIVED if arrived else NORMAL
            if in_band[i]:
                mode = ESCAPING
            elif detouring:
                mode = DETOUR
            theta_wrapped = _wrap(th + turn)
            travelled[i] += -v * h if reversed_[i] > 0 else v * h  # along the orientation
            turned[i] += _wrap(theta_wrapped - th)
            mode_out[i], velocity_out[i], blocked_out[i] = mode, velocity, blocked
            z[i], theta[i], speed[i], t[i] = z_next, theta_wrapped, v, t[i] + h
            state_goal[i], best[i], since[i] = goal[i], new_best[i], new_since[i]
            detour_left[i] = max(new_left[i] - h, 0.0) if any_detour else new_left[i]
            clearance[i] = clear[i]


@numba.njit(**JIT)
def interval(sc, sf, target, fc, ff, hc, hf, n_soft, active, has_active, soft_c, soft_f, has_field, hx, hy,
             defense, margin, prm, nearest_k, eq6, until_t_s):  # fmt: skip
    """robust.run_interval in one call: the targets moved out of the shapes
    (:func:`reachable_targets`), then the steps up to ``until_t_s`` (at least one;
    :func:`plan_steps` with :func:`near_limits`' brake flag), ``sc``/``sf`` updated in place.

    Arguments as :func:`plan_steps`' plus ``target`` (N,) and the soft shapes ``soft_c``, ``soft_f``
    of :func:`reachable_targets`. Returns ``(goal, adjusted, count, velocity, travelled_turned,
    mode, blocked)``: the goals (N,) and whether each moved, the step count and plan_steps' outputs.
    """
    goal, adjusted = reachable_targets(target, soft_c, soft_f, has_field, hx, hy, defense, margin)
    count = max(1, round((until_t_s - sf[2].max()) / prm[H]))
    near = near_limits(sc[0], sf[1], has_field, hx, hy, defense, prm, count)
    n = sc.shape[1]
    velocity = np.zeros(n, dtype=np.complex128)
    travelled_turned = np.zeros((2, n))
    mode = np.zeros(n, dtype=np.int64)
    blocked = np.zeros(n, dtype=np.bool_)
    plan_steps(sc, sf, goal, fc, ff, hc, hf, n_soft, active, has_active, has_field, hx, hy, defense, margin, prm,
               nearest_k, eq6, near, count, velocity, travelled_turned, mode, blocked)  # fmt: skip
    return goal, adjusted, count, velocity, travelled_turned, mode, blocked


@numba.njit(**JIT)
def reachable_targets(target, soft_c, soft_f, has_field, hx, hy, defense, margin):
    """robust.reachable_target: targets (N,) inside a soft shape, off the field or in a defense
    area moved to the nearest point a little outside (three passes for overlapping shapes).
    ``soft_c`` (2, L, M): centres and turns of the soft shapes (L = 1: every robot's, L = N: row
    i robot i's own); ``soft_f``: their a and b. Returns the goals (N,) and whether each moved (N,)."""
    center, turn, a, b = soft_c[0], soft_c[1], soft_f[0], soft_f[1]
    eps = 1e-3
    goal = target.copy()
    exits = np.empty(4)
    for i in range(goal.shape[0]):
        g = goal[i]
        row = i if center.shape[0] > 1 else 0
        for _ in range(3):  # a pass that moves nothing would move nothing again
            moved = False
            k, best = -1, 1.0
            for m in range(center.shape[1]):
                f = _implicit(g, center[row, m], a[row, m], b[row, m], turn[row, m])
                if f < best:
                    k, best = m, f
            if k >= 0:
                foot = _nearest_outline_point(g, center[row, k], a[row, k], b[row, k], turn[row, k])
                outward = foot - center[row, k]
                norm = max(abs(outward), 1e-12)
                g = foot + complex(eps * outward.real / norm, eps * outward.imag / norm)
                moved = True
            if has_field:
                x, y = g.real, g.imag
                lx, ly = hx - margin - eps, hy - margin - eps
                clamped = complex(min(max(x, -lx), lx), min(max(y, -ly), ly))
                moved = moved or clamped != g
                g = clamped
            for r in range(defense.shape[0]):
                if not _defense_exits(g, defense[r], margin + eps, exits):
                    continue
                side = 0
                for s in range(1, 4):
                    if exits[s] < exits[side]:
                        side = s
                g = g + exits[side] * SIDES[side]
                moved = True
            if not moved:
                break
        goal[i] = g
    return goal, np.abs(goal - target) > 1e-12


@numba.njit(**JIT)
def _nearest_outline_point(z, center, a, b, turn):
    """obstacles.nearest_boundary_point for one point and one shape (8 iterations)."""
    p = _div(z - center, turn)
    px, py = abs(p.real), abs(p.imag)
    plate = b <= 1e-9 * a
    if plate:
        fx, fy = min(px, a), 0.0
    else:
        tx = ty = math.sqrt(0.5)
        ca, cb = (a * a - b * b) / a, (a * a - b * b) / b
        for _ in range(8):  # obstacles._ellipse_foot
            ex, ey = ca * tx**3, -cb * ty**3
            qx, qy = px - ex, py - ey
            scale = math.hypot(a * tx - ex, b * ty - ey) / max(math.hypot(qx, qy), 1e-300)
            tx = min(max((qx * scale + ex) / a, 1e-300), 1.0)
            ty = min(max((qy * scale + ey) / b, 1e-300), 1.0)
            norm = math.hypot(tx, ty)
            tx, ty = tx / norm, ty / norm
        fx, fy = a * tx, b * ty
    sx = -1.0 if p.real < 0 else 1.0
    sy = -1.0 if p.imag < 0 else 1.0
    return center + turn * complex(fx * sx, fy * sy)


# -- offset shapes (offset._ellipse_growth_m) ---------------------------------------------------------


@numba.njit(**JIT)
def ellipse_growth_m(
    a, b, delta, floor, cos2, sin2, radial_factor, tangential_factor, sin2_mid, cos_mid, sin_mid, bisections, safety
):
    """offset._ellipse_growth_m for non-circles (n,): the growth of both semi-axes, m.

    The angle tables (K + 1 normals, K mid-angles) and factors come from :mod:`offset`, computed
    there with numpy, so both versions do the same arithmetic on the same numbers.
    """
    n, k = a.shape[0], sin2_mid.shape[0]
    grow = np.empty(n)
    x2 = np.empty(k)
    y2 = np.empty(k)
    for i in range(n):
        ai, bi = a[i], b[i]
        d = max(delta[i], floor * ai)
        lo, hi = -np.inf, -np.inf
        h_prev = math.sqrt((ai * ai) * cos2[0] + (bi * bi) * sin2[0])
        for j in range(k):
            h_next = math.sqrt((ai * ai) * cos2[j + 1] + (bi * bi) * sin2[j + 1])
            hsum = h_prev + h_next
            radial = (hsum + 2.0 * d) * radial_factor
            tangential = (tangential_factor * (ai * ai - bi * bi)) * (sin2_mid[j] / hsum)
            x = radial * cos_mid[j] - tangential * sin_mid[j]
            y = radial * sin_mid[j] + tangential * cos_mid[j]
            x2[j], y2[j] = x * x, y * y
            lo = max(lo, max(x - ai, y - bi))
            hi = max(hi, max(SQRT2 * x - ai, SQRT2 * y - bi))
            h_prev = h_next
        lo = max(lo, d)
        hi = max(hi, lo)
        for _ in range(bisections):
            mid = 0.5 * (lo + hi)
            big_a = ai + mid
            ratio = (big_a / (bi + mid)) ** 2
            limit = big_a * big_a
            inside = True
            for j in range(k):  # the first vertex outside decides, as the maximum would
                if not x2[j] + y2[j] * ratio <= limit:
                    inside = False
                    break
            if inside:
                hi = mid
            else:
                lo = mid
        g = max(hi * (1.0 + safety) + safety * 1e-3 * ai, delta[i])
        grow[i] = g if delta[i] > 0 else 0.0
    return grow


SQRT2 = math.sqrt(2.0)


GROWTH_SLOTS = 1 << 12  # a 300 s match meets a few hundred rounded shapes; a full table overwrites
_PROBES = 8  # slots tried per key before the first of them is overwritten


class GrowthTable(NamedTuple):
    """A fixed-size hash table of offset growths that :func:`scene` reads and fills, kept by the
    caller between frames: ``keys`` (S, 3), as offset._cached_growth_m's (ceil(a / quantum),
    ceil(b / quantum), offset), NaN where empty; ``growths`` (S,) the rounded shape's growth, m.
    Plain arrays, not a typed dict: numba compiles a typed dict's code in every process (~0.5 s)."""

    keys: np.ndarray
    growths: np.ndarray


def growth_table() -> GrowthTable:
    """An empty :class:`GrowthTable` of :data:`GROWTH_SLOTS` slots."""
    return GrowthTable(np.full((GROWTH_SLOTS, 3), np.nan), np.zeros(GROWTH_SLOTS))


_NO_TABLE = GrowthTable(np.full((1, 3), np.nan), np.zeros(1))  # what scene gets when the caller keeps none


def scene_table(cache) -> tuple:
    """``(keys, growths, keep)`` for :func:`scene`: the caller's :class:`GrowthTable`, or an unused stand-in."""
    if isinstance(cache, GrowthTable):
        return cache.keys, cache.growths, True
    return _NO_TABLE.keys, _NO_TABLE.growths, False


@numba.njit(**JIT)
def _slot(keys, ka, kb, d):
    """The slot of key (ka, kb, d) in a :class:`GrowthTable`'s ``keys``: where it is, else the first
    empty slot probed, else the first probed (to overwrite); and whether the key is there."""
    size = keys.shape[0]
    h = (np.int64(ka) * 73856093) ^ (np.int64(kb) * 19349663) ^ (np.int64(d * 1e9) * 83492791)
    first = h & (size - 1)
    for k in range(min(_PROBES, size)):
        i = (first + k) & (size - 1)
        if keys[i, 0] == ka and keys[i, 1] == kb and keys[i, 2] == d:
            return i, True
        if math.isnan(keys[i, 0]):
            return i, False
    return first, False


@numba.njit(**JIT)
def _grown(a, b, delta, quantum, growth_args, keys, growths, keep):
    """offset.offset_containing's semi-axes for each shape (n,): non-circles rounded up to whole
    ``quantum`` first when it is > 0 (as its cache does), then grown. Returns new (a, b).

    ``keep`` (only with ``quantum > 0``): each rounded non-circle's growth is looked up in, or
    added to, the :class:`GrowthTable` ``keys``/``growths``: moving opponents' swept shapes repeat
    frame after frame to the quantum, and solving one costs ~1.7 us.
    """
    n = a.shape[0]
    qa, qb = a.copy(), b.copy()
    grow = delta.copy()
    odd = np.zeros(n, dtype=np.bool_)
    key = np.zeros((n, 2))
    slot = np.zeros(n, dtype=np.int64)
    for i in range(n):
        if a[i] != b[i]:
            if quantum > 0:
                key[i, 0], key[i, 1] = np.ceil(a[i] / quantum), np.ceil(b[i] / quantum)
                qa[i], qb[i] = key[i, 0] * quantum, key[i, 1] * quantum
            odd[i] = qa[i] != qb[i]  # rounding may make a circle of it
            if odd[i] and keep:
                slot[i], known = _slot(keys, key[i, 0], key[i, 1], delta[i])
                if known:
                    grow[i], odd[i] = growths[slot[i]], False
    idx = np.flatnonzero(odd)
    if idx.size:
        floor, cos2, sin2, rf, tf, s2m, cm, sm, bisections, safety = growth_args
        grow[idx] = ellipse_growth_m(
            qa[idx], qb[idx], delta[idx], floor, cos2, sin2, rf, tf, s2m, cm, sm, bisections, safety
        )
        if keep:
            for i in idx:
                j, _ = _slot(keys, key[i, 0], key[i, 1], delta[i])  # again: an earlier shape may have taken it
                keys[j, 0], keys[j, 1], keys[j, 2], growths[j] = key[i, 0], key[i, 1], delta[i], grow[i]
    return qa + grow, qb + grow


@numba.njit(**JIT)
def shape_rows(rows, skip):
    """Obstacle arrays from rows (M, 5) of ``x, y, a, b, angle`` (m, rad), less row ``skip`` (-1:
    none): ``(c, f)``, ``c`` (2, M') complex the centres and turns ``exp(1j angle)``, ``f`` (5, M')
    a, b, angle and flows.ellipse_radius_lambda's r and lam, in :data:`obstacles._FIELDS` order."""
    m = rows.shape[0] - (1 if 0 <= skip < rows.shape[0] else 0)
    c = np.empty((2, m), dtype=np.complex128)
    f = np.empty((5, m))
    j = 0
    for i in range(rows.shape[0]):
        if i == skip:
            continue
        a, b, angle = rows[i, 2], rows[i, 3], rows[i, 4]
        c[0, j] = complex(rows[i, 0], rows[i, 1])
        c[1, j] = complex(math.cos(angle), math.sin(angle))
        f[0, j], f[1, j], f[2, j] = a, b, angle
        f[3, j], f[4, j] = 0.5 * (a + b), 0.5 * math.sqrt(max(a * a - b * b, 0.0))
        j += 1
    return c, f


@numba.njit(**JIT)
def scene(center, a, b, angle, turn, robot_radius_m, margin_m, quantum, plates_c, plates_f, growth_args, keys,
          growths, keep):  # fmt: skip
    """robust.with_obstacles' arrays in one call: the hard and soft offset shapes of physical
    obstacles (M,) and the flow set (soft shapes, then plates (P,)) with kernel.prepare's constants.

    ``plates_c`` (2, P): centres and turns; ``plates_f`` (5, P): a, b, r, lam, angle; ``keys``,
    ``growths``, ``keep``: see :func:`_grown` (:func:`scene_table`). Returns ``(hard_f, soft_f, flow_c, flow_f,
    flow_g, hard_c)``: (4, M) a, b, r, lam of the hard and soft shapes, the (5, 1, M + P) /
    (6, 1, M + P) arrays of :func:`plan_steps` (the shapes' own centres and turns), the flow set's
    angles and lams (2, M + P) and the hard shapes' centres and turns (2, 1, M).
    """
    m, p = center.shape[0], plates_c.shape[1]
    hard_f = np.empty((4, m))
    soft_f = np.empty((4, m))
    hard_f[0], hard_f[1] = _grown(a, b, np.full(m, robot_radius_m), quantum, growth_args, keys, growths, keep)
    grown = _grown(hard_f[0], hard_f[1], np.full(m, margin_m), quantum, growth_args, keys, growths, keep)
    soft_f[0], soft_f[1] = grown
    for shapes in (hard_f, soft_f):  # flows.ellipse_radius_lambda
        shapes[2] = 0.5 * (shapes[0] + shapes[1])
        shapes[3] = 0.5 * np.sqrt(np.maximum(shapes[0] * shapes[0] - shapes[1] * shapes[1], 0.0))
    flow_c = np.empty((5, 1, m + p), dtype=np.complex128)
    flow_f = np.empty((6, 1, m + p))
    flow_g = np.empty((2, m + p))
    hard_c = np.empty((2, 1, m), dtype=np.complex128)
    for j in range(m + p):
        if j < m:
            c, tu, ang = center[j], turn[j], angle[j]
            fa, fb, r, lam = soft_f[0, j], soft_f[1, j], soft_f[2, j], soft_f[3, j]
            hard_c[0, 0, j], hard_c[1, 0, j] = c, tu
        else:
            c, tu, ang = plates_c[0, j - m], plates_c[1, j - m], plates_f[4, j - m]
            fa, fb, r, lam = plates_f[0, j - m], plates_f[1, j - m], plates_f[2, j - m], plates_f[3, j - m]
        rot = tu.conjugate()  # kernel.prepare
        flow_c[0, 0, j], flow_c[1, 0, j], flow_c[2, 0, j] = rot, c * rot, rot.conjugate()
        flow_c[3, 0, j], flow_c[4, 0, j] = c, tu
        flow_f[0, 0, j], flow_f[1, 0, j], flow_f[2, 0, j], flow_f[3, 0, j] = 4.0 * lam * lam, lam * lam, r, r * r
        flow_f[4, 0, j], flow_f[5, 0, j] = fa, fb
        flow_g[0, j], flow_g[1, j] = ang, lam
    return hard_f, soft_f, flow_c, flow_f, flow_g, hard_c

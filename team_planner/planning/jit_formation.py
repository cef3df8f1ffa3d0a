"""Compiled (numba) formation and cost building of the team assignment, for :mod:`coordination`.

:func:`field_costs` does in one call what :func:`coordination.assign` needs every frame: the field
slots' wishes, clamped to the field box, the check that each clamped wish is legal (outside both
defense areas, the ball's disc and the discs of the slots placed before it), the distances from the
robots to the targets, the hysteresis bonus and the integer costs (with the tie-break terms) that
scipy's matching takes. A slot whose clamped wish is not legal is rare (the ball near a defense area
or a field line); the call then says so (``first < n``) and coordination places it exactly with its
scalar Python (``_nearest_legal``), then finishes with :func:`settled_costs`.

Every value is computed by the same IEEE operations, in the same order, as the scalar Python it
replaced (tests/coordination_reference.py keeps that "before"; tests/test_coordination.py checks
targets and assignments against it bit for bit), so every agent still agrees with every other.

Shapes: ``n`` field slots, ``r`` robots (``r = n`` in an assignment, 0 for a bare formation);
positions complex ``x + 1j*y``, m.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from team_planner.planning.jit import JIT

# where each value sits in the packed geometry (coordination._Geometry.packed)
(X0, X1, Y0, Y1, AREA_FRONT, AREA_SIDE, THEIR_GOAL_X, HALF_L, DEPTH, SIDE, START_X, RUN, TOTAL, FACE_X,
 FACE_END, SIDE_EXIT_X, TOP) = range(17)  # fmt: skip
GEOMETRY_SIZE = 17
_HALF_PI = math.pi / 2


@numba.njit(**JIT)
def field_costs(ball, standoff_m, n, geo, offsets, bounds, defender_offsets, ball_limit_m, spacing_limit_m,
                robots, held, hysteresis_m, resolution_m, limits, scales, ties):  # fmt: skip
    """The first ``n >= 1`` field slots' wishes and clamped targets, and the matching's costs.

    Args: ``geo`` (GEOMETRY_SIZE,) the packed field geometry; ``offsets`` (15,) the supporters'
    offsets per field slot (0 for others); ``bounds`` (16, 4) the supporters' centre bounds per slot
    count (NaN: no supporter in use); ``defender_offsets`` (3,) along the outline, m; a clamped wish
    within ``ball_limit_m`` of the ball or ``spacing_limit_m`` of an earlier slot breaks its disc;
    ``robots`` (r,); ``held`` (r,) each robot's previous field slot index or -1; ``resolution_m``,
    ``limits``, ``scales``, ``ties`` the integer-cost rule (see :func:`scaled_costs`).

    Returns ``(wishes (n,), targets (n,), first, distance (n + 1 + r, n + 1), cost (r, n), largest_m)``:
    ``first`` the first slot whose clamped wish is not legal (``n``: none); ``distance`` from the
    ball, the targets and the robots (rows) to the ball and the targets (columns); ``cost`` the
    solver's integer costs and ``largest_m`` the largest cost magnitude (>= 1e9: no costs), both
    only when ``first == n`` (else empty and 0).
    """
    wishes = _wishes(ball, standoff_m, geo, offsets, bounds, defender_offsets, n)
    targets = np.empty(n, np.complex128)
    first = n
    for j in range(n):  # clamped to the box as _nearest_legal clamps; the first in a defense area
        x = min(max(wishes[j].real, geo[X0]), geo[X1])
        y = min(max(wishes[j].imag, geo[Y0]), geo[Y1])
        if first == n and (x > geo[AREA_FRONT] or x < -geo[AREA_FRONT]) and -geo[AREA_SIDE] < y < geo[AREA_SIDE]:
            first = j
        targets[j] = complex(x, y)
    points = np.empty(n + 1, np.complex128)
    points[0] = ball
    points[1:] = targets
    distance = np.empty((n + 1 + robots.size, n + 1))
    _distances(points, points, distance, 0)
    first = min(first, _first_broken(distance, n, ball_limit_m, spacing_limit_m))
    if first < n:
        return wishes, targets, first, distance, np.empty((0, 0)), 0.0
    cost, largest_m = settled_costs(distance, points, robots, held, hysteresis_m, resolution_m, limits, scales, ties)
    return wishes, targets, first, distance, cost, largest_m


@numba.njit(**JIT)
def settled_costs(distance, points, robots, held, hysteresis_m, resolution_m, limits, scales, ties):
    """The matching's integer costs once the targets are placed: ``(cost (r, n), largest_m)``.

    ``points`` (n + 1,): the ball and the targets; fills rows n + 1 .. of ``distance`` (see
    :func:`field_costs`) with the robots' distances. ``largest_m`` is the largest entry of the whole
    ``distance`` plus ``|hysteresis_m|`` (no cost is larger in magnitude), taken before the bonus of
    ``hysteresis_m`` off each robot's ``held`` slot; from 1e9 on no cost is computed (empty).
    """
    n = points.size - 1
    _distances(robots, points, distance, n + 1)
    largest_m = distance.max() + abs(hysteresis_m)
    cost = distance[n + 1 :, 1:].copy()
    for r in range(robots.size):
        j = held[r]
        if 0 <= j < n:
            cost[r, j] -= hysteresis_m
    if not largest_m < 1e9:
        return np.empty((0, 0)), largest_m
    return scaled_costs(cost, largest_m, resolution_m, limits, scales, ties), largest_m


@numba.njit(**JIT)
def scaled_costs(cost, largest_m, resolution_m, limits, scales, ties):
    """``rint(cost / resolution_m) * scale + tie`` for the first option whose limit admits the costs.

    ``cost`` (n, m) of magnitude <= ``largest_m``; ``limits`` (k,) the largest integer cost each
    tie-break option allows, ``scales`` (k,), ``ties`` (k, n, m), the largest base first
    (coordination._tie_break); no option fits: the integer costs alone.
    """
    largest = largest_m / resolution_m + 1.0
    exact = np.rint(cost / resolution_m)
    for k in range(limits.size):
        if largest <= limits[k]:
            return exact * scales[k] + ties[k]
    return exact


@numba.njit(**JIT)
def _distances(rows, columns, distance, start):
    """``distance[start + i, j] = |rows[i] - columns[j]|`` (numpy's complex abs: hypot)."""
    for i in range(rows.size):
        for j in range(columns.size):
            d = rows[i] - columns[j]
            distance[start + i, j] = math.hypot(d.real, d.imag)


@numba.njit(**JIT)
def _first_broken(distance, n, ball_limit_m, spacing_limit_m):
    """The first slot whose clamped wish is inside the ball's disc or an earlier slot's; ``n``: none."""
    for i in range(1, n + 1):
        if distance[i, 0] < ball_limit_m:
            return i - 1
        for j in range(1, i):
            if distance[i, j] < spacing_limit_m:
                return i - 1
    return n


@numba.njit(**JIT)
def _wishes(ball, standoff_m, geo, offsets, bounds, defender_offsets, n):
    """Where each of the first ``n >= 1`` field slots would stand if nothing were in the way (FIELD_SLOTS order)."""
    to_x, to_y = geo[THEIR_GOAL_X] - ball.real, 0.0 - ball.imag
    ahead_x, ahead_y = 1.0, 0.0  # at the goal centre any side will do
    if to_x != 0 or to_y != 0:
        d = math.hypot(to_x, to_y)
        ahead_x, ahead_y = to_x / d, to_y / d
    wishes = np.empty(n, np.complex128)
    if not math.isnan(bounds[n, 0]):  # supporters in use: fixed offsets from a clamped centre
        cx = _clamp_mid(ball.real, bounds[n, 0], bounds[n, 1])
        cy = _clamp_mid(ball.imag, bounds[n, 2], bounds[n, 3])
        for j in range(n):
            wishes[j] = complex(cx + offsets[j].real, cy + offsets[j].imag)
    wishes[0] = complex(ball.real - standoff_m * ahead_x, ball.imag - standoff_m * ahead_y)
    if n > 1:
        defenders = _defender_wishes(ball, geo, defender_offsets)
        wishes[1] = defenders[0]
        if n > 3:
            wishes[3] = defenders[1]
        if n > 4:
            wishes[4] = defenders[2]
    return wishes


@numba.njit(**JIT)
def _defender_wishes(ball, geo, defender_offsets):
    """Defender points (centre, left, right) on our grown defense area's outline (coordination's docs)."""
    half_l, depth, side, start_x, run = geo[HALF_L], geo[DEPTH], geo[SIDE], geo[START_X], geo[RUN]
    total, face_x, face_end, side_exit_x, top = geo[TOTAL], geo[FACE_X], geo[FACE_END], geo[SIDE_EXIT_X], geo[TOP]
    off_x, off_y = ball.real + half_l, ball.imag  # from our goal centre
    heading = 0.0
    if off_x != 0 or off_y != 0:
        heading = min(max(math.atan2(off_y, off_x), -_HALF_PI), _HALF_PI)
    cos, sin = math.cos(heading), math.sin(heading)
    # Where the goal-to-ball ray leaves the grown box: the front face or a side, whichever comes first.
    to_face = depth / cos if cos > 0 else math.inf
    to_side = side / abs(sin) if sin != 0 else math.inf
    reach = to_side if to_side < to_face else to_face
    exit_x, exit_y = reach * cos - half_l, reach * sin
    if exit_x < side_exit_x:  # on a side
        along = exit_x - start_x if exit_y > 0 else total - (exit_x - start_x)
    else:
        along = run + (side - exit_y)
    along = min(max(along, defender_offsets.max()), top)
    points = np.empty(3, np.complex128)
    for k in range(3):
        s = along + defender_offsets[k]
        if s <= run:
            points[k] = complex(start_x + s, side)
        elif s <= face_end:
            points[k] = complex(face_x, side - (s - run))
        else:
            points[k] = complex(start_x + (total - s), -side)
    return points


@numba.njit(**JIT)
def _clamp_mid(value, low, high):
    """``value`` clamped to [low, high]; the midpoint when the interval is empty (a tiny field)."""
    if low > high:
        return (low + high) / 2
    return min(max(value, low), high)

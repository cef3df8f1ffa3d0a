"""A coarse global path on an occupancy grid: the robust mode's way out of local minima.

The flow field is local: a concave cluster of obstacles can hold a robot in a stagnation
pocket. When progress stalls the robust mode asks this module for a path around the cluster on a
grid of the field (free cells: outside every soft shape and band), and steers at the farthest
point of that path it can see. Vectorized wavefront; only the path read-out walks cell by cell.
"""

from __future__ import annotations

import numpy as np

SQRT2 = np.sqrt(2.0)
RESOLUTION_M = 0.1  # cell size: a robot's diameter is under two cells
NEIGHBOURS = [(-1, 0, 1.0), (1, 0, 1.0), (0, -1, 1.0), (0, 1, 1.0),
              (-1, -1, SQRT2), (-1, 1, SQRT2), (1, -1, SQRT2), (1, 1, SQRT2)]  # fmt: skip


def free_cells(points, soft_center, soft_a, soft_b, soft_turn, field_half, defense, margin_m):
    """Whether each point (any shape, complex) is outside every soft shape and band."""
    free = np.ones(points.shape, dtype=bool)
    if soft_center.size:
        local = (points[..., None] - soft_center) / soft_turn
        free &= ~(((local.real / soft_a) ** 2 + (local.imag / soft_b) ** 2) < 1.0).any(axis=-1)
    if field_half is not None:
        free &= (np.abs(points.real) <= field_half.real - margin_m) & (
            np.abs(points.imag) <= field_half.imag - margin_m
        )
    for x0, x1, y0, y1 in defense:
        m = margin_m
        free &= ~((points.real > x0 - m) & (points.real < x1 + m) & (points.imag > y0 - m) & (points.imag < y1 + m))
    return free


def grid_path(start: complex, goal: complex, is_free, extent: complex, resolution_m: float = RESOLUTION_M,
              nearest: bool = False):  # fmt: skip
    """Shortest 8-connected grid path from ``start`` to ``goal`` through free cells, or None.

    ``is_free(points) -> bool array`` tells free space; ``extent = hx + 1j*hy`` is the half size of
    the searched rectangle (centred at the origin). Returns (P,) complex cell centres from near
    ``start`` to ``goal``. ``nearest``: when no path reaches the goal, the path to the cell nearest
    ``goal`` that one does reach (the first in row-major order on a tie) instead of None.
    """
    xs = np.arange(-extent.real, extent.real + 1e-9, resolution_m)
    ys = np.arange(-extent.imag, extent.imag + 1e-9, resolution_m)
    centres = xs[:, None] + 1j * ys[None, :]
    free = is_free(centres)
    s, g = _cell(start, xs, ys), _cell(goal, xs, ys)
    s = _nearest_free(s, free, centres)
    g = _nearest_free(g, free, centres)
    if s is None or g is None:
        return None
    cost = _wavefront(free, g, s)
    if not np.isfinite(cost[s]):
        if not nearest:
            return None
        reached = np.isfinite(_wavefront(free, s, s))
        g = np.unravel_index(np.argmin(np.where(reached, np.abs(centres - goal), np.inf)), free.shape)
        g = (int(g[0]), int(g[1]))
        cost = _wavefront(free, g, s)
    path = [s]
    while path[-1] != g and len(path) < free.size:
        i, j = path[-1]
        best, best_cost = None, cost[i, j]
        for di, dj, _ in NEIGHBOURS:
            ni, nj = i + di, j + dj
            if 0 <= ni < free.shape[0] and 0 <= nj < free.shape[1] and cost[ni, nj] < best_cost:
                best, best_cost = (ni, nj), cost[ni, nj]
        if best is None:
            return None
        path.append(best)
    rows, cols = np.array(path).T
    return centres[rows, cols]


def _wavefront(free, goal, start, max_sweeps: int = 2000):
    """Grid distance (in cells) to ``goal`` through free cells, by repeated relaxation."""
    cost = np.full(free.shape, np.inf)
    cost[goal] = 0.0
    padded = np.full((free.shape[0] + 2, free.shape[1] + 2), np.inf)
    for _ in range(max_sweeps):
        padded[1:-1, 1:-1] = cost
        best = cost.copy()
        for di, dj, w in NEIGHBOURS:
            np.minimum(best, padded[1 + di : 1 + di + free.shape[0], 1 + dj : 1 + dj + free.shape[1]] + w, out=best)
        best = np.where(free, best, np.inf)
        best[goal] = 0.0
        if np.array_equal(best, cost):
            break
        cost = best
    return cost


def _cell(z: complex, xs, ys):
    return (int(np.clip(np.rint((z.real - xs[0]) / (xs[1] - xs[0])), 0, len(xs) - 1)),
            int(np.clip(np.rint((z.imag - ys[0]) / (ys[1] - ys[0])), 0, len(ys) - 1)))  # fmt: skip


def _nearest_free(cell, free, centres):
    if free[cell]:
        return cell
    if not free.any():
        return None
    d = np.where(free, np.abs(centres - centres[cell]), np.inf)
    return tuple(int(v) for v in np.unravel_index(np.argmin(d), d.shape))


def farthest_visible(z: complex, path, is_free, samples: int = 24):
    """The farthest path point whose straight segment from ``z`` stays in free space."""
    t = np.linspace(0.0, 1.0, samples)
    segments = z + (path[:, None] - z) * t[None, :]
    clear = is_free(segments)
    clear[:, 0] = True  # the robot's own cell may be in a band
    visible = clear.all(axis=1)
    if not visible.any():
        return path[min(len(path) - 1, 3)]
    return path[np.flatnonzero(visible)[-1]]

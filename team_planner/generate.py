"""Seeded random obstacle sets and poses on an SSL field, for tests and benchmarks."""

from __future__ import annotations

import numpy as np

from team_planner.obstacles import DIVISION_A, Division, Obstacles, ellipses


def random_obstacles(rng: np.random.Generator, count: int, division: Division = DIVISION_A) -> Obstacles:
    """``count`` physical obstacles inside the field: a third each circles, ellipses and plates.

    Circles have radius 0.09-0.3 m, ellipses semi-axes 0.1-0.6 m, plates half-length 0.2-1 m.
    """
    kind = rng.integers(0, 3, count)
    a = np.select(
        [kind == 0, kind == 1],
        [rng.uniform(0.09, 0.3, count), rng.uniform(0.15, 0.6, count)],
        rng.uniform(0.2, 1.0, count),
    )
    b = np.select([kind == 0, kind == 1], [a, a * rng.uniform(0.2, 1.0, count)], 0.0)
    return ellipses(random_points(rng, count, division, margin_m=0.5), a, b, rng.uniform(-np.pi, np.pi, count))


def random_points(rng: np.random.Generator, count: int, division: Division = DIVISION_A, margin_m: float = 0.3):
    """``count`` uniform points on the field at least ``margin_m`` inside its lines, (count,) complex."""
    hx, hy = division.field_length_m / 2 - margin_m, division.field_width_m / 2 - margin_m
    return rng.uniform(-hx, hx, count) + 1j * rng.uniform(-hy, hy, count)

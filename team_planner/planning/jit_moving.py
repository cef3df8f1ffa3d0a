"""Compiled (numba) screening of the moving opponents for one robot, for :mod:`scene`.

Every frame each agent asks whether any moving opponent concerns its robot (:func:`moving.concerns`)
and whether one is coming over it (:func:`moving.dodge`'s threat); mostly none does, and numpy on
a dozen opponents costs ~0.1 ms of call overhead for that answer. :func:`screen` gives both in one
call, scalar for scalar the numpy reference's arithmetic (tests/test_moving.py checks them against
each other on random worlds). Positions complex m, velocities complex m/s, shapes (M,).
"""

from __future__ import annotations

import numba
import numpy as np

from team_planner.planning.jit import JIT


@numba.njit(**JIT)
def _horizon(p, u, c, radius, w, clearance, still, low, high):
    """:func:`moving.horizons` for one course (point ``p``, velocity ``u``) and one obstacle."""
    rel_p, rel_v = c - p, w - u
    speed2 = abs(rel_v) ** 2
    if not speed2 > still * still:
        return low
    t_cpa = min(max(-(rel_p * rel_v.conjugate()).real / speed2, 0.0), high)
    reach = radius + clearance
    if abs(rel_p + rel_v * t_cpa) < reach:
        return min(max(t_cpa + reach / np.sqrt(speed2), low), high)
    return low


@numba.njit(**JIT)
def screen(z, velocity, goal, decel, centers, radii, velocities, clearance, still, low, high):
    """``(concerned, threat)``: whether any obstacle's course horizon (robot keeping ``velocity``,
    braking at ``decel``, standing at ``goal``) exceeds ``low``, and the index of the first to
    arrive of those coming over the robot at ``z`` (-1: none)."""
    stop = z + velocity * abs(velocity) / (2.0 * decel)
    concerned, threat, first = False, -1, np.inf
    for k in range(centers.size):
        c, r, w = centers[k], radii[k], velocities[k]
        if not concerned:
            for p, u in ((z, velocity), (stop, 0j), (goal, 0j)):
                if _horizon(p, u, c, r, w, clearance, still, low, high) > low:
                    concerned = True
                    break
        speed = abs(w)
        if speed > still:
            unit = w / speed
            rel = (z - c) * unit.conjugate()
            reach = r + clearance
            arrival = rel.real / speed
            if abs(rel.imag) < reach and rel.real > -reach and arrival < high and arrival < first:
                threat, first = k, arrival
    return concerned, threat

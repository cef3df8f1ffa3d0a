"""Moving obstacles for the robust mode: the still shapes the planner avoids in their place.

The flow field plans against still shapes, so an obstacle that moves at a constant velocity is
replaced by the region its disc sweeps while it could still meet our robot: from where it is now
to where it will be once it has passed (:func:`horizons`). A crosser timed to meet us becomes a
long shape across our path that the flow wraps round (behind it); one coming at a robot that
stands or drives slowly covers the robot, whose escape then leaves that shape the shortest way,
sideways (a dodge); one moving away or passing far off keeps a short sweep. Still obstacles keep
their exact shapes. Pure numpy; shapes ``(M,)``, positions complex m, velocities complex m/s.
"""

from __future__ import annotations

import numpy as np

from team_planner.obstacles import Obstacles
from team_planner.offset import swept_ellipse

MIN_HORIZON_S = 0.3  # every moving obstacle sweeps at least this far ahead (the world model's default)
MAX_HORIZON_S = 1.5  # and at most this: farther ahead a constant velocity is a guess
STILL_MPS = 1e-3  # slower than this an obstacle keeps its own shape


def horizons(z, velocity_mps, centers, radii_m, velocities_mps, clearance_m: float) -> np.ndarray:
    """How far ahead each obstacle's sweep reaches, s, (M,): until it has passed our robot at ``z``
    moving at ``velocity_mps``, if their closest approach comes within ``radii_m + clearance_m``;
    otherwise MIN_HORIZON_S. Clipped to [MIN_HORIZON_S, MAX_HORIZON_S]."""
    rel_p, rel_v = centers - z, velocities_mps - velocity_mps
    speed2 = np.abs(rel_v) ** 2
    moving = speed2 > STILL_MPS**2
    safe2 = np.where(moving, speed2, 1.0)
    t_cpa = np.clip(-(rel_p * rel_v.conjugate()).real / safe2, 0.0, MAX_HORIZON_S)
    miss = np.abs(rel_p + rel_v * t_cpa)
    reach = radii_m + clearance_m
    passed = t_cpa + reach / np.sqrt(safe2)
    threat = moving & (miss < reach)
    return np.clip(np.where(threat, passed, MIN_HORIZON_S), MIN_HORIZON_S, MAX_HORIZON_S)


def predicted(
    obstacles: Obstacles,
    velocities_mps,
    z,
    velocity_mps,
    clearance_m: float,
    goal=None,
    decel_mps2: float = 3.0,
    dodge_to=None,
    cache=None,
) -> Obstacles:
    """The physical shapes to plan against: each moving obstacle's bounding disc swept over its
    :func:`horizons` (see :func:`offset.swept_ellipse`), still ones as they are.

    The sweep reaches until the obstacle has passed our robot on whichever of its courses it
    meets: keeping its velocity, braking to a stop at ``decel_mps2`` (or standing), and standing
    at its ``goal`` (complex, m; None: not asked). So an obstacle that will cross where the robot
    is bound to be is kept off, and one that will run over the goal moves the goal away."""
    v = np.asarray(velocities_mps, dtype=complex)
    moving = np.abs(v) > STILL_MPS
    if not moving.any():
        return obstacles
    radius = obstacles.a_m[moving]  # the bounding circle of an ellipse or plate
    centers, v_m = obstacles.center[moving], v[moving]
    stop = z + velocity_mps * abs(velocity_mps) / (2 * decel_mps2)
    courses = [(z, velocity_mps), (stop, 0j)] + ([] if goal is None else [(complex(goal), 0j)])
    h = np.max([horizons(p, u, centers, radius, v_m, clearance_m) for p, u in courses], axis=0)
    rel, speed = (z - centers) * (v_m / np.abs(v_m)).conjugate(), np.abs(v_m)
    on_us = _coming_over(rel, speed, radius + clearance_m)
    # centred where the robot is, so that the way out of the sweep is sideways, never along it
    h = np.where(on_us, np.clip(2 * rel.real / speed, MIN_HORIZON_S, 2 * MAX_HORIZON_S), h)
    if dodge_to is not None and on_us.any():
        side = np.sign(((dodge_to - z) * (v_m / speed).conjugate()).imag)  # the dodge, in each one's frame
        shift = np.where(on_us, np.maximum(0.0, 0.05 - side * rel.imag), 0.0)  # the robot 5 cm on that side
        centers = centers - side * shift * 1j * v_m / speed
        radius = radius + shift
    swept = swept_ellipse(centers, radius, v_m, h, cache)
    center, a, b, angle = (np.array(x, copy=True) for x in (obstacles.center, obstacles.a_m, obstacles.b_m,
                                                            obstacles.angle_rad))  # fmt: skip
    center[moving], a[moving], b[moving], angle[moving] = swept.center, swept.a_m, swept.b_m, swept.angle_rad
    return Obstacles(center, a, b, angle)


def _coming_over(rel, speed_mps, reach_m) -> np.ndarray:
    """Whether each obstacle will pass over the robot: it is within ``reach_m`` of the obstacle's
    path, ahead of it (``rel``: the robot in the obstacle's frame, x along its motion) and within
    MAX_HORIZON_S of its arrival."""
    return (np.abs(rel.imag) < reach_m) & (rel.real > -reach_m) & (rel.real / speed_mps < MAX_HORIZON_S)


DODGE_EXTRA_M = 0.15  # a dodge goes this much beyond the obstacle's reach, so the robot waits clear of it


def dodge(z, goal, obstacles: Obstacles, velocities_mps, clearance_m: float, region) -> complex:
    """``goal``, or where to step aside when a moving obstacle is coming over our robot at ``z``.

    Threat: the robot is within ``radius + clearance_m`` of the obstacle's path, ahead of it and
    within MAX_HORIZON_S of its arrival. The way out is perpendicular to that path, to the side
    the robot is on (the goal's side on a tie), DODGE_EXTRA_M beyond its reach, or the nearest point
    there that the field, the defense areas and the still obstacles allow (``region``: a
    :class:`robust.SafetyModel` of them); only if none is left on that side, the other side. Of
    several threats the one arriving first decides.
    """
    from team_planner.robust import reachable_target  # robust needs nothing of this module

    v = np.asarray(velocities_mps, dtype=complex)
    moving = np.abs(v) > STILL_MPS
    if not moving.any():
        return goal
    c, r, w = obstacles.center[moving], obstacles.a_m[moving], v[moving]
    unit = w / np.abs(w)
    rel = (z - c) / unit  # the robot in each obstacle's frame: x along its motion, y to its left
    reach = r + clearance_m
    arrival = rel.real / np.abs(w)
    threat = _coming_over(rel, np.abs(w), reach)
    if not threat.any():
        return goal
    k = int(np.argmin(np.where(threat, arrival, np.inf)))
    side = np.sign(rel[k].imag) or np.sign(((goal - c[k]) / unit[k]).imag) or 1.0  # the sweep's way out
    candidates = [c[k] + unit[k] * complex(rel[k].real, s * (reach[k] + DODGE_EXTRA_M)) for s in (side, -side)]
    for candidate, s in zip(candidates, (side, -side), strict=True):
        legal = complex(reachable_target(np.array([candidate]), region)[0][0])  # the nearest allowed point
        # still on that side (better than crossing its path), and no still obstacle on the way there
        if s * ((legal - c[k]) / unit[k]).imag > 0 and not _blocked(z, legal, region.hard):
            return legal
    return complex(reachable_target(np.array([candidates[0]]), region)[0][0])


def _blocked(start, end, hard: Obstacles) -> bool:
    """Whether the straight way from ``start`` to ``end`` passes through one of the ``hard`` shapes
    (sampled every 2 cm) that ``start`` is not already inside."""
    if not len(hard):
        return False
    points = start + (end - start) * np.linspace(0.0, 1.0, max(2, int(abs(end - start) / 0.02) + 1))
    local = (points[:, None] - hard.center) / hard.turn
    inside = (local.real / hard.a_m) ** 2 + (local.imag / np.maximum(hard.b_m, 1e-12)) ** 2 < 1.0
    return bool((inside[1:] & ~inside[0]).any())

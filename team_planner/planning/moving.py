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

from team_planner.planning.obstacles import Obstacles
from team_planner.planning.offset import swept_rows

MIN_HORIZON_S = 0.3  # every moving obstacle sweeps at least this far ahead (the world model's default)
MAX_HORIZON_S = 1.5  # and at most this: farther ahead a constant velocity is a guess
STILL_MPS = 1e-3  # slower than this an obstacle keeps its own shape
GUIDE_REACH_M = 1.0  # a mover this close: the robust mode's grid guide yields (see yields_guide)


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


def _course_horizons(centers, radii_m, velocities_mps, z, velocity_mps, clearance_m, goal, decel_mps2):
    """:func:`horizons` on each of the robot's courses (keeping its velocity, braking to a stop at
    ``decel_mps2``, standing at ``goal`` unless None), the longest for each obstacle, (M,) s."""
    stop = z + velocity_mps * abs(velocity_mps) / (2 * decel_mps2)
    points = np.array([z, stop] + ([] if goal is None else [goal]), dtype=complex)[:, None]
    speeds = np.zeros(points.shape, dtype=complex)
    speeds[0] = velocity_mps
    return horizons(points, speeds, centers, radii_m, velocities_mps, clearance_m).max(axis=0)


def concerns(centers, radii_m, velocities_mps, z, velocity_mps, clearance_m: float, goal=None,
             decel_mps2: float = 3.0) -> bool:  # fmt: skip
    """Whether any of these moving obstacles (centres, bounding radii, velocities: (M,)) sweeps
    farther than MIN_HORIZON_S for this robot (its shapes then differ from the short sweeps a
    whole team can share)."""
    h = _course_horizons(centers, radii_m, velocities_mps, z, velocity_mps, clearance_m, goal, decel_mps2)
    return bool((h > MIN_HORIZON_S).any())


def sweeps(centers, radii_m, velocities_mps, z, velocity_mps, clearance_m: float, goal=None,
           decel_mps2: float = 3.0, dodge_to=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """What :func:`predicted` sweeps for moving obstacles (M,): their discs' centres and radii
    (shifted and grown for a dodge) and the horizons, s."""
    h = _course_horizons(centers, radii_m, velocities_mps, z, velocity_mps, clearance_m, goal, decel_mps2)
    speed = np.abs(velocities_mps)
    rel = (z - centers) * (velocities_mps / speed).conjugate()
    on_us = _coming_over(rel, speed, radii_m + clearance_m)
    # centred where the robot is, so that the way out of the sweep is sideways, never along it
    h = np.where(on_us, np.clip(2 * rel.real / speed, MIN_HORIZON_S, 2 * MAX_HORIZON_S), h)
    if dodge_to is not None and on_us.any():
        side = np.sign(((dodge_to - z) * (velocities_mps / speed).conjugate()).imag)  # in each one's frame
        shift = np.where(on_us, np.maximum(0.0, 0.05 - side * rel.imag), 0.0)  # the robot 5 cm on that side
        centers = centers - side * shift * 1j * velocities_mps / speed
        radii_m = radii_m + shift
    return centers, radii_m, h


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
    :func:`horizons` (see :func:`offset.swept_rows`), still ones as they are.

    The sweep reaches until the obstacle has passed our robot on whichever of its courses it
    meets: keeping its velocity, braking to a stop at ``decel_mps2`` (or standing), and standing
    at its ``goal`` (complex, m; None: not asked). So an obstacle that will cross where the robot
    is bound to be is kept off, and one that will run over the goal moves the goal away. One coming
    over the robot where it stands (:func:`_coming_over`) sweeps as far beyond the robot as it is
    from it, so the robot's way out of the sweep is sideways, never back towards it. ``dodge_to``:
    where :func:`dodge` sends the robot (complex, m; None: nowhere): the disc of each obstacle
    coming over it grows and moves away from that side, so the robot's way out of every such sweep
    leads there (the grown disc holds the true one). ``cache``: as :func:`offset.swept_rows`'s."""
    v = np.asarray(velocities_mps, dtype=complex)
    moving = np.abs(v) > STILL_MPS
    if not moving.any():
        return obstacles
    centers, radius, h = sweeps(obstacles.center[moving], obstacles.a_m[moving], v[moving], z, velocity_mps,
                                clearance_m, goal, decel_mps2, dodge_to)  # fmt: skip
    swept = swept_rows(centers, radius, v[moving], h, cache)
    center, a, b, angle = (np.array(x, copy=True) for x in (obstacles.center, obstacles.a_m, obstacles.b_m,
                                                            obstacles.angle_rad))  # fmt: skip
    center[moving], a[moving], b[moving], angle[moving] = swept
    return Obstacles(center, a, b, angle)


def _coming_over(rel, speed_mps, reach_m) -> np.ndarray:
    """Whether each obstacle will pass over the robot: it is within ``reach_m`` of the obstacle's
    path, ahead of it (``rel``: the robot in the obstacle's frame, x along its motion) and within
    MAX_HORIZON_S of its arrival."""
    return (np.abs(rel.imag) < reach_m) & (rel.real > -reach_m) & (rel.real / speed_mps < MAX_HORIZON_S)


CROSSING_MPS, CROSSING_DELAY_S = 1.0, 0.3  # what crossing a path to dodge takes, from rest
DODGE_EXTRA_M = 0.15  # a dodge goes this much beyond the obstacle's reach, so the robot waits clear of it


def yields_guide(z: complex, centers, velocities_mps) -> bool:
    """Whether the robot at ``z`` plans without the grid guide (``RobustParams.guide``): some
    moving obstacle or robot (``centers``, ``velocities_mps``, (M,)) is within GUIDE_REACH_M.
    The guide's short way round is laid among the shapes of this instant, sweeps included, which
    move every frame; near a mover it led robots into it (the moving batch: 5 contacts in 500
    runs with it, none without), so there the sweeps and dodges lead."""
    moving = np.abs(velocities_mps) > STILL_MPS
    return bool((moving & (np.abs(np.asarray(centers) - z) < GUIDE_REACH_M)).any())


def dodge(z, goal, centers, radii_m, velocities_mps, clearance_m: float, region) -> complex:
    """``goal``, or where to step aside when a moving obstacle (``centers``, bounding ``radii_m``,
    ``velocities_mps``: (M,)) is coming over our robot at ``z``.

    Threat: the robot is within ``radius + clearance_m`` of the obstacle's path, ahead of it and
    within MAX_HORIZON_S of its arrival. The way out is perpendicular to that path, to the side
    the robot is on (the goal's side on a tie), DODGE_EXTRA_M beyond its reach, or the nearest point
    there that the field, the defense areas and the still obstacles allow (``region``: a
    :class:`robust.SafetyModel` of them) if it is out of reach too. If not (a defense area or the
    field edge behind the robot), the other side, when there is time to cross the path first
    (CROSSING_MPS, CROSSING_DELAY_S); failing that, as far to its own side as allowed. Of several
    threats the one arriving first decides.
    """
    from team_planner.planning.robust import reachable_target  # robust needs nothing of this module

    v = np.asarray(velocities_mps, dtype=complex)
    moving = np.abs(v) > STILL_MPS
    if not moving.any():
        return goal
    c, r, w = np.asarray(centers)[moving], np.asarray(radii_m)[moving], v[moving]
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
    fallback = None
    for candidate, s in zip(candidates, (side, -side), strict=True):
        legal = complex(reachable_target(np.array([candidate]), region)[0][0])  # the nearest allowed point
        off = s * ((legal - c[k]) / unit[k]).imag  # how far to that side of its path it is
        if off <= 0 or _blocked(z, legal, region.hard):
            continue
        crossing = s != side
        in_time = abs(legal - z) / CROSSING_MPS + CROSSING_DELAY_S < arrival[k]
        if off >= reach[k] and (not crossing or in_time):
            return legal
        if fallback is None and not crossing:
            fallback = legal  # as far to its own side as allowed: better than crossing its path late
    return fallback if fallback is not None else complex(reachable_target(np.array([candidates[0]]), region)[0][0])


def _blocked(start, end, hard: Obstacles) -> bool:
    """Whether the straight way from ``start`` to ``end`` passes through one of the ``hard`` shapes
    (sampled every 2 cm) that ``start`` is not already inside."""
    if not len(hard):
        return False
    points = start + (end - start) * np.linspace(0.0, 1.0, max(2, int(abs(end - start) / 0.02) + 1))
    local = (points[:, None] - hard.center) / hard.turn
    inside = (local.real / hard.a_m) ** 2 + (local.imag / np.maximum(hard.b_m, 1e-12)) ** 2 < 1.0
    return bool((inside[1:] & ~inside[0]).any())

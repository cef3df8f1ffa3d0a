"""Seeded random obstacle sets and poses on an SSL field, for tests and benchmarks."""

from __future__ import annotations

import numpy as np

from team_planner.planning.obstacles import DIVISION_A, Division, Obstacles, ellipses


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


def random_scenario(rng: np.random.Generator, name: str, division: Division = DIVISION_A) -> dict:
    """One seeded Division A style scenario as its JSON ``dict`` (docs/planner.md, Scenario format).

    Circles, ellipses and plates scattered over the field, both defense areas, the field
    boundary; random start headings, a third of them facing a nearby obstacle; a tenth of the
    targets inside or touching an obstacle and a twentieth of the starts inside one (a pushed
    robot). The time budget is three times the straight-line time plus 3 s.
    """
    count = int(rng.integers(4, 13))
    obstacles = random_obstacles(rng, count, division)
    kind = rng.uniform()
    start, target = _free_point(rng, obstacles, division), _free_point(rng, obstacles, division)
    if kind < 0.05:  # start inside an obstacle's inflated outline
        start = obstacles.center[0] + 0.3 * obstacles.a_m[0] * np.exp(1j * rng.uniform(-np.pi, np.pi))
    if rng.uniform() < 0.10:  # target inside or right next to an obstacle
        k = int(rng.integers(count))
        target = obstacles.center[k] + obstacles.a_m[k] * rng.uniform(0.0, 1.3) * np.exp(
            1j * rng.uniform(-np.pi, np.pi)
        )
    theta = rng.uniform(-np.pi, np.pi)
    if 0.05 <= kind < 0.38:  # facing the nearest obstacle
        theta = float(np.angle(obstacles.center[np.argmin(np.abs(obstacles.center - start))] - start))
    half = division.field_length_m / 2
    return {
        "name": name,
        "start": {"x": float(start.real), "y": float(start.imag), "theta": theta},
        "targets": [{"x": float(target.real), "y": float(target.imag), "at": 0.0}],
        "obstacles": obstacles.to_dicts(),
        "field": {"length": division.field_length_m, "width": division.field_width_m},
        "defense_areas": [
            {"center": [x, 0.0], "depth": division.defense_depth_m, "width": division.defense_width_m}
            for x in (-half, half)
        ],
        "robot_radius": 0.09,
        "params": {"Qe": -1.0, "Qs_over_Qe": 0.15, "d": 0.03, "V": 3.0, "rate_hz": 128},
        "max_time": 3.0 * abs(target - start) / 3.0 + 3.0,
        "goal_tolerance": 0.05,
    }


def _free_point(rng, obstacles: Obstacles, division: Division) -> complex:
    """A point on the field clear of the defense areas and 0.3 m from every obstacle centre."""
    half_x = division.field_length_m / 2
    for _ in range(100):
        z = complex(random_points(rng, 1, division, margin_m=0.4)[0])
        in_defense = (
            abs(z.real) > half_x - division.defense_depth_m - 0.3 and abs(z.imag) < division.defense_width_m / 2 + 0.3
        )
        clear = np.all(np.abs(z - obstacles.center) > obstacles.a_m + 0.35)
        if clear and not in_defense:
            return z
    return z


MOVING_KINDS = ("crosser", "head-on", "overtaken", "mixed")
OPPONENT_RADIUS_M = 0.09
ESCAPE_M, ESCAPE_S = 0.4, 0.6  # an opponent starts at least this plus its speed times this from the robot


def random_moving_scenario(rng: np.random.Generator, name: str, division: Division = DIVISION_A) -> dict:
    """A :func:`random_scenario` with opponents (discs of an SSL robot's radius) that move at a
    constant velocity and do not avoid us, of one of MOVING_KINDS: a crosser at 0.5-3 m/s across
    the straight path, timed to meet the robot there (its bang-bang time); one coming head-on
    along the path; a slow one ahead on the path (overtaken); or two or three of these. None
    starts so close to the robot that it could not step aside in time (ESCAPE_M, ESCAPE_S).
    """
    data = random_scenario(rng, name, division)
    data["obstacles"] = data["obstacles"][: int(rng.integers(0, 5))]  # some static ones too
    start = complex(data["start"]["x"], data["start"]["y"])
    target = complex(data["targets"][0]["x"], data["targets"][0]["y"])
    kind = MOVING_KINDS[int(rng.integers(len(MOVING_KINDS)))]
    kinds = [MOVING_KINDS[int(k)] for k in rng.integers(0, 3, int(rng.integers(2, 4)))] if kind == "mixed" else [kind]
    for each in kinds:
        for _ in range(20):  # not so close that no robot could step aside in time (a dodge takes ~0.6 s)
            center, velocity = _mover(rng, each, start, target)
            if abs(center - start) >= ESCAPE_M + ESCAPE_S * abs(velocity):
                break
        data["obstacles"].append({"center": [center.real, center.imag], "semi_axes": [OPPONENT_RADIUS_M] * 2,
                                  "angle": 0.0, "velocity": [velocity.real, velocity.imag]})  # fmt: skip
    data["name"] = f"{name}-{kind}"
    return data


def _mover(rng: np.random.Generator, kind: str, start: complex, target: complex) -> tuple[complex, complex]:
    """Where one opponent starts and its velocity, m and m/s."""
    path = target - start
    along = path / max(abs(path), 1e-9)
    speed = rng.uniform(0.5, 3.0)
    if kind == "crosser":
        meet = start + path * rng.uniform(0.25, 0.85)
        heading = along * np.exp(1j * rng.choice([-1, 1]) * rng.uniform(np.pi / 3, 2 * np.pi / 3))
        when = bang_bang_s(abs(meet - start)) + rng.uniform(-0.2, 0.2)
        return meet - heading * speed * when, heading * speed
    if kind == "head-on":
        return target + along * rng.uniform(0.0, 1.0) + 1j * along * rng.uniform(-0.1, 0.1), -along * speed
    return start + along * rng.uniform(0.6, 1.5), along * rng.uniform(0.3, 1.2)  # overtaken


def bang_bang_s(distance_m: float, v_mps: float = 3.0, accel_mps2: float = 4.0, decel_mps2: float = 3.0) -> float:
    """Rest-to-rest time over ``distance_m``, s: accelerate at ``accel``, cruise at ``v``, brake at
    ``decel`` (the robust mode's defaults), on the straight line: the bound no arrival beats."""
    ramp = v_mps**2 / 2 * (1 / accel_mps2 + 1 / decel_mps2)
    if distance_m >= ramp:
        return v_mps / accel_mps2 + v_mps / decel_mps2 + (distance_m - ramp) / v_mps
    peak = np.sqrt(2 * distance_m / (1 / accel_mps2 + 1 / decel_mps2))
    return float(peak / accel_mps2 + peak / decel_mps2)

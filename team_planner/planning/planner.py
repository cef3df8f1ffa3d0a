"""The flow-field planner of the paper (Algorithm 1), batched over robots and obstacles.

One robot's flow is a sink at its target plus a source following ``d`` behind it (eq. 13).
For each obstacle both are placed in that obstacle's circle plane (inverse Joukowsky, eq. 7),
wrapped around the circle (circle theorem, eq. 9) and mapped back (eq. 6 or the exact conformal
map). The per-obstacle velocities are blended with the weights of eq. 15 (eq. 14), normalised
to the speed ``V`` (eq. 16) and integrated with one explicit Euler step of ``h``.

Shapes: ``N`` robots, ``M`` obstacles. Positions and velocities are complex (``x + 1j*y``,
world frame). Obstacles are ``(M,)`` (shared) or ``(N, M)`` (per robot) with an optional
``(N, M)`` boolean ``active`` mask; inactive entries take no part (a robot is not its own
obstacle).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from team_planner.planning.flows import TWO_PI, VELOCITY_MAPS, joukowsky, joukowsky_inverse, point_dwdz
from team_planner.planning.obstacles import Obstacles, circles, signed_distance

WEIGHTINGS = ("boundary", "center", "confocal")
MIN_WEIGHT_DISTANCE_M = 1e-9  # keeps eq. 15 finite on a boundary (there alpha -> 1 anyway)


@dataclass(frozen=True, slots=True)
class FlowParams:
    """Parameters of the flow field, in the paper's symbols.

    Attributes:
        Qe: sink strength at the target, m^2/s, < 0.
        Qs_over_Qe: source strength as a fraction of ``|Qe|`` (the paper's ratio), >= 0;
            the source strength is ``Qs = -Qs_over_Qe * Qe > 0``. 0 means no source.
        d_m: distance of the following source behind the robot, m, > 0.
        V_mps: regulated speed, m/s; ``None`` or 0 means no speed regulation.
        rate_hz: integration rate, Hz; the Euler step is ``h = 1 / rate_hz``.
        weighting: eq. 15's distance, ``"boundary"`` (to the inflated outline), ``"center"``, or
            the cheap ``"confocal"`` estimate of the boundary distance (see weight_distances).
        velocity_map: ``"eq6"`` (the paper's) or ``"exact"`` (conformal, ERRATA 3).
    """

    Qe: float = -1.0
    Qs_over_Qe: float = 0.15
    d_m: float = 0.03
    V_mps: float | None = 3.0
    rate_hz: float = 128.0
    weighting: str = "boundary"
    velocity_map: str = "eq6"

    def __post_init__(self):
        _check(np.isfinite(self.Qe) and self.Qe < 0, f"Qe (sink strength) must be finite and < 0, got {self.Qe!r}")
        _check(
            np.isfinite(self.Qs_over_Qe) and self.Qs_over_Qe >= 0,
            f"Qs_over_Qe must be finite and >= 0 (it is |Qs/Qe|), got {self.Qs_over_Qe!r}",
        )
        _check(
            np.isfinite(self.d_m) and self.d_m > 0, f"d (source distance) must be finite and > 0 m, got {self.d_m!r}"
        )
        _check(
            self.V_mps is None or (np.isfinite(self.V_mps) and self.V_mps >= 0),
            f"V (speed) must be null or finite and >= 0 m/s, got {self.V_mps!r}",
        )
        _check(np.isfinite(self.rate_hz) and self.rate_hz > 0, f"rate_hz must be finite and > 0, got {self.rate_hz!r}")
        _check(self.weighting in WEIGHTINGS, f"weighting must be one of {WEIGHTINGS}, got {self.weighting!r}")
        _check(
            self.velocity_map in VELOCITY_MAPS,
            f"velocity_map must be one of {tuple(VELOCITY_MAPS)}, got {self.velocity_map!r}",
        )

    @property
    def step_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def Qs(self) -> float:
        return -self.Qs_over_Qe * self.Qe

    @property
    def regulated(self) -> bool:
        return bool(self.V_mps)


@dataclass(frozen=True, slots=True, eq=False)
class Step:
    """Result of one planner step for N robots.

    Attributes:
        z: next positions, (N,) complex, m.
        theta_rad: next headings, (N,), rad (``atan2(v, u)`` of the step's velocity).
        velocity_mps: world-frame velocity ``u + 1j*v`` used for the step, (N,) complex.
        forward_speed_mps: unicycle forward speed ``|u + 1j*v|``, (N,).
        yaw_rate_radps: unicycle yaw rate, heading change over the step divided by h, (N,).
        weights: eq. 15 weight of each obstacle, (N, M); 0 for inactive ones.
    """

    z: np.ndarray
    theta_rad: np.ndarray
    velocity_mps: np.ndarray
    forward_speed_mps: np.ndarray
    yaw_rate_radps: np.ndarray
    weights: np.ndarray


def source_position(z, theta_rad, params: FlowParams):
    """Eq. 13: the following source sits ``d`` behind the robot along its heading."""
    return z - params.d_m * np.exp(1j * theta_rad)


def obstacle_flows(z, source, target, obstacles: Obstacles, params: FlowParams):
    """Sink and source flows about each obstacle alone (eq. 12 mapped to E), kept apart.

    ``z, source, target``: (N,) complex. Returns the (N, M) world-frame velocities of the sink
    flow and of the source flow (``None`` without a source), m/s, and the robot's circle-plane
    position ``z_c`` (N, M).
    """
    pts = np.stack(np.broadcast_arrays(z[:, None], source[:, None], target[:, None]))
    local = obstacles.to_local(pts)
    r, lam = obstacles.r_m, obstacles.lam_m
    zc, sc, ec = joukowsky_inverse(local, lam)
    to_world = VELOCITY_MAPS[params.velocity_map]
    sink = to_world(np.conj(point_dwdz(zc, ec, params.Qe, r)), zc, lam) * obstacles.turn
    if not params.Qs:
        return sink, None, zc
    return sink, to_world(np.conj(point_dwdz(zc, sc, params.Qs, r)), zc, lam) * obstacles.turn, zc


def obstacle_velocities(z, source, target, obstacles: Obstacles, params: FlowParams):
    """Velocity of the source + sink flow about each obstacle alone, (N, M) complex, m/s."""
    sink, source_vel, _ = obstacle_flows(z, source, target, obstacles, params)
    return sink if source_vel is None else sink + source_vel


def free_velocity(z, source, target, params: FlowParams):
    """Source + sink velocity with no obstacle, (N,) complex."""
    dwdz = params.Qe / (TWO_PI * (z - target))
    if params.Qs:
        dwdz = dwdz + params.Qs / (TWO_PI * (z - source))
    return np.conj(dwdz)


def weight_distances(z, obstacles: Obstacles, weighting: str, zc=None):
    """Distance entering eq. 15 for each robot and obstacle, (N, M), m (ERRATA 4).

    ``"boundary"``: exact signed distance to the outline. ``"center"``: to the centre.
    ``"confocal"``: distance to where the confocal hyperbola through the robot meets the
    outline, read off the circle plane (``zc``, the robot's :func:`obstacle_flows` position):
    exact for circles and on the outline, at most ~12% long elsewhere, and a few numpy calls.
    """
    if weighting == "center":
        return np.abs(z[:, None] - obstacles.center)
    if weighting == "confocal":
        radius = np.abs(zc)
        foot = joukowsky(obstacles.r_m * zc / radius, obstacles.lam_m)
        d = np.abs(obstacles.to_local(z[:, None]) - foot)
        return np.where(radius < obstacles.r_m, -d, d)
    return signed_distance(z[:, None], obstacles)


def obstacle_weights(distance_m, active=None):
    """Eq. 15, ``alpha_i = prod_{j != i} d_j^4 / (d_i^4 + d_j^4)``, over the last axis.

    Written as ``prod 1 / (1 + (d_i/d_j)^4)`` so an inactive obstacle (``d = inf``) contributes a
    factor 1 to the others and gets weight 0 itself. ``distance_m``: (..., M); O(M^2) work.
    """
    d = np.maximum(distance_m, MIN_WEIGHT_DISTANCE_M)
    if active is not None:
        d = np.where(active, d, np.inf)
    with np.errstate(invalid="ignore", over="ignore"):  # inf / inf on an inactive diagonal
        factor = 1.0 / (1.0 + (d[..., :, None] / d[..., None, :]) ** 4)
    m = d.shape[-1]
    factor[..., np.arange(m), np.arange(m)] = 1.0
    alpha = np.prod(factor, axis=-1)
    return alpha if active is None else np.where(active, alpha, 0.0)


def flow_velocity(z, theta_rad, target, obstacles: Obstacles, params: FlowParams, active=None):
    """Unregulated velocity of eq. 14 and the weights, ((N,) complex, (N, M)).

    At a singular point (see :func:`regulate`) the velocity is inf or nan and numpy warns.
    """
    source = source_position(z, theta_rad, params)
    if obstacles.center.shape[-1] == 0:
        return free_velocity(z, source, target, params), np.zeros((z.shape[0], 0))
    sink, source_vel, zc = obstacle_flows(z, source, target, obstacles, params)
    vel = sink if source_vel is None else sink + source_vel
    alpha = obstacle_weights(weight_distances(z, obstacles, params.weighting, zc), active)
    if active is not None:
        vel = np.where(active, vel, 0.0)
    return np.sum(alpha * vel, axis=-1), alpha


def regulate(velocity_mps, theta_rad, params: FlowParams):
    """Eq. 16: scale the velocity to ``V``; without regulation pass it through.

    Where the flow is singular or stagnant (the robot exactly on its target, an obstacle's
    centre or a stagnation point) the direction is undefined: the robot keeps its heading at
    ``V``, or stands still when unregulated, so the result is always finite.
    """
    speed = np.abs(velocity_mps)
    ok = np.isfinite(velocity_mps) & (speed > 1e-300)
    if not params.regulated:
        return np.where(ok, velocity_mps, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):  # the singular entries are replaced
        direction = np.where(ok, velocity_mps / speed, np.exp(1j * theta_rad))
    return params.V_mps * direction


def step(z, theta_rad, target, obstacles: Obstacles, params: FlowParams, active=None) -> Step:
    """One step of Algorithm 1 for N robots: (N,) complex ``z``, (N,) ``theta_rad``, (N,) ``target``.

    Scalars are accepted for one robot. ``theta_{n+1} = atan2(v, u)`` of the regulated velocity
    and ``z_{n+1} = z_n + h (u + 1j v)``.
    """
    z, theta_rad, target = _as_robots(z, theta_rad, target)
    with np.errstate(all="ignore"):  # singular points are handled by regulate()
        raw, alpha = flow_velocity(z, theta_rad, target, obstacles, params, active)
        vel = regulate(raw, theta_rad, params)
    h = params.step_s
    moving = vel != 0
    theta_next = np.where(moving, np.angle(vel), theta_rad)
    return Step(
        z=z + h * vel,
        theta_rad=theta_next,
        velocity_mps=vel,
        forward_speed_mps=np.abs(vel),
        yaw_rate_radps=wrap_angle(theta_next - theta_rad) / h,
        weights=alpha,
    )


def team_obstacles(z, static: Obstacles, robot_radius_m: float) -> tuple[Obstacles, np.ndarray]:
    """Each robot's obstacle set: the static ones plus every other robot, and the active mask.

    ``z``: (N,) robot positions. Robots are circles of ``robot_radius_m`` inflated by the same
    radius (``2 R``). Returns (N, M + N) obstacles and the (N, M + N) mask that hides each robot
    from itself.
    """
    n = z.shape[0]
    robots = circles(np.broadcast_to(z, (n, n)), 2.0 * robot_radius_m)
    combined = Obstacles.concat(static, robots)
    active = np.ones(combined.center.shape, dtype=bool)
    active[np.arange(n), len(static) + np.arange(n)] = False
    return combined, active


def team_step(z, theta_rad, target, static: Obstacles, robot_radius_m: float, params: FlowParams) -> Step:
    """One planner step for a whole team in one call; every robot avoids the others."""
    z, theta_rad, target = _as_robots(z, theta_rad, target)
    obstacles, active = team_obstacles(z, static, robot_radius_m)
    return step(z, theta_rad, target, obstacles, params, active)


def wrap_angle(angle_rad):
    """Wrap to ``[-pi, pi)``."""
    return (np.asarray(angle_rad) + np.pi) % (2 * np.pi) - np.pi


def _as_robots(z, theta_rad, target):
    z = np.asarray(z, dtype=complex).reshape(-1)
    theta_rad = np.asarray(theta_rad, dtype=float).reshape(-1)
    target = np.asarray(target, dtype=complex).reshape(-1)
    if not (z.shape == theta_rad.shape == target.shape):
        z, theta_rad, target = np.broadcast_arrays(z, theta_rad, target)
    if not np.isfinite(z.sum() + theta_rad.sum() + target.sum()):  # one cheap test, then details
        for name, value in (("position", z), ("heading", theta_rad), ("target", target)):
            if not np.isfinite(value).all():
                raise ValueError(f"robot {name} must be finite, got {value[~np.isfinite(value)][0]}")
    return z, theta_rad, target


def _check(condition, message: str) -> None:
    if not condition:
        raise ValueError(message)

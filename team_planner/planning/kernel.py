"""The robust mode's flow field as one fused pass of numpy calls over constants prepared once.

Same maths as :mod:`planner` (circle theorem, exterior-branch inverse Joukowsky, eq. 6 or the
exact map, eq. 14/15), reorganised for speed: per-obstacle constants are computed once per
obstacle set (:func:`prepare`), the robot, its source and its target go through the map together
as one ``(3, N, M)`` array, the sink and source flows share every call, and a robot's own entry
(teammate sets) is parked far away instead of masked, which changes the result by less than
1e-20 relative. On this machine a numpy call costs ~1 us whatever its size up to a few hundred
elements, so the count of calls, not the arithmetic, sets the time.

Eq. 15 truncated to the ``k`` nearest obstacles (``nearest_k``): only they get a weight, each
exact (all M factors), so the work is ``O(N M k)`` instead of ``O(N M^2)``. An obstacle ``i``
beyond the k-th has ``alpha_i / alpha_1 <= (d_1 / d_i)^4`` (every factor of its product is at
most the matching one of the nearest's, and its own is ``p_1 / (p_1 + p_i)``), so the weight
left out is at most :func:`truncation_bound` times the nearest's. Measured on random Division A
scenes (tests/test_kernel.py): k = 8 turns the flow direction by at most 1e-6 degrees.

Shapes: N robots, M obstacles; positions complex ``x + 1j*y``, world frame, m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from team_planner.planning.flows import TWO_PI
from team_planner.planning.obstacles import Obstacles, signed_distance
from team_planner.planning.planner import MIN_WEIGHT_DISTANCE_M, FlowParams

PARK = 1e6 + 0j  # m: where an inactive entry (a robot's own circle) is put; weight ~(d / 1e6)^4


@dataclass(frozen=True, slots=True, eq=False)
class Prepared:
    """Per-obstacle constants of the fused flow, each ``(1, M)`` or ``(N, M)``.

    ``shapes`` is the obstacle set itself (inactive entries parked), for the weightings that
    need the true outline.
    """

    shapes: Obstacles
    rot: np.ndarray  # exp(-1j angle): world -> obstacle frame
    crot: np.ndarray  # center * rot
    four_lam2: np.ndarray
    lam2: np.ndarray
    r: np.ndarray
    r2: np.ndarray
    turn: np.ndarray  # exp(1j angle): obstacle frame -> world

    def __len__(self) -> int:
        return self.r.shape[-1]


def prepare(obstacles: Obstacles, active=None) -> Prepared:
    """Constants of ``obstacles`` (shape ``(M,)`` or ``(N, M)``); ``active`` (N, M) parks the rest."""
    shapes = obstacles
    if active is not None:
        shapes = Obstacles(np.where(active, obstacles.center, PARK), obstacles.a_m, obstacles.b_m, obstacles.angle_rad)
    lead = (1, -1) if shapes.center.ndim == 1 else shapes.center.shape
    rot = np.conj(shapes.turn).reshape(lead)
    lam = shapes.lam_m.reshape(lead)
    r = shapes.r_m.reshape(lead)
    return Prepared(shapes, rot, shapes.center.reshape(lead) * rot, 4.0 * lam * lam, lam * lam, r, r * r, np.conj(rot))


def flow(z, heading, target, prep: Prepared, params: FlowParams, nearest_k: int | None = None):
    """Eq. 14 velocity, its sink part alone, and the weighting distances.

    ``z, heading, target``: (N,) complex (``heading`` a unit vector). Returns the unregulated
    velocity and sink velocity, (N,) complex m/s (inf or nan at a singular point), and the eq. 15
    distances (N, M), m (negative inside; parked entries ~1e6).
    """
    n = z.shape[0]
    pts = np.empty((3, n, 1), dtype=complex)
    pts[0, :, 0] = z
    pts[1, :, 0] = z - params.d_m * heading
    pts[2, :, 0] = target
    local = pts * prep.rot - prep.crot  # (3, N, M): robot, source, sink in each obstacle's frame
    # exterior branch of the inverse Joukowsky map: the principal root's cut is the focal segment
    circle = local * (0.5 + 0.5 * np.sqrt(1.0 - prep.four_lam2 / (local * local)))
    zc, at = circle[0], circle[1:]
    # dw/dz / (Q / 2 pi) of a point flow and its images (flows.point_dwdz), source and sink at once
    dwdz = 1.0 / (zc - at) - prep.r2 / (zc * (prep.r2 - np.conj(at) * zc))
    jprime = 1.0 - prep.lam2 / (zc * zc)
    to_world = (jprime if params.velocity_map == "eq6" else 1.0 / np.conj(jprime)) * prep.turn
    distance = _distances(z, zc, local[0], prep, params.weighting)
    alpha = weights(distance, nearest_k)
    # sum_m alpha_m * conj(dw/dz)_m * to_world_m, for the source (row 0) and the sink (row 1)
    per_flow = np.einsum("nm,knm->kn", alpha * to_world, np.conj(dwdz)) / TWO_PI
    sink = params.Qe * per_flow[1]
    return (sink + params.Qs * per_flow[0] if params.Qs else sink), sink, distance


def _distances(z, zc, local, prep: Prepared, weighting: str):
    """Eq. 15 distances (N, M), as :func:`planner.weight_distances` computes them."""
    if weighting == "confocal":  # to the outline along the confocal hyperbola, read off the circle plane
        radius = np.abs(zc)
        foot = zc * (prep.r / radius)
        return np.copysign(np.abs(local - (foot + prep.lam2 / foot)), radius - prep.r)
    if weighting == "center":
        return np.abs(local)
    return signed_distance(z[:, None], prep.shapes)


def weights(distance_m, nearest_k: int | None = None):
    """Eq. 15 over the last axis of ``distance_m`` (N, M), optionally for the k nearest only.

    Returns the weights (N, M).

    ``alpha_i = prod_{j != i} p_j / (p_i + p_j)`` with ``p = d^4``: the self factor is exactly 1/2,
    so the product runs over every ``j`` and is doubled. With ``nearest_k`` only the k nearest
    obstacles get a weight (each exact: all M factors); the others get 0.
    """
    p = np.square(np.square(np.maximum(distance_m, MIN_WEIGHT_DISTANCE_M)))
    if nearest_k is None or nearest_k >= p.shape[-1]:
        return 2.0 * _products(p, p)
    rows = np.argpartition(p, nearest_k - 1, axis=-1)[:, :nearest_k]
    robots = np.arange(p.shape[0])[:, None]
    alpha = np.zeros_like(p)
    alpha[robots, rows] = 2.0 * _products(p[robots, rows], p)
    return alpha


def _products(p_rows, p):
    """``prod_j p_j / (p_i + p_j)`` for each row ``i`` of ``p_rows`` (N, K) over ``p`` (N, M), (N, K)."""
    near = p[..., None, :]
    factors = p_rows[..., :, None] + near
    np.divide(near, factors, out=factors)
    return np.prod(factors, axis=-1)


def truncation_bound(distance_m, nearest_k: int):
    """Upper bound on the relative change of the nearest obstacle's weight from truncation, (N,)."""
    d = np.sort(np.maximum(distance_m, MIN_WEIGHT_DISTANCE_M), axis=-1)
    return np.sum((d[..., :1] / d[..., nearest_k:]) ** 4, axis=-1)

"""One obstacle model for every shape: an ellipse with centre, semi-axes ``a >= b >= 0`` and angle.

A circle is ``a == b``, a plate (zero-thickness segment of length ``2a``) is ``b == 0``. Arrays
broadcast: an :class:`Obstacles` may hold shape ``(M,)`` (one set shared by every robot) or
``(N, M)`` (one set per robot). Field features come from builders that already account for the
robot radius ``R`` (paper Fig. 10): the boundary plates sit on the field rectangle shrunk by
``R``; the defense-area plates on its rectangle grown by ``R``; ellipses and circles are grown
with :meth:`Obstacles.inflated`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from team_planner.planning.flows import ellipse_radius_lambda

DEFAULT_ROBOT_RADIUS_M = 0.09  # SSL robots are at most 0.18 m across
_FIELDS = ("center", "a_m", "b_m", "angle_rad", "r_m", "lam_m", "turn")


@dataclass(frozen=True, slots=True, eq=False)
class Obstacles:
    """A set of elliptical obstacles in the world frame.

    Attributes (all one broadcast shape S, ``(M,)`` or ``(N, M)``; scalars become ``(1,)``):
        center: complex centres ``x + 1j*y``, m.
        a_m, b_m: semi-axes along and across the obstacle's own x axis, ``a_m >= b_m >= 0``, m.
        angle_rad: angle of the major axis from the world x axis, rad.

    Derived once (the planner's hot path reads them every step): ``r_m`` and ``lam_m``, the
    circle-plane radius and Joukowsky constant, and ``turn = exp(1j * angle_rad)``.
    """

    center: np.ndarray
    a_m: np.ndarray
    b_m: np.ndarray
    angle_rad: np.ndarray
    r_m: np.ndarray = field(init=False, repr=False)
    lam_m: np.ndarray = field(init=False, repr=False)
    turn: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        c, a, b, ang = (  # own copies: broadcast views are read-only to the compiled kernels
            np.array(x)
            for x in np.broadcast_arrays(
                np.atleast_1d(np.asarray(self.center, dtype=complex)),
                np.asarray(self.a_m, dtype=float),
                np.asarray(self.b_m, dtype=float),
                np.asarray(self.angle_rad, dtype=float),
            )
        )
        _validate(c, a, b, ang)
        r, lam = ellipse_radius_lambda(a, b)
        derived = (c, a, b, ang, r, lam, np.exp(1j * ang))
        for name, value in zip(_FIELDS, derived, strict=True):
            object.__setattr__(self, name, value)

    def __len__(self) -> int:
        return self.center.shape[-1]

    def inflated(self, margin_m: float) -> Obstacles:
        """Grow both semi-axes by ``margin_m`` (paper Fig. 10b); a plate becomes a thin ellipse."""
        if not np.isfinite(margin_m) or margin_m < 0:
            raise ValueError(f"inflation margin must be finite and >= 0, got {margin_m!r}")
        return Obstacles(self.center, self.a_m + margin_m, self.b_m + margin_m, self.angle_rad)

    def to_local(self, z):
        """World points ``z`` (broadcast with S) in each obstacle's frame (centre 0, major axis x)."""
        return (z - self.center) / self.turn

    @staticmethod
    def concat(*parts: Obstacles) -> Obstacles:
        """Join obstacle sets along the last axis (leading axes broadcast)."""
        parts = [p for p in parts if p.center.size]
        if not parts:
            return EMPTY
        if len(parts) == 1:
            return parts[0]
        lead = np.broadcast_shapes(*(p.center.shape[:-1] for p in parts))

        def cat(field):
            if all(p.center.shape[:-1] == lead for p in parts):  # nothing to broadcast (the usual case)
                return np.concatenate([getattr(p, field) for p in parts], axis=-1)
            return np.concatenate(
                [np.broadcast_to(getattr(p, field), lead + p.center.shape[-1:]) for p in parts],
                axis=-1,
            )

        return Obstacles._trusted(*(cat(name) for name in _FIELDS))

    @classmethod
    def _trusted(cls, center, a_m, b_m, angle_rad, r_m=None, lam_m=None, turn=None) -> Obstacles:
        """An instance from arrays of one shape that are valid already (results of our own operations).

        Skips the checks and reuses the derived arrays given: the planner builds obstacle sets
        every world frame, and validating what it just computed would cost more than the step.
        """
        if r_m is None or lam_m is None:
            r_m, lam_m = ellipse_radius_lambda(a_m, b_m)
        self = object.__new__(cls)
        values = (center, a_m, b_m, angle_rad, r_m, lam_m, np.exp(1j * angle_rad) if turn is None else turn)
        for set_field, value in zip(_SETTERS, values, strict=True):
            set_field(self, value)
        return self

    def to_dicts(self) -> list[dict]:
        """The scenario-file form ``{"center": [x, y], "semi_axes": [a, b], "angle": rad}``."""
        return [
            {"center": [c.real, c.imag], "semi_axes": [a, b], "angle": ang}
            for c, a, b, ang in zip(
                self.center.ravel().tolist(),
                self.a_m.ravel().tolist(),
                self.b_m.ravel().tolist(),
                self.angle_rad.ravel().tolist(),
                strict=True,
            )
        ]


# the slots' own setters: what the frozen __init__ does, at half the cost of object.__setattr__
_SETTERS = tuple(getattr(Obstacles, name).__set__ for name in _FIELDS)


def _validate(c, a, b, ang) -> None:
    def first(values):
        return values.ravel()[0].item()

    for name, value in (("center", c), ("semi-axis a", a), ("semi-axis b", b), ("angle", ang)):
        bad = ~np.isfinite(value)
        if bad.any():
            raise ValueError(f"obstacle {name} must be finite, got {first(value[bad])}")
    if (b < 0).any():
        raise ValueError(f"obstacle semi-axis b must be >= 0, got {first(b[b < 0])}")
    if (a <= 0).any():
        raise ValueError(f"obstacle semi-axis a must be > 0, got {first(a[a <= 0])}")
    bad = a < b
    if bad.any():
        raise ValueError(
            f"obstacle semi-axes must satisfy a >= b (rotate the angle by pi/2 instead), "
            f"got a={first(a[bad])} < b={first(b[bad])}"
        )


EMPTY = Obstacles(np.zeros(0, complex), np.zeros(0), np.zeros(0), np.zeros(0))


def ellipses(center, a_m, b_m, angle_rad=0.0) -> Obstacles:
    """Ellipses from array-likes; ``center`` complex or ``(M, 2)`` float ``[x, y]`` rows."""
    return Obstacles(as_complex(center), a_m, b_m, angle_rad)


def circles(center, radius_m) -> Obstacles:
    """Circles (robots, the ball) of ``radius_m`` at ``center`` (complex or ``(M, 2)``)."""
    return Obstacles(as_complex(center), radius_m, radius_m, 0.0)


def plates(p0, p1) -> Obstacles:
    """Zero-thickness plates from segment end points ``p0 -> p1`` (complex or ``(M, 2)``)."""
    p0, p1 = as_complex(p0), as_complex(p1)
    delta = p1 - p0
    return Obstacles(0.5 * (p0 + p1), 0.5 * np.abs(delta), 0.0, np.angle(delta))


def field_boundary(length_m: float, width_m: float, robot_radius_m: float) -> Obstacles:
    """Four plates on the field rectangle (centred at the origin) shrunk by the robot radius."""
    hx, hy = _positive_half(length_m, "field length"), _positive_half(width_m, "field width")
    hx, hy = hx - robot_radius_m, hy - robot_radius_m
    if hx <= 0 or hy <= 0:
        raise ValueError(f"field {length_m} x {width_m} m leaves no room for a robot of radius {robot_radius_m} m")
    corners = np.array([-hx - 1j * hy, hx - 1j * hy, hx + 1j * hy, -hx + 1j * hy])
    return plates(corners, np.roll(corners, -1))


def defense_area(center, depth_m: float, width_m: float, robot_radius_m: float) -> Obstacles:
    """Three plates on the open sides of a defense area, grown by the robot radius.

    ``center`` is the midpoint of the side on the goal line; the rectangle extends ``depth_m``
    towards ``x = 0``. The goal-line side is left to the field boundary.
    """
    c = complex(as_complex(center))
    if c.real == 0:
        raise ValueError("defense area centre must lie on a goal line (x != 0)")
    inward = -np.sign(c.real)
    _positive_half(depth_m, "defense area depth")
    half_w = _positive_half(width_m, "defense area width") + robot_radius_m
    front = c.real + inward * (depth_m + robot_radius_m)
    back = c.real
    p0 = np.array([back, front, front]) + 1j * np.array([-half_w, -half_w, half_w]) + 1j * c.imag
    p1 = np.array([front, front, back]) + 1j * np.array([-half_w, half_w, half_w]) + 1j * c.imag
    return plates(p0, p1)


@dataclass(frozen=True, slots=True)
class Division:
    """SSL field dimensions, m."""

    name: str
    field_length_m: float
    field_width_m: float
    defense_width_m: float
    defense_depth_m: float

    def boundary(self, robot_radius_m: float = DEFAULT_ROBOT_RADIUS_M) -> Obstacles:
        return field_boundary(self.field_length_m, self.field_width_m, robot_radius_m)

    def defense_areas(self, robot_radius_m: float = DEFAULT_ROBOT_RADIUS_M) -> Obstacles:
        """Both teams' defense areas, at ``x = -length/2`` and ``x = +length/2``."""
        half = self.field_length_m / 2
        return Obstacles.concat(
            *(
                defense_area(complex(x, 0.0), self.defense_depth_m, self.defense_width_m, robot_radius_m)
                for x in (-half, half)
            )
        )


DIVISION_A = Division("A", 12.0, 9.0, 3.6, 1.8)
DIVISION_B = Division("B", 9.0, 6.0, 2.0, 1.0)
DIVISIONS = {"A": DIVISION_A, "B": DIVISION_B}


def signed_distance(z, obstacles: Obstacles, iterations: int = 8):
    """Signed Euclidean distance from points ``z`` to each obstacle's boundary, m.

    ``z`` broadcasts against the obstacles' shape S (pass ``z[..., None]`` for an ``(N, M)``
    table). Negative inside an ellipse; plates (``b = 0``) have no inside. Ellipses use a few
    fixed iterations of projecting onto the osculating circle (its centre on the evolute):
    measured against 40 iterations on 3000 random ellipses (semi-axes 0.09-6 m, points within 8 m),
    8 iterations are exact to ~1e-11 m; 6 leave up to 5e-5 m for thin ellipses seen from afar
    (a = 1 m, b = 0.09 m, 6 m away: 9e-6 m). Plates are closed form.
    """
    return _nearest(z, obstacles, iterations)[0]


def nearest_boundary_point(z, obstacles: Obstacles, iterations: int = 8):
    """The point of each obstacle's outline nearest to ``z`` (world frame, complex, shape S)."""
    return _nearest(z, obstacles, iterations)[1]


def _nearest(z, obstacles: Obstacles, iterations: int):
    p = obstacles.to_local(z)
    px, py = np.abs(p.real), np.abs(p.imag)
    a, b = np.broadcast_arrays(obstacles.a_m, obstacles.b_m)
    is_plate = b <= 1e-9 * a
    bs = np.where(is_plate, a, b)  # a harmless stand-in keeps the ellipse branch finite
    foot = _ellipse_foot(px, py, a, bs, iterations)
    foot = np.where(is_plate, np.minimum(px, a), foot)
    unsigned = np.abs(px + 1j * py - foot)
    inside = ~is_plate & ((px / a) ** 2 + (py / bs) ** 2 < 1.0)
    signs = np.where(p.real < 0, -1.0, 1.0) + 1j * np.where(p.imag < 0, -1.0, 1.0)
    world = obstacles.center + obstacles.turn * (foot.real * signs.real + 1j * foot.imag * signs.imag)
    return np.where(inside, -unsigned, unsigned), world


def _ellipse_foot(px, py, a, b, iterations):
    """Nearest point ``a tx + 1j b ty`` of the ellipse to first-quadrant points ``(px, py)``."""
    tx = np.full(np.broadcast(px, a).shape, np.sqrt(0.5))
    ty = tx
    ca, cb = (a * a - b * b) / a, (a * a - b * b) / b
    for _ in range(iterations):
        ex, ey = ca * tx**3, -cb * ty**3  # centre of curvature at (a tx, b ty)
        qx, qy = px - ex, py - ey
        scale = np.hypot(a * tx - ex, b * ty - ey) / np.maximum(np.hypot(qx, qy), 1e-300)
        # a floor instead of 0 keeps the centre of a circle (every point closest) finite
        tx = np.minimum(np.maximum((qx * scale + ex) / a, 1e-300), 1.0)
        ty = np.minimum(np.maximum((qy * scale + ey) / b, 1e-300), 1.0)
        norm = np.hypot(tx, ty)
        tx, ty = tx / norm, ty / norm
    return a * tx + 1j * b * ty


def as_complex(points) -> np.ndarray:
    """Points as complex ``x + 1j*y``: accepts complex arrays or ``(..., 2)`` float arrays."""
    arr = np.asarray(points)
    if np.iscomplexobj(arr):
        return arr.astype(complex)
    arr = arr.astype(float)
    if arr.ndim == 0 or arr.shape[-1] != 2:
        raise ValueError(f"points must be complex or have a last axis of length 2 [x, y], got shape {arr.shape}")
    return arr[..., 0] + 1j * arr[..., 1]


def _positive_half(value: float, what: str) -> float:
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{what} must be finite and > 0, got {value!r}")
    return 0.5 * float(value)


def segment_distance_m(z: complex, a: complex, b: complex) -> float:
    """Distance from ``z`` to the segment ``a``-``b``, m."""
    ab = b - a
    if ab == 0:
        return abs(z - a)
    t = min(max(((z - a) * ab.conjugate()).real / abs(ab) ** 2, 0.0), 1.0)
    return abs(z - (a + t * ab))

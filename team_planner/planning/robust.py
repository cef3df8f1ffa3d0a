"""Robust mode: the paper's flow field plus the safety, arrival and recovery it lacks.

The flow (sink, following source, circle theorem, Joukowsky, eq. 15 weights) still chooses the
direction, so heading stays continuous and each ellipse is still one flow. Around it:

* **Shapes that contain the true offset** (ERRATA 10). ``hard`` ellipses contain the R-offset of
  each physical obstacle (touching one means contact); ``soft`` ellipses contain the margin-offset
  of the hard ones, and the flow wraps around the soft ones. Field and defense-area limits are
  rectangles for the robot's centre, plus plates at ``R + margin`` for the flow.
* **Safety by construction.** One step moves at most ``V h``, which is validated to be shorter
  than the margin, so from outside every soft shape the next position cannot reach a hard one.
  Only a robot already in a margin band takes the slow path: it blends the flow with the
  shortest way out, never steps inward along a boundary, and a step that would enter a hard
  shape is not taken (the robot turns in place instead).
* **No traps.** Targets inside a soft shape move to the nearest point outside
  (:func:`reachable_target`); a robot inside one leaves it (forward or reversing, whichever is
  shorter); heading exactly away from the goal turns deterministically left; a flow straight into
  a shape slides along it; when the distance to the goal has not improved for ``stall_time_s`` the
  robot drives straight at the farthest visible point of a coarse grid path (:mod:`grid`).
* **Arrival.** Speed follows ``min(V, sqrt(2 a_dec (D - stop_radius)))`` under acceleration and
  deceleration limits, so the robot brakes smoothly and holds its position; an optional final
  heading is turned to in place.
* **Curvature handle.** The heading turns at most ``max_yaw_rate_radps`` per second.
* **Frame-rate independence.** Everything advances at the planner's own step ``h``;
  :func:`plan_interval` runs as many steps as a world frame interval holds.

Shapes: N robots (arrays ``(N,)``), M obstacles. Positions complex ``x + 1j*y``, world frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from team_planner.planning import jit
from team_planner.planning.grid import farthest_visible, free_cells, grid_path
from team_planner.planning.jit import (
    ARRIVAL_DECEL_SHARE,
    ARRIVED,
    BACK_OUT_RAD,
    DETOUR,
    ESCAPING,
    GUIDE_MIN_S,
    GUIDE_NEAR_M,
    GUIDE_PERIOD_S,
    HEADING_AWAY_RAD,
    INSIDE_M,
    LINE_SAMPLES,
    NORMAL,
    REST_MPS,
    REVERSE_RAD,
    SIDES,
    WAYPOINT_M,
)
from team_planner.planning.kernel import Prepared, prepare
from team_planner.planning.kernel import flow as fused_flow
from team_planner.planning.obstacles import (
    EMPTY,
    Obstacles,
    circles,
    defense_area,
    ellipses,
    field_boundary,
    nearest_boundary_point,
)
from team_planner.planning.offset import CACHE_QUANTUM_M, GROWTH_ARGS, offset_containing
from team_planner.planning.planner import (
    FlowParams,
    _as_robots,
    free_velocity,
    wrap_angle,
)

MODE_NAMES = ("OK", "ESCAPING", "DETOUR", "ARRIVED")  # NORMAL, ESCAPING, DETOUR, ARRIVED


@dataclass(frozen=True, slots=True)
class RobustParams:
    """Settings of the robust mode (SI units).

    Attributes:
        flow: the flow-field parameters; ``V_mps`` is the cruise speed (required here).
        margin_m: clearance kept between the robot and every obstacle surface, beyond R.
        max_accel_mps2, max_decel_mps2: longitudinal limits; braking at the goal uses the latter.
        max_yaw_rate_radps: the curvature handle: the heading never turns faster.
        stop_radius_m: the robot stops this close to its goal.
        escape_speed_mps: speed while leaving a margin band or an obstacle.
        limit_escape_speed_mps: the same in the band of a field line or defense area, at most:
            a robot sliding along a limit overshoots it by more (measured: at 1.5 m/s there, teams
            planning at 30 Hz touched a defense area in 3 of 4 kickoffs).
        approach_speed_mps: closing speed allowed at a soft outline; it must stop within the
            margin (``approach**2 / (2 a_dec) < margin``), checked.
        stall_time_s: no progress towards the goal for this long starts a detour.
        detour_distance_m: reach of the side step taken when no grid path exists.
        final_heading_rad: heading to turn to on arrival, or None.
        nearest_k: eq. 15 weights only for the k nearest obstacles (:func:`kernel.weights`), so a
            step costs O(M k) instead of O(M^2); None weighs all.
        reverse: a robot at rest whose goal lies more than ``REVERSE_RAD`` off its heading of
            travel drives there backwards instead of turning in place first (SSL robots drive
            either way; the half turn alone costs ``pi / max_yaw_rate``). False: always forwards.
        guide: while the straight way to the goal is blocked, the flow's sink is the farthest
            visible point of a grid path to the goal (searched again every ``GUIDE_PERIOD_S``,
            when it is out of sight or within ``GUIDE_NEAR_M``), so the flow takes the short way
            round instead of driving into a stagnation pocket; arrival and progress still refer
            to the goal. False: the sink is always at the goal (the paper's flow).
    """

    flow: FlowParams = field(default_factory=lambda: FlowParams(weighting="confocal"))
    margin_m: float = 0.05
    max_accel_mps2: float = 4.0
    max_decel_mps2: float = 3.0
    max_yaw_rate_radps: float = 12.0
    stop_radius_m: float = 0.02
    escape_speed_mps: float = 1.5
    limit_escape_speed_mps: float = 0.8
    approach_speed_mps: float = 0.4
    stall_time_s: float = 1.0
    detour_distance_m: float = 1.0
    final_heading_rad: float | None = None
    nearest_k: int | None = 8
    reverse: bool = True
    guide: bool = True

    def __post_init__(self):
        positive = (
            "margin_m",
            "max_accel_mps2",
            "max_decel_mps2",
            "max_yaw_rate_radps",
            "escape_speed_mps",
            "limit_escape_speed_mps",
            "approach_speed_mps",
            "stall_time_s",
            "detour_distance_m",
        )
        for name in positive:
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if self.approach_speed_mps**2 / (2 * self.max_decel_mps2) >= self.margin_m:
            raise ValueError(
                f"approach_speed_mps {self.approach_speed_mps} cannot stop within the margin {self.margin_m} m "
                f"at max_decel_mps2 {self.max_decel_mps2}"
            )
        if not np.isfinite(self.stop_radius_m) or self.stop_radius_m < 0:
            raise ValueError(f"stop_radius_m must be finite and >= 0, got {self.stop_radius_m!r}")
        if not self.flow.regulated:
            raise ValueError("the robust mode needs a cruise speed V > 0")
        if self.flow.V_mps * self.flow.step_s >= self.margin_m:
            raise ValueError(
                f"one step (V h = {self.flow.V_mps * self.flow.step_s:.4f} m) must be shorter than the margin "
                f"({self.margin_m} m): raise rate_hz or the margin"
            )
        if self.nearest_k is not None and not (isinstance(self.nearest_k, int) and self.nearest_k >= 1):
            raise ValueError(f"nearest_k must be an integer >= 1 or None, got {self.nearest_k!r}")
        for name in ("reverse", "guide"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if self.final_heading_rad is not None and not np.isfinite(self.final_heading_rad):
            raise ValueError(f"final_heading_rad must be finite or None, got {self.final_heading_rad!r}")


@dataclass(frozen=True, slots=True, eq=False)
class ObstacleSets:
    """Per-call obstacle arrays: soft ellipses first (``n_soft`` of them), then plates.

    ``prepared`` holds the flow's constants (:func:`kernel.prepare`), built once per set.
    """

    flow: Obstacles
    hard: Obstacles
    n_soft: int
    active: np.ndarray | None
    prepared: Prepared = field(init=False, repr=False)
    compiled: tuple = field(init=False, repr=False)  # the same arrays as jit.plan_steps reads them

    def __post_init__(self):
        prep = prepare(self.flow, self.active)
        object.__setattr__(self, "prepared", prep)
        flow_c = _rows(prep.rot, prep.crot, prep.turn, self.flow.center, self.flow.turn)
        flow_f = _rows(prep.four_lam2, prep.lam2, prep.r, prep.r2, self.flow.a_m, self.flow.b_m)
        hard_c, hard_f = _rows(self.hard.center, self.hard.turn), _rows(self.hard.a_m, self.hard.b_m)
        active = NO_MASK if self.active is None else self.active
        object.__setattr__(self, "compiled", (flow_c, flow_f, hard_c, hard_f, active, self.active is not None))

    @classmethod
    def _packed(cls, flow, hard, n_soft, prepared, compiled) -> ObstacleSets:
        """An instance from arrays :func:`jit.scene` built already (no :func:`kernel.prepare`)."""
        self = object.__new__(cls)
        for name, value in zip(cls.__slots__, (flow, hard, n_soft, None, prepared, compiled), strict=True):
            object.__setattr__(self, name, value)
        return self


NO_MASK = np.ones((1, 1), dtype=bool)


def _rows(*arrays) -> np.ndarray:
    """Arrays of one shape, (M,) or (L, M), stacked as (len(arrays), L, M) (L = 1 for a shared set)."""
    return np.stack([np.atleast_2d(a) for a in arrays])


@dataclass(frozen=True, slots=True, eq=False)
class SafetyModel:
    """The static world as the robust mode sees it.

    Attributes:
        hard, soft: (M,) ellipses containing the R-offset of each obstacle, and the margin-offset
            of each hard one.
        plates: boundary and defense-area plates at ``R + margin``, for the flow only.
        field_half: ``hx + 1j*hy``: the robot's centre must keep ``|x| <= hx, |y| <= hy``; or None.
        defense: (K, 4) rectangles ``x0, x1, y0, y1`` the robot's centre must stay out of.
        margin_m, robot_radius_m: as built.
    """

    hard: Obstacles
    soft: Obstacles
    plates: Obstacles
    field_half: complex | None
    defense: np.ndarray
    margin_m: float
    robot_radius_m: float
    static_sets: ObstacleSets | None = None  # the arrays a step uses when no teammate is added
    compiled: tuple | None = None  # the soft shapes and the region as the jit kernels read them


def safety_model(
    physical: Obstacles,
    robot_radius_m: float,
    margin_m: float,
    field_size_m: tuple[float, float] | None = None,
    defense_areas=(),
) -> SafetyModel:
    """Build the :class:`SafetyModel` of physical obstacles, a field and defense areas.

    ``defense_areas``: ``(centre, depth, width)`` tuples as in a scenario (centre on the goal line).
    """
    return with_obstacles(region_model(robot_radius_m, margin_m, field_size_m, defense_areas), physical)


def region_model(robot_radius_m: float, margin_m: float, field_size_m=None, defense_areas=()) -> SafetyModel:
    """The field and defense-area part of a :class:`SafetyModel`, with no obstacles yet.

    An agent builds it once and adds each world frame's obstacles with :func:`with_obstacles`.
    """
    clearance = robot_radius_m + margin_m
    plates = [field_boundary(*field_size_m, clearance)] if field_size_m is not None else []
    plates += [defense_area(c, depth, width, clearance) for c, depth, width in defense_areas]
    rects = [_defense_rect(c, depth, width, robot_radius_m) for c, depth, width in defense_areas]
    half = None
    if field_size_m is not None:
        half = complex(field_size_m[0] / 2 - robot_radius_m, field_size_m[1] / 2 - robot_radius_m)
    model = SafetyModel(
        hard=EMPTY,
        soft=EMPTY,
        plates=Obstacles.concat(*plates),
        field_half=half,
        defense=np.array(rects, dtype=float).reshape(-1, 4),
        margin_m=float(margin_m),
        robot_radius_m=float(robot_radius_m),
    )
    object.__setattr__(model, "compiled", _compiled_model(model))
    return model


def with_obstacles(
    region: SafetyModel, physical: Obstacles, cache: dict | None = None, compiled: bool = True
) -> SafetyModel:
    """``region``'s field and defense areas with the physical obstacles ``physical`` (M,).

    ``cache``: kept by the caller between calls to solve each offset shape once: a dict for the
    numpy path (see :func:`offset.offset_containing`), a :func:`jit.growth_table` for the compiled
    one (:func:`jit.scene`). Either path given the other's rounds the shapes up as a cache does
    but solves them each time, so both give the same shapes with any cache.
    ``compiled=False``: the numpy reference.
    """
    if compiled and len(physical) and physical.center.ndim == 1:
        return _compiled_scene(region, physical, cache)
    if cache is not None and not isinstance(cache, dict):
        cache = {}  # a compiled path's table: round as a cache does, solve afresh
    hard = offset_containing(physical, region.robot_radius_m, cache) if len(physical) else EMPTY
    soft = offset_containing(hard, region.margin_m, cache) if len(hard) else EMPTY
    static_sets = ObstacleSets(Obstacles.concat(soft, region.plates), hard, len(soft), None)
    model = replace(region, hard=hard, soft=soft, static_sets=static_sets)
    object.__setattr__(model, "compiled", _compiled_model(model))
    return model


def _defense_rect(center, depth_m, width_m, grow_m):
    c = complex(center)
    inward = -np.sign(c.real)
    xs = sorted((c.real - inward * grow_m, c.real + inward * (depth_m + grow_m)))
    return [xs[0], xs[1], c.imag - width_m / 2 - grow_m, c.imag + width_m / 2 + grow_m]


STATE_COMPLEX_ROWS = ("z", "goal", "detour_target", "guide")  # RobotState.packed's rows
STATE_FLOAT_ROWS = ("theta_rad", "speed_mps", "t_s", "best_distance_m", "since_progress_s", "detour_left_s",
                    "clearance_m", "detours", "reversed", "guide_age_s")  # fmt: skip


class RobotState:
    """Planner state of N robots, carried from step to step (every field an ``(N,)`` array).

    Fields: ``z``, ``theta_rad`` (the robot's orientation), ``speed_mps`` (signed, along the
    heading of travel: negative while backing out of a band), ``t_s``, ``goal`` (the reachable
    goal the progress refers to), ``best_distance_m``, ``since_progress_s``, ``detour_left_s``,
    ``detour_target``, ``detours`` (a count; its parity picks the detour side), ``clearance_m``
    (the last step's clearance to the soft shapes, for the closing speed), ``reversed`` (the
    robot drives backwards: its heading of travel is ``theta_rad + pi``), ``guide`` (where the
    flow's sink is: the goal, or the farthest visible point of a grid path to it) and
    ``guide_age_s`` (how long ago that path was searched).

    Stored packed, the way :func:`jit.plan_steps` reads it: ``packed`` is ``(c, f)``, (4, N)
    complex (z, goal, detour target, guide) and (10, N) float (the others, in order), so a frame's call
    neither packs nor unpacks. The fields are read-only views of those rows; a new state is a
    new object (:func:`evolve`).
    """

    __slots__ = ("_c", "_f")
    FIELDS = ("z", "theta_rad", "speed_mps", "t_s", "goal", "best_distance_m", "since_progress_s",
              "detour_left_s", "detour_target", "detours", "clearance_m", "reversed", "guide",
              "guide_age_s")  # fmt: skip

    def __init__(self, z, theta_rad, speed_mps, t_s, goal, best_distance_m, since_progress_s, detour_left_s,
                 detour_target, detours, clearance_m, reversed, guide, guide_age_s):  # fmt: skip
        c = np.array([z, goal, detour_target, guide], dtype=complex)
        f = np.array([theta_rad, speed_mps, t_s, best_distance_m, since_progress_s, detour_left_s, clearance_m,
                      detours, reversed, guide_age_s], dtype=float)  # fmt: skip
        self._set(c, f)

    @classmethod
    def from_packed(cls, c: np.ndarray, f: np.ndarray) -> RobotState:
        """The state whose rows ``c`` (4, N) complex and ``f`` (10, N) are (kept, made read-only)."""
        self = object.__new__(cls)
        self._set(c, f)
        return self

    def _set(self, c, f):
        c.flags.writeable = f.flags.writeable = False
        object.__setattr__(self, "_c", c)
        object.__setattr__(self, "_f", f)

    def __setattr__(self, name, value):
        raise AttributeError(f"RobotState is immutable: make a new one with evolve(state, {name}=...)")

    @property
    def packed(self) -> tuple[np.ndarray, np.ndarray]:
        """Writable copies of the packed rows, for a kernel that updates them in place."""
        return self._c.copy(), self._f.copy()

    z = property(lambda self: self._c[0])
    goal = property(lambda self: self._c[1])
    detour_target = property(lambda self: self._c[2])
    guide = property(lambda self: self._c[3])
    theta_rad = property(lambda self: self._f[0])
    speed_mps = property(lambda self: self._f[1])
    t_s = property(lambda self: self._f[2])
    best_distance_m = property(lambda self: self._f[3])
    since_progress_s = property(lambda self: self._f[4])
    detour_left_s = property(lambda self: self._f[5])
    clearance_m = property(lambda self: self._f[6])
    detours = property(lambda self: self._f[7].astype(np.int64))
    reversed = property(lambda self: self._f[8] > 0)
    guide_age_s = property(lambda self: self._f[9])

    def __repr__(self):
        return f"RobotState({', '.join(f'{n}={getattr(self, n)!r}' for n in self.FIELDS)})"


def initial_state(z, theta_rad, speed_mps=0.0, t_s=0.0) -> RobotState:
    """State of robots at rest (or at ``speed_mps``) at poses ``z``, ``theta_rad``."""
    z, theta_rad, _ = _as_robots(z, theta_rad, 0j)
    n = z.shape[0]
    zeros = np.zeros(n)
    return RobotState(
        z=z,
        theta_rad=theta_rad,
        speed_mps=np.broadcast_to(np.asarray(speed_mps, float), (n,)).copy(),
        t_s=np.full(n, float(t_s)),
        goal=np.full(n, np.nan + 0j),
        best_distance_m=np.full(n, np.inf),
        since_progress_s=zeros,
        detour_left_s=zeros,
        detour_target=z.copy(),
        detours=np.zeros(n, dtype=int),
        clearance_m=np.full(n, np.inf),
        reversed=np.zeros(n, dtype=bool),
        guide=np.full(n, np.nan + 0j),
        guide_age_s=np.full(n, np.inf),
    )


class Diagnostics(NamedTuple):  # a tuple: built at every step, where a frozen dataclass costs 2 us
    """Why the robust step did what it did, per robot (arrays ``(N,)``)."""

    mode: np.ndarray  # NORMAL, ESCAPING, DETOUR or ARRIVED
    velocity_mps: np.ndarray  # world-frame velocity of the step, complex
    yaw_rate_radps: np.ndarray
    clearance_m: np.ndarray  # smallest weighting distance to a soft outline (negative: inside)
    blocked: np.ndarray  # a step into a hard shape was refused


def obstacle_sets(model: SafetyModel, z=None, teammates=True) -> ObstacleSets:
    """The arrays one step uses; with ``z`` (N,) every other robot joins as a circle."""
    if z is None or not teammates or len(z) < 2:
        return model.static_sets
    n = len(z)
    others = np.broadcast_to(z, (n, n))
    r = model.robot_radius_m
    soft = Obstacles.concat(model.soft, circles(others, 2 * r + model.margin_m))
    hard = Obstacles.concat(model.hard, circles(others, 2 * r))
    flow = Obstacles.concat(soft, model.plates)
    active = np.ones(flow.center.shape, dtype=bool)
    active[np.arange(n), len(model.soft) + np.arange(n)] = False
    return ObstacleSets(flow, hard, len(model.soft) + n, active)


def step(state: RobotState, goal, sets: ObstacleSets, model: SafetyModel, params: RobustParams, near_limits=None):
    """One robust step of h for N robots towards ``goal`` (N,) complex (already reachable).

    Returns the new :class:`RobotState` and :class:`Diagnostics`. The common case (no robot in
    a margin band, none detouring) is a short run of numpy calls; the rest only runs when needed.
    ``near_limits``: whether any robot may come within braking distance of the field edge or a
    defense area (:func:`plan_interval` works it out once per interval); None: assume so.
    """
    h = params.flow.step_s
    z, orientation = state.z, state.theta_rad
    goal = _per_robot(goal, z.shape)
    progress = _track_progress(state, goal, sets, model, params)
    detouring = progress.detour_left_s > 0
    any_detour = bool(detouring.any())
    guide, guide_age = _guides(state, goal, detouring, sets, model, params)
    target = np.where(detouring, progress.detour_target, guide) if any_detour else guide
    reversed_, speed_before = state.reversed, state.speed_mps
    theta = orientation + np.pi * reversed_  # the heading of travel
    if params.reverse:
        banded = (state.clearance_m < 0) | _in_region_band(z, model)
        flip = _reverses(z, theta, speed_before, goal, detouring | banded, progress.distance_m, params)
        reversed_, theta = reversed_ ^ flip, theta + np.pi * flip
        speed_before = np.where(flip, -speed_before, speed_before)  # the same motion, seen the other way
    with np.errstate(all="ignore"):  # singular flows are replaced below; inf - inf on a first step
        heading = np.exp(1j * theta)
        wanted, sink, clearance = _flow(z, heading, target, sets, params)
        if any_detour:  # a detour waypoint is in plain sight: head straight at it
            wanted = np.where(detouring, progress.detour_target - z, wanted)
        at_limit = _in_region_band(z, model)
        in_band = (clearance < 0) | at_limit
        any_band = bool(in_band.any())
        if any_band:
            escape, depth = _escape(z, sets, model)
            if np.any(at_limit):  # past a field or area plate its flow runs along it to its end: read it inside
                inside = _flow(z + escape * (depth + INSIDE_M), heading, target, sets, params)[1]
                sink = np.where(at_limit & ~detouring, inside, sink)
            # in a band the source is left out: next to a goal or a limit it carries the robot along
            along = np.where(detouring, wanted, sink) if any_detour else sink
            wanted = _blend_escape(_unit(along, heading), escape, depth, model.margin_m)
        heading_error = np.angle(wanted * np.conj(heading))
        goal_error = np.abs(np.angle(sink * np.conj(heading)))  # the source only delays this turn
        closing_mps = (state.clearance_m - clearance) / h
    arrived = progress.distance_m <= params.stop_radius_m
    if any_detour:
        arrived &= ~detouring
    special = in_band | detouring if (any_band or any_detour) else None
    steering_mps = np.where(detouring, np.minimum(speed_before, 0.0), speed_before) if any_detour else speed_before
    turn, heading_error, turn_error, reverse = _steer(
        orientation, heading_error, goal_error, in_band if any_band else None, special, arrived, params, steering_mps
    )
    theta_next = theta + turn
    limit_escape = min(params.escape_speed_mps, params.limit_escape_speed_mps)
    escape_mps = np.where(at_limit, limit_escape, params.escape_speed_mps)
    wanted_speed = _wanted_speed(progress.distance_m, heading_error, turn_error, in_band, arrived, escape_mps, params)
    if any_band:
        wanted_speed = np.where(reverse, -wanted_speed, wanted_speed)
    speed = _brake_ahead(_accelerate(speed_before, wanted_speed, params), speed_before, clearance, closing_mps, params)
    if near_limits is None or near_limits:
        speed = _brake_for_region(z, theta_next, speed, speed_before, model, params)
    velocity = speed * np.exp(1j * theta_next)
    z_next = z + h * velocity
    blocked = np.zeros(z.shape, dtype=bool)
    if any_band:  # only near a hard shape can a step of V h < margin reach one
        blocked = _refused(z, z_next, sets.hard, model, sets.active)
        z_next = np.where(blocked, z, z_next)
        speed = np.where(blocked, 0.0, speed)
        velocity = np.where(blocked, 0.0, velocity)
    mode = np.where(arrived, ARRIVED, NORMAL)
    if special is not None:
        mode = np.where(in_band, ESCAPING, np.where(detouring, DETOUR, mode))
    detour_left = np.maximum(progress.detour_left_s - h, 0.0) if any_detour else progress.detour_left_s
    new_state = RobotState(
        z_next, wrap_angle(orientation + turn), speed, state.t_s + h, *progress[:3], detour_left, *progress[4:6],
        clearance, reversed_, guide, guide_age,
    )  # fmt: skip
    return new_state, Diagnostics(mode, velocity, turn / h, clearance, blocked)


def _reverses(z, theta, speed, goal, busy, distance, params: RobustParams):
    """Which robots turn their heading of travel round, (N,) bool: those at rest (within
    ``REST_MPS``), not ``busy`` (detouring, or in a band: the escape there picks its own way),
    short of the goal, whose goal lies more than ``REVERSE_RAD`` off the way they travel. The flip
    changes no motion, only which way is ahead."""
    off = np.abs(np.angle((goal - z) * np.exp(-1j * theta)))
    resting = (np.abs(speed) <= REST_MPS) & ~busy & (distance > params.stop_radius_m)
    return resting & (off > REVERSE_RAD)


def _per_robot(value, shape):
    """``value`` as a complex array of the robots' shape (broadcast only when it must be)."""
    value = np.asarray(value, dtype=complex)
    return value if value.shape == shape else np.broadcast_to(value, shape)


def _steer(theta, heading_error, goal_error, in_band, special, arrived, params: RobustParams, speed):
    """The heading change of one step and the errors the speed depends on, (N,) each.

    ``in_band``/``special``: who is in a margin band / in a band or detouring, or None when
    nobody is; ``speed``: the signed speed before the step (:func:`_back_out_rad`). Returns
    ``(turn, heading_error, turn_error, reverse)``.
    """
    heading_error = np.where(np.isfinite(heading_error), heading_error, 0.0)
    goal_error = np.where(np.isfinite(goal_error), goal_error, 0.0)
    away = goal_error > HEADING_AWAY_RAD
    if special is not None:
        away &= ~special
    heading_error = np.where(away, np.pi / 2, heading_error)  # break the symmetry: turn left
    final = 0.0 if params.final_heading_rad is None else wrap_angle(params.final_heading_rad - theta)
    heading_error = np.where(arrived, final, heading_error)
    reverse = None
    if in_band is not None:  # back out rather than turn first
        reverse = in_band & (np.abs(heading_error) > np.pi / 2 + _back_out_rad(speed))
        heading_error = np.where(reverse, wrap_angle(heading_error + np.pi), heading_error)
    size = np.abs(heading_error)
    heading_error = np.where(size > np.pi - 0.15, size, heading_error)  # no flip-flop
    limit = params.max_yaw_rate_radps * params.flow.step_s
    turn = np.minimum(np.maximum(heading_error, -limit), limit)
    turn_error = np.maximum(goal_error, size)
    if special is not None:
        turn_error = np.where(special, size, turn_error)
    return turn, heading_error, turn_error, reverse


def _back_out_rad(speed):
    """How far past a right angle the way out of a band must lie for a robot moving at signed
    ``speed`` (m/s, (N,)) to back out instead of turning, rad: BACK_OUT_RAD at rest, three times
    that while it drives forward, and minus that while it backs out already. Without the margin
    either side the choice flip-flopped from frame to frame (the latency compensation moves the
    predicted heading by 0.1-0.2 rad), and the robot turned left and right in turn, in place,
    while an opponent came at it in the crossing scenario. A robot on a detour passes a forward
    speed as 0 (the caller): with the wider margin it circled a waypoint beside a shape for 5 s."""
    speed = np.asarray(speed)
    return np.where(speed < -REST_MPS, -BACK_OUT_RAD, np.where(speed <= REST_MPS, BACK_OUT_RAD, 3.0 * BACK_OUT_RAD))


def _brake_ahead(speed, previous_mps, clearance, closing_mps, params: RobustParams):
    """Cap the speed for what is ahead, (N,) signed m/s.

    Closing on a soft outline at ``closing_mps``, the robot must be able to stop at it at the
    approach speed, which itself stops well within the margin.
    """
    approach = closing_mps > 1e-6
    if not approach.any():
        return speed
    stoppable = np.sqrt(2.0 * params.max_decel_mps2 * np.maximum(clearance, 0.0) + params.approach_speed_mps**2)
    previous = np.abs(previous_mps)
    cap = np.where(approach, stoppable * previous / np.where(approach, closing_mps, 1.0), np.inf)
    cap = np.maximum(cap, previous - params.max_decel_mps2 * params.flow.step_s)
    return np.sign(speed) * np.minimum(np.abs(speed), cap)


def _brake_for_region(z, theta, speed, previous_mps, model: SafetyModel, params: RobustParams):
    """Cap the speed so the robot can stop before the field edge or a defense area ahead, (N,) m/s.

    A step into a hard limit is refused, but a real robot cannot stop within one step: driving
    at a limit (an escape along a defense area, say) it must be able to brake to a halt at
    ``max_decel`` along its heading before reaching it. Braking is never harder than that.
    """
    ahead = np.exp(1j * theta) * np.where(speed < 0, -1.0, 1.0)
    x, y = z.real[:, None], z.imag[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        per_x, per_y = 1.0 / ahead.real[:, None], 1.0 / ahead.imag[:, None]  # inf along an axis
        distance = np.full(z.shape, np.inf)
        if model.field_half is not None:  # leaving the field rectangle from inside
            hx, hy = model.field_half.real, model.field_half.imag
            exits = np.fmin((np.copysign(hx, per_x) - x) * per_x, (np.copysign(hy, per_y) - y) * per_y)
            distance = np.maximum(exits[:, 0], 0.0)
        if len(model.defense):  # entering a rectangle from outside (slab method), (N, K)
            d = model.defense
            tx0, tx1 = (d[:, 0] - x) * per_x, (d[:, 1] - x) * per_x
            ty0, ty1 = (d[:, 2] - y) * per_y, (d[:, 3] - y) * per_y
            near = np.maximum(np.fmin(tx0, tx1), np.fmin(ty0, ty1))
            far = np.minimum(np.fmax(tx0, tx1), np.fmax(ty0, ty1))
            enters = (near >= 0) & (near <= far)  # inside already (near < 0 < far): its escape decides
            distance = np.minimum(distance, np.where(enters, near, np.inf).min(axis=1))
    # the largest v with v^2 <= 2 a (distance - v h): still stoppable after this step's move
    brake = params.max_decel_mps2 * params.flow.step_s
    cap = np.sqrt(brake * brake + 2.0 * params.max_decel_mps2 * distance) - brake
    cap = np.maximum(cap, np.abs(previous_mps) - brake)
    return np.sign(speed) * np.minimum(np.abs(speed), cap)


def _near_limits(state: RobotState, model: SafetyModel, params: RobustParams, steps: int) -> bool:
    """Whether any robot may get within braking distance of the field edge or a defense area in
    the next ``steps`` steps (speeds grow by at most ``max_accel h`` a step, up to V).

    The straight-line distance bounds the distance along any heading, so robots farther than
    the reach skip :func:`_brake_for_region`, which then could not cap their speed.
    """
    if model.field_half is None and not len(model.defense):
        return False
    h = params.flow.step_s
    top = np.minimum(np.abs(state.speed_mps) + params.max_accel_mps2 * h * steps, params.flow.V_mps)
    reach = top * h * (steps + 1) + top * top / (2.0 * params.max_decel_mps2)
    x, y = state.z.real, state.z.imag
    distance = np.full(x.shape, np.inf)
    if model.field_half is not None:
        distance = np.minimum(model.field_half.real - np.abs(x), model.field_half.imag - np.abs(y))
    if len(model.defense):
        d = model.defense
        dx = np.maximum(np.maximum(d[:, 0] - x[:, None], x[:, None] - d[:, 1]), 0.0)
        dy = np.maximum(np.maximum(d[:, 2] - y[:, None], y[:, None] - d[:, 3]), 0.0)
        distance = np.minimum(distance, np.hypot(dx, dy).min(axis=1))
    return bool((distance < reach).any())


def _flow(z, heading, target, sets: ObstacleSets, params: RobustParams):
    """The paper's flow velocity, its sink part alone, and the clearance to the soft shapes.

    Velocities (N,) complex, unnormalised (may be inf/nan at singular points); clearance (N,) m,
    negative inside a soft ellipse (the confocal weighting distance is exact in sign).
    """
    flow = params.flow
    if not len(sets.flow):
        sink = free_velocity(z, z, target, replace(flow, Qs_over_Qe=0.0))
        return free_velocity(z, z - flow.d_m * heading, target, flow), sink, np.full(z.shape, np.inf)
    total, sink, distance = fused_flow(z, heading, target, sets.prepared, flow, params.nearest_k)
    return total, sink, distance[:, : sets.n_soft].min(axis=-1, initial=np.inf)


def _unit(velocity, heading):
    """Unit vectors along ``velocity``; the heading where it is zero or not finite."""
    speed = np.abs(velocity)
    ok = np.isfinite(speed) & (speed > 1e-300)
    return np.where(ok, velocity / np.where(ok, speed, 1.0), heading)


def _in_region_band(z, model: SafetyModel):
    """Whether each robot is off the field's soft rectangle or in a defense area's band."""
    bad = False
    if model.field_half is not None:
        bad = _off_field(z, model, model.margin_m)
    if len(model.defense):
        bad = bad | _in_defense(z, model, model.margin_m).any(axis=1)
    return bad


def _escape(z, sets: ObstacleSets, model: SafetyModel):
    """The way out of every soft shape and band each robot is in, and the deepest depth, m.

    Each shape or band the robot is in pushes along its outward normal, weighted by how deep
    the robot is; in a pocket between two shapes the pushes cancel across it and the sum leads
    along and out of it. The sum never leads into a field line or a defense area whose band the
    robot is in: its part along the limit's inward normal is taken off, so the robot slides along
    the limit (deep in the ball's STOP disc by our area's side, the ball's push led straight into
    the area, and the robot stood still for good). Returns the unit escape direction (N,) complex
    and the depth (N,) (0: in no band).
    """
    n = z.shape[0]
    depth = np.zeros(n)
    push = np.zeros(n, dtype=complex)
    if sets.n_soft:
        k = sets.n_soft
        flow = sets.flow
        a, b, turn = flow.a_m[..., :k], flow.b_m[..., :k], flow.turn[..., :k]
        local = (z[:, None] - flow.center[..., :k]) / turn
        f = (local.real / a) ** 2 + (local.imag / b) ** 2
        inside = f < 1.0
        if sets.active is not None:
            inside &= sets.active[:, :k]
        if inside.any():
            # depth ~ distance to the outline along the implicit function's gradient
            d = np.where(inside, (1.0 - np.sqrt(f)) * b + 1e-9, 0.0)
            grad = (local.real / a**2 + 1j * local.imag / b**2) * turn
            norm = np.abs(grad)
            outward = np.where(norm > 0, grad / np.where(norm > 0, norm, 1.0), 1.0)
            push = push + np.sum(d * outward, axis=1)
            depth = d.max(axis=1)
    limits = []  # the region limits' outward normals (N,) each, 0 where the robot is not in their band
    if model.field_half is not None:
        hx, hy = model.field_half.real - model.margin_m, model.field_half.imag - model.margin_m
        over_x, over_y = np.abs(z.real) - hx, np.abs(z.imag) - hy
        push = push - np.sign(z.real) * np.maximum(over_x, 0.0) - 1j * np.sign(z.imag) * np.maximum(over_y, 0.0)
        depth = np.maximum(depth, np.maximum(over_x, over_y))
        limits += [np.where(over_x > 0, -np.sign(z.real), 0.0), np.where(over_y > 0, -1j * np.sign(z.imag), 0.0)]
    for rect in model.defense:
        exits, inside = _defense_exits(z, rect, model.margin_m)
        if not inside.any():
            continue
        nearest = np.argmin(exits, axis=0)
        near_m = exits[nearest, np.arange(n)]
        in_band = near_m <= model.margin_m  # outside the area: out by the side it is on
        deeper, other = _exit_blocked(z, exits, sets)
        # inside the area, prefer a side with nothing in the way, then one that at least leads out
        # of the shape the robot is in, then simply the nearest
        for blocked in (deeper | other, deeper):
            free = np.where(blocked, np.inf, exits)
            exits = np.where(np.isfinite(free).any(axis=0), free, exits)
        k = np.where(in_band, nearest, np.argmin(exits, axis=0))
        d = np.where(inside, np.where(in_band, near_m, exits[k, np.arange(n)]), 0.0)
        push = push + d * SIDES[k]
        depth = np.maximum(depth, d)
        limits.append(np.where(inside, SIDES[k], 0.0))
    for outward in limits:  # never into a field line or a defense area: slide along it instead
        along = (push * np.conj(outward)).real
        push = np.where(along < 0, push - along * outward, push)
    norm = np.abs(push)
    return np.where(norm > 0, push / np.where(norm > 0, norm, 1.0), 0.0), depth


def _defense_exits(z, rect, grow_m):
    """Distance (4, N) from each point out through each side of a defense rectangle grown by
    ``grow_m`` (inf through the goal-line side, which is no way out), and whether it is inside."""
    x0, x1, y0, y1 = rect
    exits = np.stack([z.real - (x0 - grow_m), (x1 + grow_m) - z.real, z.imag - (y0 - grow_m), (y1 + grow_m) - z.imag])
    inside = np.all(exits > 0, axis=0)
    exits[1 if abs(x1) > abs(x0) else 0] = np.inf
    return exits, inside


def _exit_blocked(z, exits, sets: ObstacleSets):
    """Whether the straight way out through each side goes deeper into a hard shape the robot is
    in, and whether it runs into another one: two (4, N) bool arrays."""
    hard = sets.hard
    if not len(hard):
        return np.zeros(exits.shape, dtype=bool), np.zeros(exits.shape, dtype=bool)
    t = np.linspace(0.1, 1.0, 8)
    reach = np.where(np.isfinite(exits), exits, 0.0)
    points = z[None, :, None] + (SIDES[:, None, None] * reach[:, :, None]) * t  # (4, N, 8)
    local = (points[..., None] - hard.center[..., None, :]) / hard.turn[..., None, :]
    f = (local.real / hard.a_m[..., None, :]) ** 2 + (local.imag / hard.b_m[..., None, :]) ** 2
    now = _implicit(z, hard)[None, :, None, :]
    # a shape the robot is in already blocks a way that goes deeper into it, and that is worse
    # than running into another shape further away
    deeper = ((now < 1.0) & (f < now - 1e-9)).any(axis=(-1, -2))
    other = ((now >= 1.0) & (f < 1.0)).any(axis=(-1, -2))
    return deeper, other


def _blend_escape(direction, escape, depth, margin_m):
    """Inside a band: never head inward, and lean outward the deeper the robot is.

    A flow straight into the shape (a symmetric head-on approach meets the stagnation point)
    leaves nothing to slide along: the robot then slides along the outline on the side the flow
    leans to, the left one on an exact tie.
    """
    inward = np.minimum((direction * np.conj(escape)).real, 0.0)
    slide = direction - inward * escape
    lean = np.where((direction * np.conj(escape)).imag >= 0, 1j, -1j)
    slide = np.where(np.abs(slide) < 0.5, escape * lean, slide)
    w = np.clip(depth / margin_m, 0.0, 1.0)
    blended = (1.0 - w) * slide + w * escape
    norm = np.abs(blended)
    return np.where(depth > 0, np.where(norm > 1e-12, blended / np.where(norm > 0, norm, 1), escape), direction)


def _wanted_speed(distance, heading_error, turn_error, in_band, arrived, escape_mps, params: RobustParams):
    """Arrival profile, turning and band limits on the speed, (N,) m/s >= 0.

    ``turn_error``: how far the heading is off where the robot should go; the robot slows down
    to turn tighter, and turns in place beyond 90 degrees. ``escape_mps``: the cap in a band.
    """
    braking = ARRIVAL_DECEL_SHARE * params.max_decel_mps2  # the rest of max_decel absorbs late commands
    arrival = np.sqrt(2.0 * braking * np.maximum(distance - params.stop_radius_m, 0.0))
    turning = params.flow.V_mps * np.maximum(np.cos(turn_error), 0.0)
    wanted = np.minimum(np.minimum(params.flow.V_mps, arrival), turning)
    # in a band only the part of the motion along the way out is allowed: turn first
    along = escape_mps * np.maximum(np.cos(heading_error), 0.0)
    wanted = np.where(in_band, np.minimum(wanted, along), wanted)
    return np.where(arrived, 0.0, wanted)


def _accelerate(speed, wanted, params: RobustParams):
    """Signed speed moved towards ``wanted`` within the acceleration and braking limits."""
    h = params.flow.step_s
    up = np.where(speed >= 0, params.max_accel_mps2, params.max_decel_mps2) * h
    down = np.where(speed > 0, params.max_decel_mps2, params.max_accel_mps2) * h
    return speed + np.minimum(np.maximum(wanted - speed, -down), up)


def _refused(z, z_next, hard: Obstacles, model: SafetyModel, active=None):
    """Steps (N,) that break a hard limit the robot was not breaking already.

    A robot pushed into a shape may leave it however it must, through the others too (they may
    overlap it), but never into a field or defense-area limit it was not breaking: escaping an
    opponent never excuses entering a defense area. ``active`` (N, >= M): which of the (N, M) hard
    shapes count for each robot (not its own circle among the teammates); None: all.
    """
    now, after = _limits(z, hard, model), _limits(z_next, hard, model)
    m = len(hard)
    mine = True if active is None else active[:, :m]
    shapes = (after[:, :m] & mine).any(axis=-1) & ~(now[:, :m] & mine).any(axis=-1)
    return shapes | (after[:, m:] & ~now[:, m:]).any(axis=-1)


def _limits(z, hard: Obstacles, model: SafetyModel):
    """Which hard limit each position ``z`` (N,) breaks, (N, L) bool: every hard shape, the
    field, every defense area."""
    broken = [_implicit(z, hard) < 1.0] if len(hard) else []
    if model.field_half is not None:
        broken.append(_off_field(z, model)[:, None])
    if len(model.defense):
        broken.append(_in_defense(z, model))
    return np.concatenate(broken, axis=-1) if broken else np.zeros((z.shape[0], 0), dtype=bool)


def _implicit(z, shapes: Obstacles):
    """``(x/a)^2 + (y/b)^2`` of each robot in each shape's frame, (N, M): < 1 inside."""
    local = shapes.to_local(z[:, None])
    return (local.real / shapes.a_m) ** 2 + (local.imag / shapes.b_m) ** 2


def _off_field(z, model: SafetyModel, margin_m: float = 0.0):
    """Whether centres ``z`` (N,) are off the field kept ``margin_m`` inside the hard limit."""
    hx, hy = model.field_half.real - margin_m, model.field_half.imag - margin_m
    return (np.abs(z.real) > hx) | (np.abs(z.imag) > hy)


def _in_defense(z, model: SafetyModel, grow_m: float = 0.0):
    """Whether centres ``z`` (N,) are in each defense rectangle grown by ``grow_m``, (N, K)."""
    x, y, d = z.real[:, None], z.imag[:, None], model.defense
    return (x > d[:, 0] - grow_m) & (x < d[:, 1] + grow_m) & (y > d[:, 2] - grow_m) & (y < d[:, 3] + grow_m)


class _Progress(NamedTuple):
    """The progress fields of :class:`RobotState` after a check, and the distance to the goal."""

    goal: np.ndarray
    best_distance_m: np.ndarray
    since_progress_s: np.ndarray
    detour_left_s: np.ndarray
    detour_target: np.ndarray
    detours: np.ndarray
    distance_m: np.ndarray


def _track_progress(state: RobotState, goal, sets: ObstacleSets, model: SafetyModel, params: RobustParams):
    """Reset on a new goal; when progress stalls, detour via a grid path around the trap."""
    distance = np.abs(goal - state.z)
    new_goal = ~(np.abs(goal - state.goal) <= 1e-9)
    best = np.where(new_goal, distance, state.best_distance_m)
    improved = distance < best - 0.05
    best = np.where(improved, distance, best)
    since = np.where(new_goal | improved, 0.0, state.since_progress_s + params.flow.step_s)
    detour_left = state.detour_left_s
    reached_detour = False
    if detour_left.any():
        detour_left = np.where(new_goal, 0.0, detour_left)
        reached_detour = (detour_left > 0) & (np.abs(state.detour_target - state.z) < WAYPOINT_M)
        detour_left = np.where(reached_detour, 0.0, detour_left)
    far = distance > 2 * params.stop_radius_m + 0.05
    stalled = (since > params.stall_time_s) & far & (detour_left <= 0)
    # at a waypoint of a detour: take the next one, if still needed; at the goal, none (its waypoint
    # was the goal itself, reached again every step: a robot turning to its heading stood in DETOUR)
    stalled |= reached_detour & far
    goal = goal.copy()
    if not stalled.any():
        return _Progress(goal, best, since, detour_left, state.detour_target, state.detours, distance)
    detour = state.detour_target.copy()
    for i in np.flatnonzero(stalled):  # rare: only robots that are stuck search a path
        detour[i] = _detour_target(state, i, goal[i], sets, model, params)
    away = np.abs(detour - state.z)
    waits = away < WAYPOINT_M  # a waypoint reached already (the nearest it can get): it waits under its flow
    return _Progress(
        goal,
        np.where(stalled, distance, best),
        np.where(stalled, 0.0, since),
        np.where(stalled, np.where(waits, 0.0, 2.0 * away / params.escape_speed_mps + 1.0), detour_left),
        np.where(stalled, detour, state.detour_target),
        state.detours + stalled,
        distance,
    )


def _detour_target(
    state: RobotState, i: int, goal: complex, sets: ObstacleSets, model: SafetyModel, params: RobustParams
) -> complex:
    """The farthest visible point of a grid path to the goal, or, when none reaches it, to the
    point nearest the goal that one reaches: a robot whose goal is walled off (by team-mates in a
    corridor along our area, say) waits as near as it can get. Side-stepping 1 m to either side
    instead, it wandered 5 m off over 20 s. A side step when the robot reaches nothing at all."""
    aim = _grid_aim(complex(state.z[i]), goal, _soft_of(sets, i), model, nearest=True)
    if aim is not None:
        return aim
    side = 1j if state.detours[i] % 2 == 0 else -1j
    return state.z[i] + params.detour_distance_m * side * np.exp(1j * np.angle(goal - state.z[i]))


def _soft_of(sets: ObstacleSets, i: int) -> tuple:
    """Robot ``i``'s soft ellipses (centre, a, b, turn), the ones a grid path must go around."""
    k = sets.n_soft
    centre = sets.flow.center[..., :k]
    a, b, turn = sets.flow.a_m[..., :k], sets.flow.b_m[..., :k], sets.flow.turn[..., :k]
    if centre.ndim == 2:
        live = sets.active[i, :k] if sets.active is not None else slice(None)
        centre, a, b, turn = centre[i][live], a[i][live], b[i][live], turn[i][live]
    return centre, a, b, turn


def _free_of(soft: tuple, model: SafetyModel):
    """``is_free(points)`` for :mod:`grid`: outside ``soft`` and the region's bands."""
    return lambda points: free_cells(points, *soft, model.field_half, model.defense, model.margin_m)


def _visible(z: complex, point: complex, soft: tuple, model: SafetyModel) -> bool:
    """Whether the segment from ``z`` to ``point`` meets no soft ellipse and no field or
    defense-area band, exactly (not sampled), leaving out those ``z`` is in already: a robot in a
    band sees out of it."""
    centre, a, b, turn = soft
    if len(centre):
        local0, local1 = (z - centre) / turn, (point - centre) / turn
        q0 = local0.real / a + 1j * local0.imag / b  # the ellipses' frames scaled to unit circles
        q1 = local1.real / a + 1j * local1.imag / b
        d = q1 - q0
        length2 = np.abs(d) ** 2
        t = np.clip(-(q0 * np.conj(d)).real / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
        if ((np.abs(q0 + t * d) < 1.0) & (np.abs(q0) >= 1.0)).any():
            return False
    if model.field_half is not None:
        lx, ly = model.field_half.real - model.margin_m, model.field_half.imag - model.margin_m
        inside = abs(z.real) <= lx and abs(z.imag) <= ly
        if inside and not (abs(point.real) <= lx and abs(point.imag) <= ly):  # a rectangle is convex
            return False
    m = model.margin_m
    return not any(_crosses_rect(z, point, (x0 - m, x1 + m, y0 - m, y1 + m)) for x0, x1, y0, y1 in model.defense)


def _crosses_rect(z: complex, point: complex, rect) -> bool:
    """Whether the segment from ``z`` (outside the open rectangle ``rect``: x0, x1, y0, y1) to
    ``point`` enters it (slab method)."""
    x0, x1, y0, y1 = rect
    if x0 < z.real < x1 and y0 < z.imag < y1:
        return False  # in it already: the robot leaves it
    low, high = 0.0, 1.0
    for start, step, lo, hi in ((z.real, point.real - z.real, x0, x1), (z.imag, point.imag - z.imag, y0, y1)):
        if step == 0.0:
            if not lo < start < hi:
                return False
            continue
        t0, t1 = sorted(((lo - start) / step, (hi - start) / step))
        low, high = max(low, t0), min(high, t1)
    return low < high


def _grid_aim(z: complex, goal: complex, soft: tuple, model: SafetyModel, nearest: bool = False):
    """The goal when the straight way is free, else the farthest visible point of a grid path
    to it (``nearest``: or to the nearest point a path reaches, :func:`grid.grid_path`); None
    when there is no path."""
    is_free = _free_of(soft, model)
    if is_free(z + (goal - z) * LINE_SAMPLES).all():
        return goal  # nothing in the way any more
    extent = (
        model.field_half
        if model.field_half is not None
        else complex(max(abs(z.real), abs(goal.real)) + 2.0, max(abs(z.imag), abs(goal.imag)) + 2.0)
    )
    path = grid_path(z, goal, is_free, extent, nearest=nearest)
    if path is None or len(path) < 2:
        return None if path is None or not nearest else complex(path[0])
    return complex(farthest_visible(path[0], path, is_free))


def _guides(state: RobotState, goal, detouring, sets: ObstacleSets, model: SafetyModel, params: RobustParams):
    """Where each robot's flow sink goes (``RobustParams.guide``) and the guide's age, (N,) each.

    Checked once every ``GUIDE_MIN_S`` of the planner's clock (an exact segment test, a few us
    for 32 shapes; in between the guide is kept). A goal in plain sight is its own guide.
    Otherwise the guide is kept while it stays in sight, farther than ``GUIDE_NEAR_M`` and younger
    than ``GUIDE_PERIOD_S``; else the grid is searched again, at most every ``GUIDE_MIN_S`` (the
    age counts from the last search). No path: the goal. A detouring robot keeps its guide (the
    detour steers it).
    """
    h = params.flow.step_s
    if not params.guide:
        return goal, np.zeros(goal.shape)
    guide, age = state.guide.copy(), state.guide_age_s + h
    due = np.floor((state.t_s + h) / GUIDE_MIN_S) != np.floor(state.t_s / GUIDE_MIN_S)
    for i in np.flatnonzero(~detouring):
        if np.isfinite(guide[i]) and not due[i]:
            continue
        z = complex(state.z[i])
        soft = _soft_of(sets, i)
        if _visible(z, goal[i], soft, model):
            guide[i] = goal[i]
            continue
        stale = age[i] >= GUIDE_PERIOD_S or not np.isfinite(guide[i]) or guide[i] == state.goal[i]
        stale = stale or abs(guide[i] - z) < GUIDE_NEAR_M or not _visible(z, guide[i], soft, model)
        if stale and age[i] >= GUIDE_MIN_S:
            aim = _grid_aim(z, complex(goal[i]), soft, model)
            guide[i], age[i] = goal[i] if aim is None else aim, 0.0
        elif not np.isfinite(guide[i]):
            guide[i] = goal[i]
    return guide, age


def reachable_target(target, model: SafetyModel, passes: int = 3, compiled: bool = True):
    """Move targets that lie inside a soft shape, off the field or in a defense area outside.

    ``target`` (N,) complex. Returns ``(goal, adjusted)``: the nearest point a little outside
    (repeated ``passes`` times for overlapping shapes) and whether it moved. ``compiled``: in
    :func:`jit.reachable_targets` (three passes; the same points within its tolerance), a
    tenth of the cost for the one point an agent asks about; False: the numpy reference.
    """
    if compiled and passes == 3 and model.compiled is not None:
        soft, region, _ = model.compiled
        points = np.ascontiguousarray(np.atleast_1d(np.asarray(target, dtype=complex)))
        return jit.reachable_targets(points, *soft, *region)
    goal = np.atleast_1d(np.asarray(target, dtype=complex)).copy()
    eps = 1e-3
    for _ in range(passes):
        moved = np.zeros(goal.shape, dtype=bool)
        if len(model.soft):
            local = model.soft.to_local(goal[:, None])
            f = (local.real / model.soft.a_m) ** 2 + (local.imag / model.soft.b_m) ** 2
            inside = f < 1.0
            if inside.any():
                foot = nearest_boundary_point(goal[:, None], model.soft)
                outward = foot - model.soft.center
                push = foot + eps * outward / np.maximum(np.abs(outward), 1e-12)
                k = np.argmin(np.where(inside, f, np.inf), axis=1)
                rows = np.arange(goal.shape[0])
                hit = inside.any(axis=1)
                goal = np.where(hit, push[rows, k], goal)
                moved |= hit
        if model.field_half is not None:
            hx = model.field_half.real - model.margin_m - eps
            hy = model.field_half.imag - model.margin_m - eps
            clamped = np.clip(goal.real, -hx, hx) + 1j * np.clip(goal.imag, -hy, hy)
            moved |= clamped != goal
            goal = clamped
        for rect in model.defense:
            exits, inside = _defense_exits(goal, rect, model.margin_m + eps)
            if not inside.any():
                continue
            k = np.argmin(exits, axis=0)
            shift = exits[k, np.arange(goal.shape[0])] * SIDES[k]
            goal = np.where(inside, goal + shift, goal)
            moved |= inside
        if not moved.any():
            break
    return goal, np.abs(goal - np.atleast_1d(target)) > 1e-12


class Command(NamedTuple):  # a tuple: built every frame, cheaply
    """What a robot should do until the next world frame (arrays ``(N,)``).

    ``forward_speed_mps`` and ``yaw_rate_radps`` drive a unicycle along the planned arc;
    ``velocity_mps`` is the world-frame velocity at the end of the interval.
    """

    forward_speed_mps: np.ndarray
    yaw_rate_radps: np.ndarray
    velocity_mps: np.ndarray
    heading_rad: np.ndarray
    mode: np.ndarray
    goal: np.ndarray
    goal_adjusted: np.ndarray
    steps: int


def plan_interval(
    state: RobotState,
    target,
    model: SafetyModel,
    params: RobustParams,
    until_t_s: float,
    teammates: bool = True,
    compiled: bool = True,
):
    """Run robust steps of h until the planner's clock reaches ``until_t_s`` (at least one).

    The frame-rate independent entry point: a world frame arrives, the caller puts the observed
    poses into ``state`` and asks for the interval to the next frame. Returns the new state and
    the :class:`Command` (average forward speed and yaw rate over the planned interval).
    ``compiled``: run the steps in :mod:`jit` (the confocal weighting; others always run here);
    False runs this module's numpy steps, the reference the compiled ones are tested against.
    """
    if compiled and params.flow.weighting == "confocal":
        return _compiled_interval(state, target, model, params, until_t_s, teammates)
    goal, adjusted = reachable_target(np.broadcast_to(target, state.z.shape), model, compiled=compiled)
    h = params.flow.step_s
    count = max(1, round((until_t_s - float(state.t_s.max())) / h))
    travelled = np.zeros(state.z.shape)
    turned = np.zeros(state.z.shape)
    sets = obstacle_sets(model, state.z, teammates)  # the others hold still within one frame
    near = _near_limits(state, model, params, count)
    for _ in range(count):
        before = state.theta_rad
        state, diag = step(state, goal, sets, model, params, near)
        travelled += np.where(state.reversed, -state.speed_mps, state.speed_mps) * h  # along the orientation
        turned += wrap_angle(state.theta_rad - before)
    duration = count * h
    command = Command(
        travelled / duration, turned / duration, diag.velocity_mps, state.theta_rad, diag.mode, goal, adjusted, count
    )
    return state, command


def _compiled_interval(state: RobotState, target, model: SafetyModel, params: RobustParams, until_t_s, teammates):
    """:func:`plan_interval` with the steps in :func:`jit.plan_steps`."""
    soft, region, _ = model.compiled or _compiled_model(model)
    sets = obstacle_sets(model, state.z, teammates)
    sc, sf = state.packed
    goal = _goals(target, state.z.shape[0])
    done = run_interval(sc, sf, goal, sets.compiled, sets.n_soft, soft, region, params, until_t_s)
    return interval_result(sc, sf, *done, params.flow.step_s)


def run_interval(sc, sf, goal, sets, n_soft: int, soft, region, params: RobustParams, until_t_s: float) -> tuple:
    """The compiled interval on packed arrays (:func:`jit.interval`): targets moved out of shapes,
    then the steps to ``until_t_s`` (``sc``/``sf`` updated in place).

    ``sets``: :attr:`ObstacleSets.compiled`; ``soft``/``region``: :attr:`SafetyModel.compiled`'s
    first two (rows (L, M) as in ``sets``). Returns ``(out, goal, adjusted, count)``, ``out`` as
    :func:`outputs` lays it out.
    """
    flow_c, flow_f, hard_c, hard_f, active, has_active = sets
    k, eq6 = params.nearest_k or 0, params.flow.velocity_map == "eq6"
    goal, adjusted, count, *out = jit.interval(
        sc, sf, goal, flow_c, flow_f, hard_c, hard_f, n_soft, active, has_active, *soft, *region,
        packed_params(params), k, eq6, float(until_t_s),
    )  # fmt: skip
    return out, goal, adjusted, count


def _steps(sc, sf, goal, sets, n_soft: int, region, params: RobustParams, near, count: int) -> tuple:
    """``count`` steps of :func:`jit.plan_steps` on packed arrays (updated in place): its outputs."""
    out = outputs(sc.shape[1])
    flow_c, flow_f, hard_c, hard_f, active, has_active = sets
    k, eq6 = params.nearest_k or 0, params.flow.velocity_map == "eq6"
    jit.plan_steps(
        sc, sf, goal, flow_c, flow_f, hard_c, hard_f, n_soft, active, has_active, *region, packed_params(params), k,
        eq6, near, count, *out,
    )  # fmt: skip
    return out


def interval_result(sc, sf, out, goal, adjusted, count: int, h_s: float, cut=slice(None)):
    """``(RobotState, Command)`` of the robots ``cut`` (a slice of columns) after :func:`run_interval`."""
    state = RobotState.from_packed(sc[:, cut], sf[:, cut])
    velocity, (travelled, turned), mode, _ = out
    duration = count * h_s
    return state, Command(
        travelled[cut] / duration, turned[cut] / duration, velocity[cut], state.theta_rad, mode[cut], goal[cut],
        adjusted[cut], count,
    )  # fmt: skip


def _goals(target, n: int) -> np.ndarray:
    """Targets as an (N,) complex array the kernels read (the caller's own when it is one)."""
    if isinstance(target, np.ndarray) and target.shape == (n,) and target.dtype == complex and target.flags.writeable:
        return target
    return np.array(np.broadcast_to(target, (n,)), dtype=complex)


def outputs(n: int) -> tuple:
    """What :func:`jit.plan_steps` writes: velocity (N,) complex, travelled and turned (2, N),
    mode (N,) int and refusals (N,) bool."""
    return np.zeros(n, dtype=complex), np.zeros((2, n)), np.zeros(n, dtype=np.int64), np.zeros(n, dtype=bool)


def compiled_step(
    state: RobotState, goal, sets: ObstacleSets, model: SafetyModel, params: RobustParams, near_limits=None
):
    """:func:`step` in :func:`jit.plan_steps`: the same arguments and results (confocal weighting)."""
    sc, sf = state.packed
    near = True if near_limits is None else near_limits
    goal = _goals(goal, state.z.shape[0])
    out = _steps(sc, sf, goal, sets.compiled, sets.n_soft, model.compiled[1], params, near, 1)
    velocity, (_, turned), mode, blocked = out
    return RobotState.from_packed(sc, sf), Diagnostics(mode, velocity, turned / params.flow.step_s, sf[6], blocked)


def _compiled_model(model: SafetyModel) -> tuple:
    """The soft shapes, the region and the plates as :mod:`jit` reads them: ``(soft_c, soft_f)``
    (see :func:`jit.reachable_targets`), ``(has_field, hx, hy, defense, margin)`` and the plates'
    ``(centre, turn)`` (2, P) and ``(a, b, r, lam, angle)`` (5, P)."""
    half = model.field_half
    region = (half is not None, 0.0 if half is None else half.real, 0.0 if half is None else half.imag)
    soft = (_rows(model.soft.center, model.soft.turn), _rows(model.soft.a_m, model.soft.b_m))
    p = model.plates
    plates = (
        np.array([p.center, p.turn], dtype=complex),
        np.array([p.a_m, p.b_m, p.r_m, p.lam_m, p.angle_rad], dtype=float),
    )
    return soft, (*region, np.ascontiguousarray(model.defense, dtype=float), model.margin_m), plates


def _compiled_scene(region: SafetyModel, physical: Obstacles, cache) -> SafetyModel:
    """:func:`with_obstacles` with the offset shapes and the flow's constants from :func:`jit.scene`."""
    _, limits, plates = region.compiled
    c, turn, angle = physical.center, physical.turn, physical.angle_rad
    hard_f, soft_f, flow_c, flow_f, flow_g, hard_c = jit.scene(
        c, physical.a_m, physical.b_m, angle, turn, region.robot_radius_m, region.margin_m,
        CACHE_QUANTUM_M if cache is not None else 0.0, *plates, GROWTH_ARGS, *jit.scene_table(cache),
    )  # fmt: skip
    hard = Obstacles._trusted(c, hard_f[0], hard_f[1], angle, hard_f[2], hard_f[3], turn)
    soft = Obstacles._trusted(c, soft_f[0], soft_f[1], angle, soft_f[2], soft_f[3], turn)
    flow = Obstacles._trusted(
        flow_c[3, 0], flow_f[4, 0], flow_f[5, 0], flow_g[0], flow_f[2, 0], flow_g[1], flow_c[4, 0]
    )
    prepared = Prepared(flow, flow_c[0], flow_c[1], flow_f[0], flow_f[1], flow_f[2], flow_f[3], flow_c[2])
    m = len(physical)
    hard_ab = hard_f[:2].reshape(2, 1, m)
    sets = ObstacleSets._packed(flow, hard, m, prepared, (flow_c, flow_f, hard_c, hard_ab, NO_MASK, False))
    soft_packed = (hard_c, soft_f[:2].reshape(2, 1, m))
    return evolve(region, hard=hard, soft=soft, static_sets=sets, compiled=(soft_packed, limits, plates))


def evolve(instance, **changes):
    """``dataclasses.replace`` for this module's frozen slotted records without a ``__post_init__``
    (:class:`SafetyModel`) and for :class:`RobotState`, at a fraction of its cost: agents do it
    each frame."""
    if isinstance(instance, RobotState):
        c, f = instance.packed
        for name, value in changes.items():
            if name in STATE_COMPLEX_ROWS:
                c[STATE_COMPLEX_ROWS.index(name)] = value
            else:
                f[STATE_FLOAT_ROWS.index(name)] = value
        return RobotState.from_packed(c, f)
    cls = type(instance)
    new = object.__new__(cls)
    for name in cls.__slots__:
        object.__setattr__(new, name, changes[name] if name in changes else getattr(instance, name))
    return new


_PACKED: dict = {}  # id(params) -> (params, packed): hashing a RobustParams costs more than a step's setup
_PACKED_MAX = 64  # agents in STOP build a new RobustParams each frame


def packed_params(params: RobustParams) -> np.ndarray:
    """:func:`jit.pack_params`, once per parameter object."""
    entry = _PACKED.get(id(params))
    if entry is not None and entry[0] is params:
        return entry[1]
    if len(_PACKED) >= _PACKED_MAX:
        _PACKED.clear()
    packed = jit.pack_params(params)
    _PACKED[id(params)] = (params, packed)  # the object kept alive, so its id is not reused meanwhile
    return packed


def warm_up(paper: bool = True) -> None:
    """Compile (or load from the on-disk cache) every kernel for the types the planner passes.

    A process calls it before it declares itself alive, so no robot waits for the compiler. It
    runs this module's own entry points, so every signature compiled is one the planner uses.
    ``paper=False`` leaves out the paper mode's kernel (:mod:`jit_paper`), which a robust agent
    never calls: each kernel loaded costs start-up time in every process.
    """
    areas = [(complex(-6.0, 0.0), 1.8, 3.6), (complex(6.0, 0.0), 1.8, 3.6)]
    model = safety_model(ellipses(np.array([1.0 + 0j]), 0.3, 0.2, 0.1), 0.09, 0.05, (12.0, 9.0), areas)
    params = RobustParams()
    for teammates, z in ((False, np.array([0.3 + 0.1j])), (True, np.array([0.3 + 0.1j, -1.0 + 0.5j]))):
        state = initial_state(z, np.zeros(z.shape))
        plan_interval(state, np.full(z.shape, 2.0 + 0j), model, params, 1 / 60, teammates=teammates)
    if paper:
        from team_planner.planning import jit_paper  # loaded only when asked: a robust agent never runs it

        jit_paper.warm_up()

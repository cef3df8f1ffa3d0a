"""Scenarios: a robot, its targets and the obstacles; integration in simulated time; metrics.

Pure: a scenario comes in as the decoded JSON ``dict`` (see docs/planner.md, Scenario format), the
trajectory and its metrics go out as arrays and plain values. No files, no clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import NamedTuple

import numpy as np

from team_planner.planning import jit, jit_paper
from team_planner.planning.moving import concerns, dodge, predicted, yields_guide
from team_planner.planning.obstacles import (
    DEFAULT_ROBOT_RADIUS_M,
    EMPTY,
    Obstacles,
    defense_area,
    ellipses,
    field_boundary,
    nearest_boundary_point,
    signed_distance,
)
from team_planner.planning.planner import FlowParams, step, wrap_angle
from team_planner.planning.robust import (
    RobustParams,
    SafetyModel,
    evolve,
    initial_state,
    plan_interval,
    region_model,
    safety_model,
    with_obstacles,
)

SCENARIO_KEYS = {
    "name",
    "start",
    "targets",
    "advance_on_reach",
    "obstacles",
    "field",
    "defense_areas",
    "robot_radius",
    "params",
    "max_time",
    "goal_tolerance",
    "robust",
}
ROBUST_KEYS = {
    "margin": "margin_m",
    "max_accel": "max_accel_mps2",
    "max_decel": "max_decel_mps2",
    "max_yaw_rate": "max_yaw_rate_radps",
    "stop_radius": "stop_radius_m",
    "escape_speed": "escape_speed_mps",
    "limit_escape_speed": "limit_escape_speed_mps",
    "approach_speed": "approach_speed_mps",
    "stall_time": "stall_time_s",
    "detour_distance": "detour_distance_m",
    "final_heading": "final_heading_rad",
    "reverse": "reverse",
    "guide": "guide",
    "weighting": None,  # the flow's weighting in robust mode (default "confocal")
}
MODES = ("paper", "robust")
PARAM_KEYS = {
    "Qe": "Qe",
    "Qs_over_Qe": "Qs_over_Qe",
    "d": "d_m",
    "V": "V_mps",
    "rate_hz": "rate_hz",
    "weighting": "weighting",
    "velocity_map": "velocity_map",
}


class ScenarioError(ValueError):
    """A scenario that cannot be run; the message says which field is wrong and why."""


@dataclass(frozen=True, slots=True, eq=False)
class Scenario:
    """One robot's run. Positions complex ``x + 1j*y`` in m, headings rad, times s."""

    name: str
    start_z: complex
    start_theta_rad: float
    targets: np.ndarray  # (T,) complex
    target_times_s: np.ndarray  # (T,) non-decreasing, first <= 0
    advance_on_reach: bool = False
    obstacles: Obstacles = EMPTY  # physical shapes, before inflation, at t = 0
    velocities_mps: np.ndarray | None = None  # (M,) complex: obstacle i's centre moves by this; None: all still
    field_size_m: tuple[float, float] | None = None
    defense_areas: tuple[tuple[complex, float, float], ...] = ()  # (centre, depth, width)
    robot_radius_m: float = DEFAULT_ROBOT_RADIUS_M
    params: FlowParams = field(default_factory=FlowParams)
    max_time_s: float = 10.0
    goal_tolerance_m: float = 0.05
    robust_settings: dict = field(default_factory=dict)  # the "robust" section, JSON keys

    def robust_params(self) -> RobustParams:
        """Robust-mode settings: the scenario's flow params, its "robust" section, defaults."""
        settings = dict(self.robust_settings)
        flow = replace(self.params, weighting=settings.pop("weighting", "confocal"))
        return RobustParams(flow=flow, **{ROBUST_KEYS[k]: v for k, v in settings.items()})

    def safety_model(self, margin_m: float) -> SafetyModel:
        return safety_model(self.obstacles, self.robot_radius_m, margin_m, self.field_size_m, self.defense_areas)

    @property
    def moving(self) -> bool:
        return self.velocities_mps is not None

    def obstacles_at(self, t_s) -> Obstacles:
        """The physical obstacles at time ``t_s`` (a scalar: shape (M,); an array (K,): (K, M))."""
        if not self.moving:
            return self.obstacles
        t = np.asarray(t_s, dtype=float)
        o = self.obstacles
        return Obstacles(o.center + self.velocities_mps * t[..., None], o.a_m, o.b_m, o.angle_rad)

    def planning_obstacles(self, t_s=0.0) -> Obstacles:
        """What the paper's planner avoids at ``t_s``: obstacles inflated by R, boundary and defense plates."""
        parts = [self.obstacles_at(t_s).inflated(self.robot_radius_m)]
        if self.field_size_m is not None:
            parts.append(field_boundary(*self.field_size_m, self.robot_radius_m))
        parts += [defense_area(c, depth, width, self.robot_radius_m) for c, depth, width in self.defense_areas]
        return Obstacles.concat(*parts)


@dataclass(frozen=True, slots=True, eq=False)
class Trajectory:
    """K recorded rows, one per step from ``t = 0``: the pose and the velocity commanded there.

    ``velocity_mps[k]`` and ``yaw_rate_radps[k]`` take the robot from row k to row k + 1 (the
    last row's are what the planner would command next). ``target_index[k]`` is the active target.
    """

    t_s: np.ndarray
    z: np.ndarray
    theta_rad: np.ndarray
    velocity_mps: np.ndarray
    yaw_rate_radps: np.ndarray
    target_index: np.ndarray
    reached: bool
    mode: np.ndarray | None = None  # robust mode: robust.MODE_NAMES index per row
    goal: np.ndarray | None = None  # robust mode: the reachable goal used per row


def active_target(scenario: Scenario, t_s: float, reached_index: int) -> int:
    """Index of the active target: the last with ``at <= t``, or the checkpoint counter."""
    if scenario.advance_on_reach:
        return reached_index
    return int(np.searchsorted(scenario.target_times_s, t_s, side="right")) - 1


def run(
    scenario: Scenario,
    obstacles: Obstacles | None = None,
    mode: str = "paper",
    frame_rate_hz=None,
    compiled: bool = True,
) -> Trajectory:
    """Integrate until the last target is reached or ``max_time`` passes.

    ``mode="paper"``: Algorithm 1 as printed, one row per Euler step. ``mode="robust"``: the
    robust planner drives a unicycle; world frames arrive at ``frame_rate_hz`` (default: every
    planner step), each one re-plans from the observed pose and the robot follows the command
    until the next frame. One row per frame. ``compiled=False`` runs the numpy reference
    (:func:`planner.step`, :func:`robust.plan_interval` with ``compiled=False``) instead of the
    compiled kernels.
    """
    if mode == "robust":
        return _run_robust(scenario, frame_rate_hz, compiled)
    if mode != "paper":
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    if scenario.moving and obstacles is not None:
        raise ValueError("a scenario with moving obstacles plans against them where they are: pass no obstacles")
    obstacles = scenario.planning_obstacles() if obstacles is None else obstacles
    params = scenario.params
    paper_step = jit_paper.step if compiled else step
    h = params.step_s
    last = len(scenario.targets) - 1
    max_steps = math.ceil(scenario.max_time_s / h - 1e-9)
    z, theta = complex(scenario.start_z), float(scenario.start_theta_rad)
    checkpoint, reached = 0, False
    rows = []
    for k in range(max_steps + 1):
        t = k * h
        index = active_target(scenario, t, checkpoint)
        target = scenario.targets[index]
        within = abs(z - target) <= scenario.goal_tolerance_m
        if within and scenario.advance_on_reach and index < last:
            checkpoint = index = index + 1
            target = scenario.targets[index]
            within = abs(z - target) <= scenario.goal_tolerance_m
        if scenario.moving:
            obstacles = scenario.planning_obstacles(t)
        result = paper_step(z, theta, target, obstacles, params)
        rows.append((t, z, theta, result.velocity_mps[0], result.yaw_rate_radps[0], index))
        if within and index == last:
            reached = True
            break
        z, theta = complex(result.z[0]), float(result.theta_rad[0])
    t_s, zs, th, vel, yaw, idx = (np.array(col) for col in zip(*rows, strict=True))
    return Trajectory(t_s, zs.astype(complex), th, vel.astype(complex), yaw, idx.astype(int), reached)


STOPPED_MPS = 0.01


def _run_robust(scenario: Scenario, frame_rate_hz, compiled: bool = True) -> Trajectory:
    params = scenario.robust_params()
    model = scenario.safety_model(params.margin_m)
    region = region_model(scenario.robot_radius_m, params.margin_m, scenario.field_size_m, scenario.defense_areas)
    clearance_m, velocity, cache = scenario.robot_radius_m + params.margin_m, 0j, jit.growth_table()
    if scenario.moving:  # where a dodge may go: off the field's limits and the still obstacles
        o, keep = scenario.obstacles, scenario.velocities_mps == 0
        still = with_obstacles(region, Obstacles(o.center[keep], o.a_m[keep], o.b_m[keep], o.angle_rad[keep]))
        unguided = replace(params, guide=False)  # near a mover its sweeps lead (moving.yields_guide)
    frame_s = params.flow.step_s if frame_rate_hz is None else 1.0 / frame_rate_hz
    frames = math.ceil(scenario.max_time_s / frame_s - 1e-9)
    last = len(scenario.targets) - 1
    state = initial_state(scenario.start_z, scenario.start_theta_rad)
    z, theta = complex(scenario.start_z), float(scenario.start_theta_rad)
    checkpoint, reached, rows = 0, False, []
    for k in range(frames + 1):
        t = k * frame_s
        index = active_target(scenario, t, checkpoint)
        state = evolve(state, z=np.array([z]), theta_rad=np.array([theta]))  # the observed pose
        target = aim = complex(scenario.targets[index])
        planning = params
        if scenario.moving:  # what a world model shows: where each obstacle is and how it moves
            now, v = scenario.obstacles_at(t), scenario.velocities_mps
            aim = dodge(z, target, now.center, now.a_m, v, clearance_m, still)
            dodging = aim if aim != target else None
            shapes = predicted(now, v, z, velocity, clearance_m, target, params.max_decel_mps2, dodging)
            model = with_obstacles(region, shapes, cache)
            concerned = concerns(now.center, now.a_m, v, z, velocity, clearance_m, target, params.max_decel_mps2)
            if dodging is not None or concerned or yields_guide(z, now.center, v):
                planning = unguided
        state, command = plan_interval(state, aim, model, planning, t + frame_s, False, compiled)
        goal = complex(command.goal[0])
        within = abs(z - goal) <= scenario.goal_tolerance_m and aim == target  # a dodge is not the goal
        if within and scenario.advance_on_reach and index < last:
            checkpoint = index + 1
        rows.append((t, z, theta, command.velocity_mps[0], command.yaw_rate_radps[0], index, command.mode[0], goal))
        if within and index == last and abs(command.forward_speed_mps[0]) <= STOPPED_MPS:
            reached = True
            break
        z, theta = unicycle(z, theta, command.forward_speed_mps[0], command.yaw_rate_radps[0], frame_s)
        velocity = complex(command.velocity_mps[0])
    t_s, zs, th, vel, yaw, idx, modes, goals = (np.array(col) for col in zip(*rows, strict=True))
    return Trajectory(t_s, zs.astype(complex), th, vel.astype(complex), yaw, idx.astype(int), reached, modes, goals)


def unicycle(z: complex, theta: float, speed_mps: float, yaw_rate_radps: float, duration_s: float):
    """Exact motion of a unicycle holding a forward speed and yaw rate for ``duration_s``."""
    turn = yaw_rate_radps * duration_s
    if abs(turn) < 1e-9:
        return z + speed_mps * duration_s * complex(math.cos(theta), math.sin(theta)), theta
    chord = 2.0 * speed_mps / yaw_rate_radps * math.sin(turn / 2)
    mid = theta + turn / 2
    return z + chord * complex(math.cos(mid), math.sin(mid)), theta + turn


@dataclass(frozen=True, slots=True)
class Metrics:
    """Summary of one run.

    ``min_clearance_m`` and ``inflated_violations`` are against the paper's inflated outlines;
    ``physical_clearance_m`` is the smallest gap between the robot's disc and a physical obstacle
    surface, and ``collisions``, ``field_violations``, ``defense_violations`` count the rows where
    the disc overlaps an obstacle, crosses a field line or overlaps a defense area. A robot that
    starts in contact (pushed) is not colliding until it has got clear once.
    """

    name: str
    reached: bool
    time_to_goal_s: float | None
    path_length_m: float
    straight_line_m: float
    min_clearance_m: float | None
    inflated_violations: int
    physical_clearance_m: float | None
    collisions: int
    started_in_contact: bool
    field_violations: int
    defense_violations: int
    max_yaw_rate_radps: float
    heading_jump_start_deg: float
    final_distance_m: float
    goal_adjusted: bool
    steps: int
    contacts: int = 0
    contacts_at_fault: int = 0
    contacts_with_faster: int = 0

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


AT_FAULT_MPS = 0.2  # a contact in which our robot moved towards the obstacle faster than this is ours


def summarize(scenario: Scenario, traj: Trajectory, obstacles: Obstacles | None = None) -> Metrics:
    """Metrics of a trajectory against the paper's inflated outlines and the physical world (the
    obstacles where they were at each row's time, when they move)."""
    if obstacles is None or scenario.moving:
        obstacles = scenario.planning_obstacles(traj.t_s if scenario.moving else 0.0)
    driven = slice(0, max(len(traj.z) - 1, 0))  # rows whose command was executed
    clearance = signed_distance(traj.z[:, None], obstacles) if len(obstacles) else None
    violations = 0
    if clearance is not None:
        inside = (clearance < 0).any(axis=1)
        crossed = np.zeros_like(inside)
        crossed[1:] = plate_crossings(traj.z, obstacles).any(axis=1)
        violations = int((inside | crossed).sum())
    gap, collisions, started_in_contact, contacts = None, 0, False, _Contacts()
    if len(scenario.obstacles):
        physical = scenario.obstacles_at(traj.t_s)
        gaps_each = signed_distance(traj.z[:, None], physical, iterations=10) - scenario.robot_radius_m  # (K, M)
        gaps = gaps_each.min(axis=1)
        contact = gaps < -1e-9
        started_in_contact = bool(contact[0])
        collisions = _new_rows(contact)
        gap = float(gaps[_first_clear(contact) :].min(initial=np.inf)) if not contact.all() else float(gaps.min())
        contacts = _contact_onsets(scenario, traj, physical, gaps_each < -1e-9)
    first_turn = wrap_angle(traj.theta_rad[1] - traj.theta_rad[0]) if len(traj.z) > 1 else 0.0
    goals = scenario.targets[traj.target_index] if traj.goal is None else traj.goal
    return Metrics(
        name=scenario.name,
        reached=traj.reached,
        time_to_goal_s=float(traj.t_s[-1]) if traj.reached else None,
        path_length_m=float(np.abs(np.diff(traj.z)).sum()),
        straight_line_m=float(abs(scenario.targets[-1] - scenario.start_z)),
        min_clearance_m=None if clearance is None else float(clearance.min()),
        inflated_violations=violations,
        physical_clearance_m=gap,
        collisions=collisions,
        started_in_contact=started_in_contact,
        field_violations=_new_rows(field_violations(scenario, traj.z)),
        defense_violations=_new_rows(defense_violations(scenario, traj.z)),
        max_yaw_rate_radps=float(np.abs(traj.yaw_rate_radps[driven]).max(initial=0.0)),
        heading_jump_start_deg=float(np.degrees(abs(first_turn))),
        final_distance_m=float(abs(traj.z[-1] - goals[-1])),
        goal_adjusted=bool(np.any(np.abs(goals - scenario.targets[traj.target_index]) > 1e-9)),
        steps=len(traj.z) - 1,
        contacts=contacts.count,
        contacts_at_fault=contacts.at_fault,
        contacts_with_faster=contacts.with_faster,
    )


class _Contacts(NamedTuple):
    count: int = 0  # contact onsets (a robot touching obstacle j after being clear of it)
    at_fault: int = 0  # of which our robot moved towards the obstacle faster than AT_FAULT_MPS
    with_faster: int = 0  # of which with an obstacle moving faster than our cruise speed


def _contact_onsets(scenario: Scenario, traj: Trajectory, physical: Obstacles, touching) -> _Contacts:
    """Count the contact onsets of ``touching`` (K, M) after the robot was first clear of every
    obstacle (as :func:`_new_rows`), and judge each by our robot's motion into it:
    its displacement over the row before (or its command, at the first row) towards the obstacle's
    nearest point."""
    onset = touching.copy()
    onset[1:] &= ~touching[:-1]
    onset[: max(1, _first_clear(touching.any(axis=1)))] = False  # a pushed robot's way out is no contact of ours
    rows, columns = np.nonzero(onset)
    if not rows.size:
        return _Contacts()
    dt = np.diff(traj.t_s, prepend=traj.t_s[0])
    moved = np.where(rows > 0, (traj.z[rows] - traj.z[np.maximum(rows - 1, 0)]) / np.maximum(dt[rows], 1e-9),
                     traj.velocity_mps[rows])  # fmt: skip
    if physical.center.ndim == 2:  # moving: each onset against the obstacles of its own row
        physical = Obstacles(*(getattr(physical, name)[rows] for name in ("center", "a_m", "b_m", "angle_rad")))
    nearest = nearest_boundary_point(traj.z[rows, None], physical)[np.arange(rows.size), columns]
    towards = nearest - traj.z[rows]
    unit = np.where(np.abs(towards) > 1e-12, towards / np.maximum(np.abs(towards), 1e-12), 0)
    speed_towards = (moved * unit.conjugate()).real
    cruise = scenario.params.V_mps or 0.0
    faster = np.zeros(rows.size, dtype=bool)
    if scenario.moving:
        faster = np.abs(scenario.velocities_mps[columns]) > cruise
    return _Contacts(int(rows.size), int((speed_towards > AT_FAULT_MPS).sum()), int(faster.sum()))


def _first_clear(bad) -> int:
    """Index of the first row that is not bad (a start in contact is a pushed robot, not a fault)."""
    return int(np.argmin(bad)) if bad.size and bad[0] else 0


def _new_rows(bad) -> int:
    """Bad rows after the robot was first clear; a run that never gets clear counts them all."""
    if bad.size and bad.all():
        return int(bad.size)
    return int(bad[_first_clear(bad) :].sum())


def field_violations(scenario: Scenario, z) -> np.ndarray:
    """Rows where the robot's disc crosses a field line, (K,) bool."""
    if scenario.field_size_m is None:
        return np.zeros(z.shape, dtype=bool)
    hx = scenario.field_size_m[0] / 2 - scenario.robot_radius_m
    hy = scenario.field_size_m[1] / 2 - scenario.robot_radius_m
    return (np.abs(z.real) > hx + 1e-9) | (np.abs(z.imag) > hy + 1e-9)


def defense_violations(scenario: Scenario, z) -> np.ndarray:
    """Rows where the robot's disc overlaps a defense area, (K,) bool."""
    bad = np.zeros(z.shape, dtype=bool)
    for centre, depth, width in scenario.defense_areas:
        x0, x1 = sorted((centre.real, centre.real - np.sign(centre.real) * depth))
        dx = np.maximum(np.maximum(x0 - z.real, z.real - x1), 0.0)
        dy = np.maximum(np.abs(z.imag - centre.imag) - width / 2, 0.0)
        bad |= np.hypot(dx, dy) < scenario.robot_radius_m - 1e-9
    return bad


def plate_crossings(z, obstacles: Obstacles):
    """Whether each step ``z[k] -> z[k+1]`` crosses each zero-thickness plate, (K-1, M) bool."""
    p = obstacles.to_local(z[:, None])
    p0, p1 = p[:-1], p[1:]
    a_m, b_m = np.atleast_2d(obstacles.a_m)[-1], np.atleast_2d(obstacles.b_m)[-1]  # shapes do not change in time
    is_plate = (b_m == 0) & np.ones(p0.shape, dtype=bool)
    dy = p1.imag - p0.imag
    with np.errstate(divide="ignore", invalid="ignore"):
        s = -p0.imag / dy  # where the step meets the plate's line
        x = p0.real + s * (p1.real - p0.real)
    opposite = (p0.imag * p1.imag < 0) | ((p1.imag == 0) & (p0.imag != 0))
    return is_plate & opposite & (np.abs(x) <= a_m)


def parse_scenario(data) -> Scenario:
    """Build a :class:`Scenario` from its decoded JSON, raising :class:`ScenarioError`."""
    if not isinstance(data, dict):
        raise ScenarioError(f"a scenario must be a JSON object, got {type(data).__name__}")
    unknown = set(data) - SCENARIO_KEYS
    if unknown:
        raise ScenarioError(f"unknown scenario key(s) {sorted(unknown)}; known: {sorted(SCENARIO_KEYS)}")
    name = data.get("name", "scenario")
    if not isinstance(name, str) or not name or any(ch in name for ch in "/\\\0") or name in {".", ".."}:
        raise ScenarioError(f"name must be a non-empty string usable as a file name, got {name!r}")
    try:
        scenario = _parse(data, name)
        scenario.planning_obstacles()  # field and defense-area geometry is checked here
        return scenario
    except ScenarioError as err:
        raise ScenarioError(f"scenario {name!r}: {err}") from None
    except ValueError as err:  # shape and parameter checks of the core
        raise ScenarioError(f"scenario {name!r}: {err}") from None


def _parse(data: dict, name: str) -> Scenario:
    start = _require(data, "start", dict)
    targets = _require(data, "targets", list)
    if not targets:
        raise ScenarioError("targets must list at least one target")
    xy = [complex(_number(t, "x", f"targets[{i}]"), _number(t, "y", f"targets[{i}]")) for i, t in enumerate(targets)]
    times = np.array([_number(t, "at", f"targets[{i}]", default=0.0) for i, t in enumerate(targets)])
    if times[0] > 0:
        raise ScenarioError(f"targets[0].at must be <= 0 so a target is active at t = 0, got {times[0]}")
    if (np.diff(times) < 0).any():
        raise ScenarioError("targets must be listed in non-decreasing 'at' order")
    robot_radius = _number(data, "robot_radius", "scenario", default=DEFAULT_ROBOT_RADIUS_M, minimum=0.0)
    obstacles, velocities = _parse_obstacles(data.get("obstacles", []))
    return Scenario(
        name=name,
        start_z=complex(_number(start, "x", "start"), _number(start, "y", "start")),
        start_theta_rad=_number(start, "theta", "start", default=0.0),
        targets=np.array(xy),
        target_times_s=times,
        advance_on_reach=_boolean(data, "advance_on_reach"),
        obstacles=obstacles,
        velocities_mps=velocities,
        field_size_m=_parse_field(data.get("field")),
        defense_areas=tuple(_parse_defense(d, i) for i, d in enumerate(_list(data, "defense_areas"))),
        robot_radius_m=robot_radius,
        params=_parse_params(data.get("params", {})),
        max_time_s=_number(data, "max_time", "scenario", default=10.0, minimum=0.0, strict=True),
        robust_settings=_parse_robust(data.get("robust", {})),
        goal_tolerance_m=_number(data, "goal_tolerance", "scenario", default=0.05, minimum=0.0, strict=True),
    )


def _parse_obstacles(items) -> tuple[Obstacles, np.ndarray | None]:
    """The obstacles at t = 0 and their velocities, (M,) complex m/s (None when none moves)."""
    if not isinstance(items, list):
        raise ScenarioError(f"obstacles must be a list, got {type(items).__name__}")
    rows = []
    for i, item in enumerate(items):
        where = f"obstacles[{i}]"
        if not isinstance(item, dict) or set(item) - {"center", "semi_axes", "angle", "velocity"}:
            raise ScenarioError(f"{where} must be an object with center, semi_axes, angle and velocity")
        cx, cy = _pair(item, "center", where)
        a, b = _pair(item, "semi_axes", where)
        angle = _number(item, "angle", where, default=0.0)
        vx, vy = _pair(item, "velocity", where) if "velocity" in item else (0.0, 0.0)
        try:
            ellipses(complex(cx, cy), a, b, angle)
        except ValueError as err:
            raise ScenarioError(f"{where}: {err}") from None
        rows.append((complex(cx, cy), a, b, angle, complex(vx, vy)))
    if not rows:
        return EMPTY, None
    c, a, b, ang, v = (np.array(col) for col in zip(*rows, strict=True))
    return ellipses(c, a, b, ang), (v.astype(complex) if np.any(v != 0) else None)


def _parse_field(item) -> tuple[float, float] | None:
    if item is None:
        return None
    if not isinstance(item, dict):
        raise ScenarioError("field must be an object {length, width}")
    return (
        _number(item, "length", "field", minimum=0.0, strict=True),
        _number(item, "width", "field", minimum=0.0, strict=True),
    )


def _parse_defense(item, i: int) -> tuple[complex, float, float]:
    where = f"defense_areas[{i}]"
    if not isinstance(item, dict):
        raise ScenarioError(f"{where} must be an object {{center, depth, width}}")
    cx, cy = _pair(item, "center", where)
    return (
        complex(cx, cy),
        _number(item, "depth", where, minimum=0.0, strict=True),
        _number(item, "width", where, minimum=0.0, strict=True),
    )


def _section(item, name: str, keys) -> dict:
    """A nested object of the scenario with only known keys."""
    if not isinstance(item, dict):
        raise ScenarioError(f"{name} must be an object")
    unknown = set(item) - set(keys)
    if unknown:
        raise ScenarioError(f"unknown {name} key(s) {sorted(unknown)}; known: {sorted(keys)}")
    return item


def _parse_params(item) -> FlowParams:
    for key, value in _section(item, "params", PARAM_KEYS).items():
        if key in ("weighting", "velocity_map") or (key == "V" and value is None):
            continue
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(f"params.{key} must be a number, got {value!r}")
    return FlowParams(**{PARAM_KEYS[k]: v for k, v in item.items()})


def _parse_robust(item) -> dict:
    for key, value in _section(item, "robust", ROBUST_KEYS).items():
        if key == "weighting" or (key == "final_heading" and value is None):
            continue
        if key in ("reverse", "guide"):
            if not isinstance(value, bool):
                raise ScenarioError(f"robust.{key} must be true or false, got {value!r}")
            continue
        _number(item, key, "robust")
    return dict(item)


def _require(data: dict, key: str, kind: type):
    if key not in data:
        raise ScenarioError(f"missing required key {key!r}")
    if not isinstance(data[key], kind):
        raise ScenarioError(f"{key} must be a {kind.__name__}, got {type(data[key]).__name__}")
    return data[key]


def _list(data: dict, key: str) -> list:
    value = data.get(key, [])
    if not isinstance(value, list):
        raise ScenarioError(f"{key} must be a list, got {type(value).__name__}")
    return value


def _boolean(data: dict, key: str) -> bool:
    value = data.get(key, False)
    if not isinstance(value, bool):
        raise ScenarioError(f"{key} must be true or false, got {value!r}")
    return value


def _number(data: dict, key: str, where: str, default=None, minimum=None, strict=False) -> float:
    if not isinstance(data, dict):
        raise ScenarioError(f"{where} must be an object")
    if key not in data or data[key] is None:
        if default is None:
            raise ScenarioError(f"{where}.{key} is required")
        return float(default)
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScenarioError(f"{where}.{key} must be a finite number, got {value!r}")
    if minimum is not None and (value < minimum or (strict and value == minimum)):
        raise ScenarioError(f"{where}.{key} must be {'>' if strict else '>='} {minimum}, got {value!r}")
    return float(value)


def _pair(data: dict, key: str, where: str) -> tuple[float, float]:
    value = data.get(key)
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ScenarioError(f"{where}.{key} must be a pair [x, y], got {value!r}")
    pair = dict(zip("xy", value, strict=True))
    return _number(pair, "x", f"{where}.{key}"), _number(pair, "y", f"{where}.{key}")

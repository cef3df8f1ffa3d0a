"""Built-in team simulator: our unicycles, scripted opponents, a rolling ball, contact events.

Pure logic in numpy: no I/O, no clock, no transport. The world-model process owns the clock,
feeds the commands it received into :func:`step` (or :meth:`Sim.command`) and publishes the
state it gets back. One call advances everything by ``dt_s``:

1. commands received so far join a queue; the newest one due (received ``command_latency_s``
   ago) becomes each robot's applied command;
2. our robots follow it as unicycles (forward speed and yaw rate, clipped to the limits,
   forward speed changed at most ``max_accel`` / ``max_decel``); a robot that has received
   nothing for ``command_timeout_s`` brakes to a halt at ``max_decel`` with zero yaw rate;
3. opponents follow their scripted behaviour (:data:`BEHAVIOURS`) as accel-limited points; a
   kicker that reaches a slow ball kicks it on (:func:`_kick`), so a game goes on by itself; a
   carrier patrols with the ball held at its front (:func:`_carried`: their ball placement);
4. the ball rolls with constant deceleration, is pushed out of any robot disc it overlaps and
   bounces off the walls (field plus ``runoff_m``); a robot of ours with a kick armed that the
   ball touches in front kicks it along its heading (a chip at 45 degrees, its ground speed),
   one with its dribbler on holds a slow ball at its front (:func:`_kick_ours`);
5. contacts are detected at the new positions and the start of each one becomes a
   :class:`SimEvent`.

Conventions. World frame = SSL field frame: origin at the field centre, x towards the
opponents' goal, our goal at ``x = -length/2``. Positions and velocities are complex
``z = x + 1j*y`` (m, m/s); N of our robots, M opponents, arrays ``(N,)`` and ``(M,)``.
Opponents appear in :attr:`SimEvent.robot_ids` as ``OPPONENT_ID_OFFSET + id`` (100 + id) so they
never collide with our ids. Of two robots that touch, the one that ran into the other (the higher
speed towards it) comes first: :func:`team_planner.planning.protocol.caused_by_us` reads that.

Not modelled: robots are not blocked by each other (contacts are counted, not resolved; the
walls do stop them), the ball does not spin, fly over robots when chipped or stop at the goals. A contact ends only
when the gap exceeds ``contact_hysteresis_m``, so a robot dribbling the ball or grazing a line
counts once, not every time the gap flickers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from team_planner.planning.obstacles import DEFAULT_ROBOT_RADIUS_M, DIVISION_A, Division, as_complex
from team_planner.planning.planner import wrap_angle
from team_planner.planning.protocol import CONTACT_KINDS, OPPONENT_ID_OFFSET, robot_label

BALL_RADIUS_M = 0.0215
EVENT_KINDS = CONTACT_KINDS  # what the simulator detects: the wire's contact kinds, in their order
BEHAVIOURS = ("stand", "patrol", "chase_ball", "random_walk", "kick", "carry", "strike")
STAND, PATROL, CHASE, WALK, KICK, CARRY, STRIKE = range(len(BEHAVIOURS))
KICKERS = (KICK, STRIKE)  # behaviours that kick a slow ball they reach
CARRY_GAP_M = 0.005  # a carried ball sits this far in front of its carrier's body: held, not touching
_KICK_READY_MPS = 0.3  # a kicker kicks a ball slower than this (a faster one it chases)
_KICK_SPREAD_RAD = 0.8  # ... within this of its run-up's direction
STRIKE_ROUND_M = 0.3  # a striker farther than this from the ball first goes round to behind it
STRIKE_SPREAD = 0.25  # a striker's kicks spread this share of a kicker's (it aims at our goal)
AREA_MARGIN_M = 0.05  # strikers stay this far out of the defense areas
_KICK_STREAM = 1  # kicks draw from their own stream: default_rng((seed, id, _KICK_STREAM, count))
_DUE_EPS_S = 1e-9  # a command due "now" must survive rounding in the accumulated time
_TOUCH_EPS_M = 1e-9  # a pushed ball sits exactly at the touching distance; that still touches
_STILL_MPS = 0.05  # an opponent slower than this keeps its heading (the velocity's angle is noise)
_ARRIVE_M = 0.005  # opponents stop this close to a goal instead of dithering around it
_TINY_M = 1e-12  # divides a zero-length vector into a zero unit vector instead of nan


@dataclass(frozen=True, slots=True)
class SimParams:
    """Simulator settings; every unit is in the name. Invalid values raise ``ValueError``."""

    division: Division = DIVISION_A
    robot_radius_m: float = DEFAULT_ROBOT_RADIUS_M
    ball_radius_m: float = BALL_RADIUS_M
    max_speed_mps: float = 3.5
    max_accel_mps2: float = 4.0
    max_decel_mps2: float = 6.0
    max_yaw_rate_radps: float = 15.0
    command_latency_s: float = 0.0
    command_timeout_s: float = 0.2
    keeper_id: int = 0  # exempt from the defense-area rule in OUR area (x < 0) only
    opponent_max_speed_mps: float = 2.0
    opponent_max_accel_mps2: float = 3.0
    opponent_max_yaw_rate_radps: float = 10.0
    walk_speed_mps: float = 1.0  # random walkers cruise slower than the opponents' top speed
    walk_margin_m: float = 0.5  # default random-walk region: the field shrunk by this
    chase_gap_m: float = 0.05  # chasers stop this far short of touching the ball
    kick_speed_mps: float = 2.5  # kickers kick the ball at 0.6..1.4 times this
    waypoint_tolerance_m: float = 0.1  # a patrol/walk goal this close counts as reached
    ball_decel_mps2: float = 0.5  # rolling friction
    ball_wall_restitution: float = 0.6
    ball_robot_restitution: float = 0.1  # pushed ball leaves at (1 + this) x the robot's normal speed
    runoff_m: float = 0.3  # walls stand this far outside the field lines
    contact_hysteresis_m: float = 0.02

    def __post_init__(self):
        _check_params(self)


_POSITIVE = (
    "robot_radius_m",
    "ball_radius_m",
    "max_speed_mps",
    "max_accel_mps2",
    "max_decel_mps2",
    "max_yaw_rate_radps",
    "command_timeout_s",
    "opponent_max_speed_mps",
    "opponent_max_accel_mps2",
    "opponent_max_yaw_rate_radps",
    "walk_speed_mps",
    "waypoint_tolerance_m",
    "ball_decel_mps2",
    "kick_speed_mps",
)
_NON_NEGATIVE = ("command_latency_s", "walk_margin_m", "chase_gap_m", "runoff_m", "contact_hysteresis_m")
_FRACTIONS = ("ball_wall_restitution", "ball_robot_restitution")


def _check_params(p: SimParams) -> None:
    if not isinstance(p.division, Division):
        raise ValueError(f"sim parameter division must be a Division, got {p.division!r}")
    if isinstance(p.keeper_id, bool) or not isinstance(p.keeper_id, int | np.integer) or p.keeper_id < 0:
        raise ValueError(f"sim parameter keeper_id must be an int >= 0, got {p.keeper_id!r}")
    for name in _POSITIVE + _NON_NEGATIVE + _FRACTIONS:
        value = _finite(f"sim parameter {name}", getattr(p, name))
        if name in _POSITIVE and value <= 0:
            raise ValueError(f"sim parameter {name} must be > 0, got {value!r}")
        if value < 0 or (name in _FRACTIONS and value > 1):
            bounds = "in [0, 1]" if name in _FRACTIONS else ">= 0"
            raise ValueError(f"sim parameter {name} must be {bounds}, got {value!r}")
    if 2 * p.walk_margin_m >= min(p.division.field_length_m, p.division.field_width_m):
        raise ValueError(f"sim parameter walk_margin_m = {p.walk_margin_m} leaves no field to walk in")


def _finite(what: str, value) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{what} must be a finite number, got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a finite number, got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"{what} must be a finite number, got {value!r}")
    return number


def param_names() -> tuple[str, ...]:
    """Names :class:`SimParams` accepts (for error messages and ``make_sim(**params)``)."""
    return tuple(f.name for f in fields(SimParams))


@dataclass(frozen=True, slots=True)
class RobotCommand:
    """A command for one of our robots, as received at ``received_time_s`` (sim time, s).

    Speeds beyond the limits are clipped by the robot, as firmware would; non-finite values raise.
    """

    robot_id: int
    forward_speed_mps: float
    yaw_rate_radps: float
    received_time_s: float
    kick_mps: float = 0.0  # a kick armed (0: none), fired when the ball touches the front
    chip: bool = False
    dribbler: bool = False

    def __post_init__(self):
        if isinstance(self.robot_id, bool) or not isinstance(self.robot_id, int | np.integer):
            raise ValueError(f"command robot_id must be an int, got {self.robot_id!r}")
        object.__setattr__(self, "robot_id", int(self.robot_id))
        for name in ("forward_speed_mps", "yaw_rate_radps", "received_time_s", "kick_mps"):
            object.__setattr__(self, name, _finite(f"command {name}", getattr(self, name)))
        if self.kick_mps < 0:
            raise ValueError(f"command kick_mps must be >= 0, got {self.kick_mps!r}")


@dataclass(frozen=True, slots=True)
class SimEvent:
    """The start of a contact or rule breach.

    ``kind`` is one of :data:`EVENT_KINDS`; ``robot_ids`` are our ids, opponents as
    ``OPPONENT_ID_OFFSET + id`` (for two robots, the one that ran into the other first);
    ``time_s`` is the end of the step that detected it. ``detail`` says what happened with
    ``{0}``, ``{1}`` for the robots (:meth:`text` fills in their names).
    """

    kind: str
    time_s: float
    robot_ids: tuple[int, ...]
    detail: str

    def text(self, team: str = "blue") -> str:
        """``detail`` with the robots' names (``B3``, ``Y4``) for our ``team`` colour."""
        return self.detail.format(*(robot_label(i, team) for i in self.robot_ids))


@dataclass(frozen=True, slots=True, eq=False)
class Robots:
    """One team's robots, read-only arrays ``(K,)``.

    ids: int; position_m: complex; heading_rad: in [-pi, pi); velocity_mps: complex, world frame;
    yaw_rate_radps: float.
    """

    ids: np.ndarray
    position_m: np.ndarray
    heading_rad: np.ndarray
    velocity_mps: np.ndarray
    yaw_rate_radps: np.ndarray

    def __post_init__(self):
        # the arrays are shared with every later state and handed to callers: freeze them (no copy, fast)
        for name in ("ids", "position_m", "heading_rad", "velocity_mps", "yaw_rate_radps"):
            getattr(self, name).flags.writeable = False


@dataclass(frozen=True, slots=True, eq=False)
class Drive:
    """Our robots' command state, arrays ``(N,)`` by robot index (not id).

    forward_speed_mps: current signed forward speed. speed_command_mps, yaw_command_radps: the
    applied command, unclipped. applied_received_s: when it was received (-inf: none yet).
    last_received_s: newest receive time, due or not (-inf: none); the timeout runs from it.
    kick: the applied command's ``(kick_mps, chip, dribbler)``, ``(N, 3)`` float.
    pending: received but not yet due, ``(index, received_s, speed_mps, yaw_radps, kick_mps, chip,
    dribbler)`` in arrival order.
    """

    forward_speed_mps: np.ndarray
    speed_command_mps: np.ndarray
    yaw_command_radps: np.ndarray
    applied_received_s: np.ndarray
    last_received_s: np.ndarray
    kick: np.ndarray
    pending: tuple[tuple, ...] = ()


@dataclass(frozen=True, slots=True, eq=False)
class Script:
    """Opponents' behaviour state, arrays ``(M,)`` (waypoints ``(M, K)``, padded).

    behaviour: index into :data:`BEHAVIOURS`. waypoints_m / waypoint_count / waypoint_index: the
    patrol loop and the waypoint being approached. walk_lo_m, walk_hi_m: opposite corners of the
    random-walk region; walk_goal_m: the current random goal, the ``walk_count``-th one drawn.
    seed: random-walk goals come from ``default_rng((seed, opponent id, count))``, so a run is
    reproducible without carrying a generator's hidden state. kick_count: kicks so far, each
    drawn the same way from its own stream.
    """

    behaviour: np.ndarray
    waypoints_m: np.ndarray
    waypoint_count: np.ndarray
    waypoint_index: np.ndarray
    walk_lo_m: np.ndarray
    walk_hi_m: np.ndarray
    walk_goal_m: np.ndarray
    walk_count: np.ndarray
    seed: int
    kick_count: np.ndarray


@dataclass(frozen=True, slots=True, eq=False)
class Contacts:
    """Which contacts are ongoing (so only starts count) and the running totals.

    Robots are indexed ours then opponents (P = N + M). pair_i, pair_j: ``(Q,)`` the pairs that
    count, ``i < j`` with ``i`` ours (ours-ours and ours-opponent; opponents bumping into each
    other are not our problem). ongoing: ``(Q + P + 2N,)`` bool, the pairs, then robot-ball
    ``(P,)``, then ours off the field ``(N,)``, then ours in a defense area ``(N,)``.
    totals: counts in :data:`EVENT_KINDS` order.
    """

    pair_i: np.ndarray
    pair_j: np.ndarray
    ongoing: np.ndarray
    totals: tuple[int, int, int, int] = (0, 0, 0, 0)

    def totals_by_kind(self) -> dict[str, int]:
        return dict(zip(EVENT_KINDS, self.totals, strict=True))


@dataclass(frozen=True, slots=True, eq=False)
class SimState:
    """Everything the simulator carries from one step to the next."""

    time_s: float
    ours: Robots
    drive: Drive
    opponents: Robots
    script: Script
    ball_position_m: complex
    ball_velocity_mps: complex
    contacts: Contacts


@dataclass(frozen=True, slots=True, eq=False)
class Layout:
    """Where a run starts (array-likes; positions complex or ``(K, 2)``).

    robot_position_m, robot_heading_rad: ``(N,)`` our robots, ids ``robot_ids`` (default 0..N-1).
    opponent_position_m, opponent_heading_rad: ``(M,)``, ids 0..M-1.
    opponent_behaviour: M names from :data:`BEHAVIOURS` (default all "stand").
    opponent_waypoints_m: per opponent, its patrol loop (needed for "patrol" and "carry", else ignored);
    ``()`` for none at all.
    opponent_walk_region_m: per opponent, ``(lo, hi)`` opposite corners of its random-walk region;
    ``()`` for the field shrunk by ``walk_margin_m``.
    """

    robot_position_m: object
    robot_heading_rad: object
    opponent_position_m: object = ()
    opponent_heading_rad: object = ()
    opponent_behaviour: tuple[str, ...] = ()
    opponent_waypoints_m: tuple = ()
    opponent_walk_region_m: tuple = ()
    ball_position_m: complex = 0j
    ball_velocity_mps: complex = 0j
    robot_ids: tuple[int, ...] = ()


def initial_state(layout: Layout, params: SimParams, seed: int = 0) -> SimState:
    """The state at ``t = 0``: everyone at rest (the ball may roll), no command received.

    Contacts present at the start are marked ongoing, so they produce no events.
    """
    seed = check_seed(seed)
    ours = _initial_robots(layout.robot_position_m, layout.robot_heading_rad, layout.robot_ids, "robot")
    opponents = _initial_robots(layout.opponent_position_m, layout.opponent_heading_rad, (), "opponent")
    n = len(ours.ids)
    if n == 0:
        raise ValueError("a simulation needs at least one robot of ours")
    zeros, never = np.zeros(n), np.full(n, -np.inf)
    drive = Drive(zeros, zeros, zeros, never, never, np.zeros((n, 3)))
    script = _initial_script(layout, opponents, params, seed)
    ball = _finite_complex("ball position", layout.ball_position_m)
    ball_v = _finite_complex("ball velocity", layout.ball_velocity_mps)
    z_all, v_all = _all(ours, opponents), np.zeros(n + len(opponents.ids), complex)
    contacts, _ = _detect(_no_contacts(n, len(opponents.ids)), ours, opponents.ids, z_all, v_all, ball, 0.0, params)
    return SimState(0.0, ours, drive, opponents, script, ball, ball_v, replace(contacts, totals=(0, 0, 0, 0)))


def check_seed(seed) -> int:
    """``seed`` as an int, or ``ValueError`` unless it is an int >= 0 (what ``default_rng`` accepts)."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be an int >= 0, got {seed!r}")
    return int(seed)


def _no_contacts(n: int, m: int) -> Contacts:
    i, j = np.triu_indices(n + m, 1)
    ours = i < n  # i < j, so the pair has one of ours exactly when i is ours
    everyone = n + m
    return Contacts(i[ours], j[ours], np.zeros(int(ours.sum()) + everyone + 2 * n, bool))


def _all(ours: Robots, opponents: Robots) -> np.ndarray:
    return np.concatenate((ours.position_m, opponents.position_m))


def _finite_complex(what: str, value) -> complex:
    arr = np.asarray(value)
    if arr.size == 1 and arr.dtype.kind in "biufc":
        z = complex(arr.reshape(-1)[0])
    elif arr.shape == (2,) and arr.dtype.kind in "biuf":
        z = complex(arr[0], arr[1])
    else:
        z = complex(math.nan)
    if not (math.isfinite(z.real) and math.isfinite(z.imag)):
        raise ValueError(f"{what} must be one finite point (complex or [x, y]), got {value!r}")
    return z


def _points(values) -> np.ndarray:
    """``(K,)`` complex from complex or ``(K, 2)`` array-likes; empty stays empty."""
    return as_complex(values).reshape(-1) if np.size(values) else np.zeros(0, complex)


def _initial_robots(position, heading, ids, team: str) -> Robots:
    z = _points(position)
    theta = np.asarray(heading, dtype=float).reshape(-1)
    if theta.shape != z.shape:
        raise ValueError(f"{team} headings {theta.shape} must match {team} positions {z.shape}")
    if not (np.isfinite(z).all() and np.isfinite(theta).all()):
        raise ValueError(f"{team} positions and headings must be finite")
    ids = np.array(ids if len(ids) else range(len(z)), dtype=int).reshape(-1)
    if ids.shape != z.shape or len(set(ids.tolist())) != len(ids) or (ids < 0).any():
        raise ValueError(f"{team} ids must be {len(z)} distinct ints >= 0, got {ids.tolist()}")
    return Robots(ids, z.copy(), wrap_angle(theta), np.zeros(len(z), complex), np.zeros(len(z)))


def _initial_script(layout: Layout, opponents: Robots, p: SimParams, seed: int) -> Script:
    m = len(opponents.ids)
    names = tuple(layout.opponent_behaviour) or ("stand",) * m
    unknown = sorted(set(names) - set(BEHAVIOURS))
    if len(names) != m or unknown:
        raise ValueError(f"need {m} opponent behaviours from {BEHAVIOURS}, got {names}")
    behaviour = np.array([BEHAVIOURS.index(name) for name in names], dtype=int)
    waypoints, count = _waypoints(layout.opponent_waypoints_m, behaviour)
    lo, hi = _walk_regions(layout.opponent_walk_region_m, m, p)
    goal = np.array([_walk_goal(seed, int(i), 0, lo[k], hi[k]) for k, i in enumerate(opponents.ids)], complex)
    zeros = np.zeros(m, dtype=int)
    return Script(behaviour, waypoints, count, zeros, lo, hi, goal.reshape(-1), zeros, seed, zeros)


def _waypoints(loops, behaviour: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    m = len(behaviour)
    loops = [_points(loop) for loop in loops] if len(loops) else [_points(())] * m
    if len(loops) != m:
        raise ValueError(f"need one waypoint loop per opponent ({m}), got {len(loops)}")
    for k, loop in enumerate(loops):
        if behaviour[k] in (PATROL, CARRY) and len(loop) == 0:
            raise ValueError(f"opponent {k} patrols but has no waypoints")
        if not np.isfinite(loop).all():
            raise ValueError(f"opponent {k} waypoints must be finite")
    count = np.array([len(loop) for loop in loops], dtype=int)
    padded = np.zeros((m, max(1, int(count.max(initial=0)))), complex)
    for k, loop in enumerate(loops):
        padded[k, : len(loop)] = loop
    return padded, count


def _walk_regions(regions, m: int, p: SimParams) -> tuple[np.ndarray, np.ndarray]:
    if not len(regions):
        hx = p.division.field_length_m / 2 - p.walk_margin_m
        hy = p.division.field_width_m / 2 - p.walk_margin_m
        return np.full(m, -hx - 1j * hy), np.full(m, hx + 1j * hy)
    if len(regions) != m:
        raise ValueError(f"need one walk region per opponent ({m}), got {len(regions)}")
    corners = as_complex(np.asarray(regions)).reshape(m, 2)
    if not np.isfinite(corners).all():
        raise ValueError("opponent walk regions must be finite")
    return corners[:, 0], corners[:, 1]


def _walk_goal(seed: int, opponent_id: int, count: int, lo: complex, hi: complex) -> complex:
    u = np.random.default_rng((seed, opponent_id, count)).random(2)
    return complex(lo.real + u[0] * (hi.real - lo.real), lo.imag + u[1] * (hi.imag - lo.imag))


# ---------------------------------------------------------------------------------------------
# one step (the hot path: few numpy calls per step, none per robot)


def step(
    state: SimState,
    commands: tuple[RobotCommand, ...] | list[RobotCommand],
    dt_s: float,
    params: SimParams,
    game_state: str = "RUNNING",
    game_team: str | None = None,
    designated_m: complex | None = None,
) -> tuple[SimState, tuple[SimEvent, ...]]:
    """Advance the world by ``dt_s`` after receiving ``commands`` (those since the last step).

    ``game_state`` (``protocol.GAME_STATES``): the opponents obey it (:func:`_move_opponents`);
    ``game_team``: whose set piece it is ("ours" or "theirs"; their strikers take theirs);
    ``designated_m``: our ball placement's target (the opponents keep off its line too).
    Returns the new state and the events that started during the step, ordered by kind
    (:data:`EVENT_KINDS` order), then by robot index.
    """
    dt = _finite("dt_s", dt_s)
    if dt <= 0:
        raise ValueError(f"dt_s must be > 0, got {dt_s!r}")
    t = state.time_s
    drive = _apply_due(_receive(state.drive, state.ours.ids, commands), t, params.command_latency_s)
    ours, drive = _drive_ours(state.ours, drive, t, dt, params)
    theirs = game_team == "theirs" and game_state in _SET_PIECES  # their strikers take it
    ball_m = state.ball_position_m
    ours_placing = game_state == "BALL_PLACEMENT" and game_team == "ours" and designated_m is not None
    line = (ball_m, complex(designated_m)) if ours_placing else (ball_m, ball_m)
    opponents, script = _move_opponents(state.opponents, state.script, ball_m, dt, params, game_state, theirs, line,
                                        ours.position_m)  # fmt: skip
    ball_v = state.ball_velocity_mps
    if game_state == "RUNNING" or theirs:  # nobody kicks while the game is stopped or a set piece waits
        ball_v, script = _kick(opponents, script, state.ball_position_m, ball_v, params, strikers_only=theirs)
    z_all = np.concatenate((ours.position_m, opponents.position_m))
    v_all = np.concatenate((ours.velocity_mps, opponents.velocity_mps))
    ball, ball_v = _move_ball(state.ball_position_m, ball_v, z_all, v_all, dt, params)
    ball, ball_v = _carried(opponents, script, ball, ball_v, params)
    live = drive.last_received_s >= t - params.command_timeout_s
    ball, ball_v = _kick_ours(ours, drive.kick * live[:, None], ball, ball_v, params)
    contacts, events = _detect(state.contacts, ours, opponents.ids, z_all, v_all, ball, t + dt, params)
    return SimState(t + dt, ours, drive, opponents, script, ball, ball_v, contacts), events


def _receive(drive: Drive, ids: np.ndarray, commands: tuple[RobotCommand, ...] | list[RobotCommand]) -> Drive:
    if not commands:
        return drive
    index = {int(r): i for i, r in enumerate(ids)}
    last = drive.last_received_s.copy()
    queued = []
    for c in commands:
        if c.robot_id not in index:
            raise ValueError(f"no robot of ours has id {c.robot_id}; ids are {sorted(index)}")
        i = index[c.robot_id]
        queued.append((i, c.received_time_s, c.forward_speed_mps, c.yaw_rate_radps, c.kick_mps, c.chip, c.dribbler))
        last[i] = max(last[i], c.received_time_s)
    return replace(drive, pending=drive.pending + tuple(queued), last_received_s=last)


def _apply_due(drive: Drive, t_s: float, latency_s: float) -> Drive:
    """Apply each robot's newest due command; older due ones are superseded and dropped."""
    due = [c for c in drive.pending if c[1] + latency_s <= t_s + _DUE_EPS_S]
    if not due:
        return drive
    speed, yaw = drive.speed_command_mps.copy(), drive.yaw_command_radps.copy()
    received, kick = drive.applied_received_s.copy(), drive.kick.copy()
    for i, received_s, speed_mps, yaw_radps, *armed in sorted(due, key=lambda c: c[1]):  # stable: ties keep order
        if received_s >= received[i]:  # an old command arriving late never overrides a newer one
            speed[i], yaw[i], received[i], kick[i] = speed_mps, yaw_radps, received_s, armed
    pending = tuple(c for c in drive.pending if c[1] + latency_s > t_s + _DUE_EPS_S)
    return replace(drive, speed_command_mps=speed, yaw_command_radps=yaw, applied_received_s=received, kick=kick,
                   pending=pending)  # fmt: skip


def _drive_ours(ours: Robots, drive: Drive, t_s: float, dt: float, p: SimParams) -> tuple[Robots, Drive]:
    live = drive.last_received_s >= t_s - p.command_timeout_s  # silent robots brake with zero yaw rate
    want = _clip(drive.speed_command_mps, p.max_speed_mps) * live
    yaw = _clip(drive.yaw_command_radps, p.max_yaw_rate_radps) * live
    v0 = drive.forward_speed_mps
    change = want - v0
    limit = np.where(v0 * change < 0, p.max_decel_mps2 * dt, p.max_accel_mps2 * dt)  # slowing down: decel limit
    v1 = v0 + np.minimum(np.maximum(change, -limit), limit)
    z, heading = _unicycle(ours.position_m, ours.heading_rad, 0.5 * (v0 + v1), yaw, dt)
    z, v1 = _inside_walls(z, v1, _wall_half_extents(p, p.robot_radius_m))
    robots = Robots(ours.ids, z, heading, v1 * np.exp(1j * heading), yaw)
    return robots, Drive(v1, *_command_fields(drive))


def _command_fields(drive: Drive) -> tuple:
    return (
        drive.speed_command_mps,
        drive.yaw_command_radps,
        drive.applied_received_s,
        drive.last_received_s,
        drive.kick,
        drive.pending,
    )


def _clip(values: np.ndarray, limit: float) -> np.ndarray:
    return np.minimum(np.maximum(values, -limit), limit)


def _unicycle(z, heading_rad, speed_mps, yaw_rate_radps, dt: float):
    """Exact arc for constant speed and yaw rate: the chord is ``v dt sinc(w dt / 2)`` at the mid heading."""
    half_turn = yaw_rate_radps * (0.5 * dt)
    safe = np.where(half_turn == 0, 1e-20, half_turn)  # sin(1e-20) / 1e-20 == 1 exactly: the straight line
    sinc = np.sin(safe) / safe
    z = z + (speed_mps * dt * sinc) * np.exp(1j * (heading_rad + half_turn))
    return z, wrap_angle(heading_rad + 2 * half_turn)


def _wall_half_extents(p: SimParams, radius_m: float) -> complex:
    """Half extents (x + 1j*y) of the box a disc's centre may occupy inside the walls."""
    grow = p.runoff_m - radius_m
    return complex(p.division.field_length_m / 2 + grow, p.division.field_width_m / 2 + grow)


def _inside_walls(z: np.ndarray, velocity: np.ndarray, half: complex) -> tuple[np.ndarray, np.ndarray]:
    """Clamp centres into the walls' box; a robot that hit a wall stops (``velocity`` real or complex)."""
    if not len(z) or (np.abs(z.real).max() <= half.real and np.abs(z.imag).max() <= half.imag):
        return z, velocity
    x = _clip(z.real, half.real)
    y = _clip(z.imag, half.imag)
    hit = (x != z.real) | (y != z.imag)
    return x + 1j * y, np.where(hit, 0, velocity)


def _unit(z: np.ndarray) -> np.ndarray:
    """Unit vectors (complex); 0 for 0."""
    return z / np.maximum(np.abs(z), _TINY_M)


# ---------------------------------------------------------------------------------------------
# opponents


YIELD_GAP_M = 0.1  # in a stoppage an opponent drives no nearer a robot than this gap between their bodies
OPPONENT_BALL_CLEAR_M = 0.7  # centre to ball, opponents off the ball while the game is not running (0.5 m + body)


KICKOFF_INSET_M = 0.15  # kickoffs: opponents keep this far beyond the halfway line, body included
PENALTY_BEHIND_M = 1.0  # penalties: the others this far behind the ball (SSL rules) ...
PENALTY_INSET_M = 0.1  # ... and this much more, body included


_SET_PIECES = ("KICKOFF", "FREE_KICK", "PENALTY")


def _move_opponents(opp: Robots, script: Script, ball_m: complex, dt: float, p: SimParams, game_state="RUNNING",
                    their_set_piece: bool = False, line: tuple[complex, complex] | None = None,
                    ours_m: np.ndarray | None = None):  # fmt: skip
    """The opponents' step: each drives towards its behaviour's goal. They obey the game state:
    in HALT they brake to a halt; in every other state but RUNNING they keep
    OPPONENT_BALL_CLEAR_M off the ball (their goals pushed out of that disc, no velocity into it),
    as the rules ask of the team that does not kick, so the ball lies still until play resumes
    (in our ball placement off ``line``, the ball to its target, as well, and those that chase the
    ball wait where they are); in a kickoff they go to their own half."""
    line = (ball_m, ball_m) if line is None else line
    if not len(opp.ids):
        return opp, script
    z, v0 = opp.position_m, opp.velocity_mps
    goals = _goals(z, script, ball_m, p)
    carrier = script.behaviour == CARRY  # the ball's own: the rules' distance is for the others
    if their_set_piece:
        carrier = carrier | (script.behaviour == STRIKE)  # ... and their set piece's kickers
    if game_state == "HALT":
        goals = z + v0 * np.abs(v0) / (2 * p.opponent_max_accel_mps2)  # where braking stops them
    elif game_state != "RUNNING":
        if line[0] != line[1]:  # our ball placement: the ball's chasers wait where they are (off its way)
            goals = np.where(np.isin(script.behaviour, (CHASE, *KICKERS)) & ~carrier, z, goals)
        goals = np.where(carrier, goals, _off_ball(goals, z, line))
    if game_state in ("PREPARE_KICKOFF", "KICKOFF"):  # every robot in its own half (theirs: x > 0)
        goals = np.maximum(goals.real, p.robot_radius_m + KICKOFF_INSET_M) + 1j * goals.imag
    if game_state in ("PREPARE_PENALTY", "PENALTY"):
        goals = _behind_the_penalty(goals, opp.ids, script, ball_m, their_set_piece, p)
    gap = goals - z
    distance = np.abs(gap)
    walking = script.behaviour == WALK
    cap = np.where(walking, p.walk_speed_mps, p.opponent_max_speed_mps)
    # braking at half the acceleration limit leaves room to track the profile without overshoot
    speed = np.minimum(cap, np.sqrt(p.opponent_max_accel_mps2 * np.maximum(distance - _ARRIVE_M, 0.0)))
    want = gap * (speed / np.maximum(distance, _TINY_M))
    if game_state not in ("RUNNING", "HALT"):
        want = np.where(carrier, want, _no_closer(want, z, line))
        others = z if ours_m is None else np.concatenate((ours_m, z))
        braking_m = np.abs(v0) ** 2 / (2 * p.opponent_max_accel_mps2)
        want = _not_into(want, z, others, 2 * p.robot_radius_m + YIELD_GAP_M + braking_m)
    v1 = v0 + _limit_norm(want - v0, p.opponent_max_accel_mps2 * dt)
    z, v1 = _inside_walls(z + 0.5 * (v0 + v1) * dt, v1, _wall_half_extents(p, p.robot_radius_m))
    heading, turn = _face(opp.heading_rad, v1, p.opponent_max_yaw_rate_radps * dt)
    script = _advance(script, opp.ids, distance < p.waypoint_tolerance_m, walking)
    return Robots(opp.ids, z, heading, v1, turn / dt), script


def _behind_the_penalty(goals: np.ndarray, ids: np.ndarray, script: Script, ball_m: complex, theirs: bool,
                        p: SimParams) -> np.ndarray:  # fmt: skip
    """``goals`` (M,) of a penalty (SSL rules): every opponent but their keeper (id 0, in goal in
    every scenario) and, in theirs, one striker (the kicker) PENALTY_BEHIND_M behind the ball as the
    kick goes, body and PENALTY_INSET_M included."""
    behind = PENALTY_BEHIND_M + p.robot_radius_m + PENALTY_INSET_M
    free = ids == 0
    if theirs:  # they kick towards -x: the others stay at x >= ball + behind
        strikers = np.flatnonzero(script.behaviour == STRIKE)
        free[strikers[:1]] = True
        return np.where(free, goals, np.maximum(goals.real, ball_m.real + behind) + 1j * goals.imag)
    return np.where(free, goals, np.minimum(goals.real, ball_m.real - behind) + 1j * goals.imag)


def _nearest_on(line: tuple[complex, complex], z: np.ndarray) -> np.ndarray:
    """The points (M,) of the segment ``line`` nearest ``z`` (M,); a segment of one point: that point."""
    a, b = line
    span = b - a
    if abs(span) < _TINY_M:
        return np.full(z.shape, a, dtype=complex)
    t = np.clip(((z - a) * np.conj(span)).real / abs(span) ** 2, 0.0, 1.0)
    return a + t * span


def _off_ball(goals: np.ndarray, z: np.ndarray, line: tuple[complex, complex]) -> np.ndarray:
    """``goals`` (M,) pushed out to OPPONENT_BALL_CLEAR_M from the ball (``line``: the ball, and
    to where our placement takes it), along the robot's side."""
    near = _nearest_on(line, goals)
    away = np.where(np.abs(goals - near) > _TINY_M, goals - near, z - _nearest_on(line, z))
    inside = np.abs(away) < OPPONENT_BALL_CLEAR_M
    return np.where(inside, near + _unit(away) * OPPONENT_BALL_CLEAR_M, goals)


def _not_into(want: np.ndarray, z: np.ndarray, others: np.ndarray, reach_m: np.ndarray) -> np.ndarray:
    """Wanted velocities (M,) of robots at ``z`` (M,) without the part towards any robot of
    ``others`` (K,; ``z``'s own entries among them are skipped) within ``reach_m`` (M,) of each:
    they slide past instead of pushing (two of theirs sent off our placement line drove B5 back
    into one)."""
    gap = others[None, :] - z[:, None]  # (M, K)
    near = (np.abs(gap) < np.asarray(reach_m)[:, None]) & (np.abs(gap) > _TINY_M)
    units = _unit(gap)
    for k in range(others.size):  # one robot at a time ...
        toward = np.maximum((want * units[:, k].conjugate()).real, 0.0)
        want = np.where(near[:, k], want - toward * units[:, k], want)
    # ... so between two robots a later removal can turn it back towards an earlier one: then it waits
    into = (near & ((want[:, None] * units.conjugate()).real > 1e-9)).any(axis=1)
    return np.where(into, 0j, want)


def _no_closer(want: np.ndarray, z: np.ndarray, line: tuple[complex, complex]) -> np.ndarray:
    """Wanted velocities (M,) without the part towards the ball (``line``, see :func:`_off_ball`)
    for opponents within OPPONENT_BALL_CLEAR_M of it (they slide round its disc, and drift out)."""
    nearest = _nearest_on(line, z)
    out = _unit(z - nearest)
    inward = np.minimum((want * out.conjugate()).real, 0.0)
    near = np.abs(z - nearest) < OPPONENT_BALL_CLEAR_M
    return np.where(near, want - inward * out + 0.2 * out, want)


def _goals(z: np.ndarray, script: Script, ball_m: complex, p: SimParams) -> np.ndarray:
    """Where each opponent heads: itself (stand), its waypoint, short of the ball (chase, kick),
    its random goal, or behind the ball as seen from our goal (strike: it kicks towards it)."""
    patrol = script.waypoints_m[np.arange(len(z)), script.waypoint_index]
    chase = ball_m + _unit(z - ball_m) * (p.robot_radius_m + p.ball_radius_m + p.chase_gap_m)
    behind = ball_m + _unit(np.array([ball_m - _our_goal(p)]))[0] * (p.robot_radius_m + p.ball_radius_m + p.chase_gap_m)
    strike = _out_of_areas(np.where(np.abs(z - ball_m) > STRIKE_ROUND_M, behind, chase), p)  # round the ball
    return np.choose(script.behaviour, (z, patrol, chase, script.walk_goal_m, chase, patrol, strike))


def _out_of_areas(goals: np.ndarray, p: SimParams) -> np.ndarray:
    """``goals`` (M,) inside either defense area (grown by the radius and AREA_MARGIN_M) moved
    out of it through its front (the rules keep field players out of both areas)."""
    d = p.division
    front = d.field_length_m / 2 - d.defense_depth_m - p.robot_radius_m - AREA_MARGIN_M
    inside = defense_depth_m(goals, p) > -AREA_MARGIN_M
    return np.where(inside, np.sign(goals.real) * front + 1j * goals.imag, goals)


def _our_goal(p: SimParams) -> complex:
    return complex(-p.division.field_length_m / 2, 0.0)


def _kick(opp: Robots, script: Script, ball_m: complex, ball_v: complex, p: SimParams,
          strikers_only: bool = False) -> tuple[complex, Script]:  # fmt: skip
    """The first kicker within reach of a slow ball kicks it away from itself: a seeded draw of
    0.6..1.4 x ``kick_speed_mps`` within :data:`_KICK_SPREAD_RAD` of the line from it through the ball."""
    kickers = script.behaviour == STRIKE if strikers_only else np.isin(script.behaviour, KICKERS)
    if abs(ball_v) >= _KICK_READY_MPS or not kickers.any():
        return ball_v, script
    reach = p.robot_radius_m + p.ball_radius_m + p.chase_gap_m + p.waypoint_tolerance_m
    ready = np.flatnonzero(kickers & (np.abs(opp.position_m - ball_m) < reach))
    if not len(ready):
        return ball_v, script
    k = int(ready[0])
    stream = (script.seed, int(opp.ids[k]), _KICK_STREAM, int(script.kick_count[k]))
    spread, scale = np.random.default_rng(stream).uniform((-_KICK_SPREAD_RAD, 0.6), (_KICK_SPREAD_RAD, 1.4))
    aim = _our_goal(p) if script.behaviour[k] == STRIKE else ball_m + (ball_m - opp.position_m[k])
    direction = complex(_unit(np.array([aim - ball_m]))[0]) or 1 + 0j
    if script.behaviour[k] == STRIKE:
        spread *= STRIKE_SPREAD
    count = script.kick_count.copy()
    count[k] += 1
    return direction * np.exp(1j * spread) * scale * p.kick_speed_mps, replace(script, kick_count=count)


def _carried(opp: Robots, script: Script, ball_m: complex, ball_v: complex, p: SimParams) -> tuple[complex, complex]:
    """The ball at the first carrier's front (its heading), moving with it; else as it was."""
    carriers = np.flatnonzero(script.behaviour == CARRY)
    if not len(carriers):
        return ball_m, ball_v
    k = int(carriers[0])
    ahead = np.exp(1j * opp.heading_rad[k]) * (p.robot_radius_m + p.ball_radius_m + CARRY_GAP_M)
    return complex(opp.position_m[k] + ahead), complex(opp.velocity_mps[k])


def _limit_norm(v: np.ndarray, limit: float) -> np.ndarray:
    return v * (limit / np.maximum(np.abs(v), limit))


def _face(heading, velocity, max_turn_rad: float):
    """Turn towards the velocity's direction, at most ``max_turn_rad``; returns (heading, turn)."""
    target = np.where(np.abs(velocity) > _STILL_MPS, np.arctan2(velocity.imag, velocity.real), heading)
    turn = _clip(wrap_angle(target - heading), max_turn_rad)
    return wrap_angle(heading + turn), turn


def _advance(script: Script, ids: np.ndarray, reached: np.ndarray, walking: np.ndarray) -> Script:
    """Next waypoint / next random goal for opponents that had reached theirs at the start of the step."""
    at_waypoint = reached & ((script.behaviour == PATROL) | (script.behaviour == CARRY))
    at_goal = reached & walking
    if not (at_waypoint.any() or at_goal.any()):
        return script
    following = (script.waypoint_index + 1) % np.maximum(script.waypoint_count, 1)
    index = np.where(at_waypoint, following, script.waypoint_index)
    count = script.walk_count + at_goal
    goal = script.walk_goal_m.copy()
    for k in np.flatnonzero(at_goal):  # rare: one draw per reached goal
        goal[k] = _walk_goal(script.seed, int(ids[k]), int(count[k]), script.walk_lo_m[k], script.walk_hi_m[k])
    return replace(script, waypoint_index=index, walk_goal_m=goal, walk_count=count)


# ---------------------------------------------------------------------------------------------
# ball


KICK_FRONT_RAD = 0.5  # the ball touches a robot's kicker within this angle of its heading
TOUCH_M = 0.005  # and within this of contact
DRIBBLE_MAX_MPS = 1.5  # a dribbler holds a ball slower than this relative to the robot
CHIP_RAD = math.pi / 4  # a chip leaves at this angle: its ground speed is cos of it


def _kick_ours(ours: Robots, kick: np.ndarray, ball: complex, ball_v: complex, p: SimParams):
    """The ball after our kickers and dribblers (``kick`` (N, 3): kick_mps, chip, dribbler of the
    applied commands, zero for a silent robot): the first robot the ball touches in front kicks
    it at ``kick_mps`` along its heading, or, with its dribbler on and no kick, holds it at its
    front moving with it."""
    reach = p.robot_radius_m + p.ball_radius_m + TOUCH_M
    gap = ball - ours.position_m
    for k in np.flatnonzero((np.abs(gap) <= reach) & ((kick[:, 0] > 0) | (kick[:, 2] > 0))):
        ahead = np.exp(1j * ours.heading_rad[k])
        if abs(np.angle(gap[k] / ahead)) > KICK_FRONT_RAD:
            continue
        front = complex(ours.position_m[k] + ahead * (p.robot_radius_m + p.ball_radius_m))
        if kick[k, 0] > 0:
            ground = kick[k, 0] * (math.cos(CHIP_RAD) if kick[k, 1] else 1.0)
            return front, complex(ahead * ground + ours.velocity_mps[k])
        if abs(ball_v - ours.velocity_mps[k]) < DRIBBLE_MAX_MPS:
            return front, complex(ours.velocity_mps[k])
    return ball, ball_v


def _move_ball(z: complex, v: complex, robots_z: np.ndarray, robots_v: np.ndarray, dt: float, p: SimParams):
    z, v = _roll(z, v, dt, p.ball_decel_mps2)
    z, v = _push(z, v, robots_z, robots_v, p.robot_radius_m + p.ball_radius_m, p.ball_robot_restitution)
    return _bounce(z, v, _wall_half_extents(p, p.ball_radius_m), p.ball_wall_restitution)


def _roll(z: complex, v: complex, dt: float, decel: float) -> tuple[complex, complex]:
    """Constant rolling deceleration, exact within the step (it stops after v^2 / 2a)."""
    speed = abs(v)
    if speed == 0:
        return z, v
    if speed <= decel * dt:
        return z + v * (speed / (2 * decel)), 0j
    return z + v * dt - v * (0.5 * decel * dt * dt / speed), v * (1 - decel * dt / speed)


def _push(z: complex, v: complex, robots_z: np.ndarray, robots_v: np.ndarray, reach_m: float, restitution: float):
    """Move the ball out of overlapping robot discs along the normal; bounce off their fronts.

    The robot counts as infinitely heavy: the normal velocity relative to it is reversed and
    scaled by ``restitution``, so a ball at rest leaves at ``(1 + restitution)`` times the
    robot's normal speed.
    """
    gap = z - robots_z
    distance = np.abs(gap)
    for k in np.flatnonzero(distance < reach_m):  # usually none, at most a few
        normal = gap[k] / distance[k] if distance[k] > 0 else 1 + 0j
        z = complex(robots_z[k] + normal * reach_m)
        closing = ((v - robots_v[k]) * normal.conjugate()).real
        if closing < 0:
            v = complex(v - (1 + restitution) * closing * normal)
    return z, v


def _bounce(z: complex, v: complex, half: complex, restitution: float) -> tuple[complex, complex]:
    x, vx = _reflect(z.real, v.real, half.real, restitution)
    y, vy = _reflect(z.imag, v.imag, half.imag, restitution)
    return complex(x, y), complex(vx, vy)


def _reflect(x: float, vx: float, half: float, restitution: float) -> tuple[float, float]:
    if x > half:
        x, vx = 2 * half - x, -restitution * abs(vx)
    elif x < -half:
        x, vx = -2 * half - x, restitution * abs(vx)
    return min(max(x, -half), half), vx  # a ball pushed far past a wall must not land beyond the other side


# ---------------------------------------------------------------------------------------------
# contacts


def _detect(prev: Contacts, ours: Robots, opponent_ids, z_all, v_all, ball_m: complex, t_s: float, p: SimParams):
    """Latch every contact test at once; the ones that just started become events (``z_all``,
    ``v_all``: ``(P,)`` complex positions and velocities, ours then opponents).

    Each test is a penetration (> 0: in contact). A contact starts when its penetration turns
    positive and lasts while it stays above ``-contact_hysteresis_m``.
    """
    r = p.robot_radius_m
    z = ours.position_m
    depth = defense_depth_m(z, p)
    depth[(ours.ids == p.keeper_id) & (z.real < 0)] = -np.inf  # the keeper may be in our own area
    penetration = np.concatenate(
        (
            2 * r - np.abs(z_all[prev.pair_i] - z_all[prev.pair_j]),
            (r + p.ball_radius_m + _TOUCH_EPS_M) - np.abs(ball_m - z_all),
            outside_field_m(z, p),
            depth,
        )
    )
    ongoing = (penetration > 0) | (prev.ongoing & (penetration > -p.contact_hysteresis_m))
    started = ongoing & ~prev.ongoing
    if not started.any():
        return Contacts(prev.pair_i, prev.pair_j, ongoing, prev.totals), ()
    labels = np.concatenate((ours.ids, OPPONENT_ID_OFFSET + np.asarray(opponent_ids, dtype=int)))
    events = tuple(_event(k, prev, labels, z_all, v_all, t_s) for k in np.flatnonzero(started).tolist())
    totals = tuple(
        total + sum(e.kind == kind for e in events) for total, kind in zip(prev.totals, EVENT_KINDS, strict=True)
    )
    return Contacts(prev.pair_i, prev.pair_j, ongoing, totals), events


def _event(k: int, contacts: Contacts, labels: np.ndarray, z_all, v_all, t_s: float) -> SimEvent:
    """The event for entry ``k`` of the concatenated tests (pairs, ball, left field, defense area)."""
    q, everyone = len(contacts.pair_i), len(labels)
    n = (len(contacts.ongoing) - q - everyone) // 2
    if k < q:
        return _collision(contacts.pair_i[k], contacts.pair_j[k], labels, z_all, v_all, t_s)
    if k < q + everyone:
        who, where = int(labels[k - q]), z_all[k - q]
        return SimEvent("contact_robot_ball", t_s, (who,), f"{{0}} touched the ball {_at(where)}")
    i = (k - q - everyone) % n
    who, where = int(labels[i]), z_all[i]
    if k < q + everyone + n:
        return SimEvent("left_field", t_s, (who,), f"{{0}} crossed the field line {_at(where)}")
    area = "our" if where.real < 0 else "their"
    return SimEvent("defense_area", t_s, (who,), f"{{0}} entered {area} defense area {_at(where)}")


def _collision(i: int, j: int, labels: np.ndarray, z_all, v_all, t_s: float) -> SimEvent:
    """Robots ``i`` and ``j`` touched: the one with the higher speed towards the other ran into it
    and comes first (on a tie, ours: ``i``)."""
    towards_j = complex(_unit(np.array([z_all[j] - z_all[i]]))[0])
    speed_i = (v_all[i] * towards_j.conjugate()).real
    speed_j = -(v_all[j] * towards_j.conjugate()).real
    if speed_j > speed_i:
        i, j, speed_i, speed_j = j, i, speed_j, speed_i
    where = 0.5 * (z_all[i] + z_all[j])
    speeds = [max(v, 0.0) + 0.0 for v in (speed_i, speed_j)]  # + 0.0: no "-0.00" when moving away
    detail = f"{{0}} ran into {{1}} at {speeds[0]:.2f} m/s ({{1}}: {speeds[1]:.2f} m/s) {_at(where)}"
    return SimEvent("contact_robot_robot", t_s, (int(labels[i]), int(labels[j])), detail)


def _at(z: complex) -> str:
    return f"at ({z.real:.3f}, {z.imag:.3f}) m"


def outside_field_m(z: np.ndarray, p: SimParams) -> np.ndarray:
    """How far each disc at ``z`` ``(K,)`` sticks out over the field lines (<= 0: fully inside), m."""
    hx = p.division.field_length_m / 2 - p.robot_radius_m
    hy = p.division.field_width_m / 2 - p.robot_radius_m
    return np.maximum(np.abs(z.real) - hx, np.abs(z.imag) - hy)


def defense_depth_m(z: np.ndarray, p: SimParams) -> np.ndarray:
    """How deep each centre ``z`` ``(K,)`` is inside either defense area grown by R (> 0: the disc touches it), m.

    Both areas are mirror images, so |x| covers them together: the grown rectangle spans
    ``half - depth - R < |x| < half + R`` and ``|y| < width/2 + R``.
    """
    d, r = p.division, p.robot_radius_m
    half = d.field_length_m / 2
    ax, ay = np.abs(z.real), np.abs(z.imag)
    inside_x = np.minimum(ax - (half - d.defense_depth_m - r), half + r - ax)
    return np.minimum(inside_x, d.defense_width_m / 2 + r - ay)


# ---------------------------------------------------------------------------------------------
# stateful convenience for the process shell


class Sim:
    """A simulator run: buffer commands with :meth:`command`, advance with :meth:`step`, read the world.

    A thin shell over the pure :func:`step`; :attr:`state` is the full immutable state.
    """

    def __init__(self, state: SimState, params: SimParams):
        self._state = state
        self._params = params
        self._inbox: list[RobotCommand] = []
        self._index = {int(r): i for i, r in enumerate(state.ours.ids)}

    @classmethod
    def from_layout(cls, layout: Layout, params: SimParams | None = None, seed: int = 0) -> Sim:
        params = SimParams() if params is None else params
        return cls(initial_state(layout, params, seed), params)

    def command(
        self, robot_id: int, forward_speed_mps: float, yaw_rate_radps: float, received_time_s: float | None = None,
        kick_mps: float = 0.0, chip: bool = False, dribbler: bool = False,
    ) -> None:  # fmt: skip
        """Receive a command for robot ``robot_id`` (at ``received_time_s``, default now), with a
        kick armed (``kick_mps``, ``chip``) and the dribbler on or off."""
        received = self._state.time_s if received_time_s is None else received_time_s
        cmd = RobotCommand(robot_id, forward_speed_mps, yaw_rate_radps, received, kick_mps, chip, dribbler)
        if cmd.robot_id not in self._index:
            raise ValueError(f"no robot of ours has id {cmd.robot_id}; ids are {sorted(self._index)}")
        self._inbox.append(cmd)

    def hold_ball(self) -> None:
        """Stop the ball where it is (a referee's stoppage: the ball is placed)."""
        self._state = replace(self._state, ball_velocity_mps=0j)

    def place_ball(self, z_m: complex) -> None:
        """Put the ball at ``z_m``, at rest (the referee places it)."""
        self._state = replace(self._state, ball_position_m=_finite_complex("z_m", z_m), ball_velocity_mps=0j)

    def step(self, dt_s: float, game_state: str = "RUNNING", game_team: str | None = None,
             designated_m: complex | None = None) -> tuple[SimEvent, ...]:  # fmt: skip
        """Advance by ``dt_s`` in ``game_state`` (``game_team``'s set piece, ``designated_m`` a
        ball placement's target; the opponents obey it); returns the events that started in this step."""
        self._state, events = step(self._state, self._inbox, dt_s, self._params, game_state, game_team, designated_m)
        self._inbox = []
        return events

    state = property(lambda self: self._state)
    params = property(lambda self: self._params)
    time_s = property(lambda self: self._state.time_s)
    keeper_id = property(lambda self: self._params.keeper_id)
    division = property(lambda self: self._params.division)
    robot_ids = property(lambda self: self._state.ours.ids)  # (N,) int
    robot_positions_m = property(lambda self: self._state.ours.position_m)  # (N,) complex
    robot_headings_rad = property(lambda self: self._state.ours.heading_rad)  # (N,)
    robot_velocities_mps = property(lambda self: self._state.ours.velocity_mps)  # (N,) complex, world frame
    robot_yaw_rates_radps = property(lambda self: self._state.ours.yaw_rate_radps)  # (N,)
    robot_forward_speeds_mps = property(lambda self: self._state.drive.forward_speed_mps.copy())  # (N,) signed
    opponent_ids = property(lambda self: self._state.opponents.ids)  # (M,) int, events use 100 + id
    opponent_positions_m = property(lambda self: self._state.opponents.position_m)  # (M,) complex
    opponent_headings_rad = property(lambda self: self._state.opponents.heading_rad)  # (M,)
    opponent_velocities_mps = property(lambda self: self._state.opponents.velocity_mps)  # (M,) complex
    ball_position_m = property(lambda self: self._state.ball_position_m)  # complex
    ball_velocity_mps = property(lambda self: self._state.ball_velocity_mps)  # complex
    totals = property(lambda self: self._state.contacts.totals_by_kind())  # {kind: count}

"""The wire protocol every process of the team speaks over Zenoh: messages, key expressions, a strict codec.

A message is one msgpack map with string keys, ``"v"`` (the protocol version), ``"type"`` and named
fields in SI units and the world frame (the SSL field frame: origin at the field centre, x towards
the opponents' goal), so a client in any language can read it. See ``docs/protocol.md``.

Decoders trust nothing: any payload either decodes to a valid message or raises
:class:`ProtocolError` naming the field at fault. The schema is declared once, as msgspec Structs
with constrained field types, so msgspec checks a payload while it decodes it (in C); the messages
themselves stay the frozen dataclasses below. ``encode`` stays lean (a world frame is published
every vision frame) and refuses non-finite numbers, values msgpack cannot carry and oversized
payloads; every other constraint is enforced by the decoders of the receivers.
Pure: no I/O, no clock, no Zenoh.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from dataclasses import fields as dataclass_fields
from typing import Annotated, Any, Callable, Literal, Union  # noqa: UP035 (the purity test admits typing, not collections.abc)

import msgspec

VERSION = 4
MAX_PAYLOAD_BYTES = 65536
MAX_ROBOTS_PER_TEAM = 16
MAX_STRING_CHARS = 64
MAX_DETAIL_CHARS = 256
MAX_EVENT_ROBOTS = 32
MAX_ID = 255
MAX_FRAME = 2**63 - 1  # fits a signed 64-bit integer in every client language
SENDER_HOLD_S = 0.5  # a robot's agent silent this long may be replaced by another (a restarted agent)
TEAMS = ("blue", "yellow")
# The game states of the SSL rules. A set piece belongs to one team (``game_team``); a timeout may;
# the other states to neither. The motion each allows our robots is documented in docs/protocol.md.
GAME_STATES = ("RUNNING", "STOP", "HALT", "TIMEOUT", "BALL_PLACEMENT", "PREPARE_KICKOFF", "KICKOFF",
               "PREPARE_PENALTY", "PENALTY", "FREE_KICK")  # fmt: skip
SET_PIECES = ("BALL_PLACEMENT", "PREPARE_KICKOFF", "KICKOFF", "PREPARE_PENALTY", "PENALTY", "FREE_KICK")
GAME_TEAMS = ("ours", "theirs")
MAX_GOAL_VALID_S = 60.0  # a goal holds at most this long after its receipt
MAX_KICK_MPS = 6.5  # SSL rules: the ball may leave a kick no faster
KICK_CAP_MPS = 6.2  # what our agents and client send at most: the rules' limit with room for the kicker's spread
MAX_GOAL_SPEED_MPS = 6.0
STATUSES = ("OK", "STOPPED", "STALE", "ESCAPING", "DETOUR", "ARRIVED", "HALT")
# what the world model detects; the other kinds are the processes' own reports
CONTACT_KINDS = ("contact_robot_robot", "contact_robot_ball", "left_field", "defense_area")
EVENT_KINDS = (
    *CONTACT_KINDS,
    "agent_joined",
    "agent_left",
    "stale_world",
    "rejected_message",
    "camera_silent",
    "goal",  # the built-in referee's: detail "ours scored: ours 1 : 0 theirs"
    "referee",  # the built-in referee's other calls: "ball out: FREE_KICK theirs", "KICKOFF ours", ...
)
OPPONENT_ID_OFFSET = 100  # events name opponent k as 100 + k, so it never collides with one of ours
# what the verdict counts against the team: these, and a robot-robot contact one of ours ran into
FOUL_KINDS = ("left_field", "defense_area")


class ProtocolError(ValueError):
    """The one error of this module: says what was wrong with a message and where."""


@dataclass(frozen=True, slots=True)
class Field:
    """Field geometry, m; the defense areas are ``defense_width_m`` wide along the goal line."""

    length_m: float
    width_m: float
    defense_depth_m: float
    defense_width_m: float
    goal_width_m: float
    robot_radius_m: float

    @classmethod
    def division_a(cls) -> Field:
        """Division A: 12 x 9 m field, defense area 3.6 m wide and 1.8 m deep, 1.8 m goal."""
        return cls(12.0, 9.0, 1.8, 3.6, 1.8, 0.09)


@dataclass(frozen=True, slots=True)
class Ball:
    x_m: float
    y_m: float
    vx_mps: float
    vy_mps: float


@dataclass(frozen=True, slots=True)
class Point:
    x_m: float
    y_m: float


@dataclass(frozen=True, slots=True)
class Shape:
    """The ellipse the planner avoids for an opponent: semi-axes ``a_m >= b_m >= 0``, ``a_m > 0``.

    ``a_m == b_m`` is a circle, ``b_m == 0`` a plate; ``angle_rad`` turns the ``a`` axis from x.
    """

    cx_m: float
    cy_m: float
    a_m: float
    b_m: float
    angle_rad: float


@dataclass(frozen=True, slots=True)
class Robot:
    """One of our robots; velocities in the world frame."""

    id: int
    x_m: float
    y_m: float
    theta_rad: float
    vx_mps: float
    vy_mps: float
    yaw_rate_radps: float


@dataclass(frozen=True, slots=True)
class Opponent:
    """An opponent robot and the obstacle shape the planner should use for it."""

    id: int
    x_m: float
    y_m: float
    theta_rad: float
    vx_mps: float
    vy_mps: float
    shape: Shape


@dataclass(frozen=True, slots=True)
class WorldState:
    """One world frame as our team sees it.

    ``capture_time_s`` is on the world's clock (vision or simulator) and orders frames;
    ``publish_time_s`` is the sender's wall clock (Unix epoch, s), only for measuring latency.
    ``game_team`` says whose set piece (or timeout) ``game_state`` is, "ours" or "theirs";
    ``designated_position`` is where the ball is to be placed (BALL_PLACEMENT), in the world frame.
    """

    frame: int
    capture_time_s: float
    publish_time_s: float
    team: str
    field: Field
    ball: Ball | None
    robots: tuple[Robot, ...]
    opponents: tuple[Opponent, ...]
    game_state: str
    keeper_id: int | None
    game_team: str | None = None
    designated_position: Point | None = None


@dataclass(frozen=True, slots=True)
class RobotCommand:
    """What one robot should do, answering world frame ``frame``.

    ``vx_mps, vy_mps`` is the world-frame velocity (for holonomic drives); ``heading_rad``,
    ``forward_speed_mps`` and ``yaw_rate_radps`` the same motion for a unicycle controller.
    ``source_id`` names the agent that sent it (drawn at random when it starts) and ``seq``
    counts its commands for this robot: a receiver rejects a replayed or reordered command and
    a second agent publishing for the same robot. ``kick_mps``: a kick armed (the ball's speed;
    0: none), fired when the ball touches the kicker, ``chip`` a chip; ``dribbler``: spin it.
    """

    robot_id: int
    frame: int
    vx_mps: float
    vy_mps: float
    heading_rad: float
    forward_speed_mps: float
    yaw_rate_radps: float
    compute_time_s: float
    status: str
    reason: str
    role: str
    target_x_m: float
    target_y_m: float
    publish_time_s: float
    source_id: int = 0
    seq: int = 0
    kick_mps: float = 0.0
    chip: bool = False
    dribbler: bool = False


@dataclass(frozen=True, slots=True)
class Goal:
    """Where a team's own strategy sends one robot (key ``<prefix>/<team>/robot/<id>/goal``).

    ``x_m, y_m``: the point, world frame (as ``world``); ``heading_rad``: the heading to arrive
    with (None: any); ``max_speed_mps``: a cruise speed below the agent's own (None: its own);
    ``valid_s``: how long after its receipt the goal holds (the agent then falls back to the
    formation unless a newer one came); ``kick_mps``: a kick to arm, the ball's speed (None: none),
    ``chip`` a chip rather than flat; ``dribbler``: spin the dribbler; ``avoid_ball``: keep off
    the ball (0.5 m) on the way; ``keeper_in_area``: the keeper may enter our defense area for it
    (no other robot ever does). ``source_id``/``seq`` as on :class:`RobotCommand`: a receiver
    refuses a replay and a second strategy driving the same robot. ``keep_off_their_area``: keep
    0.2 m from their defense area in every game state (the rules ask it in STOP and free kicks
    only; the 2025 obstacle-avoidance challenge in its ball placement too).
    """

    robot_id: int
    x_m: float
    y_m: float
    heading_rad: float | None
    max_speed_mps: float | None
    valid_s: float
    kick_mps: float | None
    chip: bool
    dribbler: bool
    avoid_ball: bool
    keeper_in_area: bool
    publish_time_s: float
    source_id: int = 0
    seq: int = 0
    keep_off_their_area: bool = False


@dataclass(frozen=True, slots=True)
class Event:
    """Something worth recording (a contact, an agent joining, a rejected message, ...)."""

    kind: str
    frame: int
    time_s: float
    robot_ids: tuple[int, ...]
    detail: str


@dataclass(frozen=True, slots=True)
class Assignment:
    """Roles and targets for the team: ``(robot_id, role, target_x_m, target_y_m)`` per robot."""

    frame: int
    roles: tuple[tuple[int, str, float, float], ...]


def robot_label(event_id: int, team: str = "blue") -> str:
    """An event's robot id as the field shows it: ``B3`` or ``Y4`` (opponents are 100 + id) when
    ``team`` (ours) is blue; the letters swap for yellow."""
    ours, theirs = ("B", "Y") if team == "blue" else ("Y", "B")
    return f"{theirs}{event_id - OPPONENT_ID_OFFSET}" if event_id >= OPPONENT_ID_OFFSET else f"{ours}{event_id}"


def caused_by_us(event: Event) -> bool:
    """Whether the verdict holds ``event`` against our team (:func:`is_foul`)."""
    return is_foul(event.kind, bool(event.robot_ids) and event.robot_ids[0] < OPPONENT_ID_OFFSET)


def is_foul(kind: str, ours_first: bool) -> bool:
    """An event of ``kind`` whose first robot is ours (``ours_first``) is a foul: a robot of ours
    left the field or entered a defense area, or ran into another robot (it comes first)."""
    return kind in FOUL_KINDS or (kind == "contact_robot_robot" and ours_first)


Message = WorldState | RobotCommand | Goal | Event | Assignment

# ---------------------------------------------------------------------------------------------
# Key expressions

_KEY_CHARS = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-")


def _is_chunk(text: str) -> bool:
    return bool(text) and set(text) <= _KEY_CHARS


@dataclass(frozen=True, slots=True)
class Keys:
    """The Zenoh key expressions of one team, e.g. ``rc/blue/robot/3/cmd``."""

    prefix: str = "rc"
    team: str = "blue"

    def __post_init__(self) -> None:
        if not isinstance(self.prefix, str) or not all(_is_chunk(c) for c in self.prefix.split("/")):
            raise ProtocolError(f"key prefix must be '/'-separated chunks of [A-Za-z0-9_-], got {self.prefix!r}")
        if self.team not in TEAMS:
            raise ProtocolError(f"team must be one of {', '.join(TEAMS)}, got {self.team!r}")

    @property
    def root(self) -> str:
        return f"{self.prefix}/{self.team}"

    @property
    def world(self) -> str:
        return f"{self.root}/world"

    def command(self, robot_id: int) -> str:
        if hasattr(robot_id, "__index__") and type(robot_id) is not bool:
            robot_id = robot_id.__index__()  # numpy integers too
        if type(robot_id) is not int or not 0 <= robot_id <= MAX_ID:
            raise ProtocolError(f"robot_id: expected an integer id 0..{MAX_ID}, got {robot_id!r}")
        return f"{self.root}/robot/{robot_id}/cmd"

    def goal(self, robot_id: int) -> str:
        """The key a strategy puts robot ``robot_id``'s :class:`Goal` on: ``rc/blue/robot/3/goal``."""
        return self.command(robot_id)[: -len("cmd")] + "goal"

    @property
    def goals(self) -> str:
        """Every robot's goal key (a wildcard)."""
        return f"{self.root}/robot/*/goal"

    @property
    def commands(self) -> str:
        """Every robot's command key (a wildcard for subscribers)."""
        return f"{self.root}/robot/*/cmd"

    @property
    def events(self) -> str:
        return f"{self.root}/events"

    @property
    def assignment(self) -> str:
        return f"{self.root}/assignment"

    def alive(self, kind: str, name: str) -> str:
        """Liveliness token of one process, e.g. ``alive("agent", "robot-3")``."""
        for what, chunk in (("kind", kind), ("name", name)):
            if not isinstance(chunk, str) or not _is_chunk(chunk):
                raise ProtocolError(f"liveliness {what} must be one chunk of [A-Za-z0-9_-], got {chunk!r}")
        return f"{self.root}/alive/{kind}/{name}"

    @property
    def alive_all(self) -> str:
        """Every liveliness token of the team (a wildcard)."""
        return f"{self.root}/alive/**"

    def robot_id_from_command_key(self, key: str) -> int:
        """The robot id of a key matching :attr:`commands`."""
        head, tail = f"{self.root}/robot/", "/cmd"
        text = str(key)
        middle = text[len(head) : -len(tail)] if text.startswith(head) and text.endswith(tail) else ""
        if not (0 < len(middle) <= 3 and middle.isascii() and middle.isdigit() and str(int(middle)) == middle):
            raise ProtocolError(f"not a command key of {self.root}: {text[:80]!r}")
        if int(middle) > MAX_ID:
            raise ProtocolError(f"robot id {middle} in command key out of range 0..{MAX_ID}")
        return int(middle)


# ---------------------------------------------------------------------------------------------
# The wire schema. A kind pairs the annotation msgspec checks a wire value against (in C, while it
# decodes) with the words that explain a value it rejected. Records become msgspec Structs: maps with
# exactly their fields, no more, no fewer. The words are only ever computed for a rejected payload.

_LARGEST_FLOAT = math.nextafter(math.inf, 0.0)  # bounds of +-this reject NaN (no comparison holds) and +-inf


@dataclass(frozen=True, slots=True)
class _Kind:
    """One wire type: ``type`` for msgspec; ``reason(value)`` says why a wire value is not one (None: it is)."""

    type: Any
    reason: Callable[[Any], str | None]
    fields: dict[str, _Kind] | None = None  # a record's
    item: _Kind | None = None  # an array's


def _show(value: Any) -> str:
    """A short description of a bad wire value (never a huge or deeply nested repr)."""
    if value is None or type(value) in (bool, int, float):
        return repr(value)
    if type(value) in (str, bytes):
        return repr(value[:40]) + ("..." if len(value) > 40 else "")
    return {dict: "a map", list: "an array"}.get(type(value), type(value).__name__)


def _finite_reason(value: Any) -> str | None:
    if type(value) is int or (type(value) is float and math.isfinite(value)):  # not bool: type(True) is bool
        return None
    return f"expected a finite number, got {_show(value)}"


def _bounded(meta: msgspec.Meta, words: str, holds: Callable[[float], bool]) -> _Kind:
    """A finite number (an int on the wire decodes as a float) for which ``holds``, as ``words`` says."""

    def reason(value: Any) -> str | None:
        if (problem := _finite_reason(value)) is not None:
            return problem
        return None if holds(float(value)) else f"expected a number {words}, got {float(value)!r}"

    return _Kind(Annotated[float, meta], reason)


def _integer(high: int, words: str) -> _Kind:
    def reason(value: Any) -> str | None:
        return None if type(value) is int and 0 <= value <= high else f"expected {words}, got {_show(value)}"

    return _Kind(Annotated[int, msgspec.Meta(ge=0, le=high)], reason)


def _text(max_chars: int) -> _Kind:
    """A string of at most ``max_chars`` characters (msgspec counts code points, as ``len`` does)."""

    def reason(value: Any) -> str | None:
        if type(value) is not str:
            return f"expected a string, got {_show(value)}"
        return f"{len(value)} characters, at most {max_chars} allowed" if len(value) > max_chars else None

    return _Kind(Annotated[str, msgspec.Meta(max_length=max_chars)], reason)


def _one_of(options: tuple[str, ...]) -> _Kind:
    def reason(value: Any) -> str | None:
        if type(value) is str and value in options:
            return None
        return f"expected one of {', '.join(options)}, got {_show(value)}"

    return _Kind(Literal[options], reason)


def _optional(kind: _Kind) -> _Kind:
    return _Kind(kind.type | None, lambda value: None if value is None else kind.reason(value), kind.fields, kind.item)


def _array(kind: _Kind, max_len: int) -> _Kind:
    """An array of ``kind``, decoded as a tuple (ids that may not repeat are checked after decoding)."""

    def reason(value: Any) -> str | None:
        if type(value) is not list:
            return f"expected an array, got {_show(value)}"
        return f"{len(value)} entries, at most {max_len} allowed" if len(value) > max_len else None

    return _Kind(Annotated[tuple[kind.type, ...], msgspec.Meta(max_length=max_len)], reason, item=kind)


def _map_reason(value: Any, names: tuple[str, ...]) -> str | None:
    if type(value) is not dict:
        return f"expected a map, got {_show(value)}"
    for name in names:
        if name not in value:
            return f"missing field {name!r}"
    unknown = [key for key in value if key not in names]  # non-string keys too: no field has such a name
    return f"unknown field {_show(unknown[0])}" if unknown else None


def _record(public: type | str, fields: dict[str, _Kind], tag: str | None = None) -> _Kind:
    """A map holding exactly ``fields``, decoded as a Struct; ``public`` is the dataclass it becomes, or a name.

    A message (``tag`` is its ``"type"``) also holds ``"v"``, the protocol version.
    """
    if isinstance(public, type):
        assert tuple(fields) == tuple(f.name for f in dataclass_fields(public)), public
    wire_fields = [(name, kind.type) for name, kind in fields.items()]
    options: dict[str, Any] = {}
    if tag is not None:
        wire_fields.insert(0, ("v", Literal[VERSION]))
        options = {"tag_field": "type", "tag": tag}
    name = public if isinstance(public, str) else public.__name__
    # gc=False: a world frame is 36 of these, none in a cycle; keeping them from the collector is cheaper
    struct = msgspec.defstruct(f"_{name}Wire", wire_fields, forbid_unknown_fields=True, gc=False, **options)
    names = tuple(fields)
    return _Kind(struct, lambda value: _map_reason(value, names), fields)


_REAL = _Kind(Annotated[float, msgspec.Meta(ge=-_LARGEST_FLOAT, le=_LARGEST_FLOAT)], _finite_reason)
_POSITIVE = _bounded(msgspec.Meta(gt=0.0, le=_LARGEST_FLOAT), "> 0", lambda number: number > 0.0)
_NONNEGATIVE = _bounded(msgspec.Meta(ge=0.0, le=_LARGEST_FLOAT), ">= 0", lambda number: number >= 0.0)
_ID = _integer(MAX_ID, f"an integer id 0..{MAX_ID}")
_FRAME = _integer(MAX_FRAME, "an integer 0..2**63-1")
_NAME = _text(MAX_STRING_CHARS)
_BOOL = _Kind(bool, lambda value: None if type(value) is bool else f"expected true or false, got {_show(value)}")

_FIELD = _record(Field, {f.name: _POSITIVE for f in dataclass_fields(Field)})
_POINT = _record(Point, {"x_m": _REAL, "y_m": _REAL})
_BALL = _record(Ball, {"x_m": _REAL, "y_m": _REAL, "vx_mps": _REAL, "vy_mps": _REAL})
_SHAPE = _record(Shape, {"cx_m": _REAL, "cy_m": _REAL, "a_m": _NONNEGATIVE, "b_m": _NONNEGATIVE, "angle_rad": _REAL})
_POSE = {"id": _ID, "x_m": _REAL, "y_m": _REAL, "theta_rad": _REAL, "vx_mps": _REAL, "vy_mps": _REAL}
_ROBOT = _record(Robot, _POSE | {"yaw_rate_radps": _REAL})
_OPPONENT = _record(Opponent, _POSE | {"shape": _SHAPE})
_ROLE = _record("Role", {"robot_id": _ID, "role": _NAME, "target_x_m": _REAL, "target_y_m": _REAL})
_GOAL_SPEED = _bounded(msgspec.Meta(gt=0.0, le=MAX_GOAL_SPEED_MPS), f"in (0, {MAX_GOAL_SPEED_MPS:g}]",
                       lambda number: 0.0 < number <= MAX_GOAL_SPEED_MPS)  # fmt: skip
_GOAL_VALID = _bounded(msgspec.Meta(gt=0.0, le=MAX_GOAL_VALID_S), f"in (0, {MAX_GOAL_VALID_S:g}] s",
                       lambda number: 0.0 < number <= MAX_GOAL_VALID_S)  # fmt: skip
_KICK = _bounded(msgspec.Meta(gt=0.0, le=MAX_KICK_MPS), f"in (0, {MAX_KICK_MPS:g}] m/s (SSL rules)",
                 lambda number: 0.0 < number <= MAX_KICK_MPS)  # fmt: skip
_KICK_ARMED = _bounded(msgspec.Meta(ge=0.0, le=MAX_KICK_MPS), f"in [0, {MAX_KICK_MPS:g}] m/s (SSL rules)",
                       lambda number: 0.0 <= number <= MAX_KICK_MPS)  # fmt: skip
_MESSAGES: dict[str, _Kind] = {
    "world": _record(
        WorldState,
        {
            "frame": _FRAME,
            "capture_time_s": _REAL,
            "publish_time_s": _REAL,
            "team": _one_of(TEAMS),
            "field": _FIELD,
            "ball": _optional(_BALL),
            "robots": _array(_ROBOT, MAX_ROBOTS_PER_TEAM),
            "opponents": _array(_OPPONENT, MAX_ROBOTS_PER_TEAM),
            "game_state": _one_of(GAME_STATES),
            "keeper_id": _optional(_ID),
            "game_team": _optional(_one_of(GAME_TEAMS)),
            "designated_position": _optional(_POINT),
        },
        tag="world",
    ),
    "command": _record(
        RobotCommand,
        {
            "robot_id": _ID,
            "frame": _FRAME,
            "vx_mps": _REAL,
            "vy_mps": _REAL,
            "heading_rad": _REAL,
            "forward_speed_mps": _REAL,
            "yaw_rate_radps": _REAL,
            "compute_time_s": _NONNEGATIVE,
            "status": _one_of(STATUSES),
            "reason": _NAME,
            "role": _NAME,
            "target_x_m": _REAL,
            "target_y_m": _REAL,
            "publish_time_s": _REAL,
            "source_id": _FRAME,
            "seq": _FRAME,
            "kick_mps": _KICK_ARMED,
            "chip": _BOOL,
            "dribbler": _BOOL,
        },
        tag="command",
    ),
    "goal": _record(
        Goal,
        {
            "robot_id": _ID,
            "x_m": _REAL,
            "y_m": _REAL,
            "heading_rad": _optional(_REAL),
            "max_speed_mps": _optional(_GOAL_SPEED),
            "valid_s": _GOAL_VALID,
            "kick_mps": _optional(_KICK),
            "chip": _BOOL,
            "dribbler": _BOOL,
            "avoid_ball": _BOOL,
            "keeper_in_area": _BOOL,
            "publish_time_s": _REAL,
            "source_id": _FRAME,
            "seq": _FRAME,
            "keep_off_their_area": _BOOL,
        },
        tag="goal",
    ),
    "event": _record(
        Event,
        {
            "kind": _one_of(EVENT_KINDS),
            "frame": _FRAME,
            "time_s": _REAL,
            "robot_ids": _array(_ID, MAX_EVENT_ROBOTS),
            "detail": _text(MAX_DETAIL_CHARS),
        },
        tag="event",
    ),
    "assignment": _record(Assignment, {"frame": _FRAME, "roles": _array(_ROLE, MAX_ROBOTS_PER_TEAM)}, tag="assignment"),
}
_TYPE_NAMES: dict[type, str] = {WorldState: "world", RobotCommand: "command", Goal: "goal", Event: "event",
                                 Assignment: "assignment"}  # fmt: skip

# ---------------------------------------------------------------------------------------------
# Decoding: msgspec decodes a payload straight into the Structs of its message type (the "type" tag
# picks one), checking every type, bound and length on the way; then the rules msgspec cannot
# express (unique ids, a_m >= b_m), and msgspec converts the Structs to the public dataclasses.


def _require_unique(ids: list[int], where: str) -> None:
    seen: set[int] = set()
    for i, robot_id in enumerate(ids):
        if robot_id in seen:
            raise ProtocolError(f"{where}[{i}]: duplicate id {robot_id}")
        seen.add(robot_id)


def _world(wire: Any) -> WorldState:
    robots, opponents = wire.robots, wire.opponents
    if len({robot.id for robot in robots}) < len(robots):  # the set is the cheap test, the loop finds the culprit
        _require_unique([robot.id for robot in robots], "world.robots")
    for i, opponent in enumerate(opponents):
        a_m, b_m = opponent.shape.a_m, opponent.shape.b_m
        if not a_m >= b_m or a_m <= 0.0:
            raise ProtocolError(
                f"world.opponents[{i}].shape: semi-axes need a_m >= b_m and a_m > 0, got {a_m=}, {b_m=}"
            )
    if len({opponent.id for opponent in opponents}) < len(opponents):
        _require_unique([opponent.id for opponent in opponents], "world.opponents")
    if (problem := game_problem(wire.game_state, wire.game_team, wire.designated_position)) is not None:
        raise ProtocolError(problem)
    return msgspec.convert(wire, WorldState, from_attributes=True)  # in C: a Python loop costs twice as much


def game_problem(game_state: str, game_team: str | None, designated: Any) -> str | None:
    """What is wrong with a world frame's game fields taken together (each is valid alone); None: nothing."""
    if game_state in SET_PIECES and game_team is None:
        return f"world.game_team: {game_state} is a set piece, expected 'ours' or 'theirs', got None"
    if game_state in ("RUNNING", "STOP", "HALT") and game_team is not None:
        return f"world.game_team: {game_state} belongs to no team, expected None, got {game_team!r}"
    if game_state == "BALL_PLACEMENT" and designated is None:
        return "world.designated_position: BALL_PLACEMENT needs the placement position, got None"
    return None


def _command(wire: Any) -> RobotCommand:
    return msgspec.convert(wire, RobotCommand, from_attributes=True)


def _goal(wire: Any) -> Goal:
    return msgspec.convert(wire, Goal, from_attributes=True)


def _event(wire: Any) -> Event:
    return Event(wire.kind, wire.frame, wire.time_s, wire.robot_ids, wire.detail)


def _assignment(wire: Any) -> Assignment:
    if len({role.robot_id for role in wire.roles}) < len(wire.roles):
        _require_unique([role.robot_id for role in wire.roles], "assignment.roles")
    return Assignment(wire.frame, tuple((r.robot_id, r.role, r.target_x_m, r.target_y_m) for r in wire.roles))


_BUILDERS: dict[type, tuple[str, Callable[[Any], Message]]] = {
    _MESSAGES[tag].type: (tag, build)
    for tag, build in (
        ("world", _world),
        ("command", _command),
        ("goal", _goal),
        ("event", _event),
        ("assignment", _assignment),
    )
}
_DECODER = msgspec.msgpack.Decoder(Union[tuple(_BUILDERS)])  # noqa: UP007 (a union built at run time)


def _decode(payload: bytes, expected: str | None) -> Message:
    if not isinstance(payload, bytes | bytearray | memoryview):
        raise ProtocolError(f"expected a bytes payload, got {type(payload).__name__}")
    size = payload.nbytes if isinstance(payload, memoryview) else len(payload)
    if size > MAX_PAYLOAD_BYTES:
        raise ProtocolError(f"payload of {size} bytes, at most {MAX_PAYLOAD_BYTES} allowed")
    try:
        wire = _DECODER.decode(payload)
    except Exception as exc:  # msgspec's DecodeError and ValidationError, RecursionError on absurd nesting
        raise ProtocolError(_explain(payload, expected, str(exc))) from None
    tag, build = _BUILDERS[type(wire)]
    if expected is not None and tag != expected:
        raise ProtocolError(f"expected message type {expected!r}, got {tag!r}")
    return build(wire)


def decode(payload: bytes) -> Message:
    """The message in ``payload`` (any type), or :class:`ProtocolError`; never another exception."""
    return _decode(payload, None)


def decode_world(payload: bytes) -> WorldState:
    return _decode(payload, "world")  # type: ignore[return-value]


def decode_command(payload: bytes) -> RobotCommand:
    return _decode(payload, "command")  # type: ignore[return-value]


def decode_goal(payload: bytes) -> Goal:
    return _decode(payload, "goal")  # type: ignore[return-value]


def decode_event(payload: bytes) -> Event:
    return _decode(payload, "event")  # type: ignore[return-value]


def decode_assignment(payload: bytes) -> Assignment:
    return _decode(payload, "assignment")  # type: ignore[return-value]


class Senders:
    """Which agent drives each robot (its ``source_id``) and the last ``seq`` it sent.

    A command whose ``seq`` is not above its agent's last is a replay (or came out of order); one
    from another agent while the robot's agent was heard within :data:`SENDER_HOLD_S` is a second
    publisher. Either is rejected; an agent that restarts (a new ``source_id``) takes its robot
    over once the old one has been silent that long.
    """

    def __init__(self, kind: str = "command", sender: str = "agent"):
        self._last: dict[int, tuple[int, int, float]] = {}  # robot -> (source_id, seq, monotonic s)
        self._kind, self._sender = kind, sender  # for the errors: "command" from an "agent", "goal"s ...

    def admit(self, command, now_s: float) -> None:
        """Note ``command`` (or a goal: anything with ``robot_id``, ``source_id`` and ``seq``) as
        its robot's newest, or raise ProtocolError saying why it is refused."""
        robot, source, seq = command.robot_id, command.source_id, command.seq
        last = self._last.get(robot)
        if last is not None and source == last[0] and seq <= last[1]:
            raise ProtocolError(f"robot {robot}: replayed or reordered {self._kind} (seq {seq} after {last[1]})")
        if last is not None and source != last[0] and now_s - last[2] < SENDER_HOLD_S:
            second = f"a second {self._sender} (source {source:x})"
            raise ProtocolError(f"robot {robot}: {second} while {last[0]:x} drives it")
        self._last[robot] = (source, seq, now_s)


# ---------------------------------------------------------------------------------------------
# Partial decoding for watchers (``sim``'s summary): a few fields of a message, the rest skipped
# unchecked. Never for planning: an agent decodes strictly. The type and version are checked.


class WorldHead(msgspec.Struct, gc=False):
    """What a watcher reads of a world frame: its number and publication time."""

    v: int
    type: str
    frame: int
    publish_time_s: float


class CommandHead(msgspec.Struct, gc=False):
    """What a watcher reads of a command: who, which frame, its status, target and role."""

    v: int
    type: str
    robot_id: int
    frame: int
    status: str
    target_x_m: float
    target_y_m: float
    role: str


def _head_decoder(head: type, tag: str) -> Callable[[bytes], Any]:
    decoder = msgspec.msgpack.Decoder(head)

    def decode_head(payload: bytes):
        try:
            message = decoder.decode(payload)
        except Exception as exc:  # msgspec's DecodeError and ValidationError, RecursionError
            raise ProtocolError(f"{tag}: {exc}") from None
        if message.type != tag or message.v != VERSION:
            raise ProtocolError(f"expected a version {VERSION} {tag}, got {message.type!r} version {message.v!r}")
        return message

    return decode_head


decode_world_head = _head_decoder(WorldHead, "world")
decode_command_head = _head_decoder(CommandHead, "command")


# ---------------------------------------------------------------------------------------------
# Explaining a rejection (the slow path): msgspec names the place of the first fault in wire order,
# e.g. "Expected `float` >= -1.79e+308 - at `$.robots[3].x_m`"; the payload decoded without a schema
# shows the value there, and the kind of that place says what is wrong with it in our words.


def _explain(payload: bytes, expected: str | None, error: str) -> str:
    """The message of the :class:`ProtocolError` for a payload msgspec rejected with ``error``."""
    try:
        data = msgspec.msgpack.decode(payload)
    except Exception as exc:  # malformed or truncated msgpack, or nesting deeper than the interpreter's stack
        return f"truncated or invalid msgpack: {str(exc) or type(exc).__name__}"
    header = _header_problem(data, expected)
    if header is not None:
        return header
    words, at, place = error.rpartition(" - at `")
    words, place = (words, place.removeprefix("key` in `").removesuffix("`")) if at else (error, "$")
    tag = data["type"]
    kind, where = _MESSAGES[tag], tag
    node = {key: value for key, value in data.items() if key not in ("v", "type")}
    for step in _steps(place):
        if (child := _child(kind, node, step)) is None:  # a repeated key: msgspec saw a value the map does not keep
            break
        kind, node = child
        where += f".{step}" if type(step) is str else f"[{step}]"
    reason = kind.reason(node)
    return f"{where}: {reason}" if reason is not None else f"{tag}{place[1:]}: {words[:1].lower()}{words[1:]}"


def _header_problem(data: Any, expected: str | None) -> str | None:
    """What is wrong with the version and the type of a message, checked in that order; None if nothing."""
    if type(data) is not dict:
        return f"expected a message map, got {_show(data)}"
    if "v" not in data:
        return "missing field 'v' (the protocol version)"
    version = data["v"]
    if type(version) is not int or version != VERSION:
        return f"unsupported protocol version {_show(version)} (this build speaks {VERSION})"
    if "type" not in data:
        return "missing field 'type'"
    kind = data["type"]
    if type(kind) is not str or kind not in _MESSAGES:
        return f"unknown message type {_show(kind)}, known: {', '.join(_MESSAGES)}"
    if expected is not None and kind != expected:
        return f"expected message type {expected!r}, got {kind!r}"
    return None


def _steps(place: str) -> list[str | int]:
    """msgspec's ``$.robots[3].x_m`` as ``["robots", 3, "x_m"]``."""
    parts = place[1:].replace("[", ".[").split(".")[1:]
    return [int(p[1:-1]) if p[:1] == "[" and p[1:-1].isascii() and p[1:-1].isdigit() else p for p in parts]


def _child(kind: _Kind, node: Any, step: str | int) -> tuple[_Kind, Any] | None:
    """The kind and the wire value one step down, or None when the data does not go there."""
    if type(step) is str and kind.fields is not None and step in kind.fields and type(node) is dict and step in node:
        return kind.fields[step], node[step]
    if type(step) is int and kind.item is not None and type(node) is list and step < len(node):
        return kind.item, node[step]
    return None


# ---------------------------------------------------------------------------------------------
# Encoding: one map per message (a world frame goes out every vision frame), msgspec writing the
# nested dataclasses field by field, in the wire's order; then a cheap finiteness probe. Only when the
# probe fails do we decode our own payload, for the receivers' precise error.


def _world_wire(w: WorldState) -> dict[str, Any]:
    return {
        "v": VERSION,
        "type": "world",
        "frame": w.frame,
        "capture_time_s": w.capture_time_s,
        "publish_time_s": w.publish_time_s,
        "team": w.team,
        "field": w.field,
        "ball": w.ball,
        "robots": w.robots,
        "opponents": w.opponents,
        "game_state": w.game_state,
        "keeper_id": w.keeper_id,
        "game_team": w.game_team,
        "designated_position": w.designated_position,
    }


def _world_probe(w: WorldState) -> float:
    """The sum of every number of a world frame: finite if each one is (overflow is a false alarm)."""
    f, b = w.field, w.ball
    total = w.capture_time_s + w.publish_time_s + f.length_m + f.width_m + f.defense_depth_m + f.defense_width_m
    total += f.goal_width_m + f.robot_radius_m + (0.0 if b is None else b.x_m + b.y_m + b.vx_mps + b.vy_mps)
    if (p := w.designated_position) is not None:
        total += p.x_m + p.y_m
    for r in w.robots:
        total += r.x_m + r.y_m + r.theta_rad + r.vx_mps + r.vy_mps + r.yaw_rate_radps
    for o in w.opponents:
        s = o.shape
        total += o.x_m + o.y_m + o.theta_rad + o.vx_mps + o.vy_mps + s.cx_m + s.cy_m + s.a_m + s.b_m + s.angle_rad
    return total


def _command_wire(c: RobotCommand) -> dict[str, Any]:
    return {
        "v": VERSION,
        "type": "command",
        "robot_id": c.robot_id,
        "frame": c.frame,
        "vx_mps": c.vx_mps,
        "vy_mps": c.vy_mps,
        "heading_rad": c.heading_rad,
        "forward_speed_mps": c.forward_speed_mps,
        "yaw_rate_radps": c.yaw_rate_radps,
        "compute_time_s": c.compute_time_s,
        "status": c.status,
        "reason": c.reason,
        "role": c.role,
        "target_x_m": c.target_x_m,
        "target_y_m": c.target_y_m,
        "publish_time_s": c.publish_time_s,
        "source_id": c.source_id,
        "seq": c.seq,
        "kick_mps": c.kick_mps,
        "chip": c.chip,
        "dribbler": c.dribbler,
    }


def _command_probe(c: RobotCommand) -> float:
    total = c.vx_mps + c.vy_mps + c.heading_rad + c.forward_speed_mps + c.yaw_rate_radps + c.compute_time_s
    return total + c.target_x_m + c.target_y_m + c.publish_time_s + c.kick_mps


def _goal_wire(g: Goal) -> dict[str, Any]:
    return {"v": VERSION, "type": "goal", **{name: getattr(g, name) for name in _GOAL_FIELDS}}


_GOAL_FIELDS = tuple(f.name for f in dataclass_fields(Goal))


def _goal_probe(g: Goal) -> float:
    optional = sum(v for v in (g.heading_rad, g.max_speed_mps, g.kick_mps) if v is not None)
    return g.x_m + g.y_m + g.valid_s + g.publish_time_s + optional


def _event_wire(e: Event) -> dict[str, Any]:
    return {
        "v": VERSION,
        "type": "event",
        "kind": e.kind,
        "frame": e.frame,
        "time_s": e.time_s,
        "robot_ids": e.robot_ids,
        "detail": e.detail,
    }


def _assignment_wire(a: Assignment) -> dict[str, Any]:
    roles = [dict(zip(_ROLE.fields, role, strict=True)) for role in a.roles]
    return {"v": VERSION, "type": "assignment", "frame": a.frame, "roles": roles}


_ENCODERS: dict[type, tuple[Callable[[Any], dict], Callable[[Any], float]]] = {
    WorldState: (_world_wire, _world_probe),
    RobotCommand: (_command_wire, _command_probe),
    Goal: (_goal_wire, _goal_probe),
    Event: (_event_wire, lambda e: e.time_s),
    Assignment: (_assignment_wire, lambda a: sum(x + y for _, _, x, y in a.roles)),
}


def _builtin(value: Any) -> Any:
    """msgspec's hook for what it cannot write: numpy (and other) scalars become plain ints and floats."""
    if hasattr(value, "__index__"):
        return value.__index__()
    if hasattr(value, "__float__"):
        return float(value)
    raise TypeError(f"cannot serialize {type(value).__name__}")


_ENCODER = msgspec.msgpack.Encoder(enc_hook=_builtin)


def encode(message: Message) -> bytes:
    """The msgpack payload of ``message``; :class:`ProtocolError` for non-finite numbers or unencodable values."""
    coder = _ENCODERS.get(type(message))
    if coder is None:
        raise ProtocolError(f"cannot encode {type(message).__name__}: not a protocol message")
    to_wire, probe = coder
    try:
        payload = _ENCODER.encode(to_wire(message))
    except (AttributeError, TypeError, ValueError, OverflowError, msgspec.EncodeError) as exc:
        raise ProtocolError(f"cannot encode {_TYPE_NAMES[type(message)]}: {exc}") from None
    try:
        suspect = not math.isfinite(probe(message))
    except (AttributeError, TypeError, ValueError):  # a non-number where a number belongs, or no record at all
        suspect = True
    if suspect or len(payload) > MAX_PAYLOAD_BYTES:
        _decode(payload, None)  # raises the receivers' precise error (a mere sum overflow passes)
    return payload

"""The codec ``team_planner.planning.protocol`` had before msgspec, kept as the reference of the equivalence tests.

A frozen copy (not product code): the table-driven validator over ``msgpack.unpackb`` that
:func:`decode` used to be, and the dict builders over ``msgpack.packb`` behind :func:`encode`.
``tests/test_protocol.py`` checks that the product accepts exactly what this accepted, with
equal results, rejects what it rejected, and writes the same bytes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import fields, is_dataclass
from typing import Any

import msgpack

from team_planner.planning.protocol import (
    EVENT_KINDS,
    GAME_STATES,
    GAME_TEAMS,
    MAX_DETAIL_CHARS,
    MAX_EVENT_ROBOTS,
    MAX_FRAME,
    MAX_ID,
    MAX_KICK_MPS,
    MAX_PAYLOAD_BYTES,
    MAX_ROBOTS_PER_TEAM,
    MAX_STRING_CHARS,
    STATUSES,
    TEAMS,
    VERSION,
    Assignment,
    Ball,
    Event,
    Field,
    Message,
    Opponent,
    Point,
    ProtocolError,
    Robot,
    RobotCommand,
    Shape,
    WorldState,
    game_problem,
)

# ---------------------------------------------------------------------------------------------
# Decoding: one small table-driven validator. A kind turns a wire value into a field value or raises
# _Invalid; records and arrays prepend the location while it propagates (no path strings on success).

Kind = Callable[[Any], Any]


class _Invalid(Exception):
    """A rejected wire value; ``path`` grows (".x_m", "[3]", ...) on the way up to the message."""

    def __init__(self, reason: str, path: str = "") -> None:
        super().__init__(reason)
        self.reason = reason
        self.path = path


def _show(value: Any) -> str:
    """A short description of a bad wire value (never a huge or deeply nested repr)."""
    if value is None or type(value) in (bool, int, float):
        return repr(value)
    if type(value) in (str, bytes):
        return repr(value[:40]) + ("..." if len(value) > 40 else "")
    return {dict: "a map", list: "an array"}.get(type(value), type(value).__name__)


def _real(value: Any) -> float:
    if type(value) is float and math.isfinite(value):
        return value
    if type(value) is int:  # not bool: type(True) is bool
        return float(value)
    raise _Invalid(f"expected a finite number, got {_show(value)}")


def _positive(value: Any) -> float:
    if (number := _real(value)) > 0.0:
        return number
    raise _Invalid(f"expected a number > 0, got {number!r}")


def _nonnegative(value: Any) -> float:
    if (number := _real(value)) >= 0.0:
        return number
    raise _Invalid(f"expected a number >= 0, got {number!r}")


def _kick(value: Any) -> float:
    if 0.0 <= (number := _real(value)) <= MAX_KICK_MPS:
        return number
    raise _Invalid(f"expected a number in [0, {MAX_KICK_MPS:g}] m/s (SSL rules), got {number!r}")


def _bool(value: Any) -> bool:
    if type(value) is bool:
        return value
    raise _Invalid(f"expected true or false, got {_show(value)}")


def _id(value: Any) -> int:
    if type(value) is int and 0 <= value <= MAX_ID:
        return value
    raise _Invalid(f"expected an integer id 0..{MAX_ID}, got {_show(value)}")


def _frame(value: Any) -> int:
    if type(value) is int and 0 <= value <= MAX_FRAME:
        return value
    raise _Invalid(f"expected an integer 0..2**63-1, got {_show(value)}")


def _text(max_chars: int) -> Kind:
    def check(value: Any) -> str:
        if type(value) is not str:
            raise _Invalid(f"expected a string, got {_show(value)}")
        if len(value) > max_chars:
            raise _Invalid(f"{len(value)} characters, at most {max_chars} allowed")
        return value

    return check


def _one_of(options: tuple[str, ...]) -> Kind:
    def check(value: Any) -> str:
        if type(value) is str and value in options:
            return value
        raise _Invalid(f"expected one of {', '.join(options)}, got {_show(value)}")

    return check


def _optional(kind: Kind) -> Kind:
    def check(value: Any) -> Any:
        return None if value is None else kind(value)

    return check


def _array(kind: Kind, max_len: int, unique: Callable[[Any], int] | None = None) -> Kind:
    """A msgpack array of ``kind`` as a tuple; ``unique`` gives the id that may not repeat."""

    def check(value: Any) -> tuple:
        if type(value) is not list:
            raise _Invalid(f"expected an array, got {_show(value)}")
        if len(value) > max_len:
            raise _Invalid(f"{len(value)} entries, at most {max_len} allowed")
        items = []
        try:
            for item in value:
                items.append(kind(item))
        except _Invalid as exc:
            exc.path = f"[{len(items)}]{exc.path}"
            raise
        if unique is not None:
            _require_unique([unique(item) for item in items])
        return tuple(items)

    return check


def _require_unique(ids: list[int]) -> None:
    seen: set[int] = set()
    for i, robot_id in enumerate(ids):
        if robot_id in seen:
            raise _Invalid(f"duplicate id {robot_id}", f"[{i}]")
        seen.add(robot_id)


def _record(spec: tuple[tuple[str, Kind], ...], build: Callable[..., Any]) -> Kind:
    """A msgpack map holding exactly the fields of ``spec`` (in ``build``'s argument order)."""
    names = tuple(name for name, _ in spec)
    if is_dataclass(build):
        assert names == tuple(f.name for f in fields(build)), build
    name_set = frozenset(names)

    def check(value: Any) -> Any:
        if type(value) is not dict:
            raise _Invalid(f"expected a map, got {_show(value)}")
        if value.keys() != name_set:
            _reject_keys(value, names)
        values = []
        try:
            for name, kind in spec:
                values.append(kind(value[name]))
        except _Invalid as exc:
            exc.path = f".{names[len(values)]}{exc.path}"
            raise
        return build(*values)

    return check


def _reject_keys(value: dict, names: tuple[str, ...]) -> None:
    for name in names:
        if name not in value:
            raise _Invalid(f"missing field {name!r}")
    unknown = next(key for key in value if key not in names)
    raise _Invalid(f"unknown field {_show(unknown)}")


def _then(kind: Kind, rule: Callable[[Any], None]) -> Kind:
    """``kind``, then a check across its fields."""

    def check(value: Any) -> Any:
        decoded = kind(value)
        rule(decoded)
        return decoded

    return check


def _shape_rule(shape: Shape) -> None:
    if not shape.a_m >= shape.b_m or shape.a_m <= 0.0:
        raise _Invalid(f"semi-axes need a_m >= b_m and a_m > 0, got a_m={shape.a_m}, b_m={shape.b_m}")


_NAME = _text(MAX_STRING_CHARS)
_FIELD = _record(
    (
        ("length_m", _positive),
        ("width_m", _positive),
        ("defense_depth_m", _positive),
        ("defense_width_m", _positive),
        ("goal_width_m", _positive),
        ("robot_radius_m", _positive),
    ),
    Field,
)
_BALL = _record((("x_m", _real), ("y_m", _real), ("vx_mps", _real), ("vy_mps", _real)), Ball)
_SHAPE = _then(
    _record(
        (("cx_m", _real), ("cy_m", _real), ("a_m", _nonnegative), ("b_m", _nonnegative), ("angle_rad", _real)), Shape
    ),
    _shape_rule,
)
_POSE = (("id", _id), ("x_m", _real), ("y_m", _real), ("theta_rad", _real), ("vx_mps", _real), ("vy_mps", _real))
_ROBOT = _record((*_POSE, ("yaw_rate_radps", _real)), Robot)
_OPPONENT = _record((*_POSE, ("shape", _SHAPE)), Opponent)
_POINT = _record((("x_m", _real), ("y_m", _real)), Point)


def _game_rule(world: WorldState) -> None:
    problem = game_problem(world.game_state, world.game_team, world.designated_position)
    if problem is not None:
        raise ProtocolError(problem)  # a whole-frame rule: its own place in the error, not a path


_WORLD = _then(
    _record(
        (
            ("frame", _frame),
            ("capture_time_s", _real),
            ("publish_time_s", _real),
            ("team", _one_of(TEAMS)),
            ("field", _FIELD),
            ("ball", _optional(_BALL)),
            ("robots", _array(_ROBOT, MAX_ROBOTS_PER_TEAM, unique=lambda robot: robot.id)),
            ("opponents", _array(_OPPONENT, MAX_ROBOTS_PER_TEAM, unique=lambda robot: robot.id)),
            ("game_state", _one_of(GAME_STATES)),
            ("keeper_id", _optional(_id)),
            ("game_team", _optional(_one_of(GAME_TEAMS))),
            ("designated_position", _optional(_POINT)),
        ),
        WorldState,
    ),
    _game_rule,
)
_COMMAND = _record(
    (
        ("robot_id", _id),
        ("frame", _frame),
        ("vx_mps", _real),
        ("vy_mps", _real),
        ("heading_rad", _real),
        ("forward_speed_mps", _real),
        ("yaw_rate_radps", _real),
        ("compute_time_s", _nonnegative),
        ("status", _one_of(STATUSES)),
        ("reason", _NAME),
        ("role", _NAME),
        ("target_x_m", _real),
        ("target_y_m", _real),
        ("publish_time_s", _real),
        ("source_id", _frame),
        ("seq", _frame),
        ("kick_mps", _kick),
        ("chip", _bool),
        ("dribbler", _bool),
    ),
    RobotCommand,
)
_EVENT = _record(
    (
        ("kind", _one_of(EVENT_KINDS)),
        ("frame", _frame),
        ("time_s", _real),
        ("robot_ids", _array(_id, MAX_EVENT_ROBOTS)),
        ("detail", _text(MAX_DETAIL_CHARS)),
    ),
    Event,
)
_ROLE_NAMES = ("robot_id", "role", "target_x_m", "target_y_m")
_ROLE = _record((("robot_id", _id), ("role", _NAME), ("target_x_m", _real), ("target_y_m", _real)), lambda *v: v)
_ASSIGNMENT = _record(
    (("frame", _frame), ("roles", _array(_ROLE, MAX_ROBOTS_PER_TEAM, unique=lambda role: role[0]))), Assignment
)
_DECODERS: dict[str, Kind] = {"world": _WORLD, "command": _COMMAND, "event": _EVENT, "assignment": _ASSIGNMENT}
_TYPE_NAMES: dict[type, str] = {WorldState: "world", RobotCommand: "command", Event: "event", Assignment: "assignment"}


def _unpack(payload: bytes) -> Any:
    if not isinstance(payload, bytes | bytearray | memoryview):
        raise ProtocolError(f"expected a bytes payload, got {type(payload).__name__}")
    size = payload.nbytes if isinstance(payload, memoryview) else len(payload)
    if size > MAX_PAYLOAD_BYTES:
        raise ProtocolError(f"payload of {size} bytes, at most {MAX_PAYLOAD_BYTES} allowed")
    try:
        return msgpack.unpackb(
            payload,
            raw=False,
            strict_map_key=True,
            max_str_len=4 * MAX_DETAIL_CHARS,  # UTF-8 takes at most 4 bytes a character
            max_bin_len=4 * MAX_DETAIL_CHARS,  # bytes are invalid everywhere, but named as such by the validator
            max_array_len=256,
            max_map_len=64,
            max_ext_len=0,
        )
    except Exception as exc:  # msgpack: "other exceptions can be raised during unpacking"
        raise ProtocolError(f"truncated or invalid msgpack: {str(exc) or type(exc).__name__}") from None


def _decode(payload: bytes, expected: str | None) -> Message:
    data = _unpack(payload)
    if type(data) is not dict:
        raise ProtocolError(f"expected a message map, got {_show(data)}")
    if "v" not in data:
        raise ProtocolError("missing field 'v' (the protocol version)")
    version = data["v"]
    if type(version) is not int or version != VERSION:
        raise ProtocolError(f"unsupported protocol version {_show(version)} (this build speaks {VERSION})")
    if "type" not in data:
        raise ProtocolError("missing field 'type'")
    kind = data["type"]
    decoder = _DECODERS.get(kind) if type(kind) is str else None
    if decoder is None:
        raise ProtocolError(f"unknown message type {_show(kind)}, known: {', '.join(_DECODERS)}")
    if expected is not None and kind != expected:
        raise ProtocolError(f"expected message type {expected!r}, got {kind!r}")
    try:
        return decoder({key: value for key, value in data.items() if key != "v" and key != "type"})
    except _Invalid as exc:
        raise ProtocolError(f"{kind}{exc.path}: {exc.reason}") from None


def decode(payload: bytes) -> Message:
    """The message in ``payload`` (any type), or :class:`ProtocolError`; never another exception."""
    return _decode(payload, None)


def decode_world(payload: bytes) -> WorldState:
    return _decode(payload, "world")  # type: ignore[return-value]


def decode_command(payload: bytes) -> RobotCommand:
    return _decode(payload, "command")  # type: ignore[return-value]


def decode_event(payload: bytes) -> Event:
    return _decode(payload, "event")  # type: ignore[return-value]


def decode_assignment(payload: bytes) -> Assignment:
    return _decode(payload, "assignment")  # type: ignore[return-value]


# ---------------------------------------------------------------------------------------------
# Encoding: plain dicts built directly (a world frame goes out every vision frame), then a cheap
# finiteness probe; only when the probe fails do we decode our own payload, for the precise error.


def _field_wire(f: Field) -> dict[str, Any]:
    return {
        "length_m": f.length_m,
        "width_m": f.width_m,
        "defense_depth_m": f.defense_depth_m,
        "defense_width_m": f.defense_width_m,
        "goal_width_m": f.goal_width_m,
        "robot_radius_m": f.robot_radius_m,
    }


def _robot_wire(r: Robot) -> dict[str, Any]:
    return {
        "id": r.id,
        "x_m": r.x_m,
        "y_m": r.y_m,
        "theta_rad": r.theta_rad,
        "vx_mps": r.vx_mps,
        "vy_mps": r.vy_mps,
        "yaw_rate_radps": r.yaw_rate_radps,
    }


def _opponent_wire(o: Opponent) -> dict[str, Any]:
    s = o.shape
    return {
        "id": o.id,
        "x_m": o.x_m,
        "y_m": o.y_m,
        "theta_rad": o.theta_rad,
        "vx_mps": o.vx_mps,
        "vy_mps": o.vy_mps,
        "shape": {"cx_m": s.cx_m, "cy_m": s.cy_m, "a_m": s.a_m, "b_m": s.b_m, "angle_rad": s.angle_rad},
    }


def _world_wire(w: WorldState) -> dict[str, Any]:
    b = w.ball
    return {
        "v": VERSION,
        "type": "world",
        "frame": w.frame,
        "capture_time_s": w.capture_time_s,
        "publish_time_s": w.publish_time_s,
        "team": w.team,
        "field": _field_wire(w.field),
        "ball": None if b is None else {"x_m": b.x_m, "y_m": b.y_m, "vx_mps": b.vx_mps, "vy_mps": b.vy_mps},
        "robots": [_robot_wire(r) for r in w.robots],
        "opponents": [_opponent_wire(o) for o in w.opponents],
        "game_state": w.game_state,
        "keeper_id": w.keeper_id,
        "game_team": w.game_team,
        "designated_position": None if (p := w.designated_position) is None else {"x_m": p.x_m, "y_m": p.y_m},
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


def _event_wire(e: Event) -> dict[str, Any]:
    return {
        "v": VERSION,
        "type": "event",
        "kind": e.kind,
        "frame": e.frame,
        "time_s": e.time_s,
        "robot_ids": list(e.robot_ids),
        "detail": e.detail,
    }


def _assignment_wire(a: Assignment) -> dict[str, Any]:
    roles = [dict(zip(_ROLE_NAMES, role, strict=True)) for role in a.roles]
    return {"v": VERSION, "type": "assignment", "frame": a.frame, "roles": roles}


_ENCODERS: dict[type, tuple[Callable[[Any], dict], Callable[[Any], float]]] = {
    WorldState: (_world_wire, _world_probe),
    RobotCommand: (_command_wire, _command_probe),
    Event: (_event_wire, lambda e: e.time_s),
    Assignment: (_assignment_wire, lambda a: sum(x + y for _, _, x, y in a.roles)),
}


def _builtin(value: Any) -> Any:
    """msgpack's fallback: numpy (and other) scalars become plain ints and floats."""
    if hasattr(value, "__index__"):
        return value.__index__()
    if hasattr(value, "__float__"):
        return float(value)
    raise TypeError(f"cannot serialize {type(value).__name__}")


def encode(message: Message) -> bytes:
    """The msgpack payload of ``message``; :class:`ProtocolError` for non-finite numbers or unencodable values."""
    coder = _ENCODERS.get(type(message))
    if coder is None:
        raise ProtocolError(f"cannot encode {type(message).__name__}: not a protocol message")
    to_wire, probe = coder
    try:
        payload = msgpack.packb(to_wire(message), use_bin_type=True, default=_builtin)
    except (AttributeError, TypeError, ValueError, OverflowError) as exc:
        raise ProtocolError(f"cannot encode {_TYPE_NAMES[type(message)]}: {exc}") from None
    try:
        suspect = not math.isfinite(probe(message))
    except (TypeError, ValueError):  # a non-number where a number belongs
        suspect = True
    if suspect or len(payload) > MAX_PAYLOAD_BYTES:
        _decode(payload, None)  # raises the receivers' precise error (a mere sum overflow passes)
    return payload

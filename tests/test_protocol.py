"""The wire protocol: round trips, pinned bytes, strict rejection that names the field, key expressions.

The payload corpora (random bytes, mutations, truncations, arbitrary values in any field) also hold
the msgspec codec to the msgpack one it replaced (``tests/protocol_reference.py``): the same
payloads accepted, as equal messages, the same rejected, the same bytes written.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import timeit

import msgpack
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from team_planner.planning.protocol import (
    EVENT_KINDS,
    GAME_STATES,
    GAME_TEAMS,
    MAX_PAYLOAD_BYTES,
    MAX_ROBOTS_PER_TEAM,
    SET_PIECES,
    STATUSES,
    VERSION,
    Assignment,
    Ball,
    Event,
    Field,
    Goal,
    Keys,
    Opponent,
    Point,
    ProtocolError,
    Robot,
    RobotCommand,
    Shape,
    WorldState,
    decode,
    decode_assignment,
    decode_command,
    decode_event,
    decode_goal,
    decode_world,
    encode,
)
from tests import protocol_reference as reference

# --- sample messages: every float field holds a float, every optional field a value -------------


def robot(robot_id: int, x_m: float = 1.0) -> Robot:
    return Robot(robot_id, x_m, -2.0, 0.5, 0.25, -0.125, 1.5)


def opponent(robot_id: int, x_m: float = -1.0) -> Opponent:
    return Opponent(robot_id, x_m, 2.0, 3.0, 0.5, 0.0, Shape(x_m, 2.0, 0.2, 0.09, 0.3))


def world(**changes) -> WorldState:
    base = WorldState(
        frame=120,
        capture_time_s=2.0,
        publish_time_s=1765530000.5,
        team="blue",
        field=Field.division_a(),
        ball=Ball(0.5, -0.5, 1.0, 0.0),
        robots=(robot(0), robot(3, 2.0)),
        opponents=(opponent(1), opponent(3, -2.0)),
        game_state="FREE_KICK",
        keeper_id=0,
        game_team="ours",
        designated_position=Point(1.0, -2.0),
    )
    return dataclasses.replace(base, **changes)


COMMAND = RobotCommand(
    3, 42, 0.5, -0.25, 1.5, 0.75, -2.0, 0.001, "DETOUR", "blocked by opponent 5", "attacker", 1.0, -2.0, 1765530000.25,
    0x5EED, 7, 3.0, True, False,
)  # fmt: skip
EVENT = Event("contact_robot_robot", 7, 0.5, (2, 5), "blue 2 touched yellow 5")
ASSIGNMENT = Assignment(9, ((0, "keeper", -5.5, 0.0), (3, "attacker", 2.0, 1.0)))
SAMPLES = {"world": world(), "command": COMMAND, "event": EVENT, "assignment": ASSIGNMENT}
GOAL = Goal(3, 1.5, -2.0, 0.5, None, 0.5, 4.0, False, True, False, False, 1765530000.25, 0x5EED, 7, True)


def wire(message) -> dict:
    """The decoded msgpack map of a message, as a client in another language sees it."""
    return msgpack.unpackb(encode(message))


def pack(data) -> bytes:
    return msgpack.packb(data, use_bin_type=True)


def leaves(node, path: str, keys: tuple = ()):
    """(path, keys, value) of every value below a wire map, parents before children."""
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, value in items:
        if keys == () and key in ("v", "type"):
            continue
        here = f"{path}.{key}" if isinstance(node, dict) else f"{path}[{key}]"
        yield here, (*keys, key), value
        if isinstance(value, dict | list):
            yield from leaves(value, here, (*keys, key))


def replaced(data: dict, keys: tuple, value) -> dict:
    data = copy.deepcopy(data)
    node = data
    for key in keys[:-1]:
        node = node[key]
    node[keys[-1]] = value
    return data


def rejected(payload: bytes, match: str | None = None) -> str:
    with pytest.raises(ProtocolError, match=match) as info:
        decode(payload)
    return str(info.value)


# --- strategies --------------------------------------------------------------------------------

reals = st.floats(allow_nan=False, allow_infinity=False)  # includes +-1e308: the encoder's sum may overflow
positives = st.floats(min_value=0.0, exclude_min=True, allow_infinity=False)
nonnegatives = st.floats(min_value=0.0, allow_infinity=False)
ids = st.integers(0, 255)
frames = st.integers(0, 2**63 - 1)
names = st.text(max_size=64)

fields_ = st.builds(Field, positives, positives, positives, positives, positives, positives)
balls = st.builds(Ball, reals, reals, reals, reals)
shapes = st.tuples(reals, reals, positives, nonnegatives, reals).map(
    lambda t: Shape(t[0], t[1], max(t[2], t[3]), min(t[2], t[3]), t[4])
)
robots = st.builds(Robot, ids, reals, reals, reals, reals, reals, reals)
opponents = st.builds(Opponent, ids, reals, reals, reals, reals, reals, shapes)


def teams_of(items):
    return st.lists(items, max_size=MAX_ROBOTS_PER_TEAM, unique_by=lambda r: r.id).map(tuple)


def _game(state: str, team: str | None, point: Point) -> tuple:
    """A (game_state, game_team, designated_position) that the world's game rule admits."""
    if state in ("RUNNING", "STOP", "HALT"):
        team = None
    elif state in SET_PIECES and team is None:
        team = "theirs"
    return state, team, point if state == "BALL_PLACEMENT" else None


games = st.builds(
    _game, st.sampled_from(GAME_STATES), st.none() | st.sampled_from(GAME_TEAMS), st.builds(Point, reals, reals)
)


def _world_of(*values) -> WorldState:
    """A WorldState of every field but the game's, then ``(game_state, game_team, designated)``."""
    *head, keeper_id, (state, team, point) = values
    return WorldState(*head, state, keeper_id, team, point)


worlds = st.builds(
    _world_of,
    frames,
    reals,
    reals,
    st.sampled_from(("blue", "yellow")),
    fields_,
    st.none() | balls,
    teams_of(robots),
    teams_of(opponents),
    st.none() | ids,
    games,
)
commands = st.builds(
    RobotCommand, ids, frames, reals, reals, reals, reals, reals, nonnegatives,
    st.sampled_from(STATUSES), names, names, reals, reals, reals, frames, frames,
)  # fmt: skip
events = st.builds(
    Event,
    st.sampled_from(EVENT_KINDS),
    frames,
    reals,
    st.lists(ids, max_size=32).map(tuple),
    st.text(max_size=256),
)
roles = st.tuples(ids, names, reals, reals)
assignments = st.builds(
    Assignment, frames, st.lists(roles, max_size=MAX_ROBOTS_PER_TEAM, unique_by=lambda r: r[0]).map(tuple)
)
messages = worlds | commands | events | assignments

# anything msgpack can carry, for the fuzz tests
wire_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**64 - 1)
    | st.floats()
    | st.text(max_size=8)
    | st.binary(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=20,
)


# --- round trips and the format ------------------------------------------------------------------


@given(worlds)
def test_world_round_trips(message):
    assert decode_world(encode(message)) == message


@given(commands)
def test_command_round_trips(message):
    assert decode_command(encode(message)) == message


@given(events)
def test_event_round_trips(message):
    assert decode_event(encode(message)) == message


@given(assignments)
def test_assignment_round_trips(message):
    assert decode_assignment(encode(message)) == message


@given(messages)
def test_decode_dispatches_on_type(message):
    decoded = decode(encode(message))
    assert type(decoded) is type(message) and decoded == message


@given(messages)
def test_the_codec_writes_and_reads_what_the_msgpack_one_did(message):
    assert encode(message) == reference.encode(message)
    assert decode(reference.encode(message)) == reference.decode(encode(message)) == message


def encoded(encoder, message) -> bytes | str:
    """The payload, or the error (what msgpack and msgspec say after "cannot encode world:" differs)."""
    try:
        return encoder(message)
    except ProtocolError as exc:
        return str(exc).split(":")[0] if str(exc).startswith("cannot encode") else str(exc)


@pytest.mark.parametrize(
    "message",
    [
        *(world(frame=frame) for frame in (0, 127, 128, 255, 256, 65535, 65536, 2**32 - 1, 2**32, 2**63 - 1, 2**64)),
        *(world(keeper_id=keeper_id) for keeper_id in (-1, -32, -33, -128, -129, -32768, -32769, -(2**31) - 1)),
        *(dataclasses.replace(COMMAND, reason="r" * n) for n in (31, 32, 255, 256, 65535, 65536)),
        dataclasses.replace(EVENT, detail="é🤖" * 100, robot_ids=tuple(range(16))),
        dataclasses.replace(COMMAND, robot_id=np.uint8(3), frame=np.int64(9), vx_mps=np.float32(0.1), vy_mps=-0.0),
        world(robots=tuple(robot(i) for i in range(16)), opponents=tuple(opponent(i) for i in range(15))),
        Assignment(2**40, tuple((i, "s" * i, -1e300, 5e-324) for i in range(16))),
        world(robots=(robot(0), dataclasses.replace(robot(1), vx_mps=math.nan))),
        dataclasses.replace(COMMAND, vx_mps="fast"),
        dataclasses.replace(COMMAND, vx_mps=object()),
    ],
    ids=lambda message: type(message).__name__,
)
def test_edge_encodings_are_the_msgpack_codec_bytes_and_errors(message):
    assert encoded(encode, message) == encoded(reference.encode, message)


def test_messages_are_string_keyed_maps_with_version_and_type():
    for kind, message in SAMPLES.items():
        data = wire(message)
        assert data["v"] == VERSION and data["type"] == kind
        assert all(isinstance(key, str) for key in data)
        assert set(data) - {"v", "type"} == {f.name for f in dataclasses.fields(message)}
    assert wire(world())["robots"][1] == {
        "id": 3, "x_m": 2.0, "y_m": -2.0, "theta_rad": 0.5, "vx_mps": 0.25, "vy_mps": -0.125, "yaw_rate_radps": 1.5
    }  # fmt: skip
    assert wire(ASSIGNMENT)["roles"][0] == {"robot_id": 0, "role": "keeper", "target_x_m": -5.5, "target_y_m": 0.0}


def test_golden_bytes_pin_the_format():
    """Changing these bytes breaks every client: bump VERSION and update docs/protocol.md."""
    assert encode(EVENT).hex() == (
        "87a17604a474797065a56576656e74a46b696e64b3636f6e746163745f726f626f745f726f626f74a56672616d6507a674696d655f73"
        "cb3fe0000000000000a9726f626f745f696473920205a664657461696cb7626c7565203220746f75636865642079656c6c6f772035"
    )
    assert encode(COMMAND).hex() == (
        "de0015a17604a474797065a7636f6d6d616e64a8726f626f745f696403a56672616d652aa676785f6d7073cb3fe0000000000000a67679"
        "5f6d7073cbbfd0000000000000ab68656164696e675f726164cb3ff8000000000000b1666f72776172645f73706565645f6d7073cb3fe8"
        "000000000000ae7961775f726174655f7261647073cbc000000000000000ae636f6d707574655f74696d655f73cb3f50624dd2f1a9fca6"
        "737461747573a64445544f5552a6726561736f6eb5626c6f636b6564206279206f70706f6e656e742035a4726f6c65a861747461636b65"
        "72aa7461726765745f785f6dcb3ff0000000000000aa7461726765745f795f6dcbc000000000000000ae7075626c6973685f74696d655f"
        "73cb41da4ef664100000a9736f757263655f6964cd5eeda373657107a86b69636b5f6d7073cb4008000000000000a463686970c3a86472"
        "6962626c6572c2"
    )


def test_messages_are_frozen_and_slotted():
    for message in [*SAMPLES.values(), Field.division_a(), robot(1), opponent(1)]:
        assert not hasattr(message, "__dict__")
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(message, dataclasses.fields(message)[0].name, 1)


def test_division_a_field():
    assert Field.division_a() == Field(12.0, 9.0, 1.8, 3.6, 1.8, 0.09)


def test_ints_are_accepted_for_floats_and_become_floats():
    data = wire(world())
    data["robots"][0]["x_m"] = 2
    decoded = decode_world(pack(data))
    assert decoded.robots[0].x_m == 2.0 and type(decoded.robots[0].x_m) is float


def test_none_ball_and_keeper_and_empty_teams_decode():
    message = world(ball=None, keeper_id=None, robots=(), opponents=())
    assert decode_world(encode(message)) == message


def test_numpy_scalars_encode_as_plain_numbers():
    message = dataclasses.replace(
        COMMAND, robot_id=np.int64(3), vx_mps=np.float32(0.5), vy_mps=np.float64(-0.25), frame=np.uint32(42)
    )
    assert decode_command(encode(message)) == COMMAND


def test_huge_finite_numbers_are_not_mistaken_for_infinite():
    message = world(robots=tuple(robot(i, 1e308) for i in range(3)))
    assert decode_world(encode(message)) == message


def test_encoding_a_full_world_is_lean():
    message = world(robots=tuple(robot(i) for i in range(11)), opponents=tuple(opponent(i) for i in range(11)))
    best_s = min(timeit.repeat(lambda: encode(message), number=20, repeat=20)) / 20
    assert best_s < 500e-6  # target: well under 100 us; this bound only catches an accidental slow path


def test_decoding_a_full_world_is_lean():
    payload = encode(world(robots=tuple(robot(i) for i in range(11)), opponents=tuple(opponent(i) for i in range(11))))
    best_s = min(timeit.repeat(lambda: decode_world(payload), number=20, repeat=20)) / 20
    assert best_s < 100e-6  # target: under 30 us (the msgpack validator took over 100); catches a slow path


# --- rejection: bytes ----------------------------------------------------------------------------


def verdict(decoder, payload: bytes) -> tuple[bool, object]:
    """(True, message) or (False, the ProtocolError's text)."""
    try:
        return True, decoder(payload)
    except ProtocolError as exc:
        return False, str(exc)


def decodes_or_rejects(payload: bytes) -> None:
    """The decoder's contract on arbitrary input: a valid message (that re-encodes) or ProtocolError.

    And the reference decoder's verdict: accepted by both as equal messages, or rejected by both.
    """
    (accepted, message), (accepted_before, message_before) = (
        verdict(decode, payload),
        verdict(reference.decode, payload),
    )
    assert accepted == accepted_before, (payload, message, message_before)
    if accepted:
        assert type(message) is type(message_before) and message == message_before
        assert decode(encode(message)) == message


def test_random_bytes_are_rejected_cleanly():
    rng = np.random.default_rng(7)
    for _ in range(2000):
        decodes_or_rejects(rng.integers(0, 256, size=rng.integers(0, 300), dtype=np.uint8).tobytes())


def test_random_byte_mutations_of_valid_payloads_are_rejected_cleanly():
    rng = np.random.default_rng(7)
    payloads = [encode(message) for message in SAMPLES.values()]
    for _ in range(3000):
        payload = bytearray(payloads[rng.integers(len(payloads))])
        for _ in range(rng.integers(1, 4)):
            payload[rng.integers(len(payload))] = rng.integers(256)
        decodes_or_rejects(bytes(payload))


@pytest.mark.parametrize("kind", SAMPLES)
def test_every_truncation_is_rejected(kind):
    payload = encode(SAMPLES[kind])
    for end in range(len(payload)):
        rejected(payload[:end], "truncated or invalid msgpack")
        decodes_or_rejects(payload[:end])
    rejected(payload + b"\x00", "truncated or invalid msgpack")  # extra data


@given(wire_values)
def test_arbitrary_msgpack_values_are_rejected_cleanly(value):
    decodes_or_rejects(pack(value))
    decodes_or_rejects(pack({"v": VERSION, "type": "world", "frame": value}))


@given(st.sampled_from(sorted(SAMPLES)), st.data(), wire_values)
def test_arbitrary_values_in_any_field_are_rejected_cleanly(kind, data, value):
    base = wire(SAMPLES[kind])
    _, keys, _ = data.draw(st.sampled_from(list(leaves(base, kind))))
    decodes_or_rejects(pack(replaced(base, keys, value)))


def test_deeply_nested_data_is_rejected():
    rejected(b"\x91" * 60_000, "truncated or invalid msgpack")
    nested: list = []
    for _ in range(500):
        nested = [nested]
    rejected(
        pack({"v": VERSION, "type": "world", "robots": nested}), r"^world.robots\[0\]: expected a map, got an array$"
    )
    rejected(pack(wire(world()) | {"colour": nested}), "^world: unknown field 'colour'$")
    deeper = b"\x83\xa1v\x01\xa4type\xa5world\xa6robots" + b"\x91" * 60_000 + b"\x90"
    rejected(deeper, "^truncated or invalid msgpack: maximum recursion depth exceeded")


def test_oversized_payload_is_rejected_before_unpacking():
    rejected(b"\x00" * (MAX_PAYLOAD_BYTES + 1), f"payload of {MAX_PAYLOAD_BYTES + 1} bytes, at most")


def test_non_bytes_payload_is_rejected():
    with pytest.raises(ProtocolError, match="expected a bytes payload, got str"):
        decode("hello")  # type: ignore[arg-type]
    assert decode(bytearray(encode(EVENT))) == decode(memoryview(encode(EVENT))) == EVENT


def test_a_repeated_key_needs_every_value_valid_and_the_last_one_counts():
    pairs = list(wire(EVENT).items())
    assert decode_event(msgpack.Packer().pack_map_pairs([*pairs, ("time_s", 1.5)])).time_s == 1.5
    # the msgpack decoder only saw the last value, so it took this one: the one payload the two disagree on
    rejected(msgpack.Packer().pack_map_pairs([("time_s", math.nan), *pairs]), r"^event.time_s: ")
    rejected(msgpack.Packer().pack_map_pairs([("v", 7), *pairs]), r"^event.v: ")


def test_top_level_must_be_a_map_with_string_keys():
    rejected(pack([1, 2]), "expected a message map, got an array")
    rejected(pack({1: 2}), "^missing field 'v'")  # a key that is not a string is no field's name
    rejected(pack(wire(EVENT) | {1: 2}), "^event: unknown field 1$")
    rejected(pack(replaced(wire(world()), ("field", 2.5), 1.0)), "^world.field: unknown field 2.5$")
    rejected(pack({"v": VERSION, "type": "event", b"kind": "left_field"}), "event: missing field 'kind'")


# --- rejection: header ---------------------------------------------------------------------------


@pytest.mark.parametrize("version", [7, 0, -1, "1", 1.0, True, None, 2**64 - 1])
def test_other_versions_are_rejected(version):
    data = wire(EVENT) | {"v": version}
    message = rejected(pack(data), "unsupported protocol version")
    assert message.endswith(f"(this build speaks {VERSION})")


def test_version_message_is_exact():
    assert rejected(pack(wire(EVENT) | {"v": 2}), "version") == "unsupported protocol version 2 (this build speaks 4)"


def test_missing_version_and_type_are_rejected():
    data = wire(EVENT)
    rejected(pack({k: v for k, v in data.items() if k != "v"}), "missing field 'v'")
    rejected(pack({k: v for k, v in data.items() if k != "type"}), "missing field 'type'")


@pytest.mark.parametrize("kind", ["nonsense", "World", "", b"world", 3, None, ["world"]])
def test_unknown_types_are_rejected(kind):
    rejected(pack(wire(EVENT) | {"type": kind}), "unknown message type")


def test_typed_decoders_insist_on_their_type():
    payload = encode(world())
    assert decode_world(payload) == world()
    with pytest.raises(ProtocolError, match=r"^expected message type 'command', got 'world'$"):
        decode_command(payload)
    for typed in (decode_event, decode_assignment):
        with pytest.raises(ProtocolError, match="got 'world'"):
            typed(payload)
    with pytest.raises(ProtocolError, match="expected message type 'world', got 'event'"):
        decode_world(encode(EVENT))


# --- rejection: fields, systematically over every field of every message --------------------------

ALWAYS_BAD = [math.nan, math.inf, -math.inf, True, False, b"x"]
BAD_BY_TYPE = {
    float: ["1.0", None, [], {}],
    int: [1.5, 3.0, -1, "3", None, 2**64 - 1],
    str: [5, 1.0, None, [], "x" * 257],
    dict: [[], "x", 1.0, {}],
    list: [{}, "x", 1.0, [None]],
}
BOOL_BAD = [math.nan, 0, 1, "true", None, b"x", [], {}]  # a flag: true or false, nothing else
NULLABLE = ("world.ball", "world.keeper_id", "world.designated_position")


def field_cases():
    for kind, message in SAMPLES.items():
        for path, keys, value in leaves(wire(message), kind):
            bads = BOOL_BAD if type(value) is bool else ALWAYS_BAD + BAD_BY_TYPE[type(value)]
            for bad in bads:
                if bad is None and path in NULLABLE:
                    continue
                yield pytest.param(kind, keys, bad, path, id=f"{path}={bad!r:.20}")


@pytest.mark.parametrize(("kind", "keys", "bad", "path"), list(field_cases()))
def test_bad_value_in_any_field_is_rejected_and_located(kind, keys, bad, path):
    payload = pack(replaced(wire(SAMPLES[kind]), keys, bad))
    message = rejected(payload)
    assert message.startswith(path), message
    assert message == verdict(reference.decode, payload)[1]  # word for word: one fault, one way to name it


def test_rejection_messages_read_well():
    data = wire(world())
    cases = {
        ("robots", 0, "x_m"): (math.nan, "world.robots[0].x_m: expected a finite number, got nan"),
        ("robots", 1, "id"): (2.0, "world.robots[1].id: expected an integer id 0..255, got 2.0"),
        ("opponents", 0, "vy_mps"): (True, "world.opponents[0].vy_mps: expected a finite number, got True"),
        ("team",): (b"blue", "world.team: expected one of blue, yellow, got b'blue'"),
        ("field",): ([1.0], "world.field: expected a map, got an array"),
        ("field", "width_m"): (0.0, "world.field.width_m: expected a number > 0, got 0.0"),
        ("game_state",): ("PLAY", f"world.game_state: expected one of {', '.join(GAME_STATES)}, got 'PLAY'"),
        ("frame",): (-1, "world.frame: expected an integer 0..2**63-1, got -1"),
    }
    for keys, (bad, expected) in cases.items():
        assert rejected(pack(replaced(data, keys, bad))) == expected


@pytest.mark.parametrize("kind", SAMPLES)
def test_missing_and_unknown_fields_are_rejected(kind):
    base = wire(SAMPLES[kind])
    maps = [(kind, ())] + [(path, keys) for path, keys, value in leaves(base, kind) if isinstance(value, dict)]
    for path, keys in maps:
        node = base
        for key in keys:
            node = node[key]
        for name in [k for k in node if k not in ("v", "type")]:
            smaller = {k: v for k, v in node.items() if k != name}
            data = replaced(base, keys, smaller) if keys else smaller
            assert rejected(pack(data), "missing") == f"{path}: missing field {name!r}"
        bigger = node | {"colour": "red"}
        data = replaced(base, keys, bigger) if keys else bigger
        assert rejected(pack(data), "unknown") == f"{path}: unknown field 'colour'"


def test_too_many_robots_are_rejected():
    data = wire(world())
    data["robots"] = [dict(data["robots"][0], id=i) for i in range(40)]
    assert rejected(pack(data), "entries") == "world.robots: 40 entries, at most 16 allowed"
    data["robots"] = data["robots"][:16]
    assert len(decode_world(pack(data)).robots) == 16
    opponents = wire(world(opponents=tuple(opponent(i) for i in range(17))))
    rejected(pack(opponents), r"world.opponents: 17 entries, at most 16")


def test_duplicate_ids_are_rejected():
    rejected(encode(world(robots=(robot(3), robot(4), robot(3)))), r"^world.robots\[2\]: duplicate id 3$")
    rejected(encode(world(opponents=(opponent(1), opponent(1)))), r"world.opponents\[1\]: duplicate id 1")
    roles = ((3, "a", 0.0, 0.0), (3, "b", 1.0, 1.0))
    rejected(encode(Assignment(1, roles)), r"assignment.roles\[1\]: duplicate id 3")
    same_id_both_teams = world(robots=(robot(3),), opponents=(opponent(3),))
    assert decode_world(encode(same_id_both_teams)) == same_id_both_teams
    assert decode_event(encode(dataclasses.replace(EVENT, robot_ids=(3, 3)))).robot_ids == (3, 3)


@pytest.mark.parametrize(
    ("message", "match"),
    [
        (world(game_state="PLAYING"), "world.game_state: expected one of"),
        (world(team="red"), "world.team: expected one of blue, yellow"),
        (dataclasses.replace(COMMAND, status="FINE"), "command.status: expected one of OK, STOPPED"),
        (dataclasses.replace(EVENT, kind="penalty"), "event.kind: expected one of contact_robot_robot"),
        (dataclasses.replace(COMMAND, compute_time_s=-1e-6), "command.compute_time_s: expected a number >= 0"),
        (dataclasses.replace(COMMAND, robot_id=256), "command.robot_id: expected an integer id 0..255, got 256"),
        (dataclasses.replace(COMMAND, role="r" * 65), "command.role: 65 characters, at most 64"),
        (dataclasses.replace(EVENT, detail="d" * 257), "event.detail: 257 characters, at most 256"),
        (dataclasses.replace(EVENT, robot_ids=tuple(range(33))), "event.robot_ids: 33 entries, at most 32"),
        (world(keeper_id=-1), "world.keeper_id: expected an integer id"),
        (world(field=Field(12.0, 9.0, 1.8, 3.6, 1.8, -0.09)), "world.field.robot_radius_m: expected a number > 0"),
    ],
)
def test_invalid_values_are_rejected(message, match):
    rejected(encode(message), f"^{match}")


@pytest.mark.parametrize(
    ("a_m", "b_m", "ok"), [(0.2, 0.1, True), (0.1, 0.1, True), (0.2, 0.0, True), (0.1, 0.2, False), (0.0, 0.0, False)]
)
def test_shape_needs_a_at_least_b_and_a_positive(a_m, b_m, ok):
    message = world(opponents=(Opponent(1, 0.0, 0.0, 0.0, 0.0, 0.0, Shape(0.0, 0.0, a_m, b_m, 0.0)),))
    if ok:
        assert decode_world(encode(message)) == message
    else:
        rejected(encode(message), r"^world.opponents\[0\].shape: semi-axes need a_m >= b_m and a_m > 0")
    rejected(pack(replaced(wire(message), ("opponents", 0, "shape", "b_m"), -0.1)), "b_m: expected a number >= 0")


def test_max_length_strings_and_lists_are_accepted():
    command = dataclasses.replace(COMMAND, reason="é" * 64, role="🤖" * 64)
    assert decode_command(encode(command)) == command
    event = dataclasses.replace(EVENT, robot_ids=tuple(range(32)), detail="🤖" * 256)
    assert decode_event(encode(event)) == event


# --- encode refuses garbage ----------------------------------------------------------------------


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_encode_refuses_non_finite_numbers(bad):
    with pytest.raises(ProtocolError, match=r"^world.robots\[1\].vx_mps: expected a finite number"):
        encode(world(robots=(robot(0), dataclasses.replace(robot(1), vx_mps=bad))))
    with pytest.raises(ProtocolError, match=r"^world.opponents\[0\].shape.angle_rad: expected a finite"):
        encode(world(opponents=(dataclasses.replace(opponent(1), shape=Shape(0.0, 0.0, 0.1, 0.1, bad)),)))
    with pytest.raises(ProtocolError, match=r"^world.ball.y_m"):
        encode(world(ball=Ball(0.0, bad, 0.0, 0.0)))
    with pytest.raises(ProtocolError, match=r"^command.target_y_m"):
        encode(dataclasses.replace(COMMAND, target_y_m=bad))
    with pytest.raises(ProtocolError, match=r"^event.time_s"):
        encode(dataclasses.replace(EVENT, time_s=bad))
    with pytest.raises(ProtocolError, match=r"^assignment.roles\[0\].target_x_m"):
        encode(Assignment(1, ((1, "keeper", bad, 0.0),)))


def test_encode_refuses_what_cannot_be_encoded():
    with pytest.raises(ProtocolError, match=r"^command.vx_mps: expected a finite number, got 'fast'"):
        encode(dataclasses.replace(COMMAND, vx_mps="fast"))
    with pytest.raises(ProtocolError, match="cannot encode command"):
        encode(dataclasses.replace(COMMAND, vx_mps=object()))
    with pytest.raises(ProtocolError, match="cannot encode world"):
        encode(world(frame=2**70))
    with pytest.raises(ProtocolError, match="cannot encode assignment"):
        encode(Assignment(1, ((1, "keeper", 0.0),)))  # type: ignore[arg-type]
    with pytest.raises(ProtocolError, match="cannot encode dict: not a protocol message"):
        encode({"v": 1})  # type: ignore[arg-type]
    with pytest.raises(ProtocolError, match=r"payload of .* bytes, at most 65536"):
        encode(dataclasses.replace(EVENT, detail="x" * 70000))


# --- key expressions -----------------------------------------------------------------------------


def test_default_keys():
    keys = Keys()
    assert keys.world == "rc/blue/world"
    assert keys.command(3) == "rc/blue/robot/3/cmd"
    assert keys.command(np.int64(11)) == "rc/blue/robot/11/cmd"
    assert keys.commands == "rc/blue/robot/*/cmd"
    assert keys.events == "rc/blue/events"
    assert keys.assignment == "rc/blue/assignment"
    assert keys.alive("agent", "robot-3") == "rc/blue/alive/agent/robot-3"
    assert keys.alive("world-model", "sim_1") == "rc/blue/alive/world-model/sim_1"
    assert keys.alive_all == "rc/blue/alive/**"


def test_keys_of_another_prefix_and_team():
    keys = Keys(prefix="lab/field-2/test_1", team="yellow")
    assert keys.world == "lab/field-2/test_1/yellow/world"
    assert keys.command(0) == "lab/field-2/test_1/yellow/robot/0/cmd"
    assert keys.robot_id_from_command_key(keys.command(255)) == 255


@pytest.mark.parametrize("prefix", ["", "rc/", "/rc", "rc//x", "rc/*", "**", "rc/$*", "r c", "rc?", "rc#1", "ß", 3])
def test_invalid_prefix_is_rejected(prefix):
    with pytest.raises(ProtocolError, match="key prefix"):
        Keys(prefix=prefix)


@pytest.mark.parametrize("team", ["red", "Blue", "", "*", None])
def test_invalid_team_is_rejected(team):
    with pytest.raises(ProtocolError, match="team must be one of blue, yellow"):
        Keys(team=team)


@pytest.mark.parametrize("robot_id", [-1, 256, 1.0, True, "3", None])
def test_invalid_command_robot_id_is_rejected(robot_id):
    with pytest.raises(ProtocolError, match="robot_id"):
        Keys().command(robot_id)


@pytest.mark.parametrize(("kind", "name"), [("agent", ""), ("", "x"), ("a/b", "x"), ("agent", "*"), ("agent", "**")])
def test_invalid_liveliness_parts_are_rejected(kind, name):
    with pytest.raises(ProtocolError, match="liveliness"):
        Keys().alive(kind, name)


def test_robot_id_from_command_key():
    keys = Keys()
    assert [keys.robot_id_from_command_key(keys.command(i)) for i in (0, 7, 15, 255)] == [0, 7, 15, 255]


@pytest.mark.parametrize(
    "key",
    [
        "rc/blue/robot/x/cmd",
        "rc/blue/robot//cmd",
        "rc/blue/robot/*/cmd",
        "rc/blue/robot/03/cmd",
        "rc/blue/robot/-1/cmd",
        "rc/blue/robot/+1/cmd",
        "rc/blue/robot/³/cmd",
        "rc/blue/robot/3/cmd/x",
        "rc/blue/robot/3",
        "rc/blue/robot/1/2/cmd",
        "rc/yellow/robot/3/cmd",
        "xrc/blue/robot/3/cmd",
        "rc/blue/world",
        "rc/blue/robot/" + "9" * 5000 + "/cmd",
    ],
)
def test_robot_id_from_command_key_rejects_other_keys(key):
    with pytest.raises(ProtocolError, match="not a command key of rc/blue"):
        Keys().robot_id_from_command_key(key)


def test_robot_id_from_command_key_rejects_out_of_range_ids():
    with pytest.raises(ProtocolError, match="out of range"):
        Keys().robot_id_from_command_key("rc/blue/robot/256/cmd")


def test_watcher_heads_read_a_few_fields_and_reject_what_is_not_that_message():
    """decode_world_head / decode_command_head (sim's watcher): the fields shown, type and version
    checked, garbage rejected with a ProtocolError."""
    from team_planner.planning.protocol import decode_command_head, decode_world_head
    from team_planner.team.local import run_team

    _, log = run_team(2, 1, 0, 60.0, 0.1)
    world, commands = log[-1]
    command = commands[0]
    head = decode_world_head(encode(world))
    assert (head.frame, head.publish_time_s) == (world.frame, world.publish_time_s)
    c = decode_command_head(encode(command))
    assert (c.robot_id, c.frame, c.status, c.target_x_m) == (0, command.frame, command.status, command.target_x_m)
    with pytest.raises(ProtocolError, match="expected a version 4 world, got 'command'"):
        decode_world_head(encode(command))
    with pytest.raises(ProtocolError, match="robot_id"):
        decode_command_head(encode(world))
    for garbage in (b"", b"\xc1", b"\x93\x01\x02\x03", bytes(range(40))):
        for decoder in (decode_world_head, decode_command_head):
            with pytest.raises(ProtocolError):
                decoder(garbage)


def test_game_fields_are_checked_together_and_name_what_is_missing():
    """A set piece says whose it is; HALT, STOP and RUNNING belong to no team; a ball placement says where."""
    for state in SET_PIECES:
        assert decode_world(encode(world(game_state=state, game_team="theirs"))).game_team == "theirs"
    cases = {
        ("KICKOFF", None, None): "world.game_team: KICKOFF is a set piece, expected 'ours' or 'theirs', got None",
        ("STOP", "ours", None): "world.game_team: STOP belongs to no team, expected None, got 'ours'",
        ("BALL_PLACEMENT", "ours", None): "world.designated_position: BALL_PLACEMENT needs the placement position",
    }
    for (state, team, point), expected in cases.items():
        payload = pack(wire(world()) | {"game_state": state, "game_team": team, "designated_position": point})
        assert rejected(payload).startswith(expected)
        assert verdict(reference.decode, payload)[1] == rejected(payload)
    timeout = world(game_state="TIMEOUT", game_team=None, designated_position=None)
    assert decode_world(encode(timeout)) == timeout  # a timeout may be named for a team or not


def test_the_documented_world_frame_decodes():
    """docs/protocol.md's example is a valid message of this version (a client author starts there)."""
    import ast
    from pathlib import Path

    text = (Path(__file__).parent.parent / "docs" / "protocol.md").read_text()
    block = text.split("```python\n", 1)[1].split("```", 1)[0]
    example = ast.literal_eval(block[block.index("{") :])
    world_state = decode_world(pack(example))
    assert f"{len(encode(world_state))} bytes of msgpack" in text
    assert world_state.game_state == "BALL_PLACEMENT" and world_state.designated_position == Point(1.0, -2.0)


# --- goal (version 4) --------------------------------------------------------------------------


def test_a_goal_round_trips_and_its_bytes_are_pinned():
    assert decode_goal(encode(GOAL)) == GOAL
    assert set(wire(GOAL)) - {"v", "type"} == {f.name for f in dataclasses.fields(Goal)}
    assert wire(GOAL)["max_speed_mps"] is None and wire(GOAL)["dribbler"] is True
    assert wire(GOAL)["keep_off_their_area"] is True
    assert encode(GOAL).hex() == (
        "de0011a17604a474797065a4676f616ca8726f626f745f696403a3785f6dcb3ff8000000000000a3795f6dcbc000000000000000ab6865"
        "6164696e675f726164cb3fe0000000000000ad6d61785f73706565645f6d7073c0a776616c69645f73cb3fe0000000000000a86b69636b"
        "5f6d7073cb4010000000000000a463686970c2a864726962626c6572c3aa61766f69645f62616c6cc2ae6b65657065725f696e5f617265"
        "61c2ae7075626c6973685f74696d655f73cb41da4ef664100000a9736f757263655f6964cd5eeda373657107b36b6565705f6f66665f74"
        "686569725f61726561c3"
    )


@pytest.mark.parametrize(
    ("field", "value", "words"),
    [
        ("kick_mps", 7.0, "goal.kick_mps: expected a number in (0, 6.5] m/s (SSL rules), got 7.0"),
        ("kick_mps", 0.0, "goal.kick_mps: expected a number in (0, 6.5] m/s (SSL rules), got 0.0"),
        ("valid_s", 0.0, "goal.valid_s: expected a number in (0, 60] s, got 0.0"),
        ("valid_s", float("nan"), "goal.valid_s: expected a finite number, got nan"),
        ("max_speed_mps", -1.0, "goal.max_speed_mps: expected a number in (0, 6], got -1.0"),
        ("heading_rad", float("inf"), "goal.heading_rad: expected a finite number, got inf"),
        ("chip", 1, "goal.chip: expected true or false, got 1"),
        ("x_m", None, "goal.x_m: expected a finite number, got None"),
        ("robot_id", 300, "goal.robot_id: expected an integer id 0..255, got 300"),
    ],
)
def test_a_bad_goal_is_rejected_naming_its_field(field, value, words):
    assert rejected(pack(wire(GOAL) | {field: value})) == words


def test_goal_keys():
    keys = Keys("rc", "yellow")
    assert keys.goal(3) == "rc/yellow/robot/3/goal" and keys.goals == "rc/yellow/robot/*/goal"
    with pytest.raises(ProtocolError):
        keys.goal(256)

"""The world-model process over real Zenoh: frames at the configured rate, commands, bad input, echo."""

from __future__ import annotations

import itertools
import json
import os
import signal
import time

import msgpack
import numpy as np
import pytest
import zenoh

from team_planner.planning.protocol import (
    SENDER_HOLD_S,
    Field,
    Keys,
    ProtocolError,
    RobotCommand,
    Senders,
    decode_event,
    decode_world,
    encode,
)
from team_planner.world_model import process as world_process
from team_planner.world_model.frames import world_state
from team_planner.world_model.scenarios import make_sim
from tests.zenoh_fixtures import collect, peer

KEYS = Keys()


SEQ = itertools.count(1)  # one sender's commands, in order


def command(robot_id: int, frame: int, forward_mps: float, yaw_radps: float = 0.0, source_id: int = 1) -> bytes:
    return encode(RobotCommand(robot_id, frame, forward_mps, 0.0, 0.0, forward_mps, yaw_radps, 0.001, "OK", "", "",
                               0, 0, 0, source_id, next(SEQ)))  # fmt: skip


def test_world_state_of_the_simulator_round_trips():
    sim = make_sim("crossing", robots=11, opponents=11, seed=4)
    for _ in range(30):
        sim.step(1 / 60)
    frame = world_state(sim, 30, "blue", 1.5e9, horizon_s=0.5)
    back = decode_world(encode(frame))
    assert back == frame
    assert len(back.robots) == 11 and len(back.opponents) == 11 and back.keeper_id == 0
    moving = [o for o in back.opponents if np.hypot(o.vx_mps, o.vy_mps) > 0.3]
    assert moving, "the crossing scenario's opponents move"
    for o in moving:  # stretched along the velocity, longer than a still robot's circle
        assert o.shape.a_m > o.shape.b_m >= sim.params.robot_radius_m - 1e-12


def test_frames_arrive_at_the_rate_and_survive_a_new_subscriber(processes):
    world = processes.start("world-model", "--rate", "60", "--duration", "60")
    with peer(processes.endpoint) as session:
        alive = session.liveliness().declare_subscriber(KEYS.alive_all, history=True)
        subscriber = session.declare_subscriber(KEYS.world, zenoh.handlers.FifoChannel(1024))
        first = [decode_world(s.payload.to_bytes()) for s in collect(subscriber, 90, 30)]
        tokens = [str(s.key_expr) for s in collect(alive, 1, 5)]
    assert len(first) == 90
    frames = [w.frame for w in first]
    assert frames == list(range(frames[0], frames[0] + 90)), "consecutive frames"
    rate = 89 / (first[-1].publish_time_s - first[0].publish_time_s)
    assert 50 < rate < 70, f"published at {rate:.1f} Hz, configured 60"
    assert np.allclose(np.diff([w.capture_time_s for w in first]), 1 / 60)
    assert tokens == [KEYS.alive("world-model", "sim")]
    with peer(processes.endpoint) as session:  # the old subscriber is gone; a new one still gets frames
        subscriber = session.declare_subscriber(KEYS.world, zenoh.handlers.FifoChannel(1024))
        later = [decode_world(s.payload.to_bytes()) for s in collect(subscriber, 30, 30)]
    assert len(later) == 30 and later[0].frame > frames[-1]
    assert world.poll() is None


def test_commands_drive_robots_and_garbage_is_rejected_not_fatal(processes):
    world = processes.start("world-model", "--rate", "60", "--speed", "2", "--duration", "4", "--json")
    rng = np.random.default_rng(5)
    with peer(processes.endpoint) as session:
        frames = session.declare_subscriber(KEYS.world, zenoh.handlers.FifoChannel(2048))
        events = session.declare_subscriber(KEYS.events, zenoh.handlers.FifoChannel(2048))
        start = decode_world(collect(frames, 1, 30)[0].payload.to_bytes())
        x0 = next(r.x_m for r in start.robots if r.id == 1)
        nan_command = msgpack.packb({**msgpack.unpackb(command(1, 0, 1.0)), "vx_mps": float("nan")})
        garbage = [rng.bytes(int(n)) for n in rng.integers(0, 200, 40)] + [nan_command, command(2, 0, 1.0)]
        for payload in garbage:  # on robot 1's key: random bytes, a NaN, another robot's command
            session.put(KEYS.command(1), payload)
            time.sleep(0.02)  # the world model keeps only the newest per frame
        for _ in range(60):  # then good commands: forward at 1 m/s
            session.put(KEYS.command(1), command(1, 0, 1.0))
            time.sleep(0.01)
        rejected = [decode_event(s.payload.to_bytes()) for s in collect(events, 200, 3)]
        last = [decode_world(s.payload.to_bytes()) for s in collect(frames, 2048, 1)][-1]
    out, err = world.communicate(timeout=60)
    assert world.returncode == 0, err
    summary = json.loads(out.splitlines()[-1])
    reasons = [e.detail for e in rejected if e.kind == "rejected_message"]
    assert summary["rejected"] == len(garbage), "each bad command counted, exactly"
    assert 1 <= len(reasons) <= 2 and "robot 1 command rejected" in reasons[0], "one event a second, not 42"
    assert summary["commands"] >= 20
    x1 = next(r.x_m for r in last.robots if r.id == 1)
    assert x1 - x0 > 0.3, "robot 1 drove forward on the good commands"
    logged = [line for line in err.splitlines() if "rejected" in line]
    assert 1 <= len(logged) <= 2, err  # rate-limited: one line a second


@pytest.mark.parametrize(
    "payload, why",
    [
        (msgpack.packb({**msgpack.unpackb(command(1, 0, 1.0)), "vx_mps": float("nan")}), "nan"),
        (command(2, 0, 1.0), "command for robot 2 published on robot 1's key"),
        (b"\xc1", "msgpack"),
    ],
)
def test_a_command_that_is_not_robot_1s_is_rejected_saying_why(payload, why):
    with pytest.raises(ProtocolError, match=why):
        world_process._checked_command(1, payload)
    assert world_process._checked_command(1, command(1, 0, 1.0)).robot_id == 1


def test_echo_prints_decoded_messages(processes):
    processes.start("world-model", "--rate", "60", "--duration", "60")
    echo = processes.start("echo", "world", "--count", "3", "--timeout", "30")
    out, err = echo.communicate(timeout=60)
    lines = [json.loads(line) for line in out.splitlines()]
    assert echo.returncode == 0, err
    assert [line["type"] for line in lines] == ["WorldState"] * 3
    assert lines[1]["frame"] == lines[0]["frame"] + 1 and len(lines[0]["robots"]) == 6


def test_echo_reports_a_rejected_payload(processes):
    echo = processes.start("echo", "events", "--count", "1", "--timeout", "30")
    with peer(processes.endpoint) as session:
        deadline = time.monotonic() + 30
        while echo.poll() is None and time.monotonic() < deadline:
            session.put(KEYS.events, b"\xc1 not msgpack")
            time.sleep(0.1)
    out, _ = echo.communicate(timeout=30)
    line = json.loads(out.splitlines()[0])
    assert line["key"] == KEYS.events and "msgpack" in line["rejected"]


def test_a_killed_world_model_leaves_the_liveliness_view(processes):
    world = processes.start("world-model", "--rate", "30", "--duration", "60")
    with peer(processes.endpoint) as session:
        alive = session.liveliness().declare_subscriber(KEYS.alive_all, history=True)
        assert [s.kind for s in collect(alive, 1, 30)] == [zenoh.SampleKind.PUT]
        os.killpg(world.pid, signal.SIGKILL)
        gone = collect(alive, 1, 10)
    assert [s.kind for s in gone] == [zenoh.SampleKind.DELETE]


def test_a_killed_subscriber_process_does_not_stop_the_frames(processes):
    world = processes.start("world-model", "--rate", "60", "--duration", "60")
    first = processes.start("echo", "world", "--timeout", "60")
    assert first.stdout.readline().startswith("{"), "the first subscriber receives frames"
    os.killpg(first.pid, signal.SIGKILL)  # dies without a goodbye: its session just vanishes
    second = processes.start("echo", "world", "--count", "5", "--timeout", "30")
    out, _ = second.communicate(timeout=60)
    frames = [json.loads(line)["frame"] for line in out.splitlines()]
    assert len(frames) == 5 and frames == sorted(frames)
    assert world.poll() is None, "the world model kept running"


def test_wait_agents_holds_the_first_frame_until_the_agents_are_live(processes):
    """``--wait-agents 2`` (how sim starts it, beside the agents): no frame while fewer than two
    agent tokens are live; frames from 0 on once both are (the first frame is not lost)."""
    processes.start("world-model", "--rate", "60", "--duration", "60", "--wait-agents", "2")
    with peer(processes.endpoint) as session:
        alive = session.liveliness().declare_subscriber(KEYS.alive_all, history=True)
        subscriber = session.declare_subscriber(KEYS.world, zenoh.handlers.FifoChannel(1024))
        assert collect(alive, 1, 30)  # the world model is up
        one = session.liveliness().declare_token(KEYS.alive("agent", "0"))
        assert collect(subscriber, 1, 1.5) == []  # one agent of two: still waiting
        two = session.liveliness().declare_token(KEYS.alive("agent", "1"))
        frames = [decode_world(s.payload.to_bytes()).frame for s in collect(subscriber, 5, 10)]
        one.undeclare()
        two.undeclare()
    assert frames == [1, 2, 3, 4, 5]


def test_a_command_acts_from_when_it_landed():
    """The world model steps a frame at once: a command sent 8 ms after the frame acts 8 ms into
    the next step (16 at --speed 2), never before the frame nor past the step."""
    from team_planner.world_model.process import command_delay_s

    assert command_delay_s(100.0, 100.008, 1.0, 1 / 60) == pytest.approx(0.008)
    assert command_delay_s(100.0, 100.008, 2.0, 1 / 60) == pytest.approx(0.016)
    assert command_delay_s(100.0, 99.9, 1.0, 1 / 60) == 0.0  # an answer to an older frame
    assert command_delay_s(100.0, 100.5, 1.0, 1 / 60) == pytest.approx(1 / 60)  # clocks apart: bounded
    assert command_delay_s(None, 100.0, 1.0, 1 / 60) == 0.0


def test_senders_refuse_a_replay_and_a_second_agent_and_let_a_restarted_one_take_over():
    senders = Senders()

    def sent(source_id: int, seq: int, at_s: float) -> None:
        senders.admit(RobotCommand(1, 0, 0, 0, 0, 0, 0, 0, "OK", "", "", 0, 0, 0, source_id, seq), at_s)

    sent(0xA, 1, 0.0)
    sent(0xA, 2, 0.01)
    with pytest.raises(ProtocolError, match=r"replayed or reordered command \(seq 2 after 2\)"):
        sent(0xA, 2, 0.02)
    with pytest.raises(ProtocolError, match="a second agent"):
        sent(0xB, 1, 0.02 + SENDER_HOLD_S / 2)
    sent(0xA, 3, 0.3)  # the robot's own agent goes on
    sent(0xB, 1, 0.3 + SENDER_HOLD_S)  # silent that long: a restarted agent takes over
    with pytest.raises(ProtocolError, match="a second agent"):
        sent(0xA, 4, 0.9)


def test_a_virtual_line_is_one_more_opponent_between_its_two_robots_grown_while_they_move():
    from dataclasses import replace

    from team_planner.world_model.frames import LINE_LEAD_S, VIRTUAL_LINE_ID, with_virtual_line

    world = world_state(make_sim("challenge-2", 1, 5), 1, "blue", 0.0)
    line = with_virtual_line(world, (2, 3)).opponents[-1]
    two, three = (next(o for o in world.opponents if o.id == i) for i in (2, 3))
    assert line.id == VIRTUAL_LINE_ID and (line.vx_mps, line.vy_mps) == (0.0, 0.0)
    assert abs(complex(line.x_m, line.y_m) - complex(two.x_m + three.x_m, two.y_m + three.y_m) / 2) < 1e-12
    assert line.shape.b_m == 0.0 and line.shape.a_m == pytest.approx(abs(two.y_m - three.y_m) / 2)  # a plate
    moving = replace(world, opponents=tuple(replace(o, vx_mps=-1.0) if o.id == 2 else o for o in world.opponents))
    grown = with_virtual_line(moving, (2, 3)).opponents[-1].shape
    assert grown.b_m == pytest.approx(LINE_LEAD_S) and grown.a_m == pytest.approx(line.shape.a_m + LINE_LEAD_S)
    assert with_virtual_line(world, (2, 9)) is world and with_virtual_line(world, None) is world  # no such robot
    assert len(with_virtual_line(with_virtual_line(world, (2, 3)), (2, 3)).opponents) == 6  # one line, not two


def test_a_tracked_opponent_slower_than_the_trackers_noise_stands():
    from team_planner.world_model.frames import OPPONENT_STILL_MPS, tracked_world_state
    from team_planner.world_model.tracker import Tracked, TrackedRobot

    still, slow = (TrackedRobot(i, complex(i, 0), v, 0.0, 0.0) for i, v in ((1, 0.1 + 0.05j), (2, 0.3 + 0j)))
    tracked = Tracked(0.0, (TrackedRobot(0, -1 + 0j, 0j, 0.0, 0.0),), (still, slow), None)
    world = tracked_world_state(tracked, 1, "blue", "blue", Field.division_a(), 0.0)
    assert abs(0.1 + 0.05j) < OPPONENT_STILL_MPS < 0.3
    assert [(o.vx_mps, o.vy_mps) for o in world.opponents] == [(0.0, 0.0), (0.3, 0.0)]

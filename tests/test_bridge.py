"""``team-planner bridge``: the agents' world-frame commands as robot-frame velocities in the SSL
simulation protocol and grSim's packet, over unicast UDP on 127.0.0.1 (a real process)."""

from __future__ import annotations

import itertools
import math
import socket
import struct

import pytest

from team_planner.planning.protocol import Ball, Field, Keys, Robot, RobotCommand, WorldState, encode
from team_planner.world_model import ssl
from team_planner.world_model.bridge import grsim_packet, local_velocity, robot_control
from tests.zenoh_fixtures import collect, peer

KEYS = Keys()


SEQ = itertools.count(1)  # one agent's commands, in order (the bridge refuses replays)


def command(robot_id: int, vx: float, vy: float, yaw: float) -> RobotCommand:
    return RobotCommand(robot_id, 1, vx, vy, 0.0, math.hypot(vx, vy), yaw, 0.001, "OK", "", "attacker", 0.0, 0.0, 0.0,
                        7, next(SEQ))  # fmt: skip


def world(headings: dict[int, float]) -> WorldState:
    robots = tuple(Robot(i, 0.0, 0.0, h, 0.0, 0.0, 0.0) for i, h in headings.items())
    return WorldState(1, 1.0, 1.0, "blue", Field.division_a(), Ball(0, 0, 0, 0), robots, (), "RUNNING", None)


@pytest.mark.parametrize("heading", [0.0, math.pi / 2, -2.0, math.pi])
def test_local_velocity_turns_the_world_velocity_into_the_robots_frame(heading):
    forward, left, angular = local_velocity(command(1, 1.0, 0.5, 0.7), heading)
    # back to the world frame: forward along the heading, left 90 degrees counter-clockwise of it
    back = (forward + 1j * left) * complex(math.cos(heading), math.sin(heading))
    assert back == pytest.approx(1.0 + 0.5j) and angular == 0.7
    ahead = local_velocity(command(1, math.cos(heading), math.sin(heading), 0.0), heading)
    assert ahead[:2] == pytest.approx((1.0, 0.0))


def test_the_datagrams_decode_to_the_velocities():
    control = ssl.RobotControl.FromString(robot_control({2: (0.5, -0.25, 1.0), 0: (1.0, 0.0, 0.0)}))
    assert [c.id for c in control.robot_commands] == [0, 2]
    move = control.robot_commands[1].move_command
    assert move.WhichOneof("command") == "local_velocity"
    assert (move.local_velocity.forward, move.local_velocity.left, move.local_velocity.angular) == (0.5, -0.25, 1.0)
    packet = ssl.GrSimPacket.FromString(grsim_packet({3: (0.5, 0.25, -1.0)}, yellow=True, t_s=5.0))
    (robot,) = packet.commands.robot_commands
    assert packet.commands.isteamyellow and (robot.id, robot.veltangent, robot.velnormal, robot.velangular) == (
        3, 0.5, 0.25, -1.0)  # fmt: skip


def test_grsim_packets_carry_grsims_own_field_numbers():
    """grSim (built from source) read our forward speed as a sideways one and our sideways speed
    as a turn: the .proto had a field 4 (triggermode) grSim does not, shifting the rest by one."""
    numbers = {f.name: f.number for f in ssl.GrSimPacket().commands.robot_commands.add().DESCRIPTOR.fields}
    assert numbers == {"id": 1, "kickspeedx": 2, "kickspeedz": 3, "veltangent": 4, "velnormal": 5, "velangular": 6,
                       "spinner": 7, "wheelsspeed": 8}  # fmt: skip
    raw = grsim_packet({3: (1.0, 0.0, 0.0)}, False, 0.0)
    assert bytes([4 << 3 | 5]) + struct.pack("<f", 1.0) in raw  # field 4, a 32-bit float: the forward speed


def test_kicks_and_the_dribbler_go_out_in_both_protocols():
    kicks = {2: (4.0, False, True), 0: (5.0, True, False)}
    control = ssl.RobotControl.FromString(robot_control({2: (0.5, 0.0, 0.0), 0: (1.0, 0.0, 0.0)}, kicks))
    flat, chip = control.robot_commands[1], control.robot_commands[0]
    assert (flat.kick_speed, flat.kick_angle, flat.dribbler_speed > 0) == (4.0, 0.0, True)
    assert (chip.kick_speed, chip.kick_angle, chip.dribbler_speed) == (5.0, 45.0, 0.0)
    plain = ssl.RobotControl.FromString(robot_control({1: (0.5, 0.0, 0.0)})).robot_commands[0]
    assert plain.kick_speed == 0.0 and plain.dribbler_speed == 0.0
    packet = ssl.GrSimPacket.FromString(grsim_packet({0: (1.0, 0.0, 0.0), 2: (0.5, 0.0, 0.0)}, False, 1.0, kicks))
    chipped, rolled = packet.commands.robot_commands
    half = pytest.approx(5.0 / math.sqrt(2))  # 45 degrees: as much up as along the ground
    assert chipped.kickspeedx == half and chipped.kickspeedz == half
    assert (rolled.kickspeedx, rolled.kickspeedz, rolled.spinner) == (4.0, 0.0, True)


def receive(sock: socket.socket, timeout_s: float = 10.0) -> bytes:
    sock.settimeout(timeout_s)
    return sock.recv(65_535)


@pytest.mark.parametrize("target", ["sim-protocol", "grsim"])
def test_bridge_sends_each_robots_newest_command_in_its_own_frame(processes, target):
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    port = rx.getsockname()[1]
    bridge = processes.start("bridge", "--to", target, f"127.0.0.1:{port}", "--our-color", "yellow",
                             "--timeout", "0.5", "--duration", "30")  # fmt: skip
    with peer(processes.endpoint) as session:
        alive = session.liveliness().declare_subscriber(KEYS.alive_all, history=True)
        assert collect(alive, 1, 60)
        session.put(KEYS.commands.replace("*", "1"), b"\x93garbage")  # rejected, not fatal
        deadline_frames = 0
        velocities = None
        while velocities is None and deadline_frames < 200:
            session.put(KEYS.world, encode(world({1: math.pi / 2})))
            sent = encode(command(1, 1.0, 0.0, 0.5))
            session.put(KEYS.command(1), sent)
            deadline_frames += 1
            try:
                payload = receive(rx, 0.05)
            except TimeoutError:
                continue
            if target == "sim-protocol":
                (c,) = ssl.RobotControl.FromString(payload).robot_commands
                v = c.move_command.local_velocity
                velocities = (c.id, v.forward, v.left, v.angular)
            else:
                packet = ssl.GrSimPacket.FromString(payload)
                assert packet.commands.isteamyellow
                (c,) = packet.commands.robot_commands
                velocities = (c.id, c.veltangent, c.velnormal, c.velangular)
        robot_id, forward, left, angular = velocities
        assert robot_id == 1 and forward == pytest.approx(0.0, abs=1e-6) and left == pytest.approx(-1.0)
        assert angular == pytest.approx(0.5)
        # no command for longer than --timeout: the bridge sends a stop
        stopped = None
        for _ in range(100):
            session.put(KEYS.world, encode(world({1: math.pi / 2})))
            stopped = sent_velocity(target, receive(rx))
            if stopped == (0.0, 0.0, 0.0):
                break
        assert stopped == (0.0, 0.0, 0.0)
        for _ in range(20):  # the last command again (its agent's seq, replayed): it restarts nothing
            session.put(KEYS.command(1), sent)
            session.put(KEYS.world, encode(world({1: math.pi / 2})))
            assert sent_velocity(target, receive(rx)) == (0.0, 0.0, 0.0), "a replay drove the robot"
    assert bridge.poll() is None
    rx.close()


def sent_velocity(target: str, payload: bytes) -> tuple[float, float, float]:
    """Robot 1's (forward, left, angular) in a datagram the bridge sent."""
    if target == "sim-protocol":
        v = ssl.RobotControl.FromString(payload).robot_commands[0].move_command.local_velocity
        return v.forward, v.left, v.angular
    c = ssl.GrSimPacket.FromString(payload).commands.robot_commands[0]
    return c.veltangent, c.velnormal, c.velangular


def test_a_bad_target_is_an_error(processes):
    child = processes.start("bridge", "--to", "radio", "127.0.0.1:10301")
    _, err = child.communicate(timeout=60)
    assert child.returncode == 2 and "sim-protocol" in err and "Traceback" not in err

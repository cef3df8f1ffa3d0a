"""``world-model --source ssl-vision`` end to end: SSL-Vision datagrams over unicast UDP on
127.0.0.1 in, tracked ``WorldState`` frames over Zenoh out (a real process, a real router)."""

from __future__ import annotations

import json
import math
import socket
import time

import numpy as np
import pytest
import zenoh

from team_planner.planning.protocol import Keys, decode_event, decode_world
from team_planner.world_model import ssl
from team_planner.world_model.tracker import Tracked, TrackedRobot
from team_planner.world_model.vision_source import UNDRIVEN_ID_OFFSET, undriven_as_obstacles
from tests.test_referee import referee
from tests.test_vision import detection, geometry, grsim_geometry
from tests.zenoh_fixtures import collect, peer

KEYS = Keys()


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_alive(session, timeout_s: float = 60) -> None:
    alive = session.liveliness().declare_subscriber(KEYS.alive_all, history=True)
    assert collect(alive, 1, timeout_s), "the vision world model did not start"


def feed(port: int, seconds: float, t0: float = 1000.0, rate_hz: float = 60.0, extra=()) -> None:
    """Two overlapping cameras: ours (blue) 0 at (1, 0.5) m moving +x at 1 m/s, seen by both;
    yellow 4 standing at (-2, 1) m on camera 1; the ball on camera 0; ``extra`` datagrams first."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        for payload in extra:
            tx.sendto(payload, ("127.0.0.1", port))
        tx.sendto(geometry(10400, 7400, 1000, 2000, 1000, radius=90), ("127.0.0.1", port))
        for k in range(int(seconds * rate_hz)):
            t = t0 + k / rate_hz
            x_mm = 1000 + 1000 * (t - t0)
            tx.sendto(detection(0, k, t, blue=[(0, x_mm, 500, 0.3, 0.9)], balls=[(0, 0, 0.9)]), ("127.0.0.1", port))
            tx.sendto(detection(1, k, t, blue=[(0, x_mm, 500, 0.3, 0.9)], yellow=[(4, -2000, 1000, 1.0, 0.8)]),
                      ("127.0.0.1", port))  # fmt: skip
            time.sleep(1 / rate_hz)


@pytest.mark.parametrize("side", ["negative", "positive"])
def test_vision_datagrams_become_tracked_world_frames(processes, side):
    port = free_udp_port()
    world = processes.start(
        "world-model", "--source", "ssl-vision", "--vision-address", f"127.0.0.1:{port}", "--our-side", side,
        "--referee-address", "none", "--keeper", "0", "--duration", "30", "--json",
    )  # fmt: skip
    with peer(processes.endpoint) as session:
        frames_sub = session.declare_subscriber(KEYS.world, zenoh.handlers.FifoChannel(1024))
        events_sub = session.declare_subscriber(KEYS.events, zenoh.handlers.FifoChannel(1024))
        wait_alive(session)
        time.sleep(0.5)  # the socket is bound once the token is up; a little slack for the subscriber
        feed(port, 2.0, extra=[b"\xff\xfenot a packet", detection(0, 0, 1.0)[:-2]])
        frames = [decode_world(s.payload.to_bytes()) for s in collect(frames_sub, 200, 1.5)]  # all came during the feed
        events = [decode_event(s.payload.to_bytes()) for s in collect(events_sub, 10, 1)]
    assert len(frames) >= 90, "one world frame per camera cycle, at most --rate"
    last = frames[-1]
    sign = 1 if side == "negative" else -1  # the positive half is turned by half a turn
    assert last.field.length_m == pytest.approx(10.4) and last.field.defense_width_m == pytest.approx(2.0)
    (robot,) = last.robots
    t = last.capture_time_s - 1000.0
    assert robot.id == 0 and last.keeper_id == 0
    assert robot.x_m == pytest.approx(sign * (1.0 + t), abs=0.02) and robot.y_m == pytest.approx(sign * 0.5, abs=0.01)
    assert robot.vx_mps == pytest.approx(sign * 1.0, abs=0.1) and abs(robot.vy_mps) < 0.1
    assert math.cos(robot.theta_rad - (0.3 if side == "negative" else 0.3 - math.pi)) > 0.999
    (opponent,) = last.opponents
    assert (opponent.id, opponent.x_m, opponent.y_m) == (4, pytest.approx(-2.0 * sign), pytest.approx(sign * 1.0))
    assert opponent.shape.a_m == pytest.approx(0.09, abs=0.01), "a still opponent is a circle of its radius"
    assert last.ball is not None and abs(last.ball.x_m) < 0.01
    rejected = [e for e in events if e.kind == "rejected_message"]
    assert len(rejected) == 2 and all("ssl-vision" in e.detail for e in rejected)
    assert world.poll() is None, "bad datagrams are not fatal"
    world.terminate()
    out, _ = world.communicate(timeout=30)
    summary = json.loads(out.splitlines()[-1])
    assert summary["rejected"] == 2 and summary["geometry"] == 1 and summary["frames"] == len(frames)


def test_a_bad_vision_address_is_an_error_not_a_traceback(processes):
    world = processes.start("world-model", "--source", "ssl-vision", "--vision-address", "localhost:10006",
                            "--referee-address", "none")  # fmt: skip
    _, err = world.communicate(timeout=60)
    assert world.returncode == 2 and "--vision-address" in err and "Traceback" not in err


def test_the_referee_sets_game_state_keeper_and_side(processes):
    """A referee message (unicast here) turns the field when blue plays on the positive half, names
    our keeper and puts the other team's ball placement on the wire; a broken one is reported, the
    good ones still apply."""
    port, ref_port = free_udp_port(), free_udp_port()
    processes.start(
        "world-model", "--source", "ssl-vision", "--vision-address", f"127.0.0.1:{port}",
        "--referee-address", f"127.0.0.1:{ref_port}", "--keeper", "5", "--duration", "30",
    )  # fmt: skip
    with peer(processes.endpoint) as session:
        frames_sub = session.declare_subscriber(KEYS.world, zenoh.handlers.FifoChannel(1024))
        events_sub = session.declare_subscriber(KEYS.events, zenoh.handlers.FifoChannel(1024))
        wait_alive(session)
        time.sleep(0.5)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            tx.sendto(b"\x01not a referee", ("127.0.0.1", ref_port))
            placement = referee("BALL_PLACEMENT_YELLOW", blue_keeper=0, blue_positive=True, designated=(1000, 500))
            tx.sendto(placement, ("127.0.0.1", ref_port))
        time.sleep(0.3)
        feed(port, 1.0)
        frames = [decode_world(s.payload.to_bytes()) for s in collect(frames_sub, 200, 1.5)]  # all came during the feed
        events = [decode_event(s.payload.to_bytes()) for s in collect(events_sub, 10, 1)]
    last = frames[-1]
    assert (last.game_state, last.game_team, last.keeper_id) == ("BALL_PLACEMENT", "theirs", 0)
    assert (last.designated_position.x_m, last.designated_position.y_m) == (-1.0, -0.5), "in m, turned as the field"
    (robot,) = last.robots
    assert robot.x_m < -0.9, "blue on the positive half: the field is turned, our robot's x negated"
    assert any(e.kind == "rejected_message" and e.detail.startswith("referee:") for e in events)


def test_the_built_in_simulator_speaks_ssl_vision_and_takes_robot_control(processes):
    """world-model --emit ssl-vision (4 overlapping cameras, noise, dropouts) read by the vision world
    model: every robot tracked once, the field from the geometry; a RobotControl drives robot 1."""
    vision_port, control_port = free_udp_port(), free_udp_port()
    processes.start(
        "world-model", "--source", "ssl-vision", "--vision-address", f"127.0.0.1:{vision_port}",
        "--referee-address", "none", "--duration", "60",
    )  # fmt: skip
    with peer(processes.endpoint) as session:
        frames_sub = session.declare_subscriber(KEYS.world, zenoh.handlers.FifoChannel(4096))
        wait_alive(session)
        time.sleep(0.5)
        processes.start(
            "world-model", "--scenario", "kickoff", "--robots", "3", "--opponents", "2", "--duration", "4",
            "--emit", "ssl-vision", f"127.0.0.1:{vision_port}", "--control-address", f"127.0.0.1:{control_port}",
        )  # fmt: skip
        first = [decode_world(s.payload.to_bytes()) for s in collect(frames_sub, 30, 60)]
        control = ssl.RobotControl()
        move = control.robot_commands.add(id=1).move_command.local_velocity
        move.forward, move.left, move.angular = 1.0, 0.0, 0.0
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            for _ in range(60):  # 1 s of commands, as a bridge sends them
                tx.sendto(control.SerializeToString(), ("127.0.0.1", control_port))
                time.sleep(1 / 60)
        later = [decode_world(s.payload.to_bytes()) for s in collect(frames_sub, 400, 3)]
    start, end = first[-1], later[-1]
    assert [r.id for r in end.robots] == [0, 1, 2] and len(end.opponents) == 2
    assert end.field.length_m == pytest.approx(12.0) and end.field.robot_radius_m == pytest.approx(0.09)
    moved = {
        r.id: abs(complex(r.x_m, r.y_m) - complex(s.x_m, s.y_m)) for r, s in zip(end.robots, start.robots, strict=True)
    }
    assert moved[1] > 0.4 and moved[0] < 0.05 and moved[2] < 0.05, moved


def tracked_packet(frame: int, t: float, blue=(), yellow=(), ball=None) -> bytes:
    """A TrackerWrapperPacket: robots as (id, x, y, orientation, vx, vy), m; the ball as (x, y, vx, vy)."""
    wrapper = ssl.TrackerWrapperPacket(uuid="test-tracker", source_name="tests")
    f = wrapper.tracked_frame
    f.frame_number, f.timestamp = frame, t
    for team, robots in ((2, blue), (1, yellow)):
        for robot_id, x, y, theta, vx, vy in robots:
            r = f.robots.add(orientation=theta)
            r.robot_id.id, r.robot_id.team = robot_id, team
            r.pos.x, r.pos.y, r.vel.x, r.vel.y = x, y, vx, vy
    if ball is not None:
        b = f.balls.add()
        b.pos.x, b.pos.y, b.pos.z = ball[0], ball[1], 0.0
        b.vel.x, b.vel.y, b.vel.z = ball[2], ball[3], 0.0
    return wrapper.SerializeToString()


def test_a_tracker_feed_becomes_world_frames_as_it_is(processes):
    """--source ssl-tracker: positions and velocities taken as the tracker gives them (metres), the
    field turned for the positive half and taken from vision's geometry packets, bad packets
    rejected and counted."""
    port, vision_port = free_udp_port(), free_udp_port()
    world = processes.start("world-model", "--source", "ssl-tracker", "--tracker-address", f"127.0.0.1:{port}",
                            "--vision-address", f"127.0.0.1:{vision_port}", "--referee-address", "none",
                            "--our-color", "yellow", "--our-side", "positive", "--duration", "30",
                            "--json")  # fmt: skip
    with peer(processes.endpoint) as session:
        frames_sub = session.declare_subscriber(KEYS.world, zenoh.handlers.FifoChannel(1024))
        wait_alive(session)
        time.sleep(0.5)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            tx.sendto(b"\x0a\x01", ("127.0.0.1", port))  # no uuid's bytes: rejected
            tx.sendto(geometry(length=9000, width=6000, depth=1000, area=2000, goal=1000), ("127.0.0.1", vision_port))
            for k in range(30):
                ours, theirs = [(4, 2.0, -1.0, 0.5, 1.0, 0.5)], [(2, 1.0, 0.0, 0.0, 0.0, 0.0)]
                payload = tracked_packet(k, 50.0 + k / 60, blue=theirs, yellow=ours, ball=(0.5, 0.5, -1.0, 0.0))
                tx.sendto(payload, ("127.0.0.1", port))
                time.sleep(1 / 60)
        frames = [decode_world(s.payload.to_bytes()) for s in collect(frames_sub, 30, 10)]
    assert len(frames) >= 25
    last = frames[-1]
    (robot,) = last.robots
    assert robot.id == 4 and (robot.x_m, robot.y_m) == (pytest.approx(-2.0), pytest.approx(1.0))
    assert (robot.vx_mps, robot.vy_mps) == (pytest.approx(-1.0), pytest.approx(-0.5))
    assert math.cos(robot.theta_rad - (0.5 - math.pi)) > 0.9999
    assert [o.id for o in last.opponents] == [2] and last.ball.x_m == pytest.approx(-0.5)
    assert (last.field.length_m, last.field.width_m, last.field.defense_depth_m) == (9.0, 6.0, 1.0), "Division B's"
    world.terminate()
    out, _ = world.communicate(timeout=30)
    assert json.loads(out.splitlines()[-1])["rejected"] == 1


def test_a_camera_gone_quiet_is_reported_once(processes):
    port = free_udp_port()
    world = processes.start("world-model", "--source", "ssl-vision", "--vision-address", f"127.0.0.1:{port}",
                            "--referee-address", "none", "--duration", "30", "--json")  # fmt: skip
    with peer(processes.endpoint) as session:
        events_sub = session.declare_subscriber(KEYS.events, zenoh.handlers.FifoChannel(1024))
        wait_alive(session)
        time.sleep(0.5)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            for k in range(90):  # camera 1 stops after 0.25 s of capture time; camera 0 goes on for 1.5 s
                t = 100.0 + k / 60
                tx.sendto(detection(0, k, t, blue=[(0, 0, 0, 0.0, 0.9)]), ("127.0.0.1", port))
                if k < 15:
                    tx.sendto(detection(1, k, t, blue=[(1, 100, 0, 0.0, 0.9)]), ("127.0.0.1", port))
                time.sleep(1 / 120)
        events = [decode_event(s.payload.to_bytes()) for s in collect(events_sub, 10, 2)]
    silent = [e for e in events if e.kind == "camera_silent"]
    assert len(silent) == 1 and silent[0].detail.startswith("camera 1:")
    world.terminate()
    out, _ = world.communicate(timeout=30)
    assert json.loads(out.splitlines()[-1])["cameras_silent"] == 1


def _frames_per_second(processes, cameras: int, camera_hz: float, capture_step_s: float, seconds: float = 3.0):
    """World frames per wall second a vision world model (``--rate 60``) publishes, by its own
    count, fed ``cameras`` cameras at ``camera_hz`` each (seeded jitter of 2 ms on the 75 Hz ones),
    capture times advancing ``capture_step_s`` per frame (rSim steps 16 ms of physics per 16.7 ms
    frame)."""
    port = free_udp_port()
    world = processes.start("world-model", "--source", "ssl-vision", "--vision-address", f"127.0.0.1:{port}",
                            "--referee-address", "none", "--duration", "60", "--json")  # fmt: skip
    rng = np.random.default_rng(cameras)
    sends = sorted((k / camera_hz + c * 0.003 + (rng.uniform(-0.002, 0.002) if cameras > 1 else 0.0), c, k)
                   for c in range(cameras) for k in range(int(seconds * camera_hz)))  # fmt: skip
    with peer(processes.endpoint) as session:
        wait_alive(session)
    time.sleep(0.5)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        start = time.monotonic()
        for at, camera, k in sends:
            time.sleep(max(start + at - time.monotonic(), 0.0))
            tx.sendto(detection(camera, k, 1000.0 + k * capture_step_s, blue=[(0, 1000, 500, 0.3, 0.9)]),
                      ("127.0.0.1", port))  # fmt: skip
    time.sleep(0.5)  # the last datagrams read
    world.terminate()
    out, _ = world.communicate(timeout=30)
    summary = json.loads(out.splitlines()[-1])
    assert summary["packets"] == len(sends)
    return summary["frames"] / seconds


def test_every_frame_of_a_60_hz_simulator_is_used_and_faster_cameras_give_the_rate(processes):
    """rSim's 16 ms capture steps at 60 Hz once lost every other frame to a minimum gap of 1/rate."""
    simulator, cameras = _frames_per_second(processes, 1, 60.0, 0.016), _frames_per_second(processes, 4, 75.0, 1 / 75)
    print(f"world frames per second: rSim-style 60 Hz {simulator:.1f}, 4 cameras at 75 Hz {cameras:.1f}")
    assert simulator >= 59.0 and abs(cameras - 60.0) <= 1.0


def test_robots_of_our_colour_no_agent_drives_are_obstacles_named_once(processes):
    """grSim's 11 a side against a team of six (issue 28): with --robots 6, our colour's robots 6
    and 7 are no robots of ours but obstacles (opponents 22 and 23, beside their 3 and 5), named
    once on stderr and in the summary; the field from grSim's lines (no defense area sizes)."""
    port = free_udp_port()
    world = processes.start("world-model", "--source", "ssl-vision", "--vision-address", f"127.0.0.1:{port}",
                            "--referee-address", "none", "--robots", "6", "--duration", "30", "--json")  # fmt: skip
    ours = [(k, -2000 + 500 * k, -2000, 0.0, 0.9) for k in range(8)]
    theirs = [(3, 1000, 1000, 0.0, 0.9), (5, 2000, 1000, 0.0, 0.9)]
    with peer(processes.endpoint) as session:
        frames_sub = session.declare_subscriber(KEYS.world, zenoh.handlers.FifoChannel(1024))
        wait_alive(session)
        time.sleep(0.5)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            tx.sendto(grsim_geometry(), ("127.0.0.1", port))
            for k in range(60):
                tx.sendto(detection(0, k, 100.0 + k / 60, blue=ours, yellow=theirs), ("127.0.0.1", port))
                time.sleep(1 / 60)
        frames = [decode_world(s.payload.to_bytes()) for s in collect(frames_sub, 60, 1.5)]
    last = frames[-1]
    assert [r.id for r in last.robots] == [0, 1, 2, 3, 4, 5]
    obstacles = {o.id: (round(o.x_m, 2), round(o.y_m, 2)) for o in last.opponents}
    assert obstacles == {3: (1.0, 1.0), 5: (2.0, 1.0), 22: (1.0, -2.0), 23: (1.5, -2.0)}
    assert (last.field.defense_depth_m, last.field.defense_width_m) == (pytest.approx(1.8), pytest.approx(3.6))
    world.terminate()
    out, err = world.communicate(timeout=30)
    summary = json.loads(out.splitlines()[-1])
    assert summary["undriven"] == [6, 7] and summary["obstacles_left_out"] == 0 and summary["rejected"] == 0
    named = [line for line in err.splitlines() if "has no agent" in line]
    assert named == [
        "world model: blue robot 6 has no agent (--robots 6: ours are 0..5): an obstacle, opponent 22",
        "world model: blue robot 7 has no agent (--robots 6: ours are 0..5): an obstacle, opponent 23",
    ], err


def _robots(ids, y_m: float = 0.0) -> tuple[TrackedRobot, ...]:
    """Robots ``ids`` standing 0.1 m apart along x at ``y_m``."""
    return tuple(TrackedRobot(i, complex(0.1 * i, y_m), 0j, 0.0, 0.0) for i in ids)


def test_undriven_robots_move_to_the_other_team_and_the_farthest_wait_when_the_wire_is_full():
    tracked = Tracked(1.0, blue=_robots(range(3), 1.0), yellow=_robots(range(11)), ball=None)
    same, undriven, left_out = undriven_as_obstacles(tracked, "blue", 6)
    assert same is tracked and undriven == () and left_out == 0, "every robot of ours has its agent"
    assert undriven_as_obstacles(tracked, "blue", None)[0] is tracked, "no --robots: all are ours"
    split, undriven, left_out = undriven_as_obstacles(tracked, "yellow", 6)  # we are yellow 0..10, 6..10 undriven
    assert [r.id for r in split.yellow] == [0, 1, 2, 3, 4, 5] and undriven == (6, 7, 8, 9, 10) and left_out == 0
    assert [r.id for r in split.blue] == [0, 1, 2, *(UNDRIVEN_ID_OFFSET + i for i in range(6, 11))]
    assert split.blue[-1].z == pytest.approx(1.0), "an obstacle where the robot is"
    far = _robots(range(8, 11), 9.0)  # blue 8..10 across the field
    full = Tracked(1.0, blue=(*_robots(range(8), 1.0), *far), yellow=_robots(range(11)), ball=None)
    split, undriven, left_out = undriven_as_obstacles(full, "yellow", 3)  # 11 + 8 obstacles, 16 on the wire
    assert undriven == tuple(range(3, 11)) and left_out == 3 and len(split.blue) == 16
    assert [r.id for r in split.blue] == [*range(8), *(UNDRIVEN_ID_OFFSET + i for i in range(3, 11))], (
        "blue 8, 9 and 10, the farthest from our yellow 0..2, wait"
    )

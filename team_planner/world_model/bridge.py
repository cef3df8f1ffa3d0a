"""``team-planner bridge``: the agents' commands out to a simulator or a field's radio, in the SSL protocols.

Agents publish world-frame velocities (``RobotCommand.vx_mps, vy_mps``, the yaw rate) in the
planner's frame. A robot drives in its own frame, so :func:`local_velocity` turns each command by
the robot's latest heading from the world frames (a half-turned field turns velocity and heading
alike, so the robot-frame velocity is the same in both frames). Every ``--period`` the newest
command of each robot goes out in one datagram: ``--to sim-protocol HOST:PORT`` sends the SSL
simulation protocol's ``RobotControl`` (local velocities; a simulator's blue port is 10301, yellow
10302), ``--to grsim HOST:PORT`` grSim's own ``grSim_Packet`` (port 20011). A robot whose last
command is older than ``--timeout`` gets zero velocities, as the simulator's robots would otherwise
run on at their last speed. A command's armed kick and dribbler go along: ``kick_speed`` (m/s),
``kick_angle`` (0 flat, 45 degrees a chip) and ``dribbler_speed`` (rpm) in ``RobotControl``;
``kickspeedx``/``kickspeedz`` and ``spinner`` in grSim's packet. Simulators fire a kick only when
the ball touches the kicker, so it stays armed for as long as the agent sends it. Bad messages are
counted and skipped.
"""

from __future__ import annotations

import json
import math
import socket
import sys
import time
from functools import partial

from team_planner import transport
from team_planner.planning.protocol import RobotCommand, Senders, decode_command, decode_world
from team_planner.transport.options import DURATION_HELP, number
from team_planner.world_model import ssl
from team_planner.world_model.vision_source import parse_address

TARGETS = ("sim-protocol", "grsim")
DEFAULT_PERIOD_S = 1 / 120
DEFAULT_TIMEOUT_S = 0.2  # as the built-in simulator's robots brake when commands stop
CHIP_DEG = 45.0  # a chip's angle above the ground
DRIBBLER_RPM = 10000.0  # the dribbler's speed when it is on (the simulation protocol's unit)
NO_KICK = (0.0, False, False)


def kick_of(command: RobotCommand) -> tuple[float, bool, bool]:
    """``(kick_mps, chip, dribbler)`` of ``command``, as the datagrams carry them."""
    return command.kick_mps, command.chip, command.dribbler


def local_velocity(command: RobotCommand, heading_rad: float) -> tuple[float, float, float]:
    """``(forward, left, angular)``: the command's world-frame velocity in the frame of a robot heading
    ``heading_rad``, m/s, and its yaw rate, rad/s."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    vx, vy = command.vx_mps, command.vy_mps
    return vx * c + vy * s, -vx * s + vy * c, command.yaw_rate_radps


def robot_control(velocities: dict[int, tuple[float, float, float]], kicks: dict | None = None) -> bytes:
    """A ``RobotControl`` datagram of local velocities, robots by id; ``kicks``: robot id ->
    ``(kick_mps, chip, dribbler)`` (none: no kick, dribbler off)."""
    message = ssl.RobotControl()
    for robot_id in sorted(velocities):
        forward, left, angular = velocities[robot_id]
        kick_mps, chip, dribbler = (kicks or {}).get(robot_id, NO_KICK)
        command = message.robot_commands.add(id=robot_id, kick_speed=kick_mps, kick_angle=CHIP_DEG if chip else 0.0,
                                             dribbler_speed=DRIBBLER_RPM if dribbler else 0.0)  # fmt: skip
        move = command.move_command.local_velocity
        move.forward, move.left, move.angular = forward, left, angular
    return message.SerializeToString()


def grsim_packet(velocities: dict[int, tuple[float, float, float]], yellow: bool, t_s: float,
                 kicks: dict | None = None) -> bytes:  # fmt: skip
    """A ``grSim_Packet`` of robot-frame velocities for one team, robots by id; ``kicks`` as for
    :func:`robot_control` (a chip splits its speed into the ground and the vertical component)."""
    message = ssl.GrSimPacket()
    commands = message.commands
    commands.timestamp, commands.isteamyellow = t_s, yellow
    for robot_id in sorted(velocities):
        forward, left, angular = velocities[robot_id]
        kick_mps, chip, dribbler = (kicks or {}).get(robot_id, NO_KICK)
        angle = math.radians(CHIP_DEG) if chip else 0.0
        commands.robot_commands.add(id=robot_id, kickspeedx=kick_mps * math.cos(angle),
                                    kickspeedz=kick_mps * math.sin(angle), veltangent=forward, velnormal=left,
                                    velangular=angular, spinner=bool(dribbler), wheelsspeed=False)  # fmt: skip
    return message.SerializeToString()


def add_parser(commands) -> None:
    p = commands.add_parser("bridge", help="send the agents' commands to a simulator or robots (SSL protocols)")
    p.add_argument("--to", nargs=2, metavar=("PROTOCOL", "HOST:PORT"), required=True,
                   help="sim-protocol HOST:PORT (RobotControl) or grsim HOST:PORT (grSim_Packet)")  # fmt: skip
    p.add_argument("--our-color", default="blue", choices=("blue", "yellow"), help="our colour (grSim needs it)")
    p.add_argument(
        "--period", type=number(0.0, 1.0, above=True), default=DEFAULT_PERIOD_S, help="seconds between datagrams"
    )
    p.add_argument(
        "--timeout",
        type=number(0.0, 10.0, above=True),
        default=DEFAULT_TIMEOUT_S,
        help="a command older than this: stop",
    )
    p.add_argument("--duration", type=number(0.0), default=0.0, help=DURATION_HELP)
    p.add_argument("--json", action="store_true", help="print the final summary as one JSON line")
    transport.add_arguments(p)
    p.set_defaults(run=run)


def run(args) -> int:
    target, address = args.to
    try:
        if target not in TARGETS:
            raise ValueError(f"PROTOCOL must be one of {', '.join(TARGETS)}, got {target!r}")
        host, port = parse_address(address)
        if not (0 < args.period <= 1.0 and args.timeout > 0 and args.duration >= 0):
            raise ValueError("--period must be in (0, 1], --timeout > 0 and --duration >= 0")
    except ValueError as exc:
        print(f"error: --to: {exc}", file=sys.stderr)
        return 2
    keys = transport.keys_from_args(args)
    with transport.session_from_args(args) as session:
        summary = _serve(session, keys, args, target, (host, port))
    print(f"bridge: {summary['datagrams']} datagrams to {target} {address}, {summary['rejected']} rejected")
    if args.json:
        print(json.dumps(summary))
    return 0


def _serve(session, keys, args, target: str, address: tuple[str, int]) -> dict:
    stop = transport.stop_event()
    token = transport.token(session, keys.alive("bridge", target))
    log = transport.RateLimitedLog(sys.stderr)
    stats = {"datagrams": 0, "commands": 0, "rejected": 0}
    reject = transport.rejecter(stats, log, "world", "bridge: world frame")
    world = transport.Latest(session, keys.world, decode_world, reject)
    commands = transport.Queued(session, keys.commands)
    headings: dict[int, float] = {}
    newest: dict[int, tuple[float, RobotCommand]] = {}  # robot -> (arrival, command)
    senders = Senders()  # a replayed command or a second agent for a robot goes no further than here
    start = time.monotonic()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as out:
        try:
            while not stop.is_set() and (args.duration <= 0 or time.monotonic() - start < args.duration):
                if (frame := world.take()) is not None:
                    headings.clear()
                    headings.update((r.id, r.theta_rad) for r in frame.robots)
                now = time.monotonic()
                for _, payload in commands.drain():
                    command = transport.decoded(partial(_admitted, senders, now), payload, stats, log, "rejected",
                                                "bridge: command")  # fmt: skip
                    if command is not None:
                        newest[command.robot_id], stats["commands"] = (now, command), stats["commands"] + 1
                velocities = {
                    rid: local_velocity(c, headings[rid]) if now - t <= args.timeout else (0.0, 0.0, 0.0)
                    for rid, (t, c) in newest.items()
                    if rid in headings
                }
                kicks = {rid: kick_of(c) if now - t <= args.timeout else NO_KICK for rid, (t, c) in newest.items()}
                yellow = args.our_color == "yellow"
                if velocities:
                    datagram = (robot_control(velocities, kicks) if target == "sim-protocol"
                                else grsim_packet(velocities, yellow, time.time(), kicks))  # fmt: skip
                    out.sendto(datagram, address)
                    stats["datagrams"] += 1
                stop.wait(args.period)
        finally:
            token.undeclare()
    return stats


def _admitted(senders: Senders, now_s: float, payload: bytes) -> RobotCommand:
    """``payload`` decoded and admitted in order from its robot's agent; ProtocolError if not."""
    command = decode_command(payload)
    senders.admit(command, now_s)
    return command

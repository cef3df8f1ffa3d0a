"""The built-in simulator speaking the SSL protocols: its frames out as SSL-Vision packets, its
commands in as ``RobotControl`` datagrams (``world-model --emit ssl-vision HOST:PORT
--control-address HOST:PORT``), so the whole team can run through the real protocols on one
machine (``sim --via ssl``)."""

from __future__ import annotations

import socket

import numpy as np

from team_planner import transport
from team_planner.world_model import ssl
from team_planner.world_model.vision import CameraLayout, Seen, detection_packets, geometry_packet
from team_planner.world_model.vision_source import parse_address

GEOMETRY_EVERY = 60  # frames between geometry packets, as SSL-Vision sends them now and then


def _robot_control(payload: bytes):
    return ssl.parse(ssl.RobotControl, payload, ValueError, "a RobotControl")


class SslIO:
    """The simulator's SSL sockets: ``vision`` (sending) and ``control`` (receiving), each or None."""

    def __init__(self, args, sim, field):
        self.field, self.layout = field, CameraLayout.quadrants(field)
        self.rng = np.random.default_rng(args.seed)
        self.vision = self.control = None
        if args.emit:
            self.vision = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.vision_address = parse_address(args.emit[1])
        if args.control_address:
            self.control = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.control.bind(parse_address(args.control_address))
            self.control.setblocking(False)

    def send_frame(self, sim, frame: int) -> None:
        """The simulator's state now as one packet per camera (and the geometry every GEOMETRY_EVERY frames)."""
        if frame % GEOMETRY_EVERY == 1:
            self.vision.sendto(geometry_packet(self.field), self.vision_address)
        for packet in detection_packets(seen_of(sim), frame, self.layout, self.rng):
            self.vision.sendto(packet, self.vision_address)

    def take_commands(self, sim, log, stats: dict) -> None:
        """Every queued ``RobotControl``: each robot's local forward speed and angular rate applied
        (the simulator's robots are unicycles: the sideways component is not theirs to follow)."""
        ids = set(map(int, sim.robot_ids))
        while True:
            try:
                payload = self.control.recv(ssl.MAX_DATAGRAM_BYTES + 1)
            except BlockingIOError:
                return
            control = transport.decoded(_robot_control, payload, stats, log, "rejected", "RobotControl")
            if control is None:
                continue
            for command in control.robot_commands:
                move = command.move_command
                if command.id in ids and move.WhichOneof("command") == "local_velocity":
                    v = move.local_velocity
                    kick = command.kick_speed if command.HasField("kick_speed") else 0.0
                    if np.isfinite([v.forward, v.angular, kick]).all() and kick >= 0:
                        chip = command.HasField("kick_angle") and command.kick_angle > 0
                        dribbler = command.HasField("dribbler_speed") and command.dribbler_speed > 0
                        sim.command(int(command.id), float(v.forward), float(v.angular), None, float(kick), chip,
                                    dribbler)  # fmt: skip
                        stats["commands"] += 1

    def close(self) -> None:
        for sock in (self.vision, self.control):
            if sock is not None:
                sock.close()


def seen_of(sim) -> Seen:
    """What the simulator's field shows now: ours as blue, the opponents as yellow, the ball."""
    ours = _robots(sim.robot_ids, sim.robot_positions_m, sim.robot_headings_rad)
    theirs = _robots(sim.opponent_ids, sim.opponent_positions_m, sim.opponent_headings_rad)
    return Seen(float(sim.time_s), ours, theirs, complex(sim.ball_position_m))


def _robots(ids, positions, headings) -> tuple[tuple[int, complex, float], ...]:
    return tuple(
        (int(i), complex(z), float(h))
        for i, z, h in zip(ids.tolist(), positions.tolist(), headings.tolist(), strict=True)
    )

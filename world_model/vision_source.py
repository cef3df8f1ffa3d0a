"""``world-model --source ssl-vision``: SSL-Vision and referee datagrams in, the same ``WorldState`` frames out.

The process shell around :mod:`world_model.vision` and :mod:`world_model.tracker`: a UDP socket
(unicast, or a multicast group joined on ``--interface`` as on a real field), each datagram
decoded, a frame turned by half a turn when our goal is on the positive half (the planner always
plays towards +x), every camera's newest frame merged, the tracker updated and, at most ``--rate``
times per second of capture time, a world frame published. The game controller's referee
messages (``--referee-address``; :mod:`world_model.referee`) set the game state, our keeper and
our side (until the first one: ``--game-state``, ``--keeper``, ``--our-side``). A bad datagram is counted, logged
(rate-limited) and published as a ``rejected_message`` event; it never stops the process.
"""

from __future__ import annotations

import ipaddress
import select
import socket
import struct
import sys
import time
from dataclasses import replace

import transport
from team_planner.protocol import Event, Field, encode
from world_model.frames import tracked_world_state
from world_model.referee import RefereeError, decode_referee
from world_model.tracker import Tracker
from world_model.vision import MAX_PACKET_BYTES, Cameras, VisionError, decode_packet, mirrored

RECEIVE_TIMEOUT_S = 0.05  # the loop looks at its stop flag and duration this often when vision is silent


def parse_address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` as (host, port); ValueError naming what is wrong."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"expected HOST:PORT, got {text!r}")
    ipaddress.ip_address(host)  # raises ValueError on a name or a typo: vision is addressed by IP
    return host, int(port)


def open_socket(address: tuple[str, int], interface: str) -> socket.socket:
    """A UDP socket receiving on ``address``: a multicast group is joined on ``interface``'s IP."""
    host, port = address
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    if ipaddress.ip_address(host).is_multicast:
        sock.bind(("", port))
        membership = struct.pack("4s4s", socket.inet_aton(host), socket.inet_aton(interface))
        sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, membership)
    else:
        sock.bind((host, port))
    sock.settimeout(RECEIVE_TIMEOUT_S)
    return sock


def serve_vision(session, keys, args, field: Field) -> dict:
    """Publish tracked world frames until stopped or ``--duration`` wall seconds; the summary."""
    stop = transport.stop_event()
    token = transport.token(session, keys.alive("world-model", "ssl-vision"))
    world_pub = transport.publisher(session, keys.world)
    events_pub = transport.publisher(session, keys.events)
    log = transport.RateLimitedLog(sys.stderr)
    vision = open_socket(parse_address(args.vision_address), args.interface)
    referee = (
        None if args.referee_address == "none" else open_socket(parse_address(args.referee_address), args.interface)
    )
    play = {"game_state": args.game_state, "keeper": args.keeper, "side": args.our_side}  # until the referee speaks
    cameras, tracker, shapes = Cameras(), Tracker(), {}
    stats = {"packets": 0, "frames": 0, "rejected": 0, "dropped_detections": 0, "geometry": 0, "referee": 0}
    start, last_published, frame = time.monotonic(), -float("inf"), 0
    sockets = [vision] + ([referee] if referee is not None else [])
    try:
        while not stop.is_set() and (args.duration <= 0 or time.monotonic() - start < args.duration):
            ready, _, _ = select.select(sockets, [], [], RECEIVE_TIMEOUT_S)
            if referee in ready:
                _take_referee(referee.recv(MAX_PACKET_BYTES + 1), args.our_color, play, frame, events_pub, log, stats)
            if vision not in ready:
                continue
            payload = vision.recv(MAX_PACKET_BYTES + 1)
            stats["packets"] += 1
            try:
                packet = decode_packet(payload)
            except VisionError as exc:
                _reject(f"ssl-vision: {exc}", frame, events_pub, log, stats)
                continue
            stats["dropped_detections"] += len(packet.problems)
            for why in packet.problems:
                log("dropped", f"ssl-vision: {why}")
            if packet.field is not None:
                field, stats["geometry"] = packet.field, stats["geometry"] + 1
            if packet.frame is None:
                continue
            seen = mirrored(packet.frame) if play["side"] == "positive" else packet.frame
            if not cameras.add(seen):
                continue
            tracked = tracker.update(cameras.merged())
            if tracked.t_s - last_published < 1.0 / args.rate - 1e-6:
                continue
            frame += 1
            last_published = tracked.t_s
            state = tracked_world_state(tracked, frame, keys.team, args.our_color, field, 0.0, args.horizon,
                                        play["game_state"], play["keeper"], shapes)  # fmt: skip
            world_pub.put(encode(replace(state, publish_time_s=time.time())))
            stats["frames"] = frame
    finally:
        for sock in sockets:
            sock.close()
        token.undeclare()
    return {**stats, "wall_time_s": round(time.monotonic() - start, 3)}


def _take_referee(payload: bytes, our_color: str, play: dict, frame: int, events_pub, log, stats: dict) -> None:
    """Apply a referee datagram to ``play`` (game state, keeper, side), or count and report why not."""
    try:
        state = decode_referee(payload, our_color)
    except RefereeError as exc:
        _reject(f"referee: {exc}", frame, events_pub, log, stats)
        return
    stats["referee"] += 1
    play["game_state"], play["keeper"] = state.game_state, state.keeper_id
    if state.our_side is not None:
        play["side"] = state.our_side


def _reject(why: str, frame: int, events_pub, log, stats: dict) -> None:
    stats["rejected"] += 1
    log("rejected", f"datagram rejected: {why}")
    events_pub.put(encode(Event("rejected_message", frame, 0.0, (), why[:200])))

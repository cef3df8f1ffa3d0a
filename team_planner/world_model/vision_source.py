"""``world-model --source ssl-vision``: SSL-Vision and referee datagrams in, the same ``WorldState`` frames out.

The process shell around :mod:`team_planner.world_model.vision` and :mod:`team_planner.world_model.tracker`: a UDP
socket (unicast, or a multicast group joined on ``--interface`` as on a real field), each datagram
decoded, a frame turned by half a turn when our goal is on the positive half (the planner always
plays towards +x), every camera's newest frame merged, the tracker updated and a world frame published at the
cameras' pace, up to ``--rate`` on average (:class:`team_planner.world_model.vision.Schedule`, on the arrival
clock times ``--speed``). The game controller's referee
messages (``--referee-address``; :mod:`team_planner.world_model.referee`) set the game state, our keeper and
our side (until the first one: ``--game-state``, ``--keeper``, ``--our-side``). A bad datagram is counted, logged
(rate-limited) and published as a ``rejected_message`` event; it never stops the process. Robots of
our colour that no agent of ours drives (ids from ``--robots`` up) are published as obstacles
(:func:`undriven_as_obstacles`), each named once on stderr and in the summary's ``undriven``.
"""

from __future__ import annotations

import contextlib
import ipaddress
import select
import socket
import struct
import sys
import time
from dataclasses import replace

from team_planner import transport
from team_planner.planning.protocol import MAX_ROBOTS_PER_TEAM, Event, Field, encode
from team_planner.world_model import ssl, ssl_log
from team_planner.world_model.frames import tracked_world_state, with_virtual_line
from team_planner.world_model.referee import RefereeError, ball_in_play, decode_referee, next_game
from team_planner.world_model.tracked import TrackerError, decode_tracked
from team_planner.world_model.tracker import Tracked, TrackedRobot, Tracker
from team_planner.world_model.vision import Cameras, Schedule, VisionError, decode_packet, detections_of, mirrored

SILENT_CAMERA_S = 0.5  # of capture time without a frame from a camera that sent before: reported
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)  # Linux's; Python does not name it
RECEIVE_TIMEOUT_S = 0.05  # the loop looks at its stop flag and duration this often when vision is silent
UNDRIVEN_ID_OFFSET = 16  # our undriven robot k is obstacle 16 + k: SSL ids are 0..15, so it is never one of theirs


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
    with contextlib.suppress(OSError):  # not Linux: the arrival is when it is read
        sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)  # the kernel stamps each datagram's arrival: a
        # process that fell behind reads a queue of them at once, and they would all seem to come now
    return sock


def receive(sock: socket.socket) -> tuple[bytes, float]:
    """One datagram and its arrival time (the kernel's stamp, else now), wall seconds since the epoch."""
    payload, ancillary, _, _ = sock.recvmsg(ssl.MAX_DATAGRAM_BYTES + 1, socket.CMSG_SPACE(16))
    for level, kind, data in ancillary:
        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS and len(data) >= 16:
            seconds, nanoseconds = struct.unpack("qq", data[:16])
            return payload, seconds + nanoseconds * 1e-9
    return payload, time.time()


def undriven_as_obstacles(tracked: Tracked, our_color: str, robots: int | None,
                          room: int = MAX_ROBOTS_PER_TEAM) -> tuple[Tracked, tuple[int, ...], int]:  # fmt: skip
    """``tracked`` with the robots of our colour that no agent of ours drives (ids ``robots`` and
    up: the team's agents drive 0..robots-1; None: all are ours) moved to the other team's as
    obstacles, id UNDRIVEN_ID_OFFSET + their own; their ids; and how many obstacles found no room.

    grSim puts 11 a side on the field: published as ours, the five robots a team of six leaves
    standing took roles no agent filled, left every frame unanswered and were no opponents to
    avoid. The wire holds ``room`` opponents; past that the ones farthest from our robots are left
    out (frame by frame: a robot that comes near gets its place back)."""
    ours, theirs = (tracked.blue, tracked.yellow) if our_color == "blue" else (tracked.yellow, tracked.blue)
    if robots is None or all(r.id < robots for r in ours):
        return tracked, (), 0
    driven = tuple(r for r in ours if r.id < robots)
    undriven = tuple(r for r in ours if r.id >= robots)
    obstacles = [*theirs, *(replace(r, id=UNDRIVEN_ID_OFFSET + r.id) for r in undriven)]
    kept = _nearest(obstacles, driven, room)
    teams = (driven, kept) if our_color == "blue" else (kept, driven)
    return Tracked(tracked.t_s, *teams, tracked.ball), tuple(r.id for r in undriven), len(obstacles) - len(kept)


def _nearest(obstacles: list[TrackedRobot], ours: tuple[TrackedRobot, ...], room: int) -> tuple[TrackedRobot, ...]:
    """The ``room`` of ``obstacles`` nearest to any of ``ours`` (all when they fit), in their order."""
    if len(obstacles) <= room:
        return tuple(obstacles)
    gap = [min((abs(o.z - r.z) for r in ours), default=0.0) for o in obstacles]
    chosen = set(sorted(range(len(obstacles)), key=gap.__getitem__)[:room])
    return tuple(o for k, o in enumerate(obstacles) if k in chosen)


class VisionWorld:
    """What the vision source keeps between datagrams: each camera's newest frame, the tracker,
    what the referee last said, the field; :meth:`vision` and :meth:`referee` take one datagram
    each (from a socket or a log), publishing world frames and events through the session's
    publishers. Counts in :attr:`stats`."""

    def __init__(self, session, keys, args, field: Field):
        self.args, self.team, self.field = args, keys.team, field
        self.world_pub = transport.publisher(session, keys.world)
        self.events_pub = transport.publisher(session, keys.events)
        self.log = transport.RateLimitedLog(sys.stderr)
        self.game, self.keeper, self.side = args.game, args.keeper, args.our_side  # until a referee says otherwise
        self.ball_m: complex | None = None  # the last published ball
        self.cameras, self.tracker, self.shapes = Cameras(), Tracker(), {}
        self.stats = {"packets": 0, "frames": 0, "rejected": 0, "dropped_detections": 0, "geometry": 0, "referee": 0,
                      "cameras_silent": 0, "undriven": [], "obstacles_left_out": 0}  # fmt: skip
        self.driven = getattr(args, "robots", None)  # our agents drive ids 0..robots-1 (sim starts them so)
        self._silent: set[int] = set()  # cameras reported silent and not heard from since
        self.schedule, self.frame = Schedule(args.rate), 0

    def vision(self, payload: bytes, now_s: float | None = None) -> None:
        """One SSL-Vision datagram arriving at ``now_s`` (world seconds: :meth:`clock_s` unless a
        log says): the field from its geometry, a world frame from its detections (:class:`Schedule`)."""
        self.stats["packets"] += 1
        try:
            packet = decode_packet(payload)
        except VisionError as exc:
            self.reject(f"ssl-vision: {exc}")
            return
        self.stats["dropped_detections"] += len(packet.problems)
        for why in packet.problems:
            self.log("dropped", f"ssl-vision: {why}")
        if packet.field is not None:
            self.field, self.stats["geometry"] = packet.field, self.stats["geometry"] + 1
        if packet.frame is None:
            return
        seen = mirrored(packet.frame) if self.side == "positive" else packet.frame
        if not self.cameras.add(seen):
            return
        self._note_silent(seen.t_capture_s)
        self._publish(self.tracker.update(detections_of(seen)), now_s)

    def _note_silent(self, now_s: float) -> None:
        """A ``camera_silent`` event for each camera newly quiet for SILENT_CAMERA_S of capture time."""
        silent = set(self.cameras.silent(now_s, SILENT_CAMERA_S))
        for camera in sorted(silent - self._silent):
            self.stats["cameras_silent"] += 1
            self.log("silent", f"ssl-vision: camera {camera} sent no frame for {SILENT_CAMERA_S:g} s")
            detail = f"camera {camera}: no frame for {SILENT_CAMERA_S:g} s"
            self.events_pub.put(encode(Event("camera_silent", self.frame, 0.0, (), detail)))
        self._silent = silent

    def geometry(self, payload: bytes) -> None:
        """One SSL-Vision datagram read for its field geometry only (objects come from a tracker)."""
        try:
            packet = decode_packet(payload)
        except VisionError as exc:
            self.reject(f"ssl-vision: {exc}")
            return
        if packet.field is not None:
            self.field, self.stats["geometry"] = packet.field, self.stats["geometry"] + 1

    def tracked(self, payload: bytes, now_s: float | None = None) -> None:
        """One tracker datagram (``--source ssl-tracker``) arriving at ``now_s``: its estimate
        published as it is (:class:`Schedule`)."""
        self.stats["packets"] += 1
        try:
            tracked, _, problems = decode_tracked(payload, mirror=self.side == "positive")
        except TrackerError as exc:
            self.reject(f"ssl-tracker: {exc}")
            return
        self.stats["dropped_detections"] += len(problems)
        for why in problems:
            self.log("dropped", f"ssl-tracker: {why}")
        self._publish(tracked, now_s)

    def clock_s(self, arrival_s: float | None = None) -> float:
        """The schedule's clock at a datagram's wall ``arrival_s`` (None: now): times ``--speed``,
        a simulator's world running faster than the wall."""
        return (time.time() if arrival_s is None else arrival_s) * self.args.speed

    def _publish(self, tracked, now_s: float | None) -> None:
        """A world frame of ``tracked`` when the :class:`Schedule` says (the cameras' pace, up to ``--rate``)."""
        if not self.schedule.due(self.clock_s() if now_s is None else now_s):
            return
        self.frame += 1
        a = self.args
        tracked = self._undriven_as_obstacles(tracked)
        self.ball_m = None if tracked.ball is None else tracked.ball.z
        self.game = ball_in_play(self.game, self.ball_m)
        state = tracked_world_state(tracked, self.frame, self.team, a.our_color, self.field, 0.0, a.horizon,
                                    self.game, self.keeper, self.shapes)  # fmt: skip
        state = with_virtual_line(state, getattr(a, "virtual_line", None))
        self.world_pub.put(encode(replace(state, publish_time_s=time.time())))
        self.stats["frames"] = self.frame

    def _undriven_as_obstacles(self, tracked: Tracked) -> Tracked:
        """``tracked`` with our colour's robots no agent drives as obstacles (:func:`undriven_as_obstacles`),
        each named once on stderr and in ``stats["undriven"]``: a robot standing in for the other
        team's, not one of ours that does not answer."""
        room = MAX_ROBOTS_PER_TEAM - (getattr(self.args, "virtual_line", None) is not None)  # the line is one more
        tracked, undriven, left_out = undriven_as_obstacles(tracked, self.args.our_color, self.driven, room)
        for robot_id in sorted(set(undriven) - set(self.stats["undriven"])):
            print(f"world model: {self.args.our_color} robot {robot_id} has no agent (--robots {self.driven}: ours "
                  f"are 0..{self.driven - 1}): an obstacle, opponent {UNDRIVEN_ID_OFFSET + robot_id}",
                  file=sys.stderr, flush=True)  # fmt: skip
            self.stats["undriven"] = sorted([*self.stats["undriven"], robot_id])
        self.stats["obstacles_left_out"] += left_out > 0  # frames whose wire had no room for every obstacle
        return tracked

    def referee(self, payload: bytes) -> None:
        """One referee datagram: the game state, our keeper and side from now on."""
        try:
            state = decode_referee(payload, self.args.our_color)
        except RefereeError as exc:
            self.reject(f"referee: {exc}")
            return
        self.stats["referee"] += 1
        self.game, self.keeper = next_game(self.game, state, self.ball_m), state.keeper_id
        if state.our_side is not None:
            self.side = state.our_side

    def reject(self, why: str) -> None:
        """Count, log (rate-limited) and publish a ``rejected_message`` event: never fatal."""
        self.stats["rejected"] += 1
        self.log("rejected", f"rejected: {why}")
        self.events_pub.put(encode(Event("rejected_message", self.frame, 0.0, (), why[:200])))


def serve_vision(session, keys, args, field: Field) -> dict:
    """Publish tracked world frames from the sockets until stopped or ``--duration`` wall seconds; the summary."""
    stop = transport.stop_event()
    token = transport.token(session, keys.alive("world-model", "ssl-vision"))
    world = VisionWorld(session, keys, args, field)
    if args.source == "ssl-tracker":  # the objects from the tracker, the field from vision's geometry
        sockets = {open_socket(parse_address(args.tracker_address), args.interface): world.tracked}
        try:
            sockets[open_socket(parse_address(args.vision_address), args.interface)] = world.geometry
        except OSError as exc:  # no vision on this network: the field stays what it is
            print(f"warning: no geometry from {args.vision_address} ({exc}); the field stays Division A",
                  file=sys.stderr)  # fmt: skip
    else:
        sockets = {open_socket(parse_address(args.vision_address), args.interface): world.vision}
    if args.referee_address != "none":
        sockets[open_socket(parse_address(args.referee_address), args.interface)] = world.referee
    timed = {world.vision, world.tracked}  # these take the datagram's arrival
    start = time.monotonic()
    try:
        while not stop.is_set() and (args.duration <= 0 or time.monotonic() - start < args.duration):
            ready, _, _ = select.select(list(sockets), [], [], RECEIVE_TIMEOUT_S)
            for sock in ready:
                payload, arrival_s = receive(sock)
                take = sockets[sock]
                if take in timed:
                    take(payload, world.clock_s(arrival_s))
                else:
                    take(payload)
    finally:
        for sock in sockets:
            sock.close()
        token.undeclare()
    return {**world.stats, "wall_time_s": round(time.monotonic() - start, 3)}


def replay_log(session, keys, args, field: Field) -> dict:
    """Play the log at ``--log`` through the same decoders and tracker, its receive times honoured
    at ``--speed``; a corrupt or truncated record ends the replay, reported with its byte offset.
    ``--log-objects tracker`` takes the objects from the log's tracker records instead of its raw
    vision (whose geometry still gives the field)."""
    stop = transport.stop_event()
    token = transport.token(session, keys.alive("world-model", "log"))
    world = VisionWorld(session, keys, args, field)
    if args.log_objects == "tracker":  # a tracker's records for the objects; vision only for the field's geometry
        takes = {ssl_log.TRACKER: world.tracked, ssl_log.VISION: world.geometry, ssl_log.REFEREE: world.referee}
    else:
        takes = {ssl_log.VISION: world.vision, ssl_log.REFEREE: world.referee}
    timed = {world.vision, world.tracked}  # these take the log's own receive time: any --speed, the same frames
    start, first_ns, skipped, error = time.monotonic(), None, 0, None
    try:
        for t_ns, kind, payload in ssl_log.records(args.log):
            first_ns = t_ns if first_ns is None else first_ns
            wait = (t_ns - first_ns) * 1e-9 / args.speed - (time.monotonic() - start)
            if (wait > 0 and stop.wait(wait)) or stop.is_set() or _past(args, start):
                break
            take = takes.get(kind)
            if take is None:
                skipped += 1  # the other source of objects, and legacy types
            elif take in timed:
                take(payload, t_ns * 1e-9)
            else:
                take(payload)
    except (ssl_log.LogError, OSError) as exc:
        error = f"{args.log}: {exc}"
        print(f"error: log replay stopped: {error}", file=sys.stderr)
        world.events_pub.put(encode(Event("rejected_message", world.frame, 0.0, (), f"log: {exc}"[:200])))
    finally:
        token.undeclare()
    return {**world.stats, "skipped_records": skipped, "log_error": error,
            "wall_time_s": round(time.monotonic() - start, 3)}  # fmt: skip


def _past(args, start: float) -> bool:
    return args.duration > 0 and time.monotonic() - start >= args.duration

"""``team-planner record`` and ``team-planner review``: the team on a Rerun recording, and a summary read back from it.

``record`` subscribes to the team's world frames, commands, events and liveliness tokens like any
other process (bounded FIFO channels, drained in its own loop; nothing runs in a Zenoh callback)
and logs them to one Rerun recording (application id ``team-planner``): a ``.rrd`` file, and with
``--spawn`` or ``--viewer URL`` also a live viewer. Rerun is imported only here, and only when one
of these two commands runs: the world model and the agents never load it.

Timelines come from the data, never from the wall clock: ``frame`` (sequence) is the world frame
a row belongs to (for a command, the frame it answers) and ``world_time`` (duration) that frame's
``capture_time_s``. Rows are buffered and sent every :data:`FLUSH_S` as columns
(``send_columns``, one call per entity), interleaved with draining the subscribers: one ``rr.log``
per robot and message would cost more than the team's whole frame budget at 128 Hz. Only the rare
events and the optional flow field use ``rr.log`` (from this one thread). Things that never change
(field lines, class labels, series names) are logged once, static.

Entity layout (world frame of the SSL field, m; the 2D view draws y downwards, so ``field``,
``world`` and ``robots`` carry a static mirror transform that shows y up; the data are unchanged):

- ``field/outline``, ``field/center_line``, ``field/center_circle``, ``field/goals``,
  ``field/defense_areas``: the field markings (static LineStrips2D, from the first frame's Field).
- ``field/inflated/boundary``, ``field/inflated/defense_areas``: the plates the planner's flow
  avoids, field shrunk and defense areas grown by robot radius + margin (``RobustParams.margin_m``).
- ``world/ball``: Points2D, one row per frame with a ball.
- ``world/ours``, ``world/opponents``: Points2D of every robot per frame, ``class_ids`` = robot id
  (a static AnnotationContext gives each id its label, ``B3`` or ``Y3``, and its team's colour);
  ``world/ours/heading``, ``world/opponents/heading``: Arrows2D of the headings.
- ``world/opponents/shapes``: LineStrips2D, the ellipse each opponent's ``shape`` asks the planner
  to avoid (at most :data:`SHAPE_HZ` rows per second of world time).
- ``robots/<id>/target``: Points2D at the commanded target; its label (the role) on the rows where
  the role changes.
- ``robots/<id>/velocity``: Arrows2D from the robot's pose in the answered frame along the
  commanded world-frame velocity (1 m of arrow per m/s).
- ``robots/<id>/preview``: LineStrips2D, the arc of the commanded unicycle (forward speed, yaw
  rate) held for :data:`PREVIEW_S` from that pose. This is the command's arc, not the planner's full
  path (the planner replans every frame).
- These three at most :data:`COMMAND_VISUAL_HZ` rows per second of world time per robot (and on
  every role change); the metrics below take every command.
- ``robots/<id>/flow_path``: LineStrips2D, the path the planner's flow field leads the robot along
  from its pose towards its target (:func:`flow_path`, up to :data:`PATH_LENGTH_M`), :data:`PATH_HZ`
  rows per second: the flow alone, without the robust mode's braking, escapes and detours.
- ``robots/<id>/trail``: LineStrips2D, the positions actually driven over the last
  :data:`TRAIL_S` (sampled at :data:`TRAIL_SAMPLE_HZ`, :data:`TRAIL_HZ` rows per second).
- ``robots/<id>/flow`` (``--flow-field ID`` only): Arrows2D, the direction of the robust planner's
  flow (``team_planner.kernel.flow`` on the soft shapes and plates of ``robust.with_obstacles``)
  towards the robot's current target on a 15 x 15 grid over 3 x 3 m around it, heading as the
  robot's; grid points inside a soft shape are left out; :data:`FLOW_HZ` rows per second.
- ``metrics/<metric>/<id>``: Scalars (one series per robot, so a view of ``metrics/<metric>/**``
  compares the robots; Rerun's entity filters only support a ``/**`` suffix), from world frames:
  ``speed_mps`` (measured), ``yaw_rate_radps`` (measured), ``clearance_m`` (centre distance to the
  nearest other robot, ours or theirs, minus both radii: a cheap approximation that ignores the
  swept shapes, the ball and the field boundary); from commands: ``compute_ms`` (the agent's
  ``compute_time_s``), ``latency_ms`` (receive time here minus the answered frame's
  ``publish_time_s``; a command is stamped when this loop takes it from its FIFO, so the stamp is
  late by at most the time since the FIFO was last seen empty, about a millisecond; commands whose
  bound exceeds :data:`LATENCY_BOUND_S`, e.g. the backlog while rerun loads, and STALE stops are
  left out).
- ``events``: TextLog, one line ``<kind> robots=<ids> frame=<f>: <detail>`` per event: the world
  model's contacts and rejected messages, agents' stale-world reports, agents and other processes
  joining and leaving (liveliness), stale stops (the first STALE command of a silence), payloads
  this recorder rejected (at most one line per second and source, with a count).

A default blueprint (the field, time series of speed, latency, compute and clearance, the event
log) goes with the recording. ``review`` reads a file back with Rerun's chunk reader
(``rerun.chunk.RrdReader(...).stream()``, which also reads a file cut short by a kill) and prints,
per robot, the distance driven, time in each role, closest approach, contacts, latency p50/p99 and
the world frames it left unanswered.

Rerun's usage analytics are off in these processes: rerun 0.41 skips them when ``CI`` is set in the
environment (its documented user-level switch is ``rerun analytics disable``), and its trace
telemetry only runs with ``TELEMETRY_ENABLED=true``; both are set before rerun is imported, and a
viewer spawned from here inherits them.
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
import time
import warnings
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import transport
from team_planner.protocol import (
    Event,
    Keys,
    ProtocolError,
    RobotCommand,
    WorldState,
    decode_command,
    decode_event,
    decode_world,
)
from team_planner.stats import percentiles

APPLICATION_ID = "team-planner"
FLUSH_S = 1.0  # wall time between column flushes: what a live viewer lags by, and a kill loses, at most
FRAME_MEMORY = 1024  # world frames remembered for the commands that answer them (8 s at 128 Hz)
SHAPE_HZ = 20.0  # rows per second of world time, at most: opponents' shapes
COMMAND_VISUAL_HZ = 32.0  # ... each robot's target, velocity arrow and command arc
PREVIEW_S, PREVIEW_POINTS = 1.0, 11
TRAIL_S, TRAIL_SAMPLE_HZ, TRAIL_HZ = 2.0, 20.0, 10.0
FLOW_HZ, FLOW_GRID, FLOW_SPAN_M = 4.0, 15, 3.0
PATH_HZ, PATH_STEP_M, PATH_LENGTH_M = 2.0, 0.06, 1.5  # the flow path ahead of each robot
ELLIPSE_POINTS = 16
HEADING_ARROW_M = 0.15
BALL_RADIUS_M = 0.0215  # SSL ball: 43 mm across
CENTER_CIRCLE_RADIUS_M = 0.5
GOAL_DEPTH_M = 0.18
REJECT_LOG_PERIOD_S = 1.0
CLOSE_TIMEOUT_S = 3.0  # `sim` gives its children 5 s to stop
LATENCY_BOUND_S = 0.02  # a command whose receive time may be later than this is left out of latency_ms
QUEUE = {"world": 4096, "commands": 16384, "events": 4096}  # FIFO depths: 32 s of frames, 11 s of 11 robots at 128 Hz
BLUE, YELLOW = (40, 110, 255), (250, 210, 30)
CONTACT_KINDS = ("contact_robot_robot", "contact_robot_ball", "left_field", "defense_area")
LEVELS = {kind: "WARN" for kind in (*CONTACT_KINDS, "stale_world", "stale_stop")}
LEVELS.update(rejected_message="ERROR")
EVENT_LINE = re.compile(r"^(?P<kind>[a-z_]+) robots=(?P<ids>[0-9,]*) frame=(?P<frame>\d+): ")
MIRROR_Y = True  # the 2D view draws y down; show the SSL frame (y up) instead


def quiet_environment(env: dict | None = None) -> dict:
    """``env`` (default ``os.environ``, changed in place) with Rerun's analytics and telemetry off."""
    env = os.environ if env is None else env
    env["TELEMETRY_ENABLED"] = "false"  # rerun's OpenTelemetry tracing (off unless "true")
    env.setdefault("CI", "1")  # rerun 0.41's analytics pipeline does not start when CI is set
    env.pop("FORCE_RERUN_ANALYTICS", None)
    return env


def import_rerun():
    """``rerun``, imported with analytics and telemetry off (lazily: no other command pays for it)."""
    quiet_environment()
    import rerun

    return rerun


# ---------------------------------------------------------------------------------------------
# command line


def add_parser(commands) -> None:
    p = commands.add_parser("record", help="record the team to a Rerun file (and/or a live viewer)")
    p.add_argument("--out", metavar="FILE.rrd", help="Rerun file to write (overwritten)")
    p.add_argument("--spawn", action="store_true", help="also spawn a Rerun viewer and stream to it")
    p.add_argument(
        "--viewer", metavar="URL", help="also stream to a running viewer, e.g. rerun+http://127.0.0.1:9876/proxy"
    )
    p.add_argument("--duration", type=float, default=0.0, help="stop after this many wall-clock seconds (0: never)")
    p.add_argument("--flow-field", type=int, metavar="ROBOT_ID", help="also log the flow field around this robot")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON line at the end")
    transport.add_arguments(p)
    p.set_defaults(run=run)
    r = commands.add_parser("review", help="per-robot summary of a Rerun recording made by `record`")
    r.add_argument("file", metavar="FILE.rrd")
    r.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    r.set_defaults(run=run_review)


def run(args) -> int:
    if not args.out and not args.spawn and not args.viewer:
        print("error: give --out FILE.rrd, --spawn or --viewer URL", file=sys.stderr)
        return 2
    if args.out and not Path(args.out).resolve().parent.is_dir():
        print(f"error: no directory for {args.out}", file=sys.stderr)
        return 2
    stop = transport.stop_event()  # before the slow imports: a SIGTERM meanwhile still ends cleanly
    keys = transport.keys_from_args(args)
    with transport.open_session(transport.config_from_args(args)) as session:
        subs = subscribe(session, keys)  # first, so what is published while rerun loads waits in the FIFOs
        rr = import_rerun()
        rec = open_recording(rr, keys, args.out, spawn=args.spawn, viewer=args.viewer)
        recorder = Recorder(rr, rec, keys, flow_robot=args.flow_field)
        summary = serve(session, recorder, subs, keys, args.duration, stop)
    if args.out:
        summary["out"] = args.out
        summary["bytes"] = os.path.getsize(args.out) if os.path.exists(args.out) else 0
    print(summary_line(summary))
    if args.json:
        print(json.dumps(summary))
    return 0


def open_recording(rr, keys: Keys, out: str | None, spawn: bool = False, viewer: str | None = None, port: int = 9876):
    """A recording stream writing to ``out`` and/or viewers, with the default blueprint sent."""
    rec = rr.RecordingStream(APPLICATION_ID)
    rec.set_log_time_enabled(False)  # timelines from the data only
    rec.set_log_tick_enabled(False)
    sinks = [rr.FileSink(out)] if out else []
    if spawn:
        rr.spawn(port=port, connect=False)
        sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{port}/proxy"))
    if viewer:
        sinks.append(rr.GrpcSink(viewer))
    rec.set_sinks(*sinks)
    rec.send_recording_name(f"{keys.root}")
    rec.send_blueprint(default_blueprint(), make_active=True, make_default=True)
    return rec


def default_blueprint():
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial2DView(name="field", origin="/", contents=["+ /field/**", "+ /world/**", "+ /robots/**"]),
            rrb.Vertical(
                rrb.TimeSeriesView(name="speed, m/s", origin="/metrics/speed_mps"),
                rrb.TimeSeriesView(name="frame to command latency, ms", origin="/metrics/latency_ms"),
                rrb.TimeSeriesView(name="planner compute, ms", origin="/metrics/compute_ms"),
                rrb.TimeSeriesView(name="clearance, m", origin="/metrics/clearance_m"),
                rrb.TextLogView(name="events", origin="/events"),
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="world_time"),
    )


def subscribe(session, keys: Keys) -> dict:
    """The recorder's subscribers: bounded FIFO channels (read in :func:`serve`'s loop) and liveliness."""
    return {
        "world": transport.Queued(session, keys.world, QUEUE["world"]),
        "commands": transport.Queued(session, keys.commands, QUEUE["commands"]),
        "events": transport.Queued(session, keys.events, QUEUE["events"]),
        "alive": transport.AliveTracker(session, keys),
    }


def serve(session, recorder: Recorder, subs: dict, keys: Keys, duration_s: float = 0.0, stop=None) -> dict:
    """Record until ``stop`` is set (SIGINT/SIGTERM) or ``duration_s`` of wall time has passed; the summary.

    One loop does everything: drain the FIFOs, then one pending ``send_columns`` (a flush is spread
    over many turns so receive times stay fresh), or sleep 1 ms when there was nothing to do.
    """
    stop = transport.stop_event() if stop is None else stop
    token = transport.token(session, keys.alive("recorder", str(os.getpid())))
    print(f"# recording {keys.root}", file=sys.stderr, flush=True)
    started = time.monotonic()
    end = started + duration_s if duration_s > 0 else float("inf")
    jobs: deque = deque()
    last_flush = started
    drain = _Drain(recorder, subs)
    while not stop.is_set() and time.monotonic() < end:
        busy = drain()
        if jobs:
            jobs.popleft()()  # one send_columns, then back to the subscribers
        elif time.monotonic() - last_flush >= FLUSH_S:
            jobs.extend(recorder.flush_jobs())
            last_flush = time.monotonic()
        elif not busy:
            time.sleep(0.001)
    drain()
    token.undeclare()
    for job in jobs:
        job()
    recorder.close()
    summary = recorder.summary()
    summary["wall_time_s"] = round(time.monotonic() - started, 3)
    return summary


class _Drain:
    """Takes every sample waiting on the subscribers and stamps its receive time.

    A FIFO sample was received somewhere between the last time its channel was seen empty and the
    moment it is taken; that interval bounds the error of the stamp and goes with each command (the
    recorder leaves latencies with a bound above :data:`LATENCY_BOUND_S` out).
    """

    def __init__(self, recorder: Recorder, subs: dict):
        self.recorder, self.subs = recorder, subs
        self.commands_empty_at = time.time()

    def __call__(self) -> bool:
        recorder, subs = self.recorder, self.subs
        busy = False
        for kind, name, joined in subs["alive"].poll():  # first: stamped with the frames seen before them
            busy = True
            recorder.on_alive(kind, name, joined)
        while (s := subs["world"].take()) is not None:
            busy = True
            recorder.ingest_world(s[1], time.time())
        while (s := subs["commands"].take()) is not None:
            busy = True
            now = time.time()
            recorder.ingest_command(*s, now, now - self.commands_empty_at)
        self.commands_empty_at = time.time()
        while (s := subs["events"].take()) is not None:
            busy = True
            recorder.ingest_event(s[1])
        return busy


def summary_line(s: dict) -> str:
    where = f" to {s['out']} ({s.get('bytes', 0) / 1e6:.2f} MB)" if s.get("out") else ""
    return (
        f"record: {s['frames']} frames, {s['commands']} commands, {s['events']} events logged{where}; "
        f"{s['dropped_frames']} frames dropped (gaps in frame numbers), {s['rejected']} rejected payloads"
    )


# ---------------------------------------------------------------------------------------------
# the recorder: decoded messages in, Rerun columns out (no Zenoh here, so a benchmark can drive it)


@dataclass
class _Frame:
    capture_s: float
    publish_s: float
    poses: dict  # robot id -> (x, y, theta)


class _Rows:
    """The rows of one entity waiting to be sent: both timelines and the values."""

    __slots__ = ("frames", "times", "values")

    def __init__(self):
        self.frames: list[int] = []
        self.times: list[float] = []
        self.values: list = []

    def add(self, frame: int, t: float, value) -> None:
        self.frames.append(frame)
        self.times.append(t)
        self.values.append(value)


@dataclass
class _RobotLog:
    """What the recorder keeps per robot of ours between messages."""

    role: str | None = None
    stale: bool = False
    target: complex | None = None
    visual_t: float = -math.inf  # world time of the last target/velocity/preview row
    path_t: float = -math.inf  # world time of the last flow path
    trail: deque = field(default_factory=lambda: deque(maxlen=int(TRAIL_S * TRAIL_SAMPLE_HZ) + 1))
    rows: dict = field(default_factory=dict)  # entity path -> _Rows


class Recorder:
    """Turns decoded team messages into Rerun rows; :meth:`flush_jobs` sends them as columns.

    ``rr`` is the imported rerun module and ``rec`` the recording stream. All methods run on the
    caller's one thread. ``recv_s`` arguments are wall-clock receive times (Unix epoch, s).
    """

    def __init__(self, rr, rec, keys: Keys, flow_robot: int | None = None):
        self.rr, self.rec, self.keys = rr, rec, keys
        self.flow_robot = flow_robot
        self.stats = {"frames": 0, "commands": 0, "events": 0, "rejected": 0, "stale_stops": 0, "latency_unknown": 0}
        self.event_kinds: dict[str, int] = {}
        self._frames: dict[int, _Frame] = {}
        self._frame_order: deque = deque()
        self._first_frame: int | None = None
        self._last_frame = 0
        self._last_capture = 0.0
        self._field = None
        self._classes: dict[str, set[int]] = {"world/ours": set(), "world/opponents": set()}
        self._robots: dict[int, _RobotLog] = {}
        self._world: dict[str, _Rows] = {}
        self._series: set[str] = set()  # metric entities whose static series name is logged
        self._shape_t = self._trail_t = self._trail_sample_t = self._flow_t = -math.inf
        self._rejects: dict[str, list] = {}  # source -> [last logged wall time, suppressed count]
        self._planners: dict = {}  # robot id -> an agents.core.Agent, for the obstacles its planner sees
        ours, theirs = (BLUE, YELLOW) if keys.team == "blue" else (YELLOW, BLUE)
        self._colors = {"world/ours": ours, "world/opponents": theirs}
        self._static_world()
        self._warm_up()

    # -- payloads ------------------------------------------------------------------------------

    def ingest_world(self, payload: bytes, recv_s: float) -> None:
        try:
            world = decode_world(payload)
        except ProtocolError as exc:
            self.on_rejected("world", str(exc))
            return
        self.on_world(world, recv_s)

    def ingest_command(self, key: str, payload: bytes, recv_s: float, recv_bound_s: float = 0.0) -> None:
        try:
            robot_id = self.keys.robot_id_from_command_key(key)
            command = decode_command(payload)
            if command.robot_id != robot_id:
                raise ProtocolError(f"command for robot {command.robot_id} published on robot {robot_id}'s key")
        except ProtocolError as exc:
            self.on_rejected("command", str(exc))
            return
        self.on_command(command, recv_s, recv_bound_s)

    def ingest_event(self, payload: bytes) -> None:
        try:
            event = decode_event(payload)
        except ProtocolError as exc:
            self.on_rejected("event", str(exc))
            return
        self.on_event(event)

    # -- messages ------------------------------------------------------------------------------

    def on_world(self, w: WorldState, recv_s: float = 0.0) -> None:
        if w.field != self._field:
            self._static_field(w.field)
        f, t = w.frame, w.capture_time_s
        self.stats["frames"] += 1
        self._first_frame = f if self._first_frame is None else min(self._first_frame, f)
        self._last_frame, self._last_capture = max(self._last_frame, f), t
        radius = w.field.robot_radius_m
        if w.ball is not None:
            self._rows("world/ball").add(f, t, (w.ball.x_m, w.ball.y_m))
        ours = np.array([(r.x_m, r.y_m, r.theta_rad, r.vx_mps, r.vy_mps, r.yaw_rate_radps) for r in w.robots])
        ours = ours.reshape(-1, 6)
        ids = np.array([r.id for r in w.robots], dtype=np.uint16)
        theirs = np.array([(o.x_m, o.y_m, o.theta_rad) for o in w.opponents]).reshape(-1, 3)
        their_ids = np.array([o.id for o in w.opponents], dtype=np.uint16)
        self._add_team("world/ours", f, t, ids, ours[:, :3])
        self._add_team("world/opponents", f, t, their_ids, theirs)
        if t - self._shape_t >= 1.0 / SHAPE_HZ - 1e-6 and w.opponents:
            self._shape_t = t
            self._rows("world/opponents/shapes").add(f, t, [_ellipse(o.shape) for o in w.opponents])
        clearance = _clearance(ours[:, :2], theirs[:, :2], radius)
        speed = np.hypot(ours[:, 3], ours[:, 4])
        sample = t - self._trail_sample_t >= 1.0 / TRAIL_SAMPLE_HZ - 1e-6
        emit = t - self._trail_t >= 1.0 / TRAIL_HZ - 1e-6
        self._trail_sample_t = t if sample else self._trail_sample_t
        self._trail_t = t if emit else self._trail_t
        poses = {}
        for i, robot_id in enumerate(ids.tolist()):
            log = self._robot(robot_id)
            x, y = ours[i, 0], ours[i, 1]
            poses[robot_id] = (x, y, ours[i, 2])
            self._metric("speed_mps", robot_id).add(f, t, speed[i])
            self._metric("yaw_rate_radps", robot_id).add(f, t, ours[i, 5])
            self._metric("clearance_m", robot_id).add(f, t, clearance[i])
            if sample:
                log.trail.append((x, y))
            if emit and log.trail:
                strip = np.array(log.trail if sample else [*log.trail, (x, y)])  # ending where the robot is
                log.rows.setdefault(f"robots/{robot_id}/trail", _Rows()).add(f, t, strip)
        self._remember(f, _Frame(t, w.publish_time_s, poses))
        for robot_id, pose in poses.items():
            log = self._robots[robot_id]
            if log.target is not None and t - log.path_t >= 1.0 / PATH_HZ - 1e-6:
                log.path_t = t
                self._log_path(w, robot_id, pose, log)
        if self.flow_robot is not None and self.flow_robot in poses and t - self._flow_t >= 1.0 / FLOW_HZ - 1e-6:
            self._log_flow(w, poses[self.flow_robot])

    def on_command(self, c: RobotCommand, recv_s: float, recv_bound_s: float = 0.0) -> None:
        """``recv_bound_s``: how late ``recv_s`` may be (the command waited in a queue at most that long)."""
        self.stats["commands"] += 1
        info = self._frames.get(c.frame)
        t = info.capture_s if info is not None else self._unknown_frame_time(c.frame)
        log = self._robot(c.robot_id)
        self._metric("compute_ms", c.robot_id).add(c.frame, t, 1e3 * c.compute_time_s)
        if c.status == "STALE":
            if not log.stale:
                self.stats["stale_stops"] += 1
                self._text("stale_stop", (c.robot_id,), c.frame, t, f"{c.status}: {c.reason}")
            log.stale = True
        else:
            log.stale = False
            if info is not None and recv_bound_s <= LATENCY_BOUND_S:
                self._metric("latency_ms", c.robot_id).add(c.frame, t, 1e3 * (recv_s - info.publish_s))
            elif info is not None:
                self.stats["latency_unknown"] += 1
        log.target = complex(c.target_x_m, c.target_y_m)
        role = c.role or "(none)"
        prefix, rows = f"robots/{c.robot_id}", log.rows
        if role != log.role:
            log.role = role
            rows.setdefault(f"{prefix}/target:labels", _Rows()).add(c.frame, t, role)
        elif t - log.visual_t < 1.0 / COMMAND_VISUAL_HZ - 1e-6:
            return  # target, velocity and preview at most COMMAND_VISUAL_HZ (the metrics above: every command)
        log.visual_t = t
        rows.setdefault(f"{prefix}/target", _Rows()).add(c.frame, t, (c.target_x_m, c.target_y_m))
        pose = None if info is None else info.poses.get(c.robot_id)
        if pose is not None:
            rows.setdefault(f"{prefix}/velocity", _Rows()).add(c.frame, t, (pose[0], pose[1], c.vx_mps, c.vy_mps))
            preview = (*pose, c.forward_speed_mps, c.yaw_rate_radps)
            rows.setdefault(f"{prefix}/preview", _Rows()).add(c.frame, t, preview)

    def on_event(self, e: Event) -> None:
        self.stats["events"] += 1
        self.event_kinds[e.kind] = self.event_kinds.get(e.kind, 0) + 1
        info = self._frames.get(e.frame)
        t = e.time_s if e.time_s > 0 else info.capture_s if info is not None else self._unknown_frame_time(e.frame)
        self._text(e.kind, e.robot_ids, e.frame, t, e.detail)

    def on_alive(self, kind: str, name: str, joined: bool) -> None:
        verb = "joined" if joined else "left"
        if kind == "agent" and name.isdigit():
            self._text(f"agent_{verb}", (int(name),), self._last_frame, self._last_capture, f"agent {name} {verb}")
        else:
            self._text(f"process_{verb}", (), self._last_frame, self._last_capture, f"{kind}/{name} {verb}")

    def on_rejected(self, source: str, reason: str) -> None:
        """A payload this recorder could not decode: counted, and logged at most once a second per source."""
        self.stats["rejected"] += 1
        last = self._rejects.setdefault(source, [-math.inf, 0])
        now = time.monotonic()
        if now - last[0] < REJECT_LOG_PERIOD_S:
            last[1] += 1
            return
        more = f" (+{last[1]} more since the last line)" if last[1] else ""
        last[0], last[1] = now, 0
        self._text("rejected_message", (), self._last_frame, self._last_capture, f"{source}: {reason}{more}")

    # -- output --------------------------------------------------------------------------------

    def flush_jobs(self) -> list:
        """Callables, one ``send_columns`` each, for every row buffered so far (the buffers restart)."""
        jobs = []
        world, self._world = self._world, {}
        for path, rows in world.items():
            jobs.append(self._world_job(path, rows))
        for log in self._robots.values():
            rows_by_path, log.rows = log.rows, {}
            for path, rows in rows_by_path.items():
                jobs.append(self._robot_job(path, rows))
        return jobs

    def close(self) -> None:
        """Write everything out and close the sinks (the file gets its footer)."""
        for job in self.flush_jobs():
            job()
        self.rec.flush(timeout_sec=CLOSE_TIMEOUT_S)  # bounded: an unreachable viewer must not hold the file up
        self.rec.disconnect()

    def summary(self) -> dict:
        first = self._first_frame
        span = 0 if first is None else self._last_frame - first + 1
        return {
            **self.stats,
            "dropped_frames": max(span - self.stats["frames"], 0),
            "frame_range": [first, self._last_frame if first is not None else None],
            "robots": sorted(self._robots),
            "event_kinds": dict(sorted(self.event_kinds.items())),
        }

    # -- internals -----------------------------------------------------------------------------

    def _unknown_frame_time(self, frame: int) -> float:
        """World time for a frame this recorder has not (or no longer) seen: 0 before the first one."""
        return 0.0 if self._first_frame is None or frame < self._first_frame else self._last_capture

    def _rows(self, path: str) -> _Rows:
        rows = self._world.get(path)
        if rows is None:
            rows = self._world[path] = _Rows()
        return rows

    def _robot(self, robot_id: int) -> _RobotLog:
        log = self._robots.get(robot_id)
        if log is None:
            log = self._robots[robot_id] = _RobotLog()
        return log

    def _metric(self, metric: str, robot_id: int) -> _Rows:
        path = f"metrics/{metric}/{robot_id}"
        rows = self._world.get(path)
        if rows is None:
            rows = self._world[path] = _Rows()
            if path not in self._series:
                self._series.add(path)
                self.rr.log(path, self.rr.SeriesLines(names=[f"robot {robot_id}"]), static=True, recording=self.rec)
        return rows

    def _add_team(self, path: str, f: int, t: float, ids: np.ndarray, poses: np.ndarray) -> None:
        if not len(ids):
            return
        self._rows(path).add(f, t, (ids, poses))
        known = self._classes[path]
        if not known.issuperset(ids.tolist()):
            known.update(ids.tolist())
            self._static_classes(path)

    def _remember(self, frame: int, info: _Frame) -> None:
        if frame not in self._frames:
            self._frame_order.append(frame)
        self._frames[frame] = info
        while len(self._frame_order) > FRAME_MEMORY:
            self._frames.pop(self._frame_order.popleft(), None)

    def _index(self, rows: _Rows):
        rr = self.rr
        return [
            rr.TimeColumn("frame", sequence=np.asarray(rows.frames, dtype=np.int64)),
            rr.TimeColumn("world_time", duration=np.asarray(rows.times, dtype=np.float64)),
        ]

    def _send(self, path: str, rows: _Rows, columns) -> None:
        self.rr.send_columns(path, indexes=self._index(rows), columns=columns, recording=self.rec)

    def _world_job(self, path: str, rows: _Rows):
        rr = self.rr
        if path.startswith("metrics/"):
            return lambda: self._send(path, rows, rr.Scalars.columns(scalars=np.asarray(rows.values, dtype=np.float64)))
        if path == "world/ball":
            return lambda: self._send(path, rows, rr.Points2D.columns(positions=np.asarray(rows.values)))
        if path == "world/opponents/shapes":

            def shapes():
                strips = [strip for row in rows.values for strip in row]
                self._send(path, rows, rr.LineStrips2D.columns(strips=strips).partition([len(r) for r in rows.values]))

            return shapes

        def team():  # world/ours, world/opponents: points and heading arrows, one row per frame
            ids = np.concatenate([r[0] for r in rows.values])
            poses = np.concatenate([r[1] for r in rows.values])
            lengths = [len(r[0]) for r in rows.values]
            heading = HEADING_ARROW_M * np.stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])], axis=1)
            points = rr.Points2D.columns(positions=poses[:, :2], class_ids=ids).partition(lengths)
            arrows = rr.Arrows2D.columns(origins=poses[:, :2], vectors=heading, class_ids=ids).partition(lengths)
            self._send(path, rows, points)
            self._send(f"{path}/heading", rows, arrows)

        return team

    def _robot_job(self, path: str, rows: _Rows):
        rr = self.rr
        kind = path.rsplit("/", 1)[1]
        if kind == "target:labels":
            return lambda: self._send(path[: -len(":labels")], rows, rr.Points2D.columns(labels=rows.values))
        if kind == "target":
            return lambda: self._send(path, rows, rr.Points2D.columns(positions=np.asarray(rows.values)))
        if kind == "velocity":

            def velocity():
                v = np.asarray(rows.values)
                self._send(path, rows, rr.Arrows2D.columns(origins=v[:, :2], vectors=v[:, 2:]))

            return velocity
        if kind == "preview":

            def preview():
                arcs = unicycle_arcs(np.asarray(rows.values), PREVIEW_S, PREVIEW_POINTS)
                self._send(path, rows, rr.LineStrips2D.columns(strips=list(arcs)).partition([1] * len(arcs)))

            return preview
        # trail
        return lambda: self._send(
            path, rows, rr.LineStrips2D.columns(strips=rows.values).partition([1] * len(rows.values))
        )

    def _text(self, kind: str, robot_ids, frame: int, t: float, detail: str) -> None:
        rr = self.rr
        self.rec.set_time("frame", sequence=int(frame))
        self.rec.set_time("world_time", duration=float(t))
        text = f"{kind} robots={','.join(str(i) for i in robot_ids)} frame={int(frame)}: {detail}"
        rr.log("events", rr.TextLog(text, level=LEVELS.get(kind, "INFO")), recording=self.rec)

    def _static(self, path: str, *parts) -> None:
        self.rr.log(path, *parts, static=True, recording=self.rec)

    def _warm_up(self) -> None:
        """Run the column builders once (their first call imports and compiles a lot, ~0.1-0.5 s) now,
        not in the middle of the first flush while commands queue up."""
        rr, z = self.rr, np.zeros((1, 2))
        import team_planner.robust  # noqa: F401 (used by the static field and the flow field)

        rr.TimeColumn("frame", sequence=[0])
        rr.TimeColumn("world_time", duration=[0.0])
        rr.Scalars.columns(scalars=[0.0])
        rr.Points2D.columns(positions=z, class_ids=[0], labels=["x"]).partition([1])
        rr.Arrows2D.columns(origins=z, vectors=z, class_ids=[0]).partition([1])
        rr.LineStrips2D.columns(strips=[np.zeros((2, 2))]).partition([1])
        rr.TextLog("x", level="INFO")

    def _static_world(self) -> None:
        rr = self.rr
        if MIRROR_Y:
            for root in ("field", "world", "robots"):
                self._static(root, rr.Transform3D(scale=[1.0, -1.0, 1.0]))
        self._static("world/ball", rr.Points2D.from_fields(radii=[BALL_RADIUS_M], colors=[(255, 140, 0)]))
        for path in ("world/ours/heading", "world/opponents/heading"):
            self._static(path, rr.Arrows2D.from_fields(show_labels=False))  # the points carry the labels
        self._static(
            "world/opponents/shapes", rr.LineStrips2D.from_fields(colors=[(*self._colors["world/opponents"], 160)])
        )

    def _static_classes(self, path: str) -> None:
        rr = self.rr
        letter = "B" if self._colors[path] == BLUE else "Y"
        infos = [rr.ClassDescription(info=(i, f"{letter}{i}", self._colors[path])) for i in sorted(self._classes[path])]
        self._static(path, rr.AnnotationContext(infos))

    def _static_field(self, f) -> None:
        """Field markings and the planner's inflated limits, once per field geometry."""
        rr = self.rr
        from team_planner.obstacles import defense_area, field_boundary
        from team_planner.robust import RobustParams

        self._field = f
        for path in ("world/ours", "world/opponents"):
            self._static(path, rr.Points2D.from_fields(radii=[f.robot_radius_m], show_labels=True))
        hx, hy = f.length_m / 2, f.width_m / 2
        white, orange = (230, 230, 230), (255, 150, 60)
        lines = {
            "field/outline": [_rect(-hx, hx, -hy, hy)],
            "field/center_line": [[(0.0, -hy), (0.0, hy)]],
            "field/center_circle": [_circle(0.0, 0.0, CENTER_CIRCLE_RADIUS_M)],
            "field/goals": [_goal(s * hx, s, f.goal_width_m / 2) for s in (-1, 1)],
            "field/defense_areas": [
                _rect(*sorted((s * hx, s * (hx - f.defense_depth_m))), -f.defense_width_m / 2, f.defense_width_m / 2)
                for s in (-1, 1)
            ],
        }
        for path, strips in lines.items():
            self._static(path, rr.LineStrips2D(strips, colors=[white], radii=[0.01]))
        clearance = f.robot_radius_m + RobustParams().margin_m
        plates = {
            "field/inflated/boundary": field_boundary(f.length_m, f.width_m, clearance),
            "field/inflated/defense_areas": [
                defense_area(complex(s * hx, 0.0), f.defense_depth_m, f.defense_width_m, clearance) for s in (-1, 1)
            ],
        }
        for path, parts in plates.items():
            segments = [seg for p in (parts if isinstance(parts, list) else [parts]) for seg in _plate_segments(p)]
            self._static(path, rr.LineStrips2D(segments, colors=[orange], radii=[0.005]))

    def _log_path(self, w: WorldState, robot_id: int, pose, log) -> None:
        """The path the flow field would lead the robot along from here (rr.log: PATH_HZ per robot)."""
        points = flow_path(w, robot_id, pose, log.target, log.role, self._planners)
        self.rec.set_time("frame", sequence=w.frame)
        self.rec.set_time("world_time", duration=w.capture_time_s)
        strip = self.rr.LineStrips2D([points], colors=[(120, 200, 255)], radii=[0.008])
        self.rr.log(f"robots/{robot_id}/flow_path", strip, recording=self.rec)

    def _log_flow(self, w: WorldState, pose) -> None:
        """The robust planner's flow direction on a grid around the flow robot (rr.log: a few per second)."""
        log = self._robots.get(self.flow_robot)
        if log is None or log.target is None:
            return  # no command yet: no target to flow to
        self._flow_t = w.capture_time_s
        origins, vectors = flow_field(w, self.flow_robot, pose, log.target, log.role, self._planners)
        rr = self.rr
        self.rec.set_time("frame", sequence=w.frame)
        self.rec.set_time("world_time", duration=w.capture_time_s)
        arrows = rr.Arrows2D(origins=origins, vectors=vectors, colors=[(150, 220, 150)], radii=[0.006])
        rr.log(f"robots/{self.flow_robot}/flow", arrows, recording=self.rec)


# ---------------------------------------------------------------------------------------------
# geometry (numpy, no Rerun)


def unicycle_arcs(rows: np.ndarray, horizon_s: float, points: int) -> np.ndarray:
    """The path of a unicycle holding (v, w) for ``horizon_s`` from each pose, (R, points, 2).

    ``rows``: (R, 5) of ``x, y, theta, forward speed v, yaw rate w``; closed form, straight where
    ``|w|`` is tiny.
    """
    x, y, th, v, w = (rows[:, i : i + 1] for i in range(5))
    t = np.linspace(0.0, horizon_s, points)[None, :]
    turning = np.abs(w) > 1e-9
    w_safe = np.where(turning, w, 1.0)
    heading = th + w * t
    dx = np.where(turning, v / w_safe * (np.sin(heading) - np.sin(th)), v * t * np.cos(th))
    dy = np.where(turning, -v / w_safe * (np.cos(heading) - np.cos(th)), v * t * np.sin(th))
    return np.stack([x + dx, y + dy], axis=-1)


def _clearance(ours: np.ndarray, theirs: np.ndarray, radius_m: float) -> np.ndarray:
    """Per robot of ours, centre distance to the nearest other robot (either team) minus both radii."""
    others = np.concatenate([ours, theirs])
    if len(others) < 2 or not len(ours):
        return np.full(len(ours), np.inf)
    d = np.hypot(ours[:, None, 0] - others[None, :, 0], ours[:, None, 1] - others[None, :, 1])
    d[np.arange(len(ours)), np.arange(len(ours))] = np.inf
    return d.min(axis=1) - 2.0 * radius_m


def _ellipse(s, n: int = ELLIPSE_POINTS) -> np.ndarray:
    u = np.linspace(0.0, 2.0 * np.pi, n + 1)
    px, py = s.a_m * np.cos(u), s.b_m * np.sin(u)
    c, sn = math.cos(s.angle_rad), math.sin(s.angle_rad)
    return np.stack([s.cx_m + c * px - sn * py, s.cy_m + sn * px + c * py], axis=1)


def _rect(x0, x1, y0, y1):
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]


def _circle(cx, cy, r, n: int = 48):
    u = np.linspace(0.0, 2.0 * np.pi, n + 1)
    return np.stack([cx + r * np.cos(u), cy + r * np.sin(u)], axis=1)


def _goal(x, side, half_w):
    back = x + side * GOAL_DEPTH_M
    return [(x, -half_w), (back, -half_w), (back, half_w), (x, half_w)]


def _plate_segments(plates) -> list:
    """Each plate (b = 0 ellipse) of an obstacle set as its two end points."""
    ends = np.stack([plates.center - plates.a_m * plates.turn, plates.center + plates.a_m * plates.turn], axis=-1)
    return [[(p.real, p.imag) for p in seg] for seg in ends.reshape(-1, 2)]


def _flow_sets(w: WorldState, robot_id: int, role, agents: dict):
    """The robust planner's obstacle sets for ``robot_id`` in frame ``w``, and its params: the
    agent's own (:meth:`agents.core.Agent.safety_model`), from an Agent kept per robot in ``agents``."""
    from agents.core import Agent, AgentConfig

    agent = agents.setdefault(robot_id, Agent(AgentConfig(robot_id)))
    return agent.safety_model(w, role).static_sets, agent.config.params


def flow_path(w: WorldState, robot_id: int, pose, target: complex, role, agents: dict):
    """Points (K, 2) of the path the flow leads the robot along from ``pose``: steps of
    :data:`PATH_STEP_M` in the flow's direction (following source included) for up to
    :data:`PATH_LENGTH_M` or to the target. The flow alone: the robust mode's braking, escapes
    and detours are not in it.
    """
    from team_planner.kernel import flow

    sets, params = _flow_sets(w, robot_id, role, agents)
    z, heading = complex(pose[0], pose[1]), complex(math.cos(pose[2]), math.sin(pose[2]))
    points = [z]
    with np.errstate(all="ignore"):  # a singular point ends the path
        for _ in range(int(PATH_LENGTH_M / PATH_STEP_M)):
            if abs(target - z) <= PATH_STEP_M:
                points.append(target)
                break
            v = flow(np.array([z]), np.array([heading]), np.array([target]), sets.prepared, params.flow,
                     params.nearest_k)[0][0]  # fmt: skip
            if not np.isfinite(v) or abs(v) < 1e-12:
                break
            heading = v / abs(v)
            z += PATH_STEP_M * heading
            points.append(z)
    return np.array([(p.real, p.imag) for p in points])


def flow_field(w: WorldState, robot_id: int, pose, target: complex, role, agents: dict):
    """Origins and vectors of the flow direction on a grid around ``pose``, (K, 2) each.

    Obstacles as :func:`_flow_sets`; grid points inside a soft shape are dropped.
    """
    from team_planner.kernel import flow

    sets, params = _flow_sets(w, robot_id, role, agents)
    half = FLOW_SPAN_M / 2
    g = np.linspace(-half, half, FLOW_GRID)
    z = (pose[0] + g[None, :] + 1j * (pose[1] + g[:, None])).ravel()
    heading = np.full(z.shape, complex(math.cos(pose[2]), math.sin(pose[2])))
    with np.errstate(all="ignore"):  # singular points (a grid point on the target) come out inf/nan
        velocity, _, distance = flow(z, heading, np.full(z.shape, target), sets.prepared, params.flow, params.nearest_k)
        speed = np.abs(velocity)
        keep = np.isfinite(speed) & (speed > 1e-12)
        if sets.n_soft:
            keep &= distance[:, : sets.n_soft].min(axis=1) > 0
    step = 0.8 * FLOW_SPAN_M / (FLOW_GRID - 1)
    unit = velocity[keep] / speed[keep]
    origins = np.stack([z[keep].real, z[keep].imag], axis=1)
    return origins, step * np.stack([unit.real, unit.imag], axis=1)


# ---------------------------------------------------------------------------------------------
# review: read a recording back with Rerun's chunk reader


@dataclass
class Column:
    """The rows of one component of one entity, sorted by frame.

    ``values`` holds every instance of every row back to back ((K,), (K, 2) or strings) and
    ``lengths`` the instances per row, so row ``i`` owns ``values[offsets[i]:offsets[i + 1]]``.
    """

    frame: np.ndarray  # (R,) int
    time_s: np.ndarray  # (R,) world time, s
    values: np.ndarray
    lengths: np.ndarray  # (R,) int

    def row_of_instance(self) -> np.ndarray:
        return np.repeat(np.arange(len(self.frame)), self.lengths)

    def scalars(self) -> np.ndarray:
        """One value per row (the first instance), for Scalars."""
        starts = np.concatenate([[0], np.cumsum(self.lengths)[:-1]]).astype(int)
        return self.values[starts[self.lengths > 0]]


def load_recording(path: str | Path) -> tuple[dict[str, dict[str, Column]], bool]:
    """Every temporal component of the recording in ``path``: ``{entity: {component: Column}}``.

    Read with Rerun's own chunk reader (``rerun.chunk.RrdReader(path).stream()``), which also reads
    a file whose writer was killed before it could write the footer. Returns the columns and
    whether the footer was there (the recording was closed properly).
    """
    rr = import_rerun()
    import pyarrow as pa
    import pyarrow.compute as pc

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        reader = rr.chunk.RrdReader(str(path))
        recordings = reader.recordings()
    complete = not any("footer" in str(w.message) for w in caught)
    if not recordings:
        raise ValueError(f"{path}: no recording in this file")
    pieces: dict[tuple[str, str], list] = {}
    for chunk in reader.stream(store=recordings[0]):
        if chunk.is_static or chunk.is_empty:
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if "frame" not in names:
            continue
        frames = batch.column("frame").to_numpy(zero_copy_only=False)
        if "world_time" in names:
            times = batch.column("world_time").cast(pa.int64()).to_numpy(zero_copy_only=False) / 1e9
        else:
            times = np.full(len(frames), np.nan)
        for name in names:
            if ":" not in name:
                continue
            column = batch.column(name)
            lengths = pc.fill_null(pc.list_value_length(column), 0).to_numpy(zero_copy_only=False)
            values = column.flatten()
            if pa.types.is_fixed_size_list(values.type):
                size = values.type.list_size
                values = values.flatten().to_numpy(zero_copy_only=False).reshape(-1, size)
            elif pa.types.is_string(values.type) or pa.types.is_large_string(values.type):
                values = np.array(values.to_pylist(), dtype=object)
            elif pa.types.is_integer(values.type) or pa.types.is_floating(values.type):
                values = values.to_numpy(zero_copy_only=False)
            else:
                continue  # nested components (line strips): review does not need them
            pieces.setdefault((chunk.entity_path, name), []).append((frames, times, values, lengths))
    out: dict[str, dict[str, Column]] = {}
    for (entity, name), parts in pieces.items():
        out.setdefault(entity, {})[name] = _sorted_column(parts)
    return out, complete


def _sorted_column(parts: list) -> Column:
    frames = np.concatenate([p[0] for p in parts]).astype(np.int64)
    times = np.concatenate([p[1] for p in parts])
    values = np.concatenate([p[2] for p in parts])
    lengths = np.concatenate([p[3] for p in parts]).astype(np.int64)
    order = np.lexsort((times, frames))
    offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    lens, starts = lengths[order], offsets[order]
    first = np.cumsum(lens) - lens
    index = np.arange(lens.sum()) - np.repeat(first, lens) + np.repeat(starts, lens)
    return Column(frames[order], times[order], values[index], lens)


def review(path: str | Path) -> dict:
    """Per-robot figures of a recording made by ``record`` (see :func:`review_lines`)."""
    data, complete = load_recording(path)
    ours = data.get("/world/ours", {})
    summary: dict = {"file": str(path), "complete": complete, "frames": 0, "world_time_s": None, "robots": {}}
    if "Points2D:positions" not in ours:
        summary.update(commands=0, events=0, event_kinds={})
        return summary
    positions, class_ids = ours["Points2D:positions"], ours["Points2D:class_ids"]
    summary["frames"] = len(positions.frame)
    summary["world_time_s"] = [round(float(positions.time_s[0]), 3), round(float(positions.time_s[-1]), 3)]
    rows = positions.row_of_instance()
    events = data.get("/events", {}).get("TextLog:text")
    parsed = [EVENT_LINE.match(text) for text in ([] if events is None else events.values)]
    contacts: dict[int, int] = {}
    kinds: dict[str, int] = {}
    for m in parsed:
        if m is None:
            continue
        kinds[m["kind"]] = kinds.get(m["kind"], 0) + 1
        if m["kind"] in CONTACT_KINDS:
            for robot_id in {int(i) for i in m["ids"].split(",") if i}:
                contacts[robot_id] = contacts.get(robot_id, 0) + 1
    commands = 0
    for robot_id in sorted(set(class_ids.values.tolist())):
        mine = class_ids.values == robot_id
        xy = positions.values[mine]
        world_frames = set(positions.frame[rows[mine]].tolist())
        compute = data.get(f"/metrics/compute_ms/{robot_id}", {}).get("Scalars:scalars")
        latency = data.get(f"/metrics/latency_ms/{robot_id}", {}).get("Scalars:scalars")
        clearance = data.get(f"/metrics/clearance_m/{robot_id}", {}).get("Scalars:scalars")
        labels = data.get(f"/robots/{robot_id}/target", {}).get("Points2D:labels")
        answered = set() if compute is None else set(compute.frame.tolist())
        commands += 0 if compute is None else len(compute.frame)
        end_s = float(positions.time_s[-1]) if compute is None else float(np.nanmax(compute.time_s))
        lat = np.array([]) if latency is None else latency.scalars()
        summary["robots"][str(robot_id)] = {
            "distance_m": round(float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(xy) > 1 else 0.0, 3),
            "roles_s": _time_in_roles(labels, end_s),
            "min_clearance_m": None if clearance is None else round(float(np.min(clearance.scalars())), 3),
            "contacts": contacts.get(robot_id, 0),
            "latency_ms": percentiles(lat, digits=3),
            "latency_samples": len(lat),
            "commands": 0 if compute is None else len(compute.frame),
            "frames": len(world_frames),
            "frames_missing_command": len(world_frames - answered),
        }
    summary.update(commands=commands, events=sum(kinds.values()), event_kinds=dict(sorted(kinds.items())))
    return summary


def _time_in_roles(labels: Column | None, end_s: float) -> dict[str, float]:
    """World time spent in each role, from the rows where the role changed to ``end_s``."""
    if labels is None or not len(labels.frame):
        return {}
    starts = labels.time_s[labels.lengths > 0]
    roles = labels.values
    ends = np.append(starts[1:], max(end_s, float(starts[-1])))
    spent: dict[str, float] = {}
    for role, t0, t1 in zip(roles.tolist(), starts.tolist(), ends.tolist(), strict=True):
        spent[role] = spent.get(role, 0.0) + max(t1 - t0, 0.0)
    return {role: round(s, 3) for role, s in sorted(spent.items(), key=lambda kv: -kv[1])}


def run_review(args) -> int:
    try:
        summary = review(args.file)
    except (OSError, ValueError, RuntimeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(summary))
    else:
        print("\n".join(review_lines(summary)))
    return 0


def review_lines(s: dict) -> list[str]:
    """The review as a table: one line per robot of ours.

    distance: path length of its positions frame to frame; roles: world time in each role, from
    the rows where its command's role changed; closest: the smallest clearance (centre distance to
    the nearest other robot minus both radii); contacts: contact events naming it; latency: p50 and
    p99 of frame-to-command latency; missing: world frames with the robot that no command of it
    answered.
    """
    span = s["world_time_s"] or [0.0, 0.0]
    state = "complete" if s["complete"] else "no footer: cut short, read up to where it stopped"
    lines = [
        f"review {s['file']}: {s['frames']} frames over {span[1] - span[0]:.2f} s of world time, "
        f"{len(s['robots'])} robots, {s['commands']} commands, {s['events']} events ({state})",
        f"{'robot':>5} {'distance m':>10} {'closest m':>9} {'contacts':>8} {'lat p50 ms':>10} {'lat p99 ms':>10} "
        f"{'missing/frames':>14}  roles (s)",
    ]

    def num(value, digits):
        return "-" if value is None else f"{value:.{digits}f}"

    for robot_id, r in s["robots"].items():
        roles = ", ".join(f"{role} {t:.1f}" for role, t in r["roles_s"].items() if t >= 0.05) or "-"
        lines.append(
            f"{robot_id:>5} {r['distance_m']:>10.2f} {num(r['min_clearance_m'], 3):>9} {r['contacts']:>8} "
            f"{num(r['latency_ms']['p50'], 2):>10} {num(r['latency_ms']['p99'], 2):>10} "
            f"{r['frames_missing_command']:>6} / {r['frames']:<6}  {roles}"
        )
    if s["event_kinds"]:
        lines.append("events: " + ", ".join(f"{k} {v}" for k, v in s["event_kinds"].items()))
    return lines


# ---------------------------------------------------------------------------------------------
# benchmark: the recorder alone, fed pre-encoded payloads (no Zenoh), as `serve` would


def bench(
    seconds: float = 10.0, robots: int = 11, opponents: int = 11, rate_hz: float = 128.0, out: str | None = None
) -> dict:
    """What recording costs per second of play: CPU (this process, every thread) and file size.

    Simulates ``seconds`` of world time (the built-in simulator's ``random`` scenario, every robot
    commanded along an arc, one command per robot per frame, 2 ms after the frame), encodes every
    message first, then times ingesting them and flushing the columns every :data:`FLUSH_S` of
    world time into ``out`` (a temporary file if None). Zenoh's own receive cost is not in it.
    Returns frames, commands, ``cpu_s``, ``cpu_share`` (CPU seconds per second of play: the share
    of one core at real time), ``bytes`` and ``mb_per_min`` of play.
    """
    import tempfile

    from team_planner.protocol import encode
    from world_model.frames import world_state
    from world_model.scenarios import make_sim

    rr = import_rerun()
    sim = make_sim("random", robots, opponents, seed=0)
    dt = 1.0 / rate_hz
    keys = Keys()
    roles = ("keeper", "attacker", "defender", "supporter")
    messages = []
    shapes: dict = {}
    t0 = time.time()
    for k in range(1, int(seconds * rate_hz) + 1):
        for i in sim.robot_ids.tolist():
            sim.command(int(i), 1.0 + 0.1 * i, 0.8 * math.sin(0.3 * k * dt + i))
        sim.step(dt)
        publish = t0 + k * dt
        messages.append(("world", None, encode(world_state(sim, k, "blue", publish, cache=shapes)), publish))
        for i in sim.robot_ids.tolist():
            i = int(i)
            command = RobotCommand(
                i, k, 1.0, 0.2, 0.1, 1.0, 0.5, 4e-4, "OK", "", roles[(i + k // 256) % 4], 1.0, -1.0, publish
            )
            messages.append(("command", keys.command(i), encode(command), publish + 0.002))
    per_flush = max(1, int(FLUSH_S * rate_hz))

    def record(path, messages):
        recorder = Recorder(rr, open_recording(rr, keys, path), keys)
        for kind, key, payload, recv in messages:
            if kind == "world":
                recorder.ingest_world(payload, recv)
                if recorder.stats["frames"] % per_flush == 0:
                    for job in recorder.flush_jobs():
                        job()
            else:
                recorder.ingest_command(key, payload, recv)
        recorder.close()
        return recorder

    with tempfile.TemporaryDirectory() as tmp:
        record(os.path.join(tmp, "warm-up.rrd"), messages[: len(messages) // 10])  # imports, first calls
        path = out or os.path.join(tmp, "bench.rrd")
        cpu0 = time.process_time()
        recorder = record(path, messages)
        cpu = time.process_time() - cpu0
        size = os.path.getsize(path)
    return {
        "frames": recorder.stats["frames"],
        "commands": recorder.stats["commands"],
        "robots": robots,
        "opponents": opponents,
        "rate_hz": rate_hz,
        "cpu_s": round(cpu, 3),
        "cpu_share": round(cpu / seconds, 4),
        "bytes": size,
        "mb_per_min": round(size / 1e6 * 60.0 / seconds, 2),
    }

"""The recording itself: decoded team messages in, Rerun rows out, sent as columns.

No Zenoh here (:mod:`team_planner.recorder.process` feeds it), so a benchmark can drive it with payloads it
encoded itself. Rows are buffered and sent every ``FLUSH_S`` of the process as columns
(``send_columns``, one call per entity), interleaved with draining the subscribers: one ``rr.log``
per robot and message would cost more than the team's whole frame budget at 128 Hz. Only the rare
events and the optional flow field use ``rr.log`` (from this one thread). Things that never change
(field lines, class labels, series names) are logged once, static. Where each row goes is
:mod:`team_planner.recorder.layout`.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from team_planner.planning.protocol import (
    CONTACT_KINDS,
    OPPONENT_ID_OFFSET,
    Event,
    Keys,
    ProtocolError,
    RobotCommand,
    WorldState,
    decode_command,
    decode_event,
    decode_world,
    robot_label,
)
from team_planner.planning.scene import SceneCache
from team_planner.recorder import geometry
from team_planner.recorder.layout import (
    BALL_COLOR,
    BALL_HALO_M,
    BALL_RADIUS_M,
    CENTER_CIRCLE_RADIUS_M,
    COMMAND_VISUAL_HZ,
    CONTACT_COLOR,
    CONTACT_LABELS,
    CONTACT_RING_M,
    CONTACT_SHOW_S,
    DRAW_ORDER,
    FIELD_ROOTS,
    FLOW_HZ,
    HEADING_COLOR,
    KEY,
    LABEL_STRIDE,
    LATENCY_BOUND_S,
    LAYER_ALPHA,
    LAYER_RADIUS_M,
    LEVELS,
    MIRROR_Y,
    PATH_HZ,
    PREVIEW_POINTS,
    PREVIEW_S,
    RIM_M,
    SHAPE_HZ,
    TEAM_COLORS,
    TOUCH_COLOR,
    TRAIL_HZ,
    TRAIL_S,
    TRAIL_SAMPLE_HZ,
    default_blueprint,
    event_text,
    other_team,
    robot_color,
)

FRAME_MEMORY = 1024  # world frames remembered for the commands that answer them (8 s at 128 Hz)
REJECT_LOG_PERIOD_S = 1.0
CLOSE_TIMEOUT_S = 3.0  # `sim` gives its children 5 s to stop


@dataclass
class _Frame:
    capture_s: float
    publish_s: float
    poses: dict  # robot id -> (x, y, theta)
    opponents: dict  # OPPONENT_ID_OFFSET + id -> (x, y), for the events that name them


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

    name: str = ""  # as the field shows it, B3
    label_class: int = 0  # the class of its label in its current role (Recorder._label_class)
    role: str | None = None
    stale: bool = False
    target: complex | None = None
    visual_t: float = -math.inf  # world time of the last target/velocity/command arc row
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
        self._theirs: set[int] = set()  # opponents' ids in their AnnotationContext
        self._roles: dict[str, int] = {"(none)": 0}  # role -> its index in our label classes
        self._labels: dict[int, str] = {}  # our label classes (role index * LABEL_STRIDE + id) -> label
        self._robots: dict[int, _RobotLog] = {}
        self._world: dict[str, _Rows] = {}
        self._contacts: deque = deque()  # (world time, xy, kind, names) of the contacts shown
        self._shape_t = self._trail_t = self._trail_sample_t = self._flow_t = -math.inf
        self._rejects: dict[str, list] = {}  # source -> [last logged wall time, suppressed count]
        self._planners = SceneCache()  # region models and offsets of the scenes the flow drawings use
        self._teams = {"world/ours": keys.team, "world/opponents": other_team(keys.team)}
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
        anchors = geometry.label_anchors(np.concatenate([ours[:, :2], theirs[:, :2]]), radius)
        classes = np.array([self._robot(i).label_class for i in ids.tolist()], dtype=np.uint16)
        self._add_team("world/ours", f, t, ids, ours[:, :3], anchors[: len(ids)], classes)
        self._add_team("world/opponents", f, t, their_ids, theirs, anchors[len(ids) :], their_ids)
        if t - self._shape_t >= 1.0 / SHAPE_HZ - 1e-6 and w.opponents:
            self._shape_t = t
            self._rows("world/opponents/shapes").add(f, t, [geometry.ellipse(o.shape) for o in w.opponents])
        clearance = geometry.clearance(ours[:, :2], theirs[:, :2], radius)
        speed = np.hypot(ours[:, 3], ours[:, 4])
        sample = t - self._trail_sample_t >= 1.0 / TRAIL_SAMPLE_HZ - 1e-6
        emit = t - self._trail_t >= 1.0 / TRAIL_HZ - 1e-6
        self._trail_sample_t = t if sample else self._trail_sample_t
        self._trail_t = t if emit else self._trail_t
        poses = {}
        for i, robot_id in enumerate(ids.tolist()):
            log = self._robots[robot_id]
            x, y = ours[i, 0], ours[i, 1]
            poses[robot_id] = (x, y, ours[i, 2])
            self._metric("speed_mps", log).add(f, t, speed[i])
            self._metric("yaw_rate_radps", log).add(f, t, ours[i, 5])
            self._metric("clearance_m", log).add(f, t, clearance[i])
            if sample:
                log.trail.append((x, y))
            if emit and log.trail:
                strip = np.array(log.trail if sample else [*log.trail, (x, y)])  # ending where the robot is
                log.rows.setdefault(f"trails/{log.name}", _Rows()).add(f, t, strip)
        opponents = {OPPONENT_ID_OFFSET + o.id: (o.x_m, o.y_m) for o in w.opponents}
        self._remember(f, _Frame(t, w.publish_time_s, poses, opponents))
        if self._contacts and t - self._contacts[0][0] > CONTACT_SHOW_S:
            self._log_contacts(f, t)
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
        self._metric("compute_ms", log).add(c.frame, t, 1e3 * c.compute_time_s)
        if c.status == "STALE":
            if not log.stale:
                self.stats["stale_stops"] += 1
                self._text("stale_stop", (c.robot_id,), c.frame, t, f"{c.status}: {c.reason}")
            log.stale = True
        else:
            log.stale = False
            if info is not None and recv_bound_s <= LATENCY_BOUND_S:
                self._metric("latency_ms", log).add(c.frame, t, 1e3 * (recv_s - info.publish_s))
            elif info is not None:
                self.stats["latency_unknown"] += 1
        log.target = complex(c.target_x_m, c.target_y_m)
        role = c.role or "(none)"
        name, rows = log.name, log.rows
        if role != log.role:
            log.role = role
            rows.setdefault(f"targets/{name}:labels", _Rows()).add(c.frame, t, role)
            log.label_class = self._label_class(c.robot_id, role)
        elif t - log.visual_t < 1.0 / COMMAND_VISUAL_HZ - 1e-6:
            return  # target, velocity and command arc at most COMMAND_VISUAL_HZ (the metrics above: every command)
        log.visual_t = t
        rows.setdefault(f"targets/{name}", _Rows()).add(c.frame, t, (c.target_x_m, c.target_y_m))
        pose = None if info is None else info.poses.get(c.robot_id)
        if pose is not None:
            rows.setdefault(f"velocities/{name}", _Rows()).add(c.frame, t, (pose[0], pose[1], c.vx_mps, c.vy_mps))
            arc = (*pose, c.forward_speed_mps, c.yaw_rate_radps)
            rows.setdefault(f"command_arcs/{name}", _Rows()).add(c.frame, t, arc)

    def on_event(self, e: Event) -> None:
        self.stats["events"] += 1
        self.event_kinds[e.kind] = self.event_kinds.get(e.kind, 0) + 1
        info = self._frames.get(e.frame)
        t = e.time_s if e.time_s > 0 else info.capture_s if info is not None else self._unknown_frame_time(e.frame)
        self._text(e.kind, e.robot_ids, e.frame, t, e.detail)
        if e.kind in CONTACT_KINDS:
            self._contact(e, t, info)

    def on_alive(self, kind: str, name: str, joined: bool) -> None:
        verb = "joined" if joined else "left"
        if kind == "agent" and name.isdigit():
            who = robot_label(int(name), self.keys.team)
            self._text(f"agent_{verb}", (int(name),), self._last_frame, self._last_capture, f"agent {who} {verb}")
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
            log = self._robots[robot_id] = _RobotLog(name=robot_label(robot_id, self.keys.team))
            log.label_class = self._label_class(robot_id, "(none)")
            self._static_robot(robot_id, log.name)
        return log

    def _metric(self, metric: str, log: _RobotLog) -> _Rows:
        return self._rows(f"metrics/{metric}/{log.name}")

    def _add_team(self, path: str, f: int, t: float, ids, poses, anchors, classes) -> None:
        """A team's row: ids (N,), poses (N, 3), label anchors (N, 2), label classes (N,)."""
        if not len(ids):
            return
        self._rows(path).add(f, t, (ids, poses, anchors, classes))
        if path == "world/opponents" and not self._theirs.issuperset(ids.tolist()):
            self._theirs.update(ids.tolist())
            self._log_labels(path, {i: robot_label(i, self._teams[path]) for i in sorted(self._theirs)}, static=True)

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

            def ball():  # the ball at its true size, and its halo
                points = rr.Points2D.columns(positions=np.asarray(rows.values))
                self._send(path, rows, points)
                self._send(f"{path}/halo", rows, points)

            return ball
        if path == "world/opponents/shapes":

            def shapes():
                strips = [strip for row in rows.values for strip in row]
                self._send(path, rows, rr.LineStrips2D.columns(strips=strips).partition([len(r) for r in rows.values]))

            return shapes

        def team():  # world/ours, world/opponents: discs, headings and labels (ours: rims), one row per frame
            ids = np.concatenate([r[0] for r in rows.values])
            poses = np.concatenate([r[1] for r in rows.values])
            anchors = np.concatenate([r[2] for r in rows.values])
            classes = np.concatenate([r[3] for r in rows.values])
            lengths = [len(r[0]) for r in rows.values]
            heading = self._field.robot_radius_m * np.stack([np.cos(poses[:, 2]), np.sin(poses[:, 2])], axis=1)
            self._send(path, rows, rr.Points2D.columns(positions=poses[:, :2], class_ids=ids).partition(lengths))
            self._send(
                f"{path}/heading", rows, rr.Arrows2D.columns(origins=poses[:, :2], vectors=heading).partition(lengths)
            )
            self._send(
                f"{path}/labels", rows, rr.Points2D.columns(positions=anchors, class_ids=classes).partition(lengths)
            )
            if path == "world/ours":
                self._send(f"{path}/rim", rows, rr.Points2D.columns(positions=poses[:, :2]).partition(lengths))

        return team

    def _robot_job(self, path: str, rows: _Rows):
        rr = self.rr
        layer = path.split("/", 1)[0]
        if path.endswith(":labels"):  # the roles, on the target
            return lambda: self._send(path[: -len(":labels")], rows, rr.LineStrips2D.columns(labels=rows.values))
        if layer == "targets":
            crosses = geometry.crosses(np.asarray(rows.values))
            return lambda: self._send(
                path, rows, rr.LineStrips2D.columns(strips=crosses).partition([2] * len(rows.values))
            )
        if layer == "velocities":

            def velocity():
                v = np.asarray(rows.values)
                self._send(path, rows, rr.Arrows2D.columns(origins=v[:, :2], vectors=v[:, 2:]))

            return velocity
        if layer == "command_arcs":

            def arcs():
                arc = geometry.unicycle_arcs(np.asarray(rows.values), PREVIEW_S, PREVIEW_POINTS)
                self._send(path, rows, rr.LineStrips2D.columns(strips=list(arc)).partition([1] * len(arc)))

            return arcs
        # trails
        return lambda: self._send(
            path, rows, rr.LineStrips2D.columns(strips=rows.values).partition([1] * len(rows.values))
        )

    def _at(self, frame: int, t: float) -> None:
        """The time of the next ``rr.log`` on this recording."""
        self.rec.set_time("frame", sequence=int(frame))
        self.rec.set_time("world_time", duration=float(t))

    def _text(self, kind: str, robot_ids, frame: int, t: float, detail: str) -> None:
        rr = self.rr
        self._at(frame, t)
        text = event_text(kind, [robot_label(i, self.keys.team) for i in robot_ids], frame, detail)
        rr.log("events", rr.TextLog(text, level=LEVELS.get(kind, "INFO")), recording=self.rec)

    def _contact(self, e: Event, t: float, info: _Frame | None) -> None:
        """A ring where contact ``e`` happened: the named robots' mean position in its frame (or the
        latest one), shown for CONTACT_SHOW_S; none when no frame names them."""
        info = info or (self._frames.get(self._frame_order[-1]) if self._frame_order else None)
        where = [] if info is None else [info.poses.get(i, info.opponents.get(i)) for i in e.robot_ids]
        where = [p[:2] for p in where if p is not None]
        if not where:
            return
        names = " ".join(robot_label(i, self.keys.team) for i in e.robot_ids)
        self._contacts.append((t, np.mean(where, axis=0), e.kind, names))
        self._log_contacts(e.frame, t)

    def _log_contacts(self, frame: int, t: float) -> None:
        """The contacts of the last CONTACT_SHOW_S before ``t`` as rings (none left: an empty row)."""
        while self._contacts and t - self._contacts[0][0] > CONTACT_SHOW_S:
            self._contacts.popleft()
        rr = self.rr
        shown = list(self._contacts)
        rings = [geometry.circle(*xy, CONTACT_RING_M, n=24) for _, xy, _, _ in shown]
        colors = [TOUCH_COLOR if kind == "contact_robot_ball" else CONTACT_COLOR for _, _, kind, _ in shown]
        labels = [f"{CONTACT_LABELS[kind]} {names}" for _, _, kind, names in shown]
        self._at(frame, t)
        rr.log("contacts", rr.LineStrips2D(rings, colors=colors, labels=labels), recording=self.rec)

    def _static(self, path: str, *parts) -> None:
        self.rr.log(path, *parts, static=True, recording=self.rec)

    def _warm_up(self) -> None:
        """Run the column builders once (their first call imports and compiles a lot, ~0.1-0.5 s) now,
        not in the middle of the first flush while commands queue up."""
        rr, z = self.rr, np.zeros((1, 2))
        import team_planner.planning.robust  # noqa: F401 (used by the static field and the flow field)
        from team_planner.planning import scene

        scene.warm_up(paper=False)  # the scenes' kernels, from numba's cache

        rr.TimeColumn("frame", sequence=[0])
        rr.TimeColumn("world_time", duration=[0.0])
        rr.Scalars.columns(scalars=[0.0])
        rr.Points2D.columns(positions=z, class_ids=[0], labels=["x"]).partition([1])
        rr.Arrows2D.columns(origins=z, vectors=z, class_ids=[0]).partition([1])
        rr.LineStrips2D.columns(strips=[np.zeros((2, 2))], labels=["x"]).partition([1])
        rr.TextLog("x", level="INFO")

    def _static_world(self) -> None:
        rr, order = self.rr, DRAW_ORDER
        if MIRROR_Y:
            for root in FIELD_ROOTS:
                self._static(root, rr.Transform3D(scale=[1.0, -1.0, 1.0]))
        self._static("key", rr.TextDocument(KEY, media_type=rr.MediaType.MARKDOWN))
        self._static("world/ball", rr.Points2D.from_fields(radii=[BALL_RADIUS_M], colors=[BALL_COLOR],
                                                            draw_order=order["ball"]))  # fmt: skip
        halo = rr.Points2D.from_fields(radii=[BALL_HALO_M], colors=[(*BALL_COLOR, 170)], draw_order=order["ball/halo"])
        self._static("world/ball/halo", halo)
        for team in ("world/ours", "world/opponents"):
            arrows = rr.Arrows2D.from_fields(colors=[HEADING_COLOR], radii=[0.012], draw_order=order["heading"])
            self._static(f"{team}/heading", arrows)
            self._static(f"{team}/labels", rr.Points2D.from_fields(radii=[0.0], show_labels=True,
                                                                 draw_order=order["labels"]))  # fmt: skip
        shapes = rr.LineStrips2D.from_fields(colors=[(*TEAM_COLORS[self._teams["world/opponents"]], 160)],
                                             draw_order=order["world/opponents/shapes"])  # fmt: skip
        self._static("world/opponents/shapes", shapes)
        self._static(
            "contacts", rr.LineStrips2D.from_fields(radii=[0.015], show_labels=True, draw_order=order["contacts"])
        )

    def _static_robot(self, robot_id: int, name: str) -> None:
        """A robot's colour on each of its layers and plots, and its series' names: once."""
        rr, color, order = self.rr, robot_color(robot_id), DRAW_ORDER
        for metric in ("speed_mps", "yaw_rate_radps", "clearance_m", "compute_ms", "latency_ms"):
            self._static(f"metrics/{metric}/{name}", rr.SeriesLines(colors=[color], names=[name]))
        lines = {layer: dict(colors=[(*color, LAYER_ALPHA[layer])], radii=[LAYER_RADIUS_M[layer]],
                             draw_order=order[layer]) for layer in LAYER_ALPHA}  # fmt: skip
        self._static(f"targets/{name}", rr.LineStrips2D.from_fields(colors=[color], radii=[0.012], show_labels=False,
                                                                    draw_order=order["targets"]))  # fmt: skip
        self._static(f"velocities/{name}", rr.Arrows2D.from_fields(**lines["velocities"]))
        self._static(f"command_arcs/{name}", rr.LineStrips2D.from_fields(**lines["command_arcs"]))
        self._static(f"flow_paths/{name}", rr.Points2D.from_fields(**lines["flow_paths"]))
        self._static(f"trails/{name}", rr.LineStrips2D.from_fields(**lines["trails"]))
        if robot_id == self.flow_robot:
            self._static(f"flow_field/{name}", rr.LineStrips2D.from_fields(**lines["flow_field"]))
            self._static(f"flow_field/{name}", rr.Arrows2D.from_fields(**lines["flow_field"]))

    def _log_labels(self, path: str, labels: dict, static: bool = False) -> None:
        """A team's AnnotationContext: each class's label and colour (ours: the robot's own; theirs: the team's)."""
        rr, team = self.rr, self._teams[path]
        color = (lambda k: robot_color(k % LABEL_STRIDE)) if path == "world/ours" else (lambda k: TEAM_COLORS[team])
        infos = [rr.ClassDescription(info=(k, label, color(k))) for k, label in sorted(labels.items())]
        self.rr.log(path, rr.AnnotationContext(infos), static=static, recording=self.rec)

    def _label_class(self, robot_id: int, role: str) -> int:
        """The class of our robot's label in ``role`` (``B3 keeper``; the discs' class is the id: ``B3``).

        Each (robot, role) has a class of its own in one static AnnotationContext, logged again
        when a new one appears: the viewer shows a temporal context's colours but not its labels.
        """
        index = self._roles.setdefault(role, len(self._roles))
        label_class = index * LABEL_STRIDE + robot_id
        if label_class not in self._labels:
            name = robot_label(robot_id, self.keys.team)
            self._labels[label_class] = name if index == 0 else f"{name} {role}"
            self._log_labels("world/ours", self._labels, static=True)
        return label_class

    def _static_field(self, f) -> None:
        """Field markings and the planner's inflated limits, once per field geometry; the blueprint
        with the first (it bounds the field view)."""
        rr, order = self.rr, DRAW_ORDER
        from team_planner.planning.obstacles import defense_area, field_boundary
        from team_planner.planning.robust import RobustParams

        if self._field is None:
            self.rec.send_blueprint(default_blueprint(f.length_m, f.width_m), make_active=True, make_default=True)
        self._field = f
        for path in ("world/ours", "world/opponents"):
            self._static(path, rr.Points2D.from_fields(radii=[f.robot_radius_m], show_labels=False,
                                                       draw_order=order["disc"]))  # fmt: skip
        rim = rr.Points2D.from_fields(radii=[f.robot_radius_m + RIM_M], colors=[TEAM_COLORS[self.keys.team]],
                                      show_labels=False, draw_order=order["rim"])  # fmt: skip
        self._static("world/ours/rim", rim)
        hx, hy = f.length_m / 2, f.width_m / 2
        white, orange = (230, 230, 230), (255, 150, 60)
        lines = {
            "field/outline": [geometry.rect(-hx, hx, -hy, hy)],
            "field/center_line": [[(0.0, -hy), (0.0, hy)]],
            "field/center_circle": [geometry.circle(0.0, 0.0, CENTER_CIRCLE_RADIUS_M)],
            "field/goals": [geometry.goal(s * hx, s, f.goal_width_m / 2) for s in (-1, 1)],
            "field/defense_areas": [
                geometry.rect(
                    *sorted((s * hx, s * (hx - f.defense_depth_m))), -f.defense_width_m / 2, f.defense_width_m / 2
                )
                for s in (-1, 1)
            ],
        }
        for path, strips in lines.items():
            self._static(path, rr.LineStrips2D(strips, colors=[white], radii=[0.01], draw_order=order["field"]))
        clearance = f.robot_radius_m + RobustParams().margin_m
        plates = {
            "field/inflated/boundary": field_boundary(f.length_m, f.width_m, clearance),
            "field/inflated/defense_areas": [
                defense_area(complex(s * hx, 0.0), f.defense_depth_m, f.defense_width_m, clearance) for s in (-1, 1)
            ],
        }
        for path, parts in plates.items():
            segments = [
                seg for p in (parts if isinstance(parts, list) else [parts]) for seg in geometry.plate_segments(p)
            ]
            self._static(path, rr.LineStrips2D(segments, colors=[orange], radii=[0.005], draw_order=order["field"]))

    def _log_path(self, w: WorldState, robot_id: int, pose, log) -> None:
        """Dots along the path the flow field would lead the robot along from here (rr.log: PATH_HZ per robot)."""
        points = geometry.flow_path(w, robot_id, pose, log.target, log.role, self._planners)
        self._at(w.frame, w.capture_time_s)
        self.rr.log(f"flow_paths/{log.name}", self.rr.Points2D(points[1:]), recording=self.rec)

    def _log_flow(self, w: WorldState, pose) -> None:
        """Streamlines of the robust planner's flow around the flow robot (rr.log: a few per second)."""
        log = self._robots.get(self.flow_robot)
        if log is None or log.target is None:
            return  # no command yet: no target to flow to
        self._flow_t = w.capture_time_s
        lines = geometry.flow_field(w, self.flow_robot, pose, log.target, log.role, self._planners)
        rr = self.rr
        self._at(w.frame, w.capture_time_s)
        heads = rr.Arrows2D(origins=lines[:, -2], vectors=lines[:, -1] - lines[:, -2])
        rr.log(f"flow_field/{log.name}", rr.LineStrips2D(list(lines[:, :-1])), heads, recording=self.rec)

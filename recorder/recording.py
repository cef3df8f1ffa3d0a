"""The recording itself: decoded team messages in, Rerun rows out, sent as columns.

No Zenoh here (:mod:`recorder.process` feeds it), so a benchmark can drive it with payloads it
encoded itself. Rows are buffered and sent every ``FLUSH_S`` of the process as columns
(``send_columns``, one call per entity), interleaved with draining the subscribers: one ``rr.log``
per robot and message would cost more than the team's whole frame budget at 128 Hz. Only the rare
events and the optional flow field use ``rr.log`` (from this one thread). Things that never change
(field lines, class labels, series names) are logged once, static. Where each row goes is
:mod:`recorder.layout`.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from recorder import geometry
from recorder.layout import (
    BALL_RADIUS_M,
    BLUE,
    CENTER_CIRCLE_RADIUS_M,
    COMMAND_VISUAL_HZ,
    FLOW_HZ,
    HEADING_ARROW_M,
    LATENCY_BOUND_S,
    LEVELS,
    MIRROR_Y,
    PATH_HZ,
    PREVIEW_POINTS,
    PREVIEW_S,
    SHAPE_HZ,
    TRAIL_HZ,
    TRAIL_S,
    TRAIL_SAMPLE_HZ,
    YELLOW,
    event_text,
)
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
from team_planner.scene import SceneCache

FRAME_MEMORY = 1024  # world frames remembered for the commands that answer them (8 s at 128 Hz)
REJECT_LOG_PERIOD_S = 1.0
CLOSE_TIMEOUT_S = 3.0  # `sim` gives its children 5 s to stop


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
        self._planners = SceneCache()  # region models and offsets of the scenes the flow drawings use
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
            self._rows("world/opponents/shapes").add(f, t, [geometry.ellipse(o.shape) for o in w.opponents])
        clearance = geometry.clearance(ours[:, :2], theirs[:, :2], radius)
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
                arcs = geometry.unicycle_arcs(np.asarray(rows.values), PREVIEW_S, PREVIEW_POINTS)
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
        text = event_text(kind, robot_ids, frame, detail)
        rr.log("events", rr.TextLog(text, level=LEVELS.get(kind, "INFO")), recording=self.rec)

    def _static(self, path: str, *parts) -> None:
        self.rr.log(path, *parts, static=True, recording=self.rec)

    def _warm_up(self) -> None:
        """Run the column builders once (their first call imports and compiles a lot, ~0.1-0.5 s) now,
        not in the middle of the first flush while commands queue up."""
        rr, z = self.rr, np.zeros((1, 2))
        import team_planner.robust  # noqa: F401 (used by the static field and the flow field)
        from team_planner import scene

        scene.warm_up(paper=False)  # the scenes' kernels, from numba's cache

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
            self._static(path, rr.LineStrips2D(strips, colors=[white], radii=[0.01]))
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
            self._static(path, rr.LineStrips2D(segments, colors=[orange], radii=[0.005]))

    def _log_path(self, w: WorldState, robot_id: int, pose, log) -> None:
        """The path the flow field would lead the robot along from here (rr.log: PATH_HZ per robot)."""
        points = geometry.flow_path(w, robot_id, pose, log.target, log.role, self._planners)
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
        origins, vectors = geometry.flow_field(w, self.flow_robot, pose, log.target, log.role, self._planners)
        rr = self.rr
        self.rec.set_time("frame", sequence=w.frame)
        self.rec.set_time("world_time", duration=w.capture_time_s)
        arrows = rr.Arrows2D(origins=origins, vectors=vectors, colors=[(150, 220, 150)], radii=[0.006])
        rr.log(f"robots/{self.flow_robot}/flow", arrows, recording=self.rec)

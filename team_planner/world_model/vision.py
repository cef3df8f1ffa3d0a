"""SSL-Vision packets to the team's picture of the field: decoding, SI units, mirroring, cameras merged.

The functional core of the vision source (the UDP socket and the clock live in the process
shell). Each datagram is an ``SSL_WrapperPacket`` (:mod:`team_planner.world_model.ssl`) with a detection frame
of one camera and/or the field's geometry. Here:

- :func:`decode_packet` parses it, converts millimetres to metres at this one boundary, checks
  every number (finite, on a plausible field, confidence in [0, 1]) and keeps the good
  detections of a frame when one is absurd, saying which and why (:class:`Packet.problems`);
  a datagram that is not a wrapper packet at all raises :class:`VisionError`.
- :func:`field_of` reads the field (the venue's, up to 10% off the rule book) from the geometry;
  the defense area from its field lines when the packet leaves its sizes out (as grSim does).
- :func:`mirrored` turns a frame by half a turn, so our goal is always at ``x < 0``: the planner
  always plays the same way, whichever half the referee gives us.
- :class:`Cameras` keeps each camera's newest capture time (an overtaken datagram is refused, a
  camera gone quiet is named); each camera's frame then goes to the tracker on its own
  (:func:`detections_of`): a robot two cameras see is two measurements of one track.

Positions are complex ``x + 1j*y``, m, in the SSL field frame (origin at the centre).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from team_planner.planning import protocol
from team_planner.world_model import ssl

MM_M = 1e-3  # SSL-Vision's millimetres
MAX_COORDINATE_M = 20.0  # beyond any field and its run-off area: a detection out there is absurd
MAX_CAMERA_AGE_S = 0.1  # a camera whose newest frame is older than this is left out of a merge
DEFAULT_ROBOT_RADIUS_M = 0.09  # when the geometry does not say (max_robot_radius is optional)


class VisionError(ValueError):
    """A datagram that is no usable SSL-Vision packet, with why."""


@dataclass(frozen=True, slots=True)
class RobotSeen:
    """One robot detection: ``id``, position ``z`` (m), heading ``theta_rad`` and ``confidence``."""

    id: int
    z: complex
    theta_rad: float
    confidence: float


@dataclass(frozen=True, slots=True)
class BallSeen:
    """One ball detection: position ``z`` (m) and ``confidence``."""

    z: complex
    confidence: float


@dataclass(frozen=True, slots=True)
class CameraFrame:
    """One camera's detections at ``t_capture_s`` (Unix time, s), in SI units."""

    camera_id: int
    frame_number: int
    t_capture_s: float
    balls: tuple[BallSeen, ...]
    blue: tuple[RobotSeen, ...]
    yellow: tuple[RobotSeen, ...]


@dataclass(frozen=True, slots=True)
class Packet:
    """What one datagram held: a camera frame, a field, or both; ``problems``: detections dropped and why."""

    frame: CameraFrame | None
    field: protocol.Field | None
    problems: tuple[str, ...] = ()


def decode_packet(payload: bytes) -> Packet:
    """The detection frame and field geometry in ``payload``, in SI units; :class:`VisionError` if unusable."""
    wrapper = ssl.parse(ssl.WrapperPacket, payload, VisionError, "an SSL_WrapperPacket")
    if not wrapper.HasField("detection") and not wrapper.HasField("geometry"):
        raise VisionError("SSL_WrapperPacket with neither a detection frame nor geometry")
    problems: list[str] = []
    frame = _camera_frame(wrapper.detection, problems) if wrapper.HasField("detection") else None
    field = field_of(wrapper.geometry) if wrapper.HasField("geometry") else None
    return Packet(frame, field, tuple(problems))


def _camera_frame(detection, problems: list[str]) -> CameraFrame:
    if not math.isfinite(detection.t_capture):
        raise VisionError(f"camera {detection.camera_id}: capture time {detection.t_capture} is not finite")
    where = f"camera {detection.camera_id} frame {detection.frame_number}"
    balls = []
    for i, b in enumerate(detection.balls):
        why = _absurd(b.x, b.y, b.confidence)
        if why:
            problems.append(f"{where}: ball {i} dropped: {why}")
        else:
            balls.append(BallSeen(complex(b.x, b.y) * MM_M, float(b.confidence)))
    teams = {}
    for colour, robots in (("blue", detection.robots_blue), ("yellow", detection.robots_yellow)):
        seen = []
        for r in robots:
            why = _absurd(r.x, r.y, r.confidence) or _no_id_or_heading(r)
            if why:
                problems.append(f"{where}: {colour} robot {r.robot_id} dropped: {why}")
            else:
                seen.append(RobotSeen(int(r.robot_id), complex(r.x, r.y) * MM_M, float(r.orientation), r.confidence))
        teams[colour] = tuple(seen)
    return CameraFrame(
        int(detection.camera_id), int(detection.frame_number), float(detection.t_capture), tuple(balls), **teams
    )


def _absurd(x_mm: float, y_mm: float, confidence: float) -> str:
    """Why a detection cannot be real, or '' (NaN fails every comparison, so it is caught too)."""
    limit_mm = MAX_COORDINATE_M / MM_M
    if not (abs(x_mm) <= limit_mm and abs(y_mm) <= limit_mm):
        return f"position ({x_mm}, {y_mm}) mm is not finite or beyond {MAX_COORDINATE_M:g} m"
    if not 0.0 <= confidence <= 1.0:
        return f"confidence {confidence} is not in [0, 1]"
    return ""


def _no_id_or_heading(robot) -> str:
    if not robot.HasField("robot_id"):
        return "no robot_id"
    if not robot.HasField("orientation") or not math.isfinite(robot.orientation):
        return "no finite orientation"
    return ""


def field_of(geometry) -> protocol.Field:
    """The field of a geometry packet, m; :class:`VisionError` for a field no robot could play on.

    The defense area comes from ``penalty_area_depth`` and ``penalty_area_width`` when they are
    given, else from the field lines (:func:`_area_from_lines_mm`): grSim leaves the two sizes out
    and draws the area only as lines."""
    f = geometry.field
    sizes_mm = (f.field_length, f.field_width, f.goal_width)
    if not all(s > 0 for s in sizes_mm):
        raise VisionError(f"geometry with non-positive or missing sizes (mm): field, goal {sizes_mm}")
    radius_m = f.max_robot_radius * MM_M if f.HasField("max_robot_radius") else DEFAULT_ROBOT_RADIUS_M
    if not 0.0 < radius_m < 0.5:
        raise VisionError(f"geometry: max_robot_radius {f.max_robot_radius} mm is not a robot's")
    given = f.penalty_area_depth > 0 and f.penalty_area_width > 0  # absent reads 0
    depth_mm, area_mm = (f.penalty_area_depth, f.penalty_area_width) if given else _area_from_lines_mm(f)
    all_mm = (f.field_length, f.field_width, depth_mm, area_mm, f.goal_width)
    length, width, depth, area_width, goal = (s * MM_M for s in all_mm)
    if not (0.0 < depth < length / 2 and 0.0 < area_width < width):
        raise VisionError(
            f"geometry: a {area_width} x {depth} m defense area does not fit a {length} x {width} m field"
        )
    return protocol.Field(length, width, depth, area_width, goal, radius_m)


PENALTY_STRETCHES = {"LeftPenaltyStretch": ("LeftGoalLine", -1.0), "RightPenaltyStretch": ("RightGoalLine", 1.0)}
LINE_TOLERANCE_MM = 5.0  # half a line: two halves' areas, or a line and the goal lines' direction, may differ this much


def _area_from_lines_mm(f) -> tuple[float, float]:
    """The defense area's (depth, width), mm, from the penalty stretches among ``f.field_lines``:
    each half's (:func:`_half_area_mm`), the mean of both when both are drawn (they must agree
    within LINE_TOLERANCE_MM: a field whose halves differ is not one we can plan on)."""
    lines = {line.name: line for line in f.field_lines}
    halves = {name: _half_area_mm(lines, name, f.field_length) for name in PENALTY_STRETCHES if name in lines}
    if not halves:
        names = ", ".join(sorted(lines)) or "none"
        raise VisionError(
            f"geometry without the defense area: penalty_area_depth and penalty_area_width missing or 0 "
            f"({f.penalty_area_depth}, {f.penalty_area_width} mm) and no LeftPenaltyStretch or RightPenaltyStretch "
            f"among its {len(lines)} field lines (looked at: {names})"
        )
    left, right = halves.get("LeftPenaltyStretch"), halves.get("RightPenaltyStretch")
    if left and right and max(abs(a - b) for a, b in zip(left, right, strict=True)) > LINE_TOLERANCE_MM:
        raise VisionError(
            f"geometry: the field lines' defense areas disagree: left {left[0]:g} x {left[1]:g} mm, right "
            f"{right[0]:g} x {right[1]:g} mm (depth x width), more than {LINE_TOLERANCE_MM:g} mm apart"
        )
    drawn = [h for h in (left, right) if h]
    return sum(h[0] for h in drawn) / len(drawn), sum(h[1] for h in drawn) / len(drawn)


def _half_area_mm(lines: dict, stretch_name: str, field_length_mm: float) -> tuple[float, float]:
    """One half's defense area (depth, width), mm, from its penalty stretch (the line across the
    field, parallel to the goal line): the width is the stretch's length; the depth runs from the
    goal line (its named line, else the field's end) to the stretch's far edge, half its thickness
    beyond its centre line, as the area includes its lines (grSim centres its 1800 mm area's
    stretch 1795 mm from its goal line; a source centring it at the full depth comes out half a
    line, 5 mm, deeper)."""
    goal_name, side = PENALTY_STRETCHES[stretch_name]
    stretch = lines[stretch_name]
    x_goal_mm = _x_across_mm(lines[goal_name]) if goal_name in lines else side * field_length_mm / 2
    depth_mm = abs(x_goal_mm - _x_across_mm(stretch)) + stretch.thickness / 2
    return depth_mm, abs(stretch.p2.y - stretch.p1.y)


def _x_across_mm(line) -> float:
    """The x of a line across the field (parallel to the goal lines), mm; VisionError if it is not one."""
    if not abs(line.p1.x - line.p2.x) <= LINE_TOLERANCE_MM:  # NaN fails too
        raise VisionError(
            f"geometry: field line {line.name} from ({line.p1.x:g}, {line.p1.y:g}) to ({line.p2.x:g}, {line.p2.y:g}) "
            "mm is not parallel to the goal lines"
        )
    return (line.p1.x + line.p2.x) / 2


def mirrored(frame: CameraFrame) -> CameraFrame:
    """``frame`` turned by half a turn about the centre: positions negated, headings + pi (wrapped)."""

    def robots(seen: tuple[RobotSeen, ...]) -> tuple[RobotSeen, ...]:
        return tuple(RobotSeen(r.id, -r.z, _wrapped(r.theta_rad + math.pi), r.confidence) for r in seen)

    balls = tuple(BallSeen(-b.z, b.confidence) for b in frame.balls)
    return CameraFrame(
        frame.camera_id, frame.frame_number, frame.t_capture_s, balls, robots(frame.blue), robots(frame.yellow)
    )


def _wrapped(angle_rad: float) -> float:
    return math.remainder(angle_rad, 2 * math.pi)


@dataclass(frozen=True, slots=True)
class Merged:
    """Detections for the tracker: one camera frame's (:func:`detections_of`), at ``t_capture_s``."""

    t_capture_s: float
    balls: tuple[BallSeen, ...]
    blue: tuple[RobotSeen, ...]
    yellow: tuple[RobotSeen, ...]
    cameras: tuple[int, ...]


def detections_of(frame: CameraFrame) -> Merged:
    """A camera frame as the tracker takes it. Each camera's frame goes to the tracker on its own:
    a robot two cameras see where their views overlap is two measurements of one track, which the
    filter weighs (no averaging of frames taken at different times)."""
    return Merged(frame.t_capture_s, frame.balls, frame.blue, frame.yellow, (frame.camera_id,))


class Cameras:
    """Each camera's newest frame, kept by the vision source between datagrams: a frame older than
    its camera's newest (a datagram overtaken on the network) is not used."""

    def __init__(self):
        self._newest: dict[int, float] = {}

    def add(self, frame: CameraFrame) -> bool:
        """Whether ``frame`` is its camera's newest (then kept as such); an older one is refused."""
        kept = self._newest.get(frame.camera_id)
        if kept is not None and frame.t_capture_s < kept:
            return False
        self._newest[frame.camera_id] = frame.t_capture_s
        return True

    def silent(self, now_s: float, after_s: float = MAX_CAMERA_AGE_S) -> list[int]:
        """Cameras whose newest frame is older than ``after_s`` at capture time ``now_s``."""
        return sorted(c for c, t in self._newest.items() if now_s - t > after_s)


class Schedule:
    """When the vision source publishes a world frame: at the cameras' own pace, up to ``rate_hz``
    on average (a token bucket on the arrival clock, world seconds). A minimum gap from the last
    publication lost every other frame of a simulator stepping 16 ms per 16.7 ms frame; here an
    arrival up to SLACK of a period early still goes out (its debt paid by the next), a gap lets at
    most BURST go out at once, and four cameras at 75 Hz give ``rate_hz``."""

    SLACK = 0.25  # of a period: camera and network jitter
    BURST = 2.0  # frames that may go out back to back after a gap

    def __init__(self, rate_hz: float):
        self.rate_hz = rate_hz
        self._tokens, self._last_s = 1.0, None

    def due(self, now_s: float) -> bool:
        """Whether the frame arriving at ``now_s`` is published (then it is counted)."""
        if self._last_s is not None:
            self._tokens = min(self.BURST, self._tokens + max(now_s - self._last_s, 0.0) * self.rate_hz)
        self._last_s = now_s
        if self._tokens < 1.0 - self.SLACK:
            return False
        self._tokens -= 1.0
        return True


# ---------------------------------------------------------------------------------------------
# The other way: a simulated field's state as SSL-Vision packets (the built-in simulator's --emit)


@dataclass(frozen=True, slots=True)
class CameraLayout:
    """Cameras over the field: camera k sees the box ``boxes[k]`` (x0, x1, y0, y1), m; neighbours overlap."""

    boxes: tuple[tuple[float, float, float, float], ...]

    @classmethod
    def quadrants(cls, field: protocol.Field, overlap_m: float = 0.5, run_off_m: float = 0.5) -> CameraLayout:
        """Four cameras, one per quadrant, each reaching ``overlap_m`` past the centre lines."""
        hx, hy = field.length_m / 2 + run_off_m, field.width_m / 2 + run_off_m
        xs, ys = ((-hx, overlap_m), (-overlap_m, hx)), ((-hy, overlap_m), (-overlap_m, hy))
        return cls(tuple((x0, x1, y0, y1) for y0, y1 in ys for x0, x1 in xs))


@dataclass(frozen=True, slots=True)
class Seen:
    """What a simulated field shows at ``t_s``: robots as (id, position m, heading rad), the ball (m)."""

    t_s: float
    blue: tuple[tuple[int, complex, float], ...]
    yellow: tuple[tuple[int, complex, float], ...]
    ball: complex | None


def detection_packets(seen: Seen, frame: int, layout: CameraLayout, rng, noise_m: float = 0.003,
                      dropout: float = 0.05) -> list[bytes]:  # fmt: skip
    """One ``SSL_WrapperPacket`` per camera: every object inside its box, with Gaussian position
    noise of ``noise_m`` (and 0.01 rad on headings), each detection lost with probability ``dropout``."""
    packets = []
    for camera, (x0, x1, y0, y1) in enumerate(layout.boxes):
        wrapper = ssl.WrapperPacket()
        d = wrapper.detection
        d.frame_number, d.t_capture, d.t_sent, d.camera_id = frame, seen.t_s, seen.t_s, camera

        def visible(z: complex) -> bool:
            return x0 <= z.real <= x1 and y0 <= z.imag <= y1 and rng.random() >= dropout  # noqa: B023

        for team, robots in ((d.robots_blue, seen.blue), (d.robots_yellow, seen.yellow)):
            for robot_id, z, theta in robots:
                if visible(z):
                    x, y = _noisy_mm(z, noise_m, rng)
                    team.add(confidence=0.9, robot_id=robot_id, x=x, y=y, orientation=theta + 0.01 * rng.normal(),
                             pixel_x=0, pixel_y=0, height=150)  # fmt: skip
        if seen.ball is not None and visible(seen.ball):
            x, y = _noisy_mm(seen.ball, noise_m, rng)
            d.balls.add(confidence=0.9, x=x, y=y, z=0, pixel_x=0, pixel_y=0, area=100)
        packets.append(wrapper.SerializeToString())
    return packets


def _noisy_mm(z: complex, noise_m: float, rng) -> tuple[float, float]:
    dx, dy = noise_m * rng.normal(size=2)
    return (z.real + dx) / MM_M, (z.imag + dy) / MM_M


def geometry_packet(field: protocol.Field) -> bytes:
    """An ``SSL_WrapperPacket`` with the field's geometry (mm), as SSL-Vision sends it now and then."""
    wrapper = ssl.WrapperPacket()
    f = wrapper.geometry.field
    f.field_length, f.field_width = round(field.length_m / MM_M), round(field.width_m / MM_M)
    f.goal_width, f.goal_depth, f.boundary_width = round(field.goal_width_m / MM_M), 180, 300
    f.penalty_area_depth, f.penalty_area_width = (
        round(field.defense_depth_m / MM_M),
        round(field.defense_width_m / MM_M),
    )
    f.max_robot_radius = field.robot_radius_m / MM_M
    return wrapper.SerializeToString()

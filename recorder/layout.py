"""Where everything goes in the team's Rerun recording: the entity layout, the default blueprint and the stream.

Timelines come from the data, never from the wall clock: ``frame`` (sequence) is the world frame
a row belongs to (for a command, the frame it answers) and ``world_time`` (duration) that frame's
``capture_time_s``.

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
  from its pose towards its target (:func:`recorder.geometry.flow_path`, up to :data:`PATH_LENGTH_M`), :data:`PATH_HZ`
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

A default blueprint (:func:`default_blueprint`: the field, time series of speed, latency, compute
and clearance, the event log) goes with the recording.
"""

from __future__ import annotations

import re

from team_planner.protocol import CONTACT_KINDS, Keys

APPLICATION_ID = "team-planner"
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
LATENCY_BOUND_S = 0.02  # a command whose receive time may be later than this is left out of latency_ms
BLUE, YELLOW = (40, 110, 255), (250, 210, 30)
LEVELS = {kind: "WARN" for kind in (*CONTACT_KINDS, "stale_world", "stale_stop")}
LEVELS.update(rejected_message="ERROR")
EVENT_LINE = re.compile(r"^(?P<kind>[a-z_]+) robots=(?P<ids>[0-9,]*) frame=(?P<frame>\d+): ")
MIRROR_Y = True  # the 2D view draws y down; show the SSL frame (y up) instead


def event_text(kind: str, robot_ids, frame: int, detail: str) -> str:
    """One line of the ``events`` log, as :data:`EVENT_LINE` (the review) reads it back."""
    return f"{kind} robots={','.join(str(i) for i in robot_ids)} frame={int(frame)}: {detail}"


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

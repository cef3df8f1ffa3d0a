"""Where everything goes in the team's Rerun recording: the entity layout, the default blueprint and the stream.

Timelines come from the data, never from the wall clock: ``frame`` (sequence) is the world frame
a row belongs to (for a command, the frame it answers) and ``world_time`` (duration) that frame's
``capture_time_s``.

Robots are named as the field shows them, everywhere (labels, entity paths, plot legends, the
event log): ``B3`` for blue robot 3, ``Y4`` for yellow robot 4 (:func:`team_planner.planning.protocol.robot_label`;
an event's ``100 + id`` is an opponent). ``<r>`` below is such a name of one of ours.

Colours: each robot of ours has its own colour (:func:`robot_color`), the same in every field layer
and every plot; its team shows as a rim in the team's colour around its disc. Opponents are discs
in their team's colour (they have no plots or layers of their own).

Entity layout (world frame of the SSL field, m; the 2D view draws y downwards, so each root of the
field view (:data:`FIELD_ROOTS`) carries a static mirror transform that shows y up; the data are
unchanged). Every layer is one root, so one click on its eye in the blueprint panel hides it for
all robots, and its children hide it for one robot:

- ``field/outline``, ``field/center_line``, ``field/center_circle``, ``field/goals``,
  ``field/defense_areas``: the field markings (static LineStrips2D, from the first frame's Field).
- ``field/inflated/boundary``, ``field/inflated/defense_areas``: the plates the planner's flow
  avoids, field shrunk and defense areas grown by robot radius + margin (``RobustParams.margin_m``).
- ``world/ball``: Points2D of the ball at its true size (radius :data:`BALL_RADIUS_M`), one row per
  frame with a ball; ``world/ball/halo``: the same positions as a translucent disc of
  :data:`BALL_HALO_M`, so the ball shows on a whole field.
- ``world/ours``, ``world/opponents``: Points2D, every robot per frame as a disc of the field's
  robot radius, ``class_ids`` = robot id; their AnnotationContext gives each id its colour and its
  label (``B3 keeper``: name and role, logged again when a role changes; ``Y4``);
  ``world/ours/rim``: our discs' rim in our team's colour; ``world/<team>/heading``: Arrows2D from
  each centre to the rim along the heading; ``world/<team>/labels``: Points2D carrying each
  robot's one label, under its disc, or over, right or left of it where the label under it
  would cover a disc or a label placed before (:func:`team_planner.recorder.geometry.label_anchors`).
- ``world/opponents/shapes``: LineStrips2D, the ellipse each opponent's ``shape`` asks the planner
  to avoid (at most :data:`SHAPE_HZ` rows per second of world time).
- ``targets/<r>``: LineStrips2D, a cross at the commanded target; its ``labels`` (not shown: the
  robot's label says it) the role, on the rows where the role changes.
- ``velocities/<r>``: Arrows2D from the robot's pose in the answered frame along the commanded
  world-frame velocity (1 m of arrow per m/s).
- ``command_arcs/<r>``: LineStrips2D, the arc of the commanded unicycle (forward speed, yaw rate)
  held for :data:`PREVIEW_S` from that pose. This is the command's arc, not the planner's full
  path (the planner replans every frame).
- These three at most :data:`COMMAND_VISUAL_HZ` rows per second of world time per robot (and on
  every role change); the metrics below take every command.
- ``flow_paths/<r>``: Points2D, dots every :data:`PATH_STEP_M` along the path the planner's flow
  field leads the robot along from its pose towards its target (:func:`team_planner.recorder.geometry.flow_path`,
  up to :data:`PATH_LENGTH_M`), :data:`PATH_HZ` rows per second: the flow alone, without the
  robust mode's braking, escapes and detours.
- ``trails/<r>``: LineStrips2D, the positions actually driven over the last :data:`TRAIL_S`
  (sampled at :data:`TRAIL_SAMPLE_HZ`, :data:`TRAIL_HZ` rows per second); wide and faint.
- ``flow_field/<r>`` (``--flow-field ID`` only): LineStrips2D streamlines of the robust planner's
  flow (``team_planner.planning.kernel.flow`` on the soft shapes and plates of ``robust.with_obstacles``)
  towards the robot's current target, from a :data:`FLOW_GRID` x :data:`FLOW_GRID` grid of seeds
  over :data:`FLOW_SPAN_M` x :data:`FLOW_SPAN_M` m around it, each :data:`STREAM_STEPS` steps of
  :data:`STREAM_STEP_M`, with Arrows2D heads on their last step; seeds inside a soft shape are left
  out; :data:`FLOW_HZ` rows per second.
- ``contacts``: LineStrips2D, a ring where each contact or rule violation of the world model
  (:data:`team_planner.planning.protocol.CONTACT_KINDS`) happened, at the named robots' mean position in its
  frame, labelled with its kind (:data:`CONTACT_LABELS`) and robots, ``contact B3 Y1``; each
  stays :data:`CONTACT_SHOW_S` of world time (rows when one appears and when one expires). Red:
  robot-robot contacts and rule violations; white: touches of the ball.
- ``metrics/<metric>/<r>``: Scalars (one series per robot, named ``<r>`` in the robot's colour, so a
  view of ``metrics/<metric>/**`` compares the robots; Rerun's entity filters only support a
  ``/**`` suffix), from world frames: ``speed_mps`` (measured), ``yaw_rate_radps`` (measured),
  ``clearance_m`` (centre distance to the nearest other robot, ours or theirs, minus both radii: a
  cheap approximation that ignores the swept shapes, the ball and the field boundary); from
  commands: ``compute_ms`` (the agent's ``compute_time_s``), ``latency_ms`` (receive time here
  minus the answered frame's ``publish_time_s``; a command is stamped when this loop takes it from
  its FIFO, so the stamp is late by at most the time since the FIFO was last seen empty, about a
  millisecond; commands whose bound exceeds :data:`LATENCY_BOUND_S`, e.g. the backlog while rerun
  loads, and STALE stops are left out).
- ``events``: TextLog, one line ``<kind> robots=<names> frame=<f>: <detail>`` per event: the world
  model's contacts and rejected messages, agents' stale-world reports, agents and other processes
  joining and leaving (liveliness), stale stops (the first STALE command of a silence), payloads
  this recorder rejected (at most one line per second and source, with a count).
- ``key``: a static TextDocument (markdown) saying what each layer looks like (:data:`KEY`).

The default blueprint (:func:`default_blueprint`, sent with the first world frame, which says the
field's size) gives the field view :data:`FIELD_SHARE` of the width, bounded to the field and its
run-off; a column on the right holds time series of speed, latency, compute and clearance and, in
tabs, the event log and the key. The side panels start collapsed, the time panel compact.
"""

from __future__ import annotations

import re

from team_planner.planning.protocol import CONTACT_KINDS, Keys

APPLICATION_ID = "team-planner"
SHAPE_HZ = 20.0  # rows per second of world time, at most: opponents' shapes
COMMAND_VISUAL_HZ = 32.0  # ... each robot's target, velocity arrow and command arc
PREVIEW_S, PREVIEW_POINTS = 1.0, 11
TRAIL_S, TRAIL_SAMPLE_HZ, TRAIL_HZ = 2.0, 20.0, 10.0
FLOW_HZ, FLOW_GRID, FLOW_SPAN_M = 4.0, 9, 3.0  # streamline seeds 0.375 m apart: a flow, not a hatching
STREAM_STEPS, STREAM_STEP_M = 5, 0.05
PATH_HZ, PATH_STEP_M, PATH_LENGTH_M = 2.0, 0.06, 1.5  # the flow path ahead of each robot
CONTACT_SHOW_S, CONTACT_RING_M = 1.5, 0.22
ELLIPSE_POINTS = 16
BALL_RADIUS_M = 0.0215  # SSL ball: 43 mm across
BALL_HALO_M = 0.07  # drawn around it: the true size is 2 px on a whole field
RIM_M = 0.025  # our team's colour around each robot's own
LABEL_GAP_M = 0.03  # between a disc and its label
LABEL_BOX_M = (0.8, 0.2)  # what a label covers on a whole-field view (~95 px/m): labels closer clash
TARGET_CROSS_M = 0.12  # half the cross: its arms show past a robot standing on its target
CENTER_CIRCLE_RADIUS_M = 0.5
GOAL_DEPTH_M = 0.18
FIELD_MARGIN_M = 0.35  # the field view's bounds: the field and its run-off
FIELD_SHARE = 0.75  # of the viewer's width: the field view; the plots and the event log share the rest
LATENCY_BOUND_S = 0.02  # a command whose receive time may be later than this is left out of latency_ms
LABEL_STRIDE = 256  # our label classes: role index * LABEL_STRIDE + robot id (ids are 0..255)
TEAM_COLORS = {"blue": (40, 110, 255), "yellow": (250, 210, 30)}
# our robots' own colours: apart from either team's, the ball's orange and the contacts' red
ROBOT_COLORS = (
    (0, 220, 130), (255, 90, 200), (0, 215, 235), (185, 130, 255), (170, 235, 60), (255, 160, 150),
    (235, 235, 235), (40, 160, 110), (200, 60, 255), (150, 200, 255), (190, 150, 90), (255, 215, 150),
)  # fmt: skip
BALL_COLOR, HEADING_COLOR, CONTACT_COLOR, TOUCH_COLOR = (255, 150, 20), (15, 15, 15), (255, 40, 40), (255, 255, 255)
LAYER_ALPHA = {"trails": 90, "flow_field": 140, "command_arcs": 255, "flow_paths": 220, "velocities": 200}
LAYER_RADIUS_M = {"trails": 0.03, "flow_field": 0.006, "command_arcs": 0.012, "flow_paths": 0.014, "velocities": 0.01}
LAYERS = ("targets", "velocities", "command_arcs", "flow_paths", "trails", "flow_field")
FIELD_ROOTS = ("field", "world", *LAYERS, "contacts")
# what is drawn over what: field lines < layers < robots < ball < labels
DRAW_ORDER = {"field": 10.0, "world/opponents/shapes": 12.0, "trails": 21.0, "flow_field": 22.0, "command_arcs": 23.0,
              "flow_paths": 24.0, "velocities": 25.0, "targets": 26.0, "contacts": 27.0, "rim": 29.0, "disc": 30.0,
              "heading": 31.0, "ball/halo": 32.0, "ball": 33.0, "labels": 40.0}  # fmt: skip
CONTACT_LABELS = {"contact_robot_robot": "contact", "contact_robot_ball": "ball", "left_field": "left field",
                  "defense_area": "defense area"}  # fmt: skip
LEVELS = {kind: "WARN" for kind in (*CONTACT_KINDS, "stale_world", "stale_stop")}
LEVELS.update(rejected_message="ERROR")
EVENT_LINE = re.compile(r"^(?P<kind>[a-z_]+) robots=(?P<ids>[A-Z0-9,]*) frame=(?P<frame>\d+): ")
MIRROR_Y = True  # the 2D view draws y down; show the SSL frame (y up) instead
METRICS = {
    "speed_mps": "speed, m/s",
    "latency_ms": "frame to command latency, ms",
    "compute_ms": "planner compute, ms",
    "clearance_m": "clearance, m",
}  # the plots of the default blueprint (yaw_rate_radps is recorded, not shown)
KEY = """\
**Field layers** (each robot of ours in its own colour, rimmed in our team's; one click on a
layer's eye in the blueprint panel hides it for every robot):

- disc + black heading notch + label `B3 keeper`: the robot (`world`); opponents are discs in
  their team's colour, `Y4`; the ball is orange, in a translucent halo
- cross: its commanded target (`targets`)
- arrow: the commanded velocity, 1 m per m/s (`velocities`)
- solid line ahead: the command held for 1 s (`command_arcs`)
- dots ahead: the path the planner's flow leads along (`flow_paths`)
- wide faint line behind: where it drove over the last 2 s (`trails`)
- thin lines with heads: the flow field around one robot (`flow_field`, `--flow-field ID`)
- red ring: a contact or rule violation, white ring: a touch of the ball, shown 1.5 s (`contacts`)
- thin outlines: opponents' obstacle shapes; orange lines: the planner's inflated limits
"""


def other_team(team: str) -> str:
    return "yellow" if team == "blue" else "blue"


def robot_color(robot_id: int) -> tuple[int, int, int]:
    return ROBOT_COLORS[int(robot_id) % len(ROBOT_COLORS)]


def event_text(kind: str, names, frame: int, detail: str) -> str:
    """One line of the ``events`` log, as :data:`EVENT_LINE` (the review) reads it back; ``names``
    as :func:`team_planner.planning.protocol.robot_label` gives them."""
    return f"{kind} robots={','.join(names)} frame={int(frame)}: {detail}"


def open_recording(rr, keys: Keys, out: str | None, spawn: bool = False, viewer: str | None = None, port: int = 9876):
    """A recording stream writing to ``out`` and/or viewers (the blueprint follows with the first frame)."""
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
    return rec


def field_bounds(length_m: float, width_m: float) -> tuple[list[float], list[float]]:
    """x and y ranges of the field view: the field with :data:`FIELD_MARGIN_M` around it."""
    hx, hy = length_m / 2 + FIELD_MARGIN_M, width_m / 2 + FIELD_MARGIN_M
    return [-hx, hx], [-hy, hy]


def default_blueprint(length_m: float = 12.0, width_m: float = 9.0):
    """The field at :data:`FIELD_SHARE` of the width; on the right the plots of :data:`METRICS`, and
    the event log and the key in tabs."""
    import rerun.blueprint as rrb

    x_range, y_range = field_bounds(length_m, width_m)
    field = rrb.Spatial2DView(
        name="field",
        origin="/",
        contents=[f"+ /{root}/**" for root in FIELD_ROOTS],
        visual_bounds=rrb.VisualBounds2D(x_range=x_range, y_range=y_range),
        background=(22, 60, 34),  # a field's green, dark enough for the robots' colours
    )
    plot = {m: rrb.TimeSeriesView(name=title, origin=f"/metrics/{m}") for m, title in METRICS.items()}
    side = rrb.Vertical(  # every plot tall enough for a legend of 11 robots
        plot["speed_mps"],
        plot["clearance_m"],
        rrb.Tabs(plot["latency_ms"], plot["compute_ms"]),
        rrb.Tabs(rrb.TextLogView(name="events", origin="/events"), rrb.TextDocumentView(name="key", origin="/key")),
    )
    return rrb.Blueprint(
        rrb.Horizontal(field, side, column_shares=[FIELD_SHARE, 1.0 - FIELD_SHARE]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline="world_time", state="collapsed", play_state="following"),
    )

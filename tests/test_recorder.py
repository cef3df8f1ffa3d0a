"""The recorder on synthetic messages, no Zenoh: every row it logs and every figure ``review`` reads is known exactly.

The recordings are read with Rerun's own API (``rerun rrd verify``, the chunk reader); Rerun's
analytics and telemetry stay off (the ``quiet`` fixture).
"""

from __future__ import annotations

import numpy as np
import pytest

from team_planner.planning.protocol import (
    Ball,
    Event,
    Field,
    Keys,
    Opponent,
    Robot,
    RobotCommand,
    Shape,
    WorldState,
    encode,
)
from team_planner.planning.scene import SceneCache
from team_planner.recorder import import_rerun
from team_planner.recorder.geometry import flow_field, flow_path, label_anchors, unicycle_arcs
from team_planner.recorder.layout import (
    FIELD_ROOTS,
    FIELD_SHARE,
    LABEL_BOX_M,
    PATH_STEP_M,
    STREAM_STEP_M,
    STREAM_STEPS,
    default_blueprint,
    open_recording,
)
from team_planner.recorder.recording import Recorder
from team_planner.recorder.review import load_recording, review, review_lines
from tests.rerun_fixtures import chunks, rows, verify

KEYS = Keys()

FIELD = Field.division_a()
RATE = 100.0


def world(frame: int) -> WorldState:
    """Robot 0 drives +1 cm a frame along y = 0, robot 5 stands at (0, 1), one opponent at (2, 0)."""
    t = frame / RATE
    robots = (Robot(0, 0.01 * frame, 0.0, 0.0, 1.0, 0.0, 0.0), Robot(5, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0))
    opponent = Opponent(1, 2.0, 0.0, np.pi, 0.0, 0.0, Shape(2.0, 0.0, 0.09, 0.09, 0.0))
    return WorldState(frame, t, 1e9 + t, "blue", FIELD, Ball(0.5, 0.5, 0.0, 0.0), robots, (opponent,), "RUNNING", 0)


def command(robot_id: int, frame: int, role: str, status: str = "OK", forward: float = 1.0) -> RobotCommand:
    return RobotCommand(robot_id, frame, forward, 0.0, 0.0, forward, 0.0, 4e-4, status, "", role, 3.0, 0.0, 0.0)


def test_recorder_logs_every_row_and_review_reads_the_known_figures(quiet):
    rr = import_rerun()
    path = quiet / "synthetic.rrd"
    recorder = Recorder(rr, open_recording(rr, KEYS, str(path)), KEYS, flow_robot=0)
    for f in range(1, 101):
        w = world(f)
        recorder.ingest_world(encode(w), w.publish_time_s + 0.001)
        if not 10 <= f < 20:  # robot 0 leaves ten frames unanswered
            role = "attacker" if f <= 50 else "supporter"
            recorder.ingest_command(KEYS.command(0), encode(command(0, f, role)), w.publish_time_s + 0.003)
        recorder.ingest_command(KEYS.command(5), encode(command(5, f, "keeper", forward=0.0)), w.publish_time_s + 0.006)
        if f == 40:
            recorder.ingest_event(encode(Event("contact_robot_robot", f, w.capture_time_s, (5, 101), "touch")))
            recorder.ingest_world(b"\xc1 not msgpack", 0.0)  # rejected, not fatal
            recorder.ingest_command(KEYS.command(5), encode(command(0, f, "x")), 0.0)  # wrong key
        if f % 25 == 0:
            for job in recorder.flush_jobs():
                job()
    recorder.ingest_command(KEYS.command(5), encode(command(5, 100, "keeper", "STALE", 0.0)), 1e9 + 2.0)
    recorder.on_alive("agent", "5", False)
    recorder.close()
    summary = recorder.summary()
    assert summary["frames"] == 100 and summary["commands"] == 191 and summary["rejected"] == 2
    assert summary["dropped_frames"] == 0 and summary["stale_stops"] == 1

    check = verify(path)
    assert check.returncode == 0, check.stdout + check.stderr
    data, complete = load_recording(path)
    assert complete
    for entity in ("/world/ours", "/world/ours/rim", "/world/ours/labels", "/world/opponents/labels", "/world/ball",
                   "/world/ball/halo"):  # fmt: skip
        assert rows(data, entity, "Points2D:positions") == 100, entity
    assert rows(data, "/world/opponents/heading", "Arrows2D:vectors") == 100
    for metric in ("speed_mps", "yaw_rate_radps", "clearance_m"):
        assert rows(data, f"/metrics/{metric}/B0", "Scalars:scalars") == 100
    assert rows(data, "/metrics/compute_ms/B0", "Scalars:scalars") == 90
    assert rows(data, "/metrics/latency_ms/B5", "Scalars:scalars") == 100  # the STALE stop has none
    speed = data["/metrics/speed_mps/B0"]["Scalars:scalars"]
    assert np.allclose(speed.values, 1.0) and list(speed.frame) == list(range(1, 101))
    assert np.allclose(speed.time_s, np.arange(1, 101) / RATE), "world_time is the frames' capture time"
    assert list(data["/targets/B0"]["LineStrips2D:labels"].values) == ["attacker", "supporter"]
    assert 18 <= rows(data, "/velocities/B0", "Arrows2D:vectors") <= 32, "at most 32 rows per second"
    flow = data["/flow_field/B0"]["Arrows2D:vectors"]
    assert 4 <= len(flow.frame) <= 5, "4 flow fields per second of world time"
    assert flow.values[:, 0].mean() > 0.02, "the flow runs towards the target at x = 3"
    assert 2 <= rows(data, "/flow_paths/B0", "Points2D:positions") <= 3, "2 flow paths per second"
    points = flow_path(world(1), 0, (0.0, 0.0, 0.0), 3 + 0j, "attacker", SceneCache())
    assert len(points) > 5 and points[-1, 0] - points[0, 0] > 0.3, "the flow path leads towards the target at x = 3"
    assert np.allclose(np.linalg.norm(np.diff(points, axis=0), axis=1), PATH_STEP_M)
    texts = list(data["/events"]["TextLog:text"].values)
    assert "contact_robot_robot robots=B5,Y1 frame=40: touch" in texts, "opponent 1 (event id 101) is Y1"
    assert any(t.startswith("rejected_message") and "msgpack" in t for t in texts)
    assert any(t.startswith("stale_stop robots=B5") for t in texts)
    assert "agent_left robots=B5 frame=100: agent B5 left" in texts
    assert_one_label_and_colour_per_robot(chunks(path))

    s = review(path)
    r0, r5 = s["robots"]["0"], s["robots"]["5"]
    assert r0["name"] == "B0" and r5["name"] == "B5"
    assert s["frames"] == 100 and sorted(s["robots"]) == ["0", "5"]
    assert r0["distance_m"] == pytest.approx(0.99, abs=1e-6) and r5["distance_m"] == 0.0
    assert r0["frames_missing_command"] == 10 and r5["frames_missing_command"] == 0
    assert r0["latency_ms"]["p50"] == pytest.approx(3.0, abs=0.01)
    assert r5["latency_ms"]["p99"] == pytest.approx(6.0, abs=0.01)
    assert r0["roles_s"] == {"attacker": pytest.approx(0.50, abs=1e-6), "supporter": pytest.approx(0.49, abs=1e-6)}
    assert r0["contacts"] == 0 and r5["contacts"] == 1
    # robot 5 at (0, 1) comes closest to robot 0 at frame 1 (1.00005 m); robot 0 to the opponent at x = 1 (1 m)
    assert r5["min_clearance_m"] == pytest.approx(1.0 - 2 * FIELD.robot_radius_m, abs=1e-3)
    assert r0["min_clearance_m"] == pytest.approx(1.0 - 2 * FIELD.robot_radius_m, abs=1e-3)
    lines = review_lines(s)
    assert len(lines) == 7 and lines[2].endswith("attacker 0.5, supporter 0.5") and lines[2].split()[0] == "B0"
    assert lines[-1].startswith("verdict: FAILED: 1 foul by our robots: t=0.40 s: touch; faults in play: rejected")
    assert not (quiet / "config" / "rerun").exists(), "rerun's analytics never started"


def annotations(found: dict, entity: str) -> dict:
    """The static AnnotationContext of ``entity``: class id -> (label, packed RGBA colour)."""
    (context,) = found[entity]["static"]["AnnotationContext:context"]
    return {e["class_id"]: (e["class_description"]["info"]["label"], e["class_description"]["info"]["color"])
            for e in context}  # fmt: skip


def assert_one_label_and_colour_per_robot(found: dict) -> None:
    """One label per robot, ``B0 supporter`` (name and role) at the end, on its own entity; none on
    the targets; each robot's colour the same on its disc, its layers and its plots' series."""
    classes = annotations(found, "/world/ours")
    last = found["/world/ours/labels"]["Points2D:class_ids"][-1]
    assert sorted(classes[k][0] for k in last) == ["B0 supporter", "B5 keeper"]
    assert found["/targets/B0"]["static"]["LineStrips2D:show_labels"] == [False]
    assert [label for label, _ in annotations(found, "/world/opponents").values()] == ["Y1"]
    colours = {}
    for robot_id in (0, 5):
        name = f"B{robot_id}"
        disc = classes[robot_id][1]
        assert classes[robot_id][0] == name, "a disc's class is the robot's id"
        for metric in ("speed_mps", "latency_ms", "compute_ms", "clearance_m"):
            series = found[f"/metrics/{metric}/{name}"]["static"]
            assert series["SeriesLines:names"] == [name] and series["SeriesLines:colors"] == [disc], metric
        for layer in ("targets", "trails", "command_arcs"):
            layer_colour = found[f"/{layer}/{name}"]["static"]["LineStrips2D:colors"][0]
            assert layer_colour >> 8 == disc >> 8, (layer, "the same RGB, its own alpha")
        colours[robot_id] = disc
    assert colours[0] != colours[5]


def test_contacts_are_rings_where_they_happened_for_a_while_and_a_yellow_team_names_itself_y(quiet):
    """Our team yellow: ours are Y0, Y5, opponents B1; the ring is at the robots' mean position and
    goes after CONTACT_SHOW_S."""
    rr, keys = import_rerun(), Keys(team="yellow")
    path = quiet / "contacts.rrd"
    recorder = Recorder(rr, open_recording(rr, keys, str(path)), keys)
    for f in (1, 2, 200):
        recorder.ingest_world(encode(world(f)), 0.0)
        if f == 2:
            recorder.ingest_event(encode(Event("contact_robot_robot", f, 0.0, (5, 101), "robots Y5 and B1 touched")))
    recorder.close()
    found = chunks(path)
    texts = found["/events"]["TextLog:text"]
    assert texts == [["contact_robot_robot robots=Y5,B1 frame=2: robots Y5 and B1 touched"]]
    assert found["/contacts"]["LineStrips2D:labels"] == [["contact Y5 B1"], []], "shown, then gone at 2 s"
    ring = np.array(found["/contacts"]["LineStrips2D:strips"][0][0])
    assert np.allclose(ring.mean(axis=0), [1.0, 0.5], atol=0.02), "between Y5 at (0, 1) and B1 at (2, 0)"
    assert [label for label, _ in annotations(found, "/world/opponents").values()] == ["B1"]
    assert "/metrics/speed_mps/Y5" in found


def test_touching_robots_labels_do_not_merge():
    radius = FIELD.robot_radius_m
    xy = np.array([[0.0, 0.0], [2 * radius, 0.0], [3.0, 3.0]])  # two touching, one apart
    boxes = label_anchors(xy, radius) - np.array([0.0, LABEL_BOX_M[1] / 2])  # a label's text hangs under its point
    assert boxes[0, 1] < -radius and boxes[2, 1] < 3.0 - radius, "under the disc by default"
    apart = np.abs(boxes[0] - boxes[1])
    assert apart[0] >= LABEL_BOX_M[0] or apart[1] >= LABEL_BOX_M[1], boxes
    for i in range(3):  # on no disc
        d = np.abs(boxes[i] - xy)
        assert not ((d[:, 0] < LABEL_BOX_M[0] / 2 + radius) & (d[:, 1] < LABEL_BOX_M[1] / 2 + radius)).any()


def test_the_default_blueprint_gives_the_field_most_of_the_screen():
    root = default_blueprint(9.0, 6.0).root_container
    field, _ = root.contents
    assert root.column_shares == [FIELD_SHARE, 1 - FIELD_SHARE] and FIELD_SHARE >= 0.7
    assert field.origin == "/" and field.contents == [f"+ /{r}/**" for r in FIELD_ROOTS]
    bounds = field.properties["VisualBounds2D"].range.as_arrow_array().to_pylist()[0]
    assert bounds["x_range"][0] < -4.5 < 4.5 < bounds["x_range"][1] < 5.0, "division B: 9 m and its run-off"
    assert bounds["y_range"][0] < -3.0 < 3.0 < bounds["y_range"][1] < 3.5


def test_the_flow_field_is_streamlines_towards_the_target():
    lines = flow_field(world(1), 0, (0.0, 0.0, 0.0), 3 + 0j, "attacker", SceneCache())
    assert lines.shape[1:] == (STREAM_STEPS + 1, 2) and len(lines) > 40
    steps = np.linalg.norm(np.diff(lines, axis=1), axis=2)
    assert np.allclose(steps[steps > 0], STREAM_STEP_M)
    assert (lines[:, -1, 0] - lines[:, 0, 0]).mean() > 0.5 * STREAM_STEPS * STREAM_STEP_M, "mostly towards +x"


def test_the_command_arc_is_the_unicycle_held_for_the_horizon():
    rows_ = np.array([[0.0, 0.0, 0.0, 1.0, np.pi], [1.0, 2.0, np.pi / 2, 2.0, 0.0]])
    arcs = unicycle_arcs(rows_, 1.0, 11)
    assert arcs.shape == (2, 11, 2)
    assert np.allclose(arcs[0, -1], [0.0, 2 / np.pi]), "half a circle of radius 1/pi"
    assert np.allclose(np.hypot(arcs[0, :, 0], arcs[0, :, 1] - 1 / np.pi), 1 / np.pi)
    assert np.allclose(arcs[1, -1], [1.0, 4.0]), "straight on at 2 m/s"

"""The recorder on synthetic messages, no Zenoh: every row it logs and every figure ``review`` reads is known exactly.

The recordings are read with Rerun's own API (``rerun rrd verify``, the chunk reader); Rerun's
analytics and telemetry stay off (the ``quiet`` fixture).
"""

from __future__ import annotations

import numpy as np
import pytest

from recorder import import_rerun
from recorder.geometry import flow_path, unicycle_arcs
from recorder.layout import PATH_STEP_M, open_recording
from recorder.recording import Recorder
from recorder.review import load_recording, review, review_lines
from team_planner.protocol import Ball, Event, Field, Keys, Opponent, Robot, RobotCommand, Shape, WorldState, encode
from team_planner.scene import SceneCache
from tests.rerun_fixtures import rows, verify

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
    assert rows(data, "/world/ours", "Points2D:positions") == 100
    assert rows(data, "/world/opponents/heading", "Arrows2D:vectors") == 100
    assert rows(data, "/world/ball", "Points2D:positions") == 100
    for metric in ("speed_mps", "yaw_rate_radps", "clearance_m"):
        assert rows(data, f"/metrics/{metric}/0", "Scalars:scalars") == 100
    assert rows(data, "/metrics/compute_ms/0", "Scalars:scalars") == 90
    assert rows(data, "/metrics/latency_ms/5", "Scalars:scalars") == 100  # the STALE stop has none
    speed = data["/metrics/speed_mps/0"]["Scalars:scalars"]
    assert np.allclose(speed.values, 1.0) and list(speed.frame) == list(range(1, 101))
    assert np.allclose(speed.time_s, np.arange(1, 101) / RATE), "world_time is the frames' capture time"
    targets = data["/robots/0/target"]
    assert list(targets["Points2D:labels"].values) == ["attacker", "supporter"]
    assert 18 <= rows(data, "/robots/0/target", "Points2D:positions") <= 32, "at most 32 rows per second"
    flow = data["/robots/0/flow"]["Arrows2D:vectors"]
    assert 4 <= len(flow.frame) <= 5, "4 flow fields per second of world time"
    assert flow.values[:, 0].mean() > 0.05, "the flow runs towards the target at x = 3"
    assert 2 <= rows(data, "/robots/0/flow_path", "LineStrips2D:radii") <= 3, "2 flow paths per second"
    points = flow_path(world(1), 0, (0.0, 0.0, 0.0), 3 + 0j, "attacker", SceneCache())
    assert len(points) > 5 and points[-1, 0] - points[0, 0] > 0.3, "the flow path leads towards the target at x = 3"
    assert np.allclose(np.linalg.norm(np.diff(points, axis=0), axis=1), PATH_STEP_M)
    texts = list(data["/events"]["TextLog:text"].values)
    assert any(t.startswith("contact_robot_robot robots=5,101 frame=40: touch") for t in texts)
    assert any(t.startswith("rejected_message") and "msgpack" in t for t in texts)
    assert any(t.startswith("stale_stop robots=5") for t in texts)
    assert any(t.startswith("agent_left robots=5") for t in texts)

    s = review(path)
    r0, r5 = s["robots"]["0"], s["robots"]["5"]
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
    assert len(lines) == 5 and lines[2].endswith("attacker 0.5, supporter 0.5")
    assert not (quiet / "config" / "rerun").exists(), "rerun's analytics never started"


def test_the_command_arc_is_the_unicycle_held_for_the_horizon():
    rows_ = np.array([[0.0, 0.0, 0.0, 1.0, np.pi], [1.0, 2.0, np.pi / 2, 2.0, 0.0]])
    arcs = unicycle_arcs(rows_, 1.0, 11)
    assert arcs.shape == (2, 11, 2)
    assert np.allclose(arcs[0, -1], [0.0, 2 / np.pi]), "half a circle of radius 1/pi"
    assert np.allclose(np.hypot(arcs[0, :, 0], arcs[0, :, 1] - 1 / np.pi), 1 / np.pi)
    assert np.allclose(arcs[1, -1], [1.0, 4.0]), "straight on at 2 m/s"

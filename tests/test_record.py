"""``team-planner record`` and ``review``: real teams recorded to Rerun files, read back with Rerun's own API.

No viewer is spawned and nothing leaves loopback; Rerun's analytics and telemetry are off in every
process (the environment switches rerun 0.41 honours, set by ``record.quiet_environment``).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from team_planner.cli import record
from team_planner.protocol import (
    Ball,
    Event,
    Field,
    Keys,
    Opponent,
    Robot,
    RobotCommand,
    Shape,
    WorldState,
    decode_command,
    decode_world,
    encode,
)
from tests.zenoh_fixtures import collect, peer

KEYS = Keys()


@pytest.fixture
def quiet(monkeypatch, tmp_path):
    """Rerun's analytics and telemetry off for this test and its children; its config dirs in tmp_path."""
    for name, value in record.quiet_environment({}).items():
        monkeypatch.setenv(name, value)
    monkeypatch.delenv("FORCE_RERUN_ANALYTICS", raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    return tmp_path


def verify(path, footers: bool = True) -> subprocess.CompletedProcess:
    """``rerun rrd verify`` (the CLI shipped with rerun-sdk) on ``path``."""
    command = [sys.executable, "-m", "rerun", "rrd", "verify", "--check-footers", str(footers).lower(), str(path)]
    env = record.quiet_environment(dict(os.environ))
    return subprocess.run(command, capture_output=True, text=True, timeout=120, env=env)


def review_json(path) -> dict:
    run = subprocess.run(
        [sys.executable, "-m", "team_planner", "review", str(path), "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    return json.loads(run.stdout.splitlines()[-1])


def rows(data: dict, entity: str, component: str) -> int:
    column = data.get(entity, {}).get(component)
    return 0 if column is None else len(column.frame)


def wait_for_token(session, kind: str, timeout_s: float = 60.0) -> None:
    alive = session.liveliness().declare_subscriber(KEYS.alive_all, history=True)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        sample = alive.try_recv()
        if sample is not None and f"/alive/{kind}/" in str(sample.key_expr):
            return
        time.sleep(0.01)
    raise AssertionError(f"no {kind} token within {timeout_s} s")


def cpu_s(pid: int) -> float:
    """utime + stime of a live process, s."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


# ---------------------------------------------------------------------------------------------
# the recorder on synthetic messages: every figure of the review is known exactly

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
    rr = record.import_rerun()
    path = quiet / "synthetic.rrd"
    recorder = record.Recorder(rr, record.open_recording(rr, KEYS, str(path)), KEYS, flow_robot=0)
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
    data, complete = record.load_recording(path)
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
    points = record.flow_path(world(1), 0, (0.0, 0.0, 0.0), 3 + 0j, "attacker", {})
    assert len(points) > 5 and points[-1, 0] - points[0, 0] > 0.3, "the flow path leads towards the target at x = 3"
    assert np.allclose(np.linalg.norm(np.diff(points, axis=0), axis=1), record.PATH_STEP_M)
    texts = list(data["/events"]["TextLog:text"].values)
    assert any(t.startswith("contact_robot_robot robots=5,101 frame=40: touch") for t in texts)
    assert any(t.startswith("rejected_message") and "msgpack" in t for t in texts)
    assert any(t.startswith("stale_stop robots=5") for t in texts)
    assert any(t.startswith("agent_left robots=5") for t in texts)

    s = record.review(path)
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
    lines = record.review_lines(s)
    assert len(lines) == 5 and lines[2].endswith("attacker 0.5, supporter 0.5")
    assert not (quiet / "config" / "rerun").exists(), "rerun's analytics never started"


def test_the_command_arc_is_the_unicycle_held_for_the_horizon():
    rows_ = np.array([[0.0, 0.0, 0.0, 1.0, np.pi], [1.0, 2.0, np.pi / 2, 2.0, 0.0]])
    arcs = record.unicycle_arcs(rows_, 1.0, 11)
    assert arcs.shape == (2, 11, 2)
    assert np.allclose(arcs[0, -1], [0.0, 2 / np.pi]), "half a circle of radius 1/pi"
    assert np.allclose(np.hypot(arcs[0, :, 0], arcs[0, :, 1] - 1 / np.pi), 1 / np.pi)
    assert np.allclose(arcs[1, -1], [1.0, 4.0]), "straight on at 2 m/s"


# ---------------------------------------------------------------------------------------------
# real teams


def test_a_recorded_sim_run_has_every_entity_verifies_and_reviews(quiet):
    path = quiet / "team.rrd"
    prefix = f"r{os.getpid()}a"
    command = [sys.executable, "-m", "team_planner", "sim", "--record", str(path), "--duration", "3"]
    command += ["--robots", "3", "--opponents", "2", "--quiet", "--json", "--prefix", prefix]
    run = subprocess.run(command, capture_output=True, text=True, timeout=300)
    sim = json.loads(run.stdout.splitlines()[-1])  # on a loaded machine the sim may fail its own bar: no matter
    assert sim["exit_codes"]["recorder"] == 0 and sim["exit_codes"]["world model"] == 0, run.stderr[-2000:]

    check = verify(path)
    assert check.returncode == 0, check.stdout + check.stderr
    data, complete = record.load_recording(path)
    assert complete
    frames = rows(data, "/world/ours", "Points2D:positions")
    assert 0.95 * sim["frames"] <= frames <= 3 * 60, (frames, sim["frames"])  # the world model publishes 180
    for entity in ("/world/ours/heading", "/world/opponents", "/world/opponents/heading", "/world/ball"):
        assert rows(data, entity, next(iter(data[entity]))) == frames, entity
    logged = 0
    for i in range(3):
        assert rows(data, f"/metrics/speed_mps/{i}", "Scalars:scalars") == frames
        assert rows(data, f"/metrics/clearance_m/{i}", "Scalars:scalars") == frames
        commands = rows(data, f"/metrics/compute_ms/{i}", "Scalars:scalars")
        logged += commands
        assert rows(data, f"/metrics/latency_ms/{i}", "Scalars:scalars") >= 0.25 * commands > 0
        assert rows(data, f"/robots/{i}/target", "Points2D:labels") >= 1
    answered = sim["commands_per_frame"] * sim["frames"]  # frames answered per robot, as the sim itself saw them
    assert logged >= 0.95 * answered, (logged, answered)  # (plus the STALE stops before and after the frames)
    texts = list(data["/events"]["TextLog:text"].values)
    assert sum(t.startswith("agent_joined") for t in texts) == 3

    s = review_json(path)
    assert s["complete"] and s["frames"] == frames and sorted(s["robots"]) == ["0", "1", "2"]
    gaps = sim["distance_to_target_m"]
    assert any(start - end > 0.5 for start, end in gaps.values()), "the kickoff sends robots to their formation"
    for robot_id, (start, end) in gaps.items():  # closing a gap of D takes a drive of at least D
        assert s["robots"][robot_id]["distance_m"] >= 0.9 * (start - end) - 0.05, (robot_id, s["robots"][robot_id])
    for r in s["robots"].values():
        assert r["latency_ms"]["p50"] is not None and 0 < r["latency_ms"]["p50"] <= r["latency_ms"]["p99"] < 2000
        assert r["min_clearance_m"] is not None and sum(r["roles_s"].values()) > 1.0
    missing = sum(r["frames_missing_command"] for r in s["robots"].values())
    expected = sim["frames"] * (3 - sim["commands_per_frame"])  # what the sim's own count implies
    assert abs(missing - expected) <= 0.05 * 3 * frames + 5, (missing, expected)
    assert not (quiet / "config" / "rerun").exists(), "rerun's analytics never started"


def test_a_killed_recorder_leaves_the_team_running_and_a_readable_file(processes, quiet):
    path = quiet / "killed.rrd"
    world_model = processes.start(
        "world-model", "--rate", "60", "--duration", "60", "--robots", "2", "--opponents", "1"
    )
    for i in range(2):
        processes.start("agent", "--robot", str(i))
    recorder = processes.start("record", "--out", str(path))
    with peer(processes.endpoint) as session:
        wait_for_token(session, "recorder")
        frames = session.declare_subscriber(KEYS.world, zenoh.handlers.FifoChannel(4096))
        commands = session.declare_subscriber(KEYS.commands, zenoh.handlers.FifoChannel(4096))
        time.sleep(2.5)  # a couple of flushes
        os.killpg(recorder.pid, signal.SIGSTOP)  # a recorder that stops reading does not hold the team up
        collect(frames, 4096, 0.01)
        stalled = [decode_world(s.payload.to_bytes()) for s in collect(frames, 4096, 1.5)]
        os.killpg(recorder.pid, signal.SIGCONT)
        time.sleep(1.5)
        os.killpg(recorder.pid, signal.SIGKILL)
        recorder.wait(timeout=30)
        collect(frames, 4096, 0.01)
        collect(commands, 4096, 0.01)
        after = [decode_world(s.payload.to_bytes()) for s in collect(frames, 4096, 1.0)]
        answers = [decode_command(s.payload.to_bytes()) for s in collect(commands, 4096, 1.0)]
    rate = (len(stalled) - 1) / (stalled[-1].publish_time_s - stalled[0].publish_time_s)
    assert 50 < rate < 70, f"{rate:.1f} frames/s while the recorder was stopped"
    assert len(after) >= 45 and after[0].frame > stalled[-1].frame, "frames go on after the kill"
    assert {c.robot_id for c in answers if c.status != "STALE"} == {0, 1}, "and the agents answer them"
    assert world_model.poll() is None

    assert verify(path).returncode != 0, "no footer: the recorder never closed the file"
    check = verify(path, footers=False)
    assert check.returncode == 0, check.stdout + check.stderr
    data, complete = record.load_recording(path)
    assert not complete
    logged = rows(data, "/world/ours", "Points2D:positions")
    assert logged >= 60, f"{logged} frames readable from the cut-short file"
    assert rows(data, "/metrics/compute_ms/0", "Scalars:scalars") >= 30
    s = review_json(path)
    assert not s["complete"] and s["frames"] == logged and sorted(s["robots"]) == ["0", "1"]


def test_the_recorder_keeps_up_with_22_robots_at_128_hz(processes, quiet):
    recorder = processes.start("record", "--out", str(quiet / "busy.rrd"), "--json")
    with peer(processes.endpoint) as session:
        wait_for_token(session, "recorder")
    cpu0, t0 = cpu_s(recorder.pid), time.monotonic()
    world_args = ("--rate", "128", "--robots", "11", "--opponents", "11", "--duration", "4", "--json")
    world_model = processes.start("world-model", *world_args)
    out, err = world_model.communicate(timeout=120)
    assert world_model.returncode == 0, err
    published = json.loads(out.splitlines()[-1])["frames"]
    time.sleep(1.5)  # the last frames reach the recorder
    share = (cpu_s(recorder.pid) - cpu0) / (time.monotonic() - t0)
    os.killpg(recorder.pid, signal.SIGTERM)
    out, err = recorder.communicate(timeout=60)
    assert recorder.returncode == 0, err
    s = json.loads(out.splitlines()[-1])
    assert published == 512
    assert s["frames"] >= 0.99 * published and s["dropped_frames"] <= 0.01 * published, (s, published)
    assert share < 1.0, f"the recorder used {share:.2f} of a core"

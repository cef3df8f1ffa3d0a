"""``team-planner record`` and ``review`` with real teams, real processes and real Rerun files.

Recorded runs verify and review; a stopped or killed recorder never holds the team up; it keeps up
with 22 robots at 128 Hz.

No viewer is spawned and nothing leaves loopback; Rerun's analytics and telemetry are off in every
process (the ``quiet`` fixture).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import zenoh

from team_planner.planning.protocol import Keys, decode_command, decode_world
from team_planner.recorder.review import load_recording
from tests.rerun_fixtures import review_json, rows, verify
from tests.zenoh_fixtures import collect, peer

KEYS = Keys()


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


def test_a_recorded_sim_run_has_every_entity_verifies_and_reviews(quiet):
    path = quiet / "team.rrd"
    prefix = f"r{os.getpid()}a"
    command = [sys.executable, "-m", "team_planner", "sim", "--record", str(path), "--duration", "3"]
    command += ["--robots", "3", "--opponents", "2", "--quiet", "--json", "--prefix", prefix]
    run = subprocess.run(command, capture_output=True, text=True, timeout=300)
    sim = json.loads(run.stdout.splitlines()[-1])  # on a loaded machine the sim may fail its own bar: no matter
    assert sim["exit_codes"]["recorder"] == 0 and sim["exit_codes"]["world model"] == 0, run.stderr[-2000:]
    assert f"recording: {path} (open it with: rerun {path})" in run.stdout.splitlines(), "where the file is"

    check = verify(path)
    assert check.returncode == 0, check.stdout + check.stderr
    data, complete = load_recording(path)
    assert complete
    frames = rows(data, "/world/ours", "Points2D:positions")
    assert 0.95 * sim["frames"] <= frames <= 3 * 60, (frames, sim["frames"])  # the world model publishes 180
    for entity in ("/world/ours/heading", "/world/ours/labels", "/world/opponents", "/world/opponents/labels",
                   "/world/ball"):  # fmt: skip
        assert rows(data, entity, next(iter(data[entity]))) == frames, entity
    logged = 0
    for i in range(3):
        assert rows(data, f"/metrics/speed_mps/B{i}", "Scalars:scalars") == frames
        assert rows(data, f"/metrics/clearance_m/B{i}", "Scalars:scalars") == frames
        commands = rows(data, f"/metrics/compute_ms/B{i}", "Scalars:scalars")
        logged += commands
        assert rows(data, f"/metrics/latency_ms/B{i}", "Scalars:scalars") >= 0.25 * commands > 0
        assert rows(data, f"/targets/B{i}", "LineStrips2D:labels") >= 1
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
    data, complete = load_recording(path)
    assert not complete
    logged = rows(data, "/world/ours", "Points2D:positions")
    assert logged >= 60, f"{logged} frames readable from the cut-short file"
    assert rows(data, "/metrics/compute_ms/B0", "Scalars:scalars") >= 30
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

"""``team-planner review``'s verdict on synthetic recordings: our fouls and the faults in play fail it,
start-up and shut-down reports do not (issue 16: every run's stale stops counted as faults)."""

from __future__ import annotations

import subprocess
import sys

from team_planner.planning.protocol import Event, Opponent, Shape, encode
from team_planner.recorder import import_rerun
from team_planner.recorder.layout import open_recording
from team_planner.recorder.recording import Recorder
from team_planner.recorder.review import UNDRIVEN_ID_OFFSET, review, review_lines
from tests.rerun_fixtures import quiet  # noqa: F401 (a fixture)
from tests.test_recorder import KEYS, command, world


def recording(path, events: dict[int, Event], unanswered=range(0), world=world) -> None:
    """100 frames at 100 Hz of ``world`` (tests.test_recorder's), both robots answering (robot 0 not
    ``unanswered``), ``events`` logged at their frames."""
    rr = import_rerun()
    recorder = Recorder(rr, open_recording(rr, KEYS, str(path)), KEYS)
    startup = Event("stale_world", 0, 0.0, (0,), "agent 0: no world frame for 0.10 s")
    recorder.ingest_event(encode(startup))  # before the first frame: start-up
    for f in range(1, 101):
        w = world(f)
        recorder.ingest_world(encode(w), w.publish_time_s + 0.001)
        if f not in unanswered:
            recorder.ingest_command(KEYS.command(0), encode(command(0, f, "attacker")), w.publish_time_s + 0.003)
        recorder.ingest_command(KEYS.command(5), encode(command(5, f, "keeper")), w.publish_time_s + 0.004)
        if f in events:
            recorder.ingest_event(encode(events[f]))
    for robot in (0, 5):  # every agent, once the world model has gone: shut-down
        recorder.ingest_event(encode(Event("stale_world", 100, 1.0, (robot,), "no world frame for 0.10 s")))
    recorder.close()


def test_a_clean_run_passes_though_every_agent_reported_a_stale_world_at_start_and_end(quiet):  # noqa: F811
    path = quiet / "clean.rrd"
    opponents_fault = Event("contact_robot_robot", 30, 0.30, (101, 5), "Y1 ran into B5 at 1.00 m/s (B5: 0.00 m/s)")
    recording(path, {30: opponents_fault})
    s = review(path)
    assert s["verdict"] == "ok" and s["fouls"] == [] and s["faults"] == {}
    assert s["start_up_shut_down_reports"] == 3 and s["robots"]["5"]["contacts"] == 1
    lines = review_lines(s)
    assert lines[-1] == "verdict: ok" and "start-up and shut-down: 3 stale or leaving reports (no faults)" in lines


def test_our_fouls_a_stale_world_in_play_and_unanswered_frames_fail_the_review_with_the_evidence(quiet):  # noqa: F811
    path = quiet / "fouls.rrd"
    events = {
        20: Event("contact_robot_robot", 20, 0.20, (0, 101), "B0 ran into Y1 at 1.00 m/s (Y1: 0.00 m/s)"),
        50: Event("stale_world", 50, 0.50, (0,), "agent 0: no world frame for 0.12 s"),
        60: Event("defense_area", 60, 0.60, (5,), "B5 entered our defense area at (-4.110, 0.000) m"),
    }
    recording(path, events, unanswered=range(40, 60))
    s = review(path)
    assert s["verdict"] == (
        "FAILED: 2 fouls by our robots: t=0.20 s: B0 ran into Y1 at 1.00 m/s (Y1: 0.00 m/s); t=0.60 s: B5 entered "
        "our defense area at (-4.110, 0.000) m; faults in play: stale_world 1; B0 left 20 of 74 frames in play "
        "unanswered"
    ), s["verdict"]
    run = subprocess.run([sys.executable, "-m", "team_planner", "review", str(path)], capture_output=True, text=True)
    assert run.returncode == 1 and run.stdout.splitlines()[-1] == f"verdict: {s['verdict']}"


def test_robots_of_our_colour_without_an_agent_are_named_not_counted_as_unanswered(quiet):  # noqa: F811
    """grSim's 11 a side against a team of six: the vision world model publishes blue 6 and 7 as
    obstacles (opponents 22, 23); the review names them and the run passes (issue 28: "B6 left 1275
    of 1275 frames in play unanswered")."""
    from dataclasses import replace

    from team_planner.world_model.vision_source import UNDRIVEN_ID_OFFSET as PUBLISHED

    def with_undriven(frame: int):
        w = world(frame)
        standing = tuple(Opponent(UNDRIVEN_ID_OFFSET + i, -1.0, 0.5 * i - 3, 0.0, 0.0, 0.0,
                                  Shape(-1.0, 0.5 * i - 3, 0.09, 0.09, 0.0)) for i in (6, 7))  # fmt: skip
        return replace(w, opponents=(*w.opponents, *standing))

    assert UNDRIVEN_ID_OFFSET == PUBLISHED, "review reads what the vision world model publishes"
    path = quiet / "undriven.rrd"
    recording(path, {}, world=with_undriven)
    s = review(path)
    assert s["verdict"] == "ok" and sorted(s["robots"]) == ["0", "5"] and s["undriven"] == ["B6", "B7"]
    assert "undriven: B6, B7 (our colour, no agent: obstacles, not robots of ours)" in review_lines(s)

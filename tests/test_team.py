"""``team-planner sim`` end to end: separate OS processes over Zenoh on loopback."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

from team_planner.benchmarks.fouls import METRICS
from team_planner.team.processes import agent_hosts, available_cores, default_agents_per_process


def team_processes(prefix: str) -> list[int]:
    """Pids of live processes whose command line carries ``prefix`` (children of one sim run)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmdline = (entry / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if prefix.encode() in cmdline and int(entry.name) != os.getpid():
                pids.append(int(entry.name))
    return pids


def sim(*args: str, prefix: str, timeout: float = 240) -> subprocess.Popen:
    """``sim`` in the kickoff scenario (still, once the team stands): these tests watch the processes."""
    command = [sys.executable, "-m", "team_planner", "sim", "--quiet", "--json", "--prefix", prefix]
    command += ["--scenario", "kickoff", *args]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_team_drives_to_its_targets_without_contacts_and_leaves_no_process():
    prefix = f"t{os.getpid()}a"
    run = sim("--robots", "4", "--opponents", "3", "--duration", "6", "--rate", "30", "--seed", "2", prefix=prefix)
    out, err = run.communicate(timeout=240)
    assert run.returncode == 0, err[-2000:]
    s = json.loads(out.splitlines()[-1])
    assert s["ok"] and s["died"] == [] and set(s["exit_codes"].values()) == {0}
    assert s["frames"] >= 0.9 * 6 * 30
    assert s["frames_answered_by_all"] >= 0.8, "every agent answers most frames"
    contacts = s["contacts"]
    assert contacts["contact_robot_robot"] == 0 and contacts["left_field"] == 0 and contacts["defense_area"] == 0
    gaps = s["distance_to_target_m"]
    assert len(gaps) == 4
    assert sum(end for _, end in gaps.values()) < 0.5 * sum(start for start, _ in gaps.values()), gaps
    time.sleep(0.5)
    assert team_processes(prefix) == [], "no orphan process"


def test_interrupted_sim_stops_every_child():
    prefix = f"t{os.getpid()}b"
    run = sim("--robots", "3", "--opponents", "0", "--duration", "600", prefix=prefix)
    deadline = time.monotonic() + 120
    expected = len(agent_hosts(3, default_agents_per_process(3))) + 1  # the agents' processes + the world model
    while len(team_processes(prefix)) < expected and time.monotonic() < deadline:
        time.sleep(0.2)
    assert len(team_processes(prefix)) >= expected
    time.sleep(1.0)
    run.send_signal(signal.SIGINT)
    run.communicate(timeout=60)
    time.sleep(0.5)
    assert team_processes(prefix) == []


def test_a_killed_sim_takes_its_children_along():
    prefix = f"t{os.getpid()}c"
    run = sim("--robots", "2", "--opponents", "0", "--duration", "600", prefix=prefix)
    deadline = time.monotonic() + 120
    expected = len(agent_hosts(2, default_agents_per_process(2))) + 1
    while len(team_processes(prefix)) < expected and time.monotonic() < deadline:
        time.sleep(0.2)
    run.kill()  # SIGKILL: no clean-up code runs in the parent
    run.communicate(timeout=30)
    deadline = time.monotonic() + 15
    while team_processes(prefix) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert team_processes(prefix) == []


def test_planner_none_team_answers_nearly_every_frame():
    """The transport floor the benchmark measures: agents that only decode and answer keep up."""
    prefix = f"t{os.getpid()}d"
    run = sim("--robots", "3", "--opponents", "2", "--duration", "3", "--planner", "none", prefix=prefix)
    out, err = run.communicate(timeout=240)
    assert run.returncode == 0, err[-2000:]
    s = json.loads(out.splitlines()[-1])
    assert s["ok"] and s["frames"] >= 0.9 * 3 * 60
    assert s["frames_answered_by_all"] >= 0.9 and s["commands_per_frame"] >= 2.7
    held = [abs(start - end) < 0.01 for start, end in s["distance_to_target_m"].values()]
    assert len(held) == 3 and all(held), "every robot is held where it started"


def _agent_pid(prefix: str, robot: int, timeout_s: float = 120) -> int:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for pid in team_processes(prefix):
            try:
                argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if b"agent" in argv and argv[argv.index(b"--robot") + 1] == str(robot).encode():
                return pid
        time.sleep(0.2)
    raise AssertionError(f"agent {robot} did not start")


def test_sim_fails_when_an_agent_dies_or_falls_silent(router):
    """SIGKILL of one agent, SIGSTOP of another: both named, exit code 1, nothing left behind."""
    from tests.zenoh_fixtures import peer

    prefix = f"t{os.getpid()}e"
    with peer(router) as session:
        tokens = _agent_tokens(session, prefix)
        # a process per robot: one robot's is killed, another's frozen
        run = sim("--robots", "3", "--opponents", "0", "--duration", "6", "--rate", "30", "--connect", router,
                  "--agents-per-process", "1", prefix=prefix)  # fmt: skip
        killed, frozen = _agent_pid(prefix, 1), _agent_pid(prefix, 2)
        assert _wait_for(tokens, lambda live: live == {0, 1, 2}) == {0, 1, 2}  # the world model starts now
    time.sleep(1.0)
    os.kill(killed, signal.SIGKILL)
    os.kill(frozen, signal.SIGSTOP)
    try:
        out, err = run.communicate(timeout=120)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.kill(frozen, signal.SIGCONT)
    assert run.returncode == 1, err[-2000:]
    s = json.loads(out.splitlines()[-1])
    assert not s["ok"] and any(d.startswith("agent 1:") for d in s["died"]) and s["silent"] == [1, 2]
    time.sleep(0.5)
    assert team_processes(prefix) == []


def test_bench_team_prints_a_row_per_case_secured_too():
    command = [sys.executable, "-m", "team_planner", "bench", "team", "--seconds", "2", "--cases", "2@30",
               "--planner", "none", "--security", "on", "--json"]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True, timeout=240, check=False)
    assert result.returncode == 0, result.stderr[-2000:]
    rows = json.loads(result.stdout.splitlines()[-1])["rows"]
    assert [row["secure"] for row in rows] == [True]
    for row in rows:
        assert (row["agents"], row["rate_hz"]) == (2, 30.0) and row["frames"] >= 50 and row["ok"]
        assert 0 < row["p50"] <= row["p99"] <= row["max"] and row["commands_per_frame"] >= 1.8
        assert row["steal_percent"] is None or 0 <= row["steal_percent"] <= 100


def test_a_busy_machine_gets_a_hint_not_a_failure():
    from team_planner.team.watch import short_of_cpu

    busy = {"died": [], "silent": [], "robots": 6, "rate_hz": 60.0, "recent_commands_per_frame": 2.7}
    assert "45% of the last 10 s" in short_of_cpu(busy) and "6 agents at 60 Hz" in short_of_cpu(busy)
    assert short_of_cpu({**busy, "recent_commands_per_frame": 5.9}) is None  # a slow start (a cold cache) is none
    assert short_of_cpu({**busy, "silent": [2]}) is None  # a failure says so itself


def test_the_verdict_fails_on_our_fouls_and_says_which():
    from team_planner.planning.protocol import Event, encode
    from team_planner.team.watch import Watch, drain, summary_line

    events = [
        Event("contact_robot_robot", 9, 0.15, (101, 2), "Y1 ran into B2 at 1.10 m/s (B2: 0.00 m/s)"),  # theirs
        Event("contact_robot_ball", 10, 0.16, (2,), "B2 touched the ball"),  # no foul
        Event("contact_robot_robot", 80, 1.33, (3, 104), "B3 ran into Y4 at 0.90 m/s (Y4: 0.10 m/s)"),
        Event("defense_area", 90, 1.50, (1,), "B1 entered our defense area at (-4.110, 1.200) m"),
    ]
    watch = Watch(6)
    drain(watch, {"world": Inbox([]), "commands": Inbox([]), "events": Inbox([encode(e) for e in events])})
    assert watch.fouls == 2 and watch.contacts["contact_robot_robot"] == 2
    s = {"robots": 6, "agents_per_process": 1, "frames": 600, "wall_time_s": 10.0, "startup_s": {}, "ok": False,
         "frames_answered_by_all": 1.0, "commands_per_frame": 6.0, "latency_ms": {"p50": 4, "p99": 6, "max": 9},
         "contacts": watch.contacts, "died": [], "silent": [], "exit_codes": {"world model": 0},
         "fouls": watch.fouls, "foul_events": watch.foul_log}  # fmt: skip
    line = summary_line(s)
    assert line.endswith(
        "FAILED: 2 fouls by our robots (a contact one ran into, a field line or defense area): t=1.33 s: B3 ran into "
        "Y4 at 0.90 m/s (Y4: 0.10 m/s); t=1.50 s: B1 entered our defense area at (-4.110, 1.200) m"
    ), line
    assert summary_line({**s, "ok": True, "fouls": 0, "foul_events": []}).endswith("; ok")


def test_the_progress_line_says_world_time_the_ball_and_which_roles_changed():
    from team_planner.planning.protocol import encode
    from team_planner.team.watch import Watch, drain, progress_line
    from tests.test_protocol import COMMAND
    from tests.test_protocol import world as world_state

    first = world_state(frame=4, capture_time_s=1798105100.0)  # a field's vision stamps the epoch
    world = world_state(frame=5, capture_time_s=1798105112.25)
    commands = [replace(COMMAND, robot_id=2, frame=f, role=role) for f, role in ((4, "supporter"), (5, "attacker"))]
    watch = Watch(2, team="yellow")
    inboxes = {"world": Inbox([encode(first)]), "commands": Inbox([]), "events": Inbox([])}
    drain(watch, inboxes)
    inboxes = {"world": Inbox([encode(world)]), "commands": Inbox([encode(c) for c in commands]), "events": Inbox([])}
    drain(watch, inboxes)
    line = progress_line(watch, [5], 1.0)
    b = world.ball
    assert line.startswith(f"t= 12.2 s  ball ({b.x_m:+5.2f}, {b.y_m:+5.2f}) m "), line  # field time, not the epoch
    assert "roles: Y2 attacker  |" in line and line.endswith("contacts 0, fouls 0")
    assert "roles: as before" in progress_line(watch, [5], 1.0)  # each change is told once


class Inbox:
    """What :func:`team_planner.team.watch.drain` reads: ``drain()`` -> ``(arrival_s, payload)`` pairs, once."""

    def __init__(self, payloads):
        self.payloads = list(payloads)

    def drain(self):
        taken, self.payloads = self.payloads, []
        return [(1.0, p) for p in taken]


def _agent_processes(prefix: str, count: int, timeout_s: float = 120) -> dict[int, tuple[int, ...]]:
    """Pid -> the robots it hosts, of ``prefix``'s agent processes, once ``count`` of them run."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        hosts = {}
        for pid in team_processes(prefix):
            try:
                argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if b"agent" in argv:
                hosts[pid] = tuple(int(argv[i + 1]) for i, a in enumerate(argv) if a == b"--robot")
        if len(hosts) >= count:
            return hosts
        time.sleep(0.2)
    raise AssertionError(f"{count} agent processes did not start")


def _agent_tokens(session, prefix: str):
    """A liveliness subscriber on the team's agent tokens, and a function: robot ids whose token is live now."""
    import zenoh

    from team_planner.planning.protocol import Keys

    keys = Keys(prefix)
    subscriber = session.liveliness().declare_subscriber(keys.alive_all, history=True)
    live: set[int] = set()

    def poll() -> set[int]:
        while (sample := subscriber.try_recv()) is not None:
            kind, _, name = str(sample.key_expr).removeprefix(f"{keys.root}/alive/").partition("/")
            if kind == "agent":
                (live.add if sample.kind == zenoh.SampleKind.PUT else live.discard)(int(name))
        return set(live)

    return poll


def _wait_for(poll, condition, timeout_s: float = 120):
    deadline = time.monotonic() + timeout_s
    while not condition(got := poll()) and time.monotonic() < deadline:
        time.sleep(0.1)
    return got


def test_agents_sharing_processes_answer_for_every_robot(router):
    """6 robots in 2 agent processes: a token per robot, every robot answered, no contacts."""
    from tests.zenoh_fixtures import peer

    prefix = f"t{os.getpid()}f"
    args = ("--robots", "6", "--agents-per-process", "3", "--opponents", "3", "--duration", "6", "--rate", "30")
    with peer(router) as session:
        tokens = _agent_tokens(session, prefix)
        run = sim(*args, "--seed", "2", "--connect", router, prefix=prefix)
        hosts = _agent_processes(prefix, 2)
        assert sorted(hosts.values()) == [(0, 1, 2), (3, 4, 5)], "one process per three robots, in order"
        assert _wait_for(tokens, lambda live: live == set(range(6))) == set(range(6)), "one token per robot"
        out, err = run.communicate(timeout=240)
    assert run.returncode == 0, err[-2000:]
    s = json.loads(out.splitlines()[-1])
    assert s["ok"] and s["died"] == [] and s["agents_per_process"] == 3
    assert set(s["exit_codes"]) == {"agents 0-2", "agents 3-5", "world model"} and set(s["exit_codes"].values()) == {0}
    assert s["frames_answered_by_all"] >= 0.8 and s["commands_per_frame"] >= 0.8 * 6
    assert s["contacts"]["contact_robot_robot"] == 0 and s["contacts"]["defense_area"] == 0
    assert len(s["distance_to_target_m"]) == 6, "every robot was commanded"
    assert 0 < s["startup_s"]["team_ready_s"] < s["startup_s"]["first_command_s"]
    time.sleep(0.5)
    assert team_processes(prefix) == [], "no orphan process"


def test_a_killed_multi_agent_process_is_its_robots_dying(router):
    """SIGKILL of the process hosting robots 3-5: their tokens vanish, sim names each of them; 0-2 go on."""
    from tests.zenoh_fixtures import peer

    prefix = f"t{os.getpid()}g"
    args = ("--robots", "6", "--agents-per-process", "3", "--opponents", "0", "--duration", "6", "--rate", "30")
    with peer(router) as session:
        tokens = _agent_tokens(session, prefix)
        run = sim(*args, "--connect", router, prefix=prefix)
        victim = next(pid for pid, robots in _agent_processes(prefix, 2).items() if robots == (3, 4, 5))
        assert _wait_for(tokens, lambda live: live == set(range(6))) == set(range(6))
        time.sleep(1.0)
        os.kill(victim, signal.SIGKILL)
        assert _wait_for(tokens, lambda live: live == {0, 1, 2}, 15) == {0, 1, 2}, "its robots' tokens vanish"
        out, err = run.communicate(timeout=120)
    assert run.returncode == 1, err[-2000:]
    s = json.loads(out.splitlines()[-1])
    assert not s["ok"] and s["silent"] == [3, 4, 5]
    assert sorted(d.split(":")[0] for d in s["died"]) == ["agent 3", "agent 4", "agent 5"], s["died"]
    assert all("exit -9" in d for d in s["died"]), "the process's exit, not only its vanished tokens"
    time.sleep(0.5)
    assert team_processes(prefix) == []


def test_one_agent_process_answers_each_frame_for_every_robot_it_hosts(processes):
    """``agent --robot 0 --robot 1``: one decode per frame, a command and a token per robot, figures per robot."""
    import zenoh

    from team_planner.planning.protocol import Keys, decode_command
    from tests.zenoh_fixtures import collect, peer

    keys = Keys()
    with peer(processes.endpoint) as session:
        tokens = _agent_tokens(session, "rc")
        commands = session.declare_subscriber(keys.commands, zenoh.handlers.FifoChannel(4096))
        agent = processes.start("agent", "--robot", "0", "--robot", "1", "--planner", "none", "--duration", "120",
                                "--json")  # fmt: skip
        assert _wait_for(tokens, lambda live: live == {0, 1}) == {0, 1}, "a token per robot"
        world = processes.start("world-model", "--rate", "60", "--duration", "3", "--robots", "2", "--opponents", "0")
        world.communicate(timeout=120)
        time.sleep(0.3)  # the last answers are on their way
        answers = [decode_command(s.payload.to_bytes()) for s in collect(commands, 4096, 0.5)]
        agent.send_signal(signal.SIGTERM)
        out, err = agent.communicate(timeout=60)
    assert agent.returncode == 0, err
    by_frame: dict[int, set[int]] = {}
    for c in answers:
        if c.frame > 0 and c.status != "STALE":
            by_frame.setdefault(c.frame, set()).add(c.robot_id)
    assert len(by_frame) >= 100 and sum(r == {0, 1} for r in by_frame.values()) >= 0.9 * len(by_frame)
    s = json.loads(out.splitlines()[-1])
    assert set(s["robots"]) == {"0", "1"} and s["frames"] >= 100
    assert all(r["commands"] == s["frames"] for r in s["robots"].values()), "each robot answers each decoded frame"
    assert s["robots"]["0"]["compute_ms_p50"] <= s["robots"]["1"]["compute_ms_p50"], "robot 1 waits for robot 0"
    assert [line.split(":")[0] for line in out.splitlines()[:2]] == ["agent 0", "agent 1"]


def test_an_agent_process_refuses_a_robot_twice():
    command = [
        sys.executable,
        "-m",
        "team_planner",
        "agent",
        "--robot",
        "1",
        "--robot",
        "1",
        "--connect",
        "tcp/127.0.0.1:9",
    ]
    result = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 2 and "each --robot once" in result.stderr


def test_files_in_the_working_directory_shadow_none_of_the_packages(tmp_path):
    """Children start with ``python -P``: a ``team.py`` or ``agents.py`` where the user stands is
    not imported in place of the project's packages (one was, and every agent died at once)."""
    for name in ("team", "agents", "transport", "benchmarks"):
        (tmp_path / f"{name}.py").write_text("raise ImportError('the stray file was imported')\n")
    prefix = f"t{os.getpid()}p"
    command = [sys.executable, "-P", "-m", "team_planner", "sim", "--quiet", "--json", "--prefix", prefix,
               "--robots", "1", "--opponents", "0", "--duration", "1"]  # fmt: skip
    run = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=240, check=False)
    assert run.returncode == 0, run.stderr[-2000:]
    assert json.loads(run.stdout.splitlines()[-1])["died"] == []


def test_team_through_the_ssl_protocols_reaches_its_formation_without_contacts():
    """sim --via ssl: simulator -> SSL-Vision -> vision world model and tracker -> agents -> bridge ->
    RobotControl -> simulator, all on loopback; the team gets where it gets over the native world.
    In STOP: in RUNNING the ball skills send our robots to the ball the play scenario's kickers
    ram their way to, and whether they meet there depends on the loopback's timing (3 runs in 5
    had a kicker run into one of ours); the SSL path is what this test is about."""
    prefix = f"t{os.getpid()}v"
    run = sim("--via", "ssl", "--robots", "4", "--opponents", "3", "--duration", "6", "--rate", "30", "--seed", "2",
              "--agents-per-process", "4", "--game-state", "STOP", prefix=prefix)  # fmt: skip
    out, err = run.communicate(timeout=240)
    assert run.returncode == 0, err[-2000:]
    s = json.loads(out.splitlines()[-1])
    assert s["ok"] and set(s["exit_codes"]) >= {"world model", "vision world model", "bridge"}
    assert s["frames"] >= 0.9 * 6 * 30 and s["frames_answered_by_all"] >= 0.8
    contacts = s["contacts"]
    assert contacts["contact_robot_robot"] == 0 and contacts["left_field"] == 0 and contacts["defense_area"] == 0
    gaps = s["distance_to_target_m"]
    assert len(gaps) == 4 and sum(end for _, end in gaps.values()) < 0.5 * sum(start for start, _ in gaps.values())
    time.sleep(0.5)
    assert team_processes(prefix) == [], "no orphan process"


def test_sim_attaches_to_an_external_simulator_over_ssl_vision_and_the_bridge(processes):
    """sim --source ssl-vision --bridge sim-protocol: no built-in simulator in the team; here the
    'external' simulator is world-model --emit, on loopback. In STOP the targets hold still (the
    formation 0.5 m off a ball nobody kicks): in RUNNING the skills chase a rolling ball and the
    gap at the end says where the ball went, not whether the commands arrived."""
    from team_planner import transport
    from team_planner.world_model.vision_source import parse_address  # noqa: F401 (the address form the options take)

    prefix = f"t{os.getpid()}x"
    vision, control = transport.free_udp_port(), transport.free_udp_port()
    external = processes.start("world-model", "--robots", "3", "--opponents", "0", "--duration", "30", "--prefix",
                               f"{prefix}ext", "--emit", "ssl-vision", f"127.0.0.1:{vision}",
                               "--control-address", f"127.0.0.1:{control}")  # fmt: skip
    run = sim("--source", "ssl-vision", "--vision-address", f"127.0.0.1:{vision}", "--bridge", "sim-protocol",
              "--bridge-address", f"127.0.0.1:{control}", "--robots", "3", "--agents-per-process", "3",
              "--duration", "8", "--game-state", "STOP", prefix=prefix)  # fmt: skip
    out, err = run.communicate(timeout=240)
    assert run.returncode == 0, err[-2000:]
    s = json.loads(out.splitlines()[-1])
    assert s["ok"] and "world model" not in s["exit_codes"] and {"vision world model", "bridge"} <= set(s["exit_codes"])
    assert s["frames"] > 100 and s["frames_answered_by_all"] >= 0.8
    gaps = s["distance_to_target_m"]
    assert len(gaps) == 3 and sum(end for _, end in gaps.values()) < 0.5 * sum(start for start, _ in gaps.values())
    assert external.poll() is None


def test_the_default_layout_is_a_process_per_robot_where_half_the_cores_cover_the_team():
    assert default_agents_per_process(11, cores=2) == 11  # one process on CI's 2 cores
    assert default_agents_per_process(11, cores=4) == 6  # two
    assert default_agents_per_process(11, cores=8) == 3  # four: 3, 3, 3, 2
    assert default_agents_per_process(11, cores=22) == 1 == default_agents_per_process(6, cores=64)
    assert default_agents_per_process(3, cores=1) == 3 == default_agents_per_process(3, cores=0.5)
    assert 1 <= available_cores() <= os.cpu_count()


def test_ctrl_c_ends_sim_with_its_summary_and_exit_0():
    """Issue 16: Ctrl-C reported FAILED and exit 1 (every child, given the terminal's SIGINT too,
    was counted as dead, and a SIGTERM during its shutdown killed the world model with -15)."""
    command = [sys.executable, "-m", "team_planner", "sim", "--robots", "2", "--opponents", "1", "--duration", "60",
               "--json"]  # fmt: skip
    sim = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        first = [sim.stdout.readline().strip() for _ in range(2)]
        per_process = default_agents_per_process(2)
        assert first[0].startswith("router: tcp/127.0.0.1:"), first
        assert first[1].startswith(f"layout: 2 agents in {-(-2 // per_process)} process"), first  # by the cores
        assert "the default for" in first[1] and "--agents-per-process K to choose" in first[1], first
        progress = 0
        while progress < 2 and (line := sim.stdout.readline()):
            progress += "frames/s" in line
        assert progress == 2, "the team runs"
        os.killpg(sim.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole foreground group
        out, err = sim.communicate(timeout=60)
    finally:
        sim.kill()
    summary = json.loads(out.splitlines()[-1])
    assert sim.returncode == 0, err[-2000:]
    assert "sim: stopped (Ctrl-C)" in out and summary["interrupted"] and summary["ok"] and summary["frames"] > 30
    assert set(summary["exit_codes"].values()) == {0}, summary["exit_codes"]


def test_bench_fouls_counts_what_the_verdict_holds_against_the_team_and_is_the_same_every_run():
    """Seed 1 of play fouled 3 times in its first 4.5 s (defense-area touches, a team-mate contact)
    before every command had to be one the robot can stop from; the team plays on meanwhile."""
    command = [sys.executable, "-m", "team_planner", "bench", "fouls", "--seeds", "1", "--seed", "1",
               "--seconds", "4.5", "--jobs", "1", "--json"]  # fmt: skip
    runs = [subprocess.run(command, capture_output=True, text=True, timeout=240, check=False) for _ in range(2)]
    assert runs[0].returncode == 0, runs[0].stderr[-2000:]
    report = json.loads(runs[0].stdout.splitlines()[-1])
    (row,) = report["rows"]
    assert report["total"] == row["fouls"] == sum(row["by_kind"].values()) == 0, row["first"]
    assert row["speed_mps"] > 0.5 and 0 < row["target_m"] < 2.0 and 0 < row["ball_m"] < 3.0, row
    assert report["achieved"] == {k: row[k] for k in METRICS}
    assert "total: 0 fouls" in runs[0].stdout and runs[1].stdout == runs[0].stdout  # lockstep

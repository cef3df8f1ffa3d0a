"""The team-planner command as a user runs it: real processes, real files."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tests.test_scenario import base


def cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "team_planner", *args], capture_output=True, text=True, timeout=timeout, check=False
    )


def refused(capsys, *args: str) -> tuple[int, str, str]:
    """``team-planner ARGS`` refused by its parser, in this process (a subprocess costs ~1.7 s of
    imports each): ``(exit code, stdout, stderr)``; the one subprocess case below shows it is the same."""
    from team_planner.cli import main

    with pytest.raises(SystemExit) as exit_:
        main(list(args))
    out, err = capsys.readouterr()
    return exit_.value.code, out, err


@pytest.fixture
def scenario_file(tmp_path: Path) -> Path:
    path = tmp_path / "one.json"
    path.write_text(json.dumps(base(name="one")))
    return path


def test_plan_prints_metrics_and_json_last_line(scenario_file):
    human = cli("plan", str(scenario_file))
    assert human.returncode == 0, human.stderr
    assert "one: reached its goal in" in human.stdout and "us/step" in human.stdout
    result = cli("plan", str(scenario_file), "--json")
    report = json.loads(result.stdout.strip().splitlines()[-1])
    expected = {
        "name",
        "reached",
        "time_to_goal_s",
        "path_length_m",
        "min_clearance_m",
        "max_yaw_rate_radps",
        "heading_jump_start_deg",
        "compute_us_per_step",
        "steps",
        "inflated_violations",
        "final_distance_m",
    }
    assert expected <= set(report)
    assert report["reached"] and report["compute_us_per_step"] > 0
    assert report["mode"] == "robust"  # the default; the paper's method is one flag away


def test_plan_runs_the_paper_mode_on_request(scenario_file):
    result = cli("plan", str(scenario_file), "--json", "--mode", "paper")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["mode"] == "paper" and report["reached"]


def test_plan_writes_the_path_csv(scenario_file, tmp_path):
    out = tmp_path / "path.csv"
    result = cli("plan", str(scenario_file), "--json", "--out", str(out), "--mode", "paper")  # regulated: speed V
    report = json.loads(result.stdout.splitlines()[-1])
    lines = out.read_text().splitlines()
    assert lines[0] == "t,x,y,theta,u,v"
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    assert table.shape == (report["steps"] + 1, 6)
    np.testing.assert_allclose(table[:, 0], np.arange(len(table)) / 128, atol=1e-9)
    np.testing.assert_allclose(table[0, 1:4], [-2.0, 0.1, 0.0])
    np.testing.assert_allclose(np.hypot(table[:, 4], table[:, 5]), 2.0, rtol=1e-9)
    np.testing.assert_allclose(np.diff(table[:, 1]), table[:-1, 4] / 128, atol=1e-9)  # x_{n+1} = x_n + h u


def test_jsonl_keeps_going_past_a_bad_line(tmp_path):
    lines = [
        json.dumps(base(name="first")),
        "{not json",
        json.dumps(base(name="bad", obstacles=[{"center": [0, 0], "semi_axes": [0.1, 0.5]}])),
        "",
        json.dumps(base(name="last", start={"x": -1.0, "y": -1.0, "theta": 1.0})),
        json.dumps(base(name="first")),
    ]
    source = tmp_path / "batch.jsonl"
    source.write_text("\n".join(lines) + "\n")
    out = tmp_path / "paths"
    result = cli("plan", str(source), "--json", "--out", str(out))
    assert result.returncode == 1
    rows = [json.loads(line) for line in result.stdout.splitlines()]
    assert [r.get("name", r.get("line")) for r in rows] == ["first", 2, 3, "last", 6]
    assert "not valid JSON" in rows[1]["error"] and "a >= b" in rows[2]["error"] and "duplicate" in rows[4]["error"]
    assert "batch.jsonl:2:" in result.stderr
    assert sorted(p.name for p in out.iterdir()) == ["first.csv", "last.csv"]


def test_missing_file_and_invalid_json_fail_cleanly(tmp_path):
    missing = cli("plan", str(tmp_path / "nope.json"))
    assert missing.returncode == 2 and "cannot read" in missing.stderr and "Traceback" not in missing.stderr
    broken = tmp_path / "broken.json"
    broken.write_text('{"name": "x", "start": {"x": NaN}}')
    result = cli("plan", str(broken))
    assert result.returncode == 2 and "NaN" in result.stderr and "Traceback" not in result.stderr


def test_bench_agent_times_every_part_of_a_frame():
    result = cli("bench", "agent", "--seconds", "0.2", "--robots", "2", "--opponents", "1", "--json")
    assert result.returncode == 0, result.stderr
    rows = {r["part"]: r for r in json.loads(result.stdout.splitlines()[-1])["rows"]}
    assert list(rows) == ["decode", "assignment", "scene (safety model)", "on_world (assign, scene, plan)", "encode",
                          "frame (decode, on_world, encode)", "CPU of the frame", "on_world, planner none",
                          "CPU of the frame, one period apart", "team in one process",
                          "team in one process, period apart"]  # fmt: skip
    assert all(0 < r["p50"] <= r["p99"] <= r["max"] for r in rows.values())
    assert rows["on_world, planner none"]["p50"] < rows["on_world (assign, scene, plan)"]["p50"], "planning costs"
    assert rows["frame (decode, on_world, encode)"]["p50"] >= rows["on_world (assign, scene, plan)"]["p50"]


def test_bench_planner_prints_every_row():
    result = cli("bench", "planner", "--calls", "20", "--json")
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout.splitlines()[-1])["rows"]
    cases = [r["case"] for r in rows]
    assert cases[:4] == [f"1 robot, M = {m}" for m in (1, 8, 32, 128)]
    assert cases[4:6] == ["11 robots, M = 32"] * 2
    assert cases[6:10] == [f"1 robot, M = {m}" for m in (1, 8, 32, 128)] and cases[10] == "11 robots, M = 32"
    assert [r["call"] for r in rows[6:12]] == ["robust step"] * 4 + ["robust step (one call)", "team assignment"]
    assert rows[12]["case"] == "1 robot, M = 32" and rows[12]["call"].startswith("step + grid search")
    assert all(r["median_us_per_call"] > 0 for r in rows)
    # every compiled planner row carries its numpy reference's time beside it (the assignment's
    # reference is tests/coordination_reference.py, checked value for value in test_coordination)
    assert all(r["numpy_us_per_call"] > 0 for i, r in enumerate(rows) if i not in (5, 11))
    assert "cores" in result.stdout.splitlines()[0]


def test_bench_vision_prints_a_row_per_team_size():
    result = cli("bench", "vision", "--seconds", "0.5", "--json")
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout.splitlines()[-1])["rows"]
    assert [r["robots"] for r in rows] == [6, 11]
    assert all(r["packets"] == 4 * 30 and r["decode_us_p50"] > 0 for r in rows)
    assert all(0 < r["frame_ms_p50"] <= r["frame_ms_p99"] for r in rows)


def test_plan_moves_the_obstacles_that_have_a_velocity(tmp_path):
    """A crosser timed to meet the robot, planned by both modes from the file; a NaN velocity is refused."""
    from tests.test_moving import crossing

    path = tmp_path / "crossing.json"
    path.write_text(json.dumps({**crossing(2.0), "name": "crossing"}))
    for mode in ("robust", "paper"):
        result = cli("plan", str(path), "--json", "--mode", mode)
        assert result.returncode == 0, result.stderr
        report = json.loads(result.stdout.strip().splitlines()[-1])
        assert {"contacts", "contacts_at_fault", "contacts_with_faster"} <= set(report)
        if mode == "robust":
            assert report["reached"] and report["contacts"] == 0
    human = cli("plan", str(path))
    assert "contacts" in human.stdout and "driving into the obstacle" in human.stdout
    bad = json.loads(path.read_text())
    bad["obstacles"][0]["velocity"] = [1.0]
    path.write_text(json.dumps(bad))
    refused = cli("plan", str(path))
    assert refused.returncode == 2 and "obstacles[0].velocity must be a pair" in refused.stderr
    path.write_text(json.dumps(bad).replace("[1.0]", "[NaN, 0.0]"))  # strict JSON has no NaN: refused too
    refused = cli("plan", str(path))
    assert refused.returncode == 2 and "NaN" in refused.stderr


@pytest.mark.parametrize(
    ("flag", "value", "words"),
    [
        ("--rate", "nan", "finite number at least 1 and at most 240"),
        ("--rate", "0.5", "at least 1"),
        ("--rate", "1000", "at most 240"),
        ("--robots", "100", "integer at least 1 and at most 11"),
        ("--robots", "0", "at least 1"),
        ("--robots", "2.5", "must be an integer"),
        ("--opponents", "-1", "at least 0"),
        ("--duration", "-1", "above 0"),
        ("--duration", "inf", "finite number above 0"),
        ("--speed", "0", "above 0"),
        ("--agents-per-process", "0", "at least 1"),
    ],
)
def test_sim_refuses_a_bad_number_in_one_line_before_starting_anything(flag, value, words, capsys):
    """Each bad number: exit code 2, one line naming the option, the allowed range and the value
    (no traceback, no usage screen), and nothing on stdout: no team was started (issue 15: `sim
    --robots 100` started 100 agents before failing, `sim --duration -1` never ended)."""
    code, out, err = refused(capsys, "sim", flag, value)
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and flag in lines[0] and words in lines[0] and repr(value) in lines[0], lines
    assert out == ""


def test_the_real_command_refuses_as_its_parser_does():
    result = cli("sim", "--robots", "100", timeout=30)
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr.strip().splitlines() == [
        "team-planner sim: error: argument --robots: must be an integer at least 1 and at most 11, got '100' "
        "(see team-planner sim --help)"
    ]


DEEP = b"[" * 100_000 + b"]" * 100_000


@pytest.mark.parametrize(
    ("content", "words"),
    [
        (b'{"name": "\xff"}', "not UTF-8 text: byte 10 is 0xff"),
        (DEEP, "nests its JSON too deeply"),
        (b" " * (2**20 + 1) + b"{}", "over the 1048576 a scenario may have"),
        (b'{"name": "x", "start": {"x": NaN}}', "NaN is not a number JSON allows"),
    ],
    ids=["not-utf8", "deep", "oversized", "nan"],
)
def test_plan_refuses_a_bad_scenario_file_in_one_line(tmp_path, content, words, capsys):
    from team_planner.cli import main

    source = tmp_path / "bad.json"
    source.write_bytes(content)
    code = main(["plan", str(source)])  # in this process: ~1.5 s of imports saved per case
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and words in lines[0], lines


def test_jsonl_reports_each_unreadable_line_by_number_and_runs_the_rest(tmp_path):
    good = [json.dumps(base(name=n)).encode() for n in ("one", "two", "three")]
    source = tmp_path / "batch.jsonl"
    source.write_bytes(
        b"\n".join([good[0], b'{"name": "\xfe"}', DEEP, good[1], b'{"name": "' + b"x" * 2**20 + b'"}', good[2]]) + b"\n"
    )
    result = cli("plan", str(source), "--json")
    rows = [json.loads(line) for line in result.stdout.splitlines()]
    assert result.returncode == 1
    assert [r.get("name", r.get("line")) for r in rows] == ["one", 2, 3, "two", 5, "three"]
    assert "not UTF-8" in rows[1]["error"] and "too deeply" in rows[2]["error"] and "bytes" in rows[4]["error"]
    assert "Traceback" not in result.stderr and "batch.jsonl:3:" in result.stderr


@pytest.mark.parametrize(
    ("options", "words"),
    [
        (["--connect", "bogus"], "--connect bogus: Endpoints must be of the form"),
        (["--listen", "tcp/127.0.0.1:99999"], "invalid port value"),
        (["--zenoh-config", "/nonexistent/team.json5"], "--zenoh-config /nonexistent/team.json5: No such file"),
        (["--zenoh-config", "BROKEN"], "expected array, boolean"),
        (["--mode", "client", "--connect", "tcp/127.0.0.1:1"], "no Zenoh session (client, connecting to tcp/127"),
    ],
    ids=["endpoint", "port", "missing-config", "broken-config", "dead-router"],
)
def test_a_bad_endpoint_or_zenoh_config_is_one_line_and_exit_2(tmp_path, options, words):
    broken = tmp_path / "broken.json5"
    broken.write_text("{ bad json5")
    options = [str(broken) if o == "BROKEN" else o for o in options]
    result = cli("echo", "world", "--timeout", "1", *options, timeout=60)
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1 and words in lines[0], result.stderr
    assert "Traceback" not in result.stderr and ".rs:" not in lines[0]


def test_sim_against_a_router_that_is_not_there_says_so_in_one_line():
    """Issue 15: it waited a minute for its agents, then failed with a traceback."""
    from team_planner.transport import free_loopback_endpoint

    result = cli("sim", "--connect", free_loopback_endpoint(), "--robots", "2", "--opponents", "0", timeout=60)
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1 and "nothing answers at tcp/127.0.0.1:" in lines[0], lines


@pytest.mark.parametrize(
    "argv",
    [
        ["agent", "--robot", "0", "--duration", "4"],
        ["world-model", "--duration", "4"],
        ["echo", "world", "--timeout", "4"],
    ],
    ids=lambda argv: argv[0],
)
def test_a_peer_whose_router_is_not_there_says_so_and_keeps_trying(argv):
    """Issue 15: a peer whose --connect reached nothing ran silently to its end."""
    from team_planner.transport import free_loopback_endpoint

    endpoint = free_loopback_endpoint()
    result = cli(*argv, "--connect", endpoint, timeout=60)
    warned = [line for line in result.stderr.splitlines() if line.startswith("warning: nothing answers at")]
    assert warned == [f"warning: nothing answers at {endpoint} within 3 s (is the router running there?); "
                      "still trying"], result.stderr  # fmt: skip


@pytest.mark.parametrize(
    "argv",
    [
        ["world-model", "--rate", "nan"],
        ["world-model", "--robots", "12"],
        ["world-model", "--duration", "-1"],
        ["world-model", "--speed", "0"],
        ["world-model", "--latency", "inf"],
        ["agent", "--robot", "1", "--stale-timeout", "-1"],
        ["agent", "--robot", "99"],
        ["bridge", "--to", "grsim", "127.0.0.1:1", "--period", "0"],
        ["echo", "world", "--timeout", "-5"],
        ["record", "--duration", "nan"],
    ],
    ids=lambda argv: " ".join(argv),
)
def test_every_process_refuses_a_bad_number_in_one_line(argv, capsys):
    code, _, err = refused(capsys, *argv)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and f"error: argument {argv[-2]}" in lines[0], err


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["sim", "--robot", "3"], "unrecognized arguments: --robot 3; did you mean --robots?"),
        (["plan", "--fram-rate", "3", "x.json"], "did you mean --frame-rate?"),
        (["simm"], "invalid choice: 'simm' (choose from 'plan', "),
        (["simm"], "; did you mean sim?"),
        (["bench", "tem"], "did you mean team?"),
        (["world-model", "--dur", "3"], "unrecognized arguments: --dur 3; did you mean --duration?"),
        (["sim", "--scenario", "kikoff"], "'random', 'challenge-1', 'challenge-2'); did you mean kickoff?"),
    ],
    ids=lambda v: " ".join(v) if isinstance(v, list) else None,
)
def test_a_mistyped_flag_or_command_is_refused_with_a_suggestion_never_taken_as_an_abbreviation(argv, words, capsys):
    """Issue 16: `sim --robot 3` was silently taken as `--robots 3`, and a typo got no suggestion."""
    code, _, err = refused(capsys, *argv)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and words in lines[0], err


def test_version_prints_the_installed_version():
    import importlib.metadata

    result = cli("--version", timeout=60)
    version = importlib.metadata.version("team-planner")
    assert result.returncode == 0 and result.stdout.strip() == f"team-planner {version}"


def on_a_terminal(*args: str, timeout_s: float = 120) -> str:
    """What ``team-planner ARGS`` writes to stderr when stderr is a terminal (a pseudo-terminal here)."""
    import fcntl
    import os
    import pty
    import struct
    import termios

    leader, follower = pty.openpty()
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a terminal has a width
    child = subprocess.Popen([sys.executable, "-m", "team_planner", *args], stdout=subprocess.DEVNULL,
                             stderr=follower, stdin=subprocess.DEVNULL)  # fmt: skip
    os.close(follower)
    seen = b""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            chunk = os.read(leader, 4096)
        except OSError:  # the child closed the terminal: it is done
            break
        if not chunk:
            break
        seen += chunk
    child.wait(timeout=timeout_s)
    os.close(leader)
    return seen.decode(errors="replace")


def test_long_work_shows_progress_with_the_time_left_on_a_terminal_and_none_off_it(tmp_path):
    """Issue 16: `bench batch` and a large `.jsonl` printed nothing until they ended."""
    batch = ["bench", "batch", "--count", "4", "--jobs", "1"]
    shown = on_a_terminal(*batch)
    assert "scenarios:" in shown and "<" in shown, shown  # tqdm: "scenarios:  50%|#####  | 2/4 [00:01<00:01, ...]"
    off = cli(*batch, timeout=120)
    assert off.returncode == 0 and "scenarios:" not in off.stderr and off.stderr.strip() == "", off.stderr
    assert "scenarios:" not in on_a_terminal(*batch, "--quiet")
    source = tmp_path / "many.jsonl"
    source.write_text("\n".join(json.dumps(base(name=f"s{i}")) for i in range(5)) + "\n")
    assert "scenarios:" in on_a_terminal("plan", str(source))
    assert "scenarios:" not in cli("plan", str(source), timeout=120).stderr


def test_every_option_with_a_default_shows_it_in_its_help():
    """Issue 16: defaults shown; 16 options' help said nothing of theirs."""
    import argparse

    from team_planner.cli import build_parser

    def parsers(parser, path):
        yield " ".join(path), parser
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    yield from parsers(sub, [*path, name])

    silent = []
    for command, parser in parsers(build_parser(), ["team-planner"]):
        formatter = parser._get_formatter()
        for action in parser._actions:
            if action.option_strings and action.default not in (None, False, argparse.SUPPRESS) and action.help:
                silent += [] if "default" in formatter._expand_help(action) else [(command, action.option_strings)]
    assert silent == []
    bridge = " ".join(build_parser()._subparsers._group_actions[0].choices["bridge"].format_help().split())
    assert "a command older than this: stop (default: 0.2)" in bridge


def test_warm_up_fills_the_kernel_cache_the_agents_load(capsys):
    """What CI and the README run once after the install: every kernel a scene runs, compiled
    or loaded; a second call loads them all from the cache (well under the ~65 s CPU of a compile)."""
    from team_planner.cli import main

    assert main(["warm-up"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("warm-up: the planner's kernels compiled or loaded in "), out
    cpu_s = float(out.split("(")[1].split(" s CPU")[0])
    assert 0.0 <= cpu_s < 30.0, out

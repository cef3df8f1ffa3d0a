"""``bench soak`` and what keeps a long run's memory bounded: the bounded samples, the watcher's window."""

from __future__ import annotations

import json
import subprocess
import sys
import tracemalloc

import numpy as np
import pytest

from team_planner.benchmarks import soak
from team_planner.planning.stats import Samples, percentiles
from team_planner.team.processes import agent_hosts, default_agents_per_process
from team_planner.team.watch import OPEN_FRAMES, Watch, progress_line


def test_samples_hold_every_value_while_they_fit_and_give_the_lists_percentiles(rng):
    values = rng.exponential(size=1000)
    samples = Samples(1024)
    for v in values:
        samples.append(v)
    assert samples.stride == 1 and samples.count == 1000
    np.testing.assert_array_equal(np.asarray(samples), values)
    assert percentiles(samples, ("p50", "p99", "max")) == percentiles(values, ("p50", "p99", "max"))


def test_full_samples_hold_an_even_stride_of_the_whole_run_and_the_exact_extremes():
    samples = Samples(64)
    for v in range(1000):
        samples.append(float(v))
    held = np.asarray(samples)
    assert samples.stride == 16 and len(held) <= 64
    np.testing.assert_array_equal(held, np.arange(0, 1000, 16))  # the start, the middle and the end alike
    assert (samples.count, samples.min, samples.max) == (1000, 0.0, 999.0)
    assert percentiles(samples, ("max",))["max"] == 999.0, "the max is exact, not the largest value held"


def test_samples_percentiles_of_a_long_run_stay_close_to_those_of_every_value(rng):
    values = rng.lognormal(1.5, 0.5, size=100_000)  # latencies, ms: a long right tail
    samples = Samples()
    for v in values:
        samples.append(v)
    held, exact = percentiles(samples, ("p50", "p99")), percentiles(values, ("p50", "p99"))
    assert len(np.asarray(samples)) <= 16384
    for name in held:
        assert abs(held[name] - exact[name]) < 0.03 * exact[name], (name, held, exact)


def test_samples_refuse_an_odd_limit():
    with pytest.raises(ValueError, match="even"):
        Samples(7)


def _feed(watch: Watch, frames: range, robots: int) -> None:
    """Frames published 1/60 s apart, each answered by the robots but robot 0 in every 7th frame,
    a few ms later; in every 50th frame robot 1 answers 20 ms late, after the next frame's answers."""
    late = []
    for f in frames:
        t = f / 60.0
        watch.published[f] = t
        for frame, robot, arrival in late:
            watch.answers.setdefault(frame, {})[robot] = arrival
        late = []
        for robot in range(robots):
            if f % 7 == 0 and robot == 0:
                continue
            if f % 50 == 0 and robot == 1:
                late.append((f, robot, t + 0.023))
                continue
            watch.answers.setdefault(f, {})[robot] = t + 0.003 + 0.001 * robot
        watch.settle()  # as drain does after each batch


def test_the_watchers_totals_are_those_of_every_frame_though_it_holds_only_the_newest():
    robots, count = 3, 3 * OPEN_FRAMES  # its last frame is no 50th: every late answer is in
    watch = Watch(robots)
    _feed(watch, range(1, count + 1), robots)
    assert len(watch.published) == OPEN_FRAMES and len(watch.answers) <= OPEN_FRAMES
    whole = watch.totals()
    every = [f for f in range(1, count + 1) if f % 7]  # frames every robot answered
    expected_ms = [1e3 * (0.023 if f % 50 == 0 else 0.003 + 0.001 * (robots - 1)) for f in every]
    assert (whole.frames, whole.answered_by_all) == (count, len(every))
    assert whole.commands == count * robots - count // 7
    assert percentiles(whole.latency_ms, ("p50", "p99", "max"), 6) == percentiles(expected_ms, ("p50", "p99", "max"), 6)
    assert watch.totals().frames == count, "totals leave the watcher as it was"


def test_the_watchers_memory_stops_growing_once_its_window_is_full():
    """The leak that was: every frame's answers kept for the summary (~12 MB per 300 s at 60 Hz)."""
    watch = Watch(6)
    tracemalloc.start()
    try:
        _feed(watch, range(1, 2 * OPEN_FRAMES), 6)
        full, _ = tracemalloc.get_traced_memory()
        _feed(watch, range(2 * OPEN_FRAMES, 12 * OPEN_FRAMES), 6)  # 20480 frames more: ~14 MB as before
        later, _ = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert later - full < 100_000, f"grew {later - full} bytes over {10 * OPEN_FRAMES} frames"


def test_soak_reads_sims_progress_lines_as_the_watcher_writes_them():
    watch = Watch(2)
    _feed(watch, range(1, 61), 2)
    line = progress_line(watch, list(range(1, 61)), 1.0)
    figures = soak.progress_figures(line)
    assert figures is not None and figures["frames_per_s"] == 60.0 and figures["contacts"] == 0
    assert 3.0 < figures["p50_ms"] < 25.0 and figures["commands_per_frame"] > 1.5
    assert soak.progress_figures("sim: 6 agents, 300 frames in 5.0 s, ...") is None


def test_soak_names_the_processes_sim_starts():
    def argv(*args):
        return b"\0".join(a.encode() for a in (sys.executable, "-P", "-m", "team_planner", *args)) + b"\0"

    assert soak.process_name(argv("agent", "--robot", "3", "--planner", "robust", "--connect", "tcp/x")) == "agent 3"
    assert soak.process_name(argv("agent", "--robot", "0", "--robot", "1", "--robot", "2")) == "agents 0-2"
    assert soak.process_name(argv("world-model", "--rate", "60", "--wait-agents", "6")) == "world model"
    assert soak.process_name(argv("world-model", "--source", "ssl-vision")) == "vision world model"
    assert soak.process_name(argv("record", "--out", "x.rrd")) == "recorder"
    assert soak.status_field("Name:\tpython\nVmRSS:\t  219308 kB\nPPid:\t12\n", "VmRSS") == 219308
    assert soak.status_field("Name:\tpython\n", "VmRSS") is None


def test_soak_growth_counts_from_the_warm_ups_end_and_fits_the_slope():
    t = np.arange(0.0, 601.0, 10.0)
    plateau = np.where(t < 60, 200e6 + 1e5 * t, 206e6)  # fills its caches in the first minute, then flat
    leak = 200e6 + 4e4 * t  # 40 kB/s: 144 MB/hour
    flat, leaking = soak.growth(t, plateau, 60.0), soak.growth(t, leak, 60.0)
    assert flat["growth_mb"] == 0.0 and flat["growth_mb_per_h"] == 0.0 and flat["start_mb"] == 200.0
    assert leaking["growth_mb"] == pytest.approx(21.6) and leaking["growth_mb_per_h"] == pytest.approx(144.0)
    assert soak.growth(t[:3], leak[:3], 60.0)["warm_up_end_s"] == 10.0, "a run shorter than its warm-up: its middle"


def test_bench_soak_runs_the_team_and_reports_bounded_memory_per_process():
    """A quarter of a minute of the real team (< 40 s in all): RSS of every process, frames answered, growth judged."""
    command = [sys.executable, "-m", "team_planner", "bench", "soak", "--minutes", "0.25", "--robots", "3",
               "--opponents", "2", "--sample-s", "2", "--warm-up-s", "8", "--json"]  # fmt: skip
    run = subprocess.run(command, capture_output=True, text=True, timeout=150, check=False)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    lines = run.stdout.splitlines()
    r = json.loads(lines[-1])
    agents = agent_hosts(3, default_agents_per_process(3))  # sim's default layout on this machine
    assert set(r["processes"]) == {"sim (watcher, router)", *agents, "world model"}
    for name, p in r["processes"].items():
        assert len(p["rss_mb"]) == soak.COLUMNS and min(p["rss_mb"]) > 20, (name, p)
        assert p["growth_mb"] <= r["max_growth_mb"], (name, p)
        assert any(line.startswith(name) for line in lines), f"a table row for {name}"
    assert r["frames"] >= 0.5 * 15 * 60 * soak.DEFAULT_SPEED, "faster than real time, though a busy host may lag"
    over_s = r["world_time_s"] - r["planned_world_time_s"]  # the stop takes a second or so of wall time
    assert over_s <= 1.5 * soak.DEFAULT_SPEED and r["wall_time_s"] < 25, "stopped on time"
    assert r["commands_per_frame_per_robot"] > 0.5 and r["frames_answered_by_all"] > 0.5
    assert r["latency_ms"]["p50"] > 0 and r["latency_ms"]["p99"] >= r["latency_ms"]["p50"]
    assert r["ok"] and r["grew"] == [] and "contact_robot_robot" in r["contacts"]
    assert any(line.startswith("ok: no process grew") for line in lines)

"""``bench protocol`` and ``bench zenoh`` as real processes: the plumbing works and the figures are sane.

The bounds are loose on purpose (a slow, busy 2-core machine must pass): they catch a broken
benchmark, not a slow one.
"""

from __future__ import annotations

import json
import subprocess
import sys


def run_bench(*args: str, timeout_s: float = 120) -> dict:
    done = subprocess.run(
        [sys.executable, "-m", "team_planner", "bench", *args, "--json"],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    lines = done.stdout.strip().splitlines()
    assert "cores" in lines[0], "the machine line comes first"
    return json.loads(lines[-1])


def test_protocol_bench_times_and_sizes_a_full_world_and_a_command():
    report = run_bench("protocol", "--calls", "50")
    rows = {(r["message"], r["call"]): r for r in report["rows"]}
    assert set(rows) == {(m, c) for m in ("world (11 + 11)", "command") for c in ("encode", "decode")}
    for row in rows.values():
        assert 0 < row["p50_us"] <= row["p99_us"] < 1e6
    world, command = rows["world (11 + 11)", "encode"], rows["command", "encode"]
    assert 1000 <= world["bytes"] <= 20000
    assert rows["world (11 + 11)", "decode"]["bytes"] == world["bytes"]
    assert 50 <= command["bytes"] < world["bytes"]


def test_zenoh_bench_receives_the_frames_of_a_world_model_child():
    report = run_bench("zenoh", "--seconds", "2", "--rates", "60")
    [row] = report["rows"]
    assert row["rate_hz"] == 60
    assert 0 < row["p50_ms"] < 100
    assert row["p50_ms"] <= row["p99_ms"] <= row["max_ms"]
    assert row["expected"] > 0 and row["received"] >= 0.8 * row["expected"]
    assert row["missing"] == row["expected"] - row["received"]
    assert row["received"] <= row["published"] <= 2 * 60 + 1  # the child ran its 2 s of world time and stopped
    assert 20 < row["achieved_hz"] < 200


def test_reply_bench_measures_each_variant_of_a_receive_and_reply_child():
    report = run_bench("reply", "--messages", "40", "--repeats", "1", timeout_s=240)
    rows = {r["variant"]: r for r in report["rows"]}
    assert list(rows) == ["zenoh defaults, callback", "one worker, callback", "one worker, ring (Latest)"]
    for row in rows.values():
        assert 1 < row["cpu_us_min"] <= row["cpu_us_per_message"] <= row["cpu_us_max"] < 1e5
        assert 0 < row["rtt_ms_p50"] <= row["rtt_ms_p99"] < 1000
    assert rows["one worker, ring (Latest)"]["threads"] < rows["zenoh defaults, callback"]["threads"], "fewer threads"

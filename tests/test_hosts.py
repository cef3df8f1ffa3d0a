"""The team over several hosts (``team_planner.benchmarks.hosts``): network namespaces on this machine joined
by veth links, every process a TLS client of the router with its own credentials; one host's
link cut and restored. Needs root (CI runs as root); no packet leaves the machine."""

from __future__ import annotations

import os
import subprocess

import pytest

from team_planner.benchmarks import hosts

WHY = hosts.available()
pytestmark = pytest.mark.skipif(WHY is not None, reason=f"no network namespaces here: {WHY}")


def namespaces() -> set[str]:
    listed = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True, check=True).stdout
    return {line.split()[0] for line in listed.splitlines() if line.strip()}


def test_the_hosts_are_deleted_even_when_the_run_fails():
    tag = f"tpf{os.getpid() % 100000}"
    with pytest.raises(RuntimeError, match="boom"), hosts.Hosts(tag) as built:
        assert {built.names[h] for h in ("field", *hosts.HOSTS)} <= namespaces()
        addresses = subprocess.run(["ip", "-n", built.names["team-a"], "-br", "addr"], capture_output=True,
                                   text=True, check=True).stdout  # fmt: skip
        assert f"{hosts.NET}.2/24" in addresses, addresses
        raise RuntimeError("boom")
    assert not {n for n in namespaces() if n.startswith(tag)}


def test_a_team_over_four_hosts_plays_loses_one_host_and_takes_it_back(tmp_path):
    """13 s of play: robots 3-5's host cut off 4 s in for 2.5 s. They stand within a second (the
    simulator brakes robots whose commands stop; their agents, seeing no frame, command STALE
    stops nobody hears) while robots 0-2 are answered as before; they are driven by their agents
    again once the link is back, nothing restarted; the recorder (a host of its own) has every frame."""
    tag = f"tph{os.getpid() % 100000}"
    r = hosts.run_hosts(13.0, 4.0, 2.5, str(tmp_path), tag)
    print(f"\n[hosts] {r}")
    assert not {n for n in namespaces() if n.startswith(tag)}, "the namespaces are gone"
    assert all(code == 0 for name, code in r["exit_codes"].items() if name != "router"), r["exit_codes"]
    assert r["latency_ms"]["team-a"]["n"] > 300 and r["latency_ms"]["team-b"]["n"] > 300
    assert r["latency_ms"]["team-a"]["p50"] < 20 and r["latency_ms"]["team-b"]["p50"] < 20
    assert r["stood_after_cut_s"] is not None and r["stood_after_cut_s"] < 1.0, r
    assert r["others_answered_during_cut"] >= 0.9, r
    assert r["cut_off_planned_during_cut"] == 0
    assert r["stale_stops"]["team-b"] > r["stale_stops"]["team-a"] + 10, r["stale_stops"]  # 2.5 s at 10 Hz
    assert all(v is not None and v < 5.0 for v in r["rejoined_after_s"].values()), r["rejoined_after_s"]
    assert r["recorded"]["complete"] and r["recorded"]["frames"] >= 0.95 * r["world_frames"], r["recorded"]

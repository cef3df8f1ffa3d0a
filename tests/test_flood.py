"""Floods of bad messages on the team's keys, over real Zenoh between real processes (loopback, bounded).

A bad message must never displace a good one, every one is counted, the log stays quiet, and a
flood of megabyte payloads must not fill a process's memory. Each test prints what it measured.
"""

from __future__ import annotations

import json
import os
import signal
import time

import numpy as np
import zenoh

from team_planner.planning.protocol import Keys, decode_world
from tests.zenoh_fixtures import collect, peer

KEYS = Keys()
RATE_HZ = 1000  # bad messages a second, on each flooded key


def flood(session, keys: list[str], count: int, rate_hz: float, rng, size=(0, 200)) -> int:
    """``count`` bad payloads on each of ``keys`` at ``rate_hz`` (paced, not bursts); returns the sent total."""
    start = time.monotonic()
    for i in range(count):
        for key in keys:
            session.put(key, rng.bytes(int(rng.integers(*size))))
        if (late := start + (i + 1) / rate_hz - time.monotonic()) > 0:
            time.sleep(late)
    return count * len(keys)


def first_frame(session, timeout_s: float = 60.0):
    frames = session.declare_subscriber(KEYS.world, zenoh.handlers.FifoChannel(16))
    got = collect(frames, 1, timeout_s)
    frames.undeclare()
    assert got, "no world frame"
    return decode_world(got[0].payload.to_bytes())


def summary_of(child, timeout_s: float = 60.0) -> tuple[dict, str]:
    out, err = child.communicate(timeout=timeout_s)
    assert child.returncode == 0, err
    return json.loads(out.splitlines()[-1]), err


def test_every_bad_message_of_a_flood_is_counted_and_none_displaces_a_good_command(processes, rng):
    agents = processes.start("agent", "--robot", "0", "--robot", "1", "--json")
    world = processes.start("world-model", "--robots", "2", "--opponents", "2", "--rate", "60", "--duration",
                            "12", "--wait-agents", "2", "--json", "--scenario", "kickoff")  # fmt: skip
    count = 3000  # 3 s at 1000 a second on each of three keys
    with peer(processes.endpoint) as session:
        first_frame(session)
        sent = flood(session, [KEYS.command(0), KEYS.command(1), KEYS.world], count, RATE_HZ, rng)
        flood_end_s = time.monotonic()
    world_summary, world_err = summary_of(world)
    os.kill(agents.pid, signal.SIGTERM)
    agent_summary, agent_err = summary_of(agents)
    frames, commands = world_summary["frames"], world_summary["commands"]
    per_frame = commands / (2 * frames)
    print(f"flood: {sent} bad messages sent; the world model rejected {world_summary['rejected']} commands, "
          f"the agents {agent_summary['rejected']} frames; {per_frame:.3f} good commands per frame per robot "
          f"over {frames} frames, {time.monotonic() - flood_end_s:.1f} s after the flood")  # fmt: skip
    assert world_summary["rejected"] == 2 * count, "every bad command counted, none lost in the ring"
    assert agent_summary["rejected"] == count, "every bad world frame counted"
    assert per_frame >= 0.9, "good commands reach the world model through the flood"
    for err in (world_err, agent_err):
        assert len([line for line in err.splitlines() if "rejected" in line]) <= 2 * 8, "rate-limited log"


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as status:
        return next(int(line.split()[1]) for line in status if line.startswith("VmRSS")) / 1024


def test_megabyte_payloads_leave_memory_bounded_and_the_team_driving(processes, rng):
    agent = processes.start("agent", "--robot", "0", "--json")
    world = processes.start("world-model", "--robots", "1", "--opponents", "1", "--rate", "60", "--duration",
                            "120", "--wait-agents", "1", "--json", "--scenario", "kickoff")  # fmt: skip
    # 2 x 20 MB/s of garbage on the command and the world keys: 10 s of it, 400 MB through each
    # process (the README's minute grew no more than its first 10 s; the suite's time is better spent elsewhere)
    seconds, rate_hz = 10, 20
    big = np.random.default_rng(3).bytes(1 << 20)
    with peer(processes.endpoint) as session:
        first_frame(session)
        time.sleep(2.0)  # past the start-up's allocations
        before = {"world model": rss_mb(world.pid), "agent": rss_mb(agent.pid)}
        samples = []
        start = time.monotonic()
        for i in range(seconds * rate_hz):
            session.put(KEYS.command(0), big)
            session.put(KEYS.world, big)
            if i % rate_hz == 0:
                samples.append((rss_mb(world.pid), rss_mb(agent.pid)))
            if (late := start + (i + 1) / rate_hz - time.monotonic()) > 0:
                time.sleep(late)
        after = {"world model": rss_mb(world.pid), "agent": rss_mb(agent.pid)}
    os.kill(world.pid, signal.SIGTERM)  # the flood is over: so is the run
    world_summary, _ = summary_of(world, 120)
    os.kill(agent.pid, signal.SIGTERM)
    summary_of(agent)
    peak = {"world model": max(s[0] for s in samples), "agent": max(s[1] for s in samples)}
    per_frame = world_summary["commands"] / world_summary["frames"]
    print(f"megabyte flood, {seconds} s: RSS before/peak/after " + ", ".join(
        f"{k} {before[k]:.0f}/{peak[k]:.0f}/{after[k]:.0f} MB" for k in before) +
        f"; {per_frame:.3f} good commands per frame")  # fmt: skip
    for name in before:
        assert peak[name] - before[name] < 30, f"{name} grew by {peak[name] - before[name]:.0f} MB"
    assert per_frame >= 0.9

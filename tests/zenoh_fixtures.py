"""Real Zenoh sessions and real ``team-planner`` processes for the process-level tests.

Everything stays on 127.0.0.1 with multicast scouting off (the project's own configuration);
each test gets its own router on a free port, and every process it starts is killed at the end.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
import zenoh

from team_planner import transport


class Processes:
    """``team-planner`` child processes of one test, stopped (and reaped) at teardown."""

    def __init__(self, endpoint: str):
        self.endpoint = endpoint
        self._children: list[subprocess.Popen] = []

    def start(self, *args: str) -> subprocess.Popen:
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        child = subprocess.Popen(
            [sys.executable, "-m", "team_planner", *args, "--connect", self.endpoint],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            start_new_session=True,
        )
        self._children.append(child)
        return child

    def stop_all(self) -> None:
        for child in self._children:
            if child.poll() is None:
                os.killpg(child.pid, signal.SIGKILL)
            child.communicate(timeout=10)


@pytest.fixture
def router():
    """A router session in the test process on a free loopback port; yields its endpoint."""
    endpoint = transport.free_loopback_endpoint()
    session = zenoh.open(transport.make_config("router", listen=[endpoint]))
    yield endpoint
    session.close()


@pytest.fixture
def processes(router):
    procs = Processes(router)
    yield procs
    procs.stop_all()


def peer(endpoint: str) -> zenoh.Session:
    return zenoh.open(transport.make_config("peer", connect=[endpoint]))


def collect(subscriber, count: int, timeout_s: float) -> list:
    """Up to ``count`` samples from a FIFO subscriber within ``timeout_s``."""
    samples, deadline = [], time.monotonic() + timeout_s
    while len(samples) < count and time.monotonic() < deadline:
        sample = subscriber.try_recv()
        if sample is None:
            time.sleep(0.002)
        else:
            samples.append(sample)
    return samples

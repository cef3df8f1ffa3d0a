"""Zenoh sessions for every process of the team, configured in one place.

Defaults never touch the network: multicast scouting is off and every endpoint is on
127.0.0.1, so a team runs on one host with nothing else installed. ``--connect``/``--listen``,
``--mode`` and ``--zenoh-config FILE.json5`` reach real deployments (a router on the field
network, robots on other hosts). A short transport lease lets liveliness tokens of a process that
died vanish within about a second.

Small processes (an agent, the world model: a few hundred small messages a second) pay mostly for
Zenoh's own threads, not for their Python: :func:`open_session` gives every peer and client one
Zenoh worker thread instead of Zenoh's five pools of seven to twelve threads (``ZENOH_RUNTIME``,
read once, when the process opens its first session), and :func:`make_config` turns the
shared-memory transport off (on loopback it costs more than it saves for frames of a few kB, and
it adds a watchdog thread). :class:`Latest` hands samples over without running Python on Zenoh's
threads. Together they cut the CPU of a receive-and-reply process from 0.40 to 0.27 ms a
message here (``team-planner bench reply``: 3.3 kB frames at 128 Hz, 11 threads down to 7).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import threading
import time
from collections import deque

import zenoh

from team_planner.protocol import Keys

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"  # where the team's router (or `sim`'s embedded one) listens
LOOPBACK_ANY_PORT = "tcp/127.0.0.1:0"
LEASE_MS = 1000
MODES = ("peer", "client", "router")
# every Zenoh pool handed over to one worker thread: a small process has no use for parallel I/O,
# and each extra thread is a wake-up (and a context switch) per message
SMALL_PROCESS_RUNTIME = (
    "(app: (worker_threads: 1), rx: (handover: app), tx: (handover: app), acc: (handover: app), net: (handover: app))"
)
RUNTIME_ENV = "ZENOH_RUNTIME"  # Zenoh reads it once, when the process opens its first session
LATEST_RING = 2  # the newest sample and a wake-up (see Latest.wake) both fit: a wake-up never displaces a frame
WAKE = b"team-planner/wake"  # the attachment that marks Latest's own wake-up samples


def add_arguments(parser, team: bool = True) -> None:
    """The network options shared by every long-running command."""
    g = parser.add_argument_group("network (Zenoh)")
    g.add_argument("--connect", action="append", metavar="ENDPOINT", help=f"endpoint to connect to, repeatable "
                   f"(default {DEFAULT_ENDPOINT}, the router of `team-planner router` or `sim`)")  # fmt: skip
    g.add_argument("--listen", action="append", metavar="ENDPOINT", help=f"endpoint to listen on, repeatable "
                   f"(default {LOOPBACK_ANY_PORT} for a peer)")  # fmt: skip
    g.add_argument("--mode", choices=MODES, default="peer", help="Zenoh mode (default peer)")
    g.add_argument("--zenoh-config", metavar="FILE.json5", help="a Zenoh configuration file; the options above "
                   "override its endpoints, and multicast scouting stays off unless the file turns it on")  # fmt: skip
    if team:
        g.add_argument("--prefix", default="rc", help="key expression prefix (default rc)")
        g.add_argument("--team", default="blue", choices=("blue", "yellow"), help="team colour (default blue)")


def config_from_args(args) -> zenoh.Config:
    return make_config(args.mode, args.connect, args.listen, args.zenoh_config)


def make_config(mode="peer", connect=None, listen=None, file=None, lease_ms: int = LEASE_MS) -> zenoh.Config:
    """A Zenoh configuration that stays on loopback unless told otherwise.

    ``connect``/``listen``: endpoint lists, or None for the defaults (connect to
    :data:`DEFAULT_ENDPOINT`; a peer listens on a free loopback port, a router on the default
    endpoint, a client nowhere).
    """
    if mode not in MODES:
        raise ValueError(f"Zenoh mode must be one of {MODES}, got {mode!r}")
    config = zenoh.Config.from_file(file) if file else zenoh.Config()
    if not file or json.loads(config.get_json("scouting/multicast/enabled")) is None:
        config.insert_json5("scouting/multicast/enabled", "false")
    if not file:  # a file that asks for shared memory gets it
        config.insert_json5("transport/shared_memory/enabled", "false")
    if connect is None:
        connect = [] if mode == "router" else [DEFAULT_ENDPOINT]
    if listen is None:
        listen = {"peer": [LOOPBACK_ANY_PORT], "router": [DEFAULT_ENDPOINT], "client": []}[mode]
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("connect/endpoints", json.dumps(list(connect)))
    config.insert_json5("listen/endpoints", json.dumps(list(listen)))
    config.insert_json5("transport/link/tx/lease", str(int(lease_ms)))
    return config


def open_session(config: zenoh.Config) -> zenoh.Session:
    """Open a session; a peer or client that is this process's first gets :data:`SMALL_PROCESS_RUNTIME`.

    A router keeps Zenoh's thread pools (it forwards for the whole team), and so does a process
    whose environment already sets ``ZENOH_RUNTIME`` (an empty ``()`` asks for Zenoh's defaults).
    The variable is set only while the session opens, so no child process inherits it.
    """
    if json.loads(config.get_json("mode")) == "router" or RUNTIME_ENV in os.environ:
        return zenoh.open(config)
    os.environ[RUNTIME_ENV] = SMALL_PROCESS_RUNTIME
    try:
        return zenoh.open(config)
    finally:
        del os.environ[RUNTIME_ENV]


def keys_from_args(args) -> Keys:
    return Keys(prefix=args.prefix, team=args.team)


def free_loopback_endpoint() -> str:
    """A TCP endpoint on a port of 127.0.0.1 that is free now (for an embedded router)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


class Latest:
    """The newest sample on a key, kept by Zenoh's own ring channel; the caller's loop reads it.

    No Python runs on Zenoh's threads: a Python callback there costs a hand-over of the GIL and a
    second wake-up per message (about 0.15 ms of CPU here), and makes Zenoh wait for the GIL. A
    slow loop never builds a backlog (the ring keeps the newest), and :meth:`wait` sleeps inside
    Zenoh instead of polling. Zenoh's blocking receive has no timeout, so for :meth:`wait` an
    alarm thread sends this session an empty, session-local sample (:meth:`wake`) once nothing
    has arrived for the timeout: it wakes up about once per timeout, not once per sample.
    """

    def __init__(self, session: zenoh.Session, key: str):
        self._session, self._key = session, key
        self._subscriber = session.declare_subscriber(key, zenoh.handlers.RingChannel(LATEST_RING))
        self._alarm: _Alarm | None = None

    def take(self) -> bytes | None:
        """The newest payload, or None if none arrived since the last take."""
        return self._newest(self._subscriber.try_recv())

    def wait(self, timeout_s: float) -> bytes | None:
        """The newest payload; sleeps until one arrives, or returns None after about ``timeout_s`` without one.

        The main thread runs Python's signal handlers only between two waits, so a SIGTERM takes
        effect within one frame or one timeout.
        """
        if self._alarm is None:
            self._alarm = _Alarm(self.wake, timeout_s)
        self._alarm.arm(timeout_s)
        return self._newest(self._subscriber.recv())

    def wake(self) -> None:
        """Make a :meth:`wait` under way return None now (only this session sees the sample)."""
        self._session.put(self._key, b"", attachment=WAKE, allowed_destination=zenoh.Locality.SESSION_LOCAL)

    def _newest(self, sample) -> bytes | None:
        newest = None
        while sample is not None:
            if not _is_wake(sample):
                newest = sample
            sample = self._subscriber.try_recv()
        return None if newest is None else newest.payload.to_bytes()

    def close(self) -> None:
        if self._alarm is not None:
            self._alarm.close()
        self._subscriber.undeclare()


def _is_wake(sample) -> bool:
    attachment = sample.attachment
    return attachment is not None and attachment.to_bytes() == WAKE


class _Alarm:
    """A thread that calls ``wake`` when :meth:`arm` was last called more than the timeout ago."""

    def __init__(self, wake, timeout_s: float):
        self._wake, self._timeout_s = wake, timeout_s
        self._armed_at = time.monotonic()
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._run, name="latest-alarm", daemon=True)
        self._thread.start()

    def arm(self, timeout_s: float) -> None:
        # two plain assignments, no lock or notify: the alarm thread reads them when it wakes
        self._timeout_s, self._armed_at = max(timeout_s, 0.001), time.monotonic()

    def _run(self) -> None:
        while not self._closed.is_set():
            left = self._armed_at + self._timeout_s - time.monotonic()
            if left > 0:
                self._closed.wait(left)
                continue
            self._armed_at = time.monotonic()  # once per timeout while nothing comes, not in a loop
            try:
                self._wake()
            except zenoh.ZError:  # the session closed before its Latest did: nobody is waiting
                return

    def close(self) -> None:
        self._closed.set()
        self._thread.join(timeout=1.0)


class Stamped:
    """Every sample on a key with its arrival time, for a watcher that measures latency.

    Zenoh's thread only appends ``(time.time(), payload)`` to a bounded deque (the oldest fall off
    past ``limit``); the caller drains it whenever it likes, so the stamp is the arrival, not the
    moment the loop got round to it, and the loop need not poll.
    """

    def __init__(self, session: zenoh.Session, key: str, limit: int = 16384):
        self._samples: deque = deque(maxlen=limit)
        self._subscriber = session.declare_subscriber(key, self._put)

    def _put(self, sample) -> None:  # runs on Zenoh's thread
        self._samples.append((time.time(), sample.payload.to_bytes()))

    def drain(self):
        """``(arrival_s, payload)`` of every sample since the last drain, oldest first."""
        while self._samples:
            yield self._samples.popleft()


class RateLimitedLog:
    """Print at most one line per ``period_s`` per reason, with how many were suppressed."""

    def __init__(self, stream, period_s: float = 1.0):
        self._stream, self._period_s = stream, period_s
        self._last: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}

    def __call__(self, reason: str, message: str) -> None:
        now = time.monotonic()
        if now - self._last.get(reason, -1e9) < self._period_s:
            self._suppressed[reason] = self._suppressed.get(reason, 0) + 1
            return
        more = self._suppressed.pop(reason, 0)
        self._last[reason] = now
        tail = f" (+{more} more since the last report)" if more else ""
        print(message + tail, file=self._stream, flush=True)


class Ticker:
    """A real-time clock of period ``period_s``: :meth:`sleep` waits for the next tick.

    A loop that falls more than a period behind restarts the schedule from now (and reports an
    overrun) instead of bursting through the missed ticks.
    """

    def __init__(self, period_s: float):
        self._period_s = period_s
        self._next = time.monotonic() + period_s

    def sleep(self) -> int:
        """Wait for the next tick; returns 1 if this one was overrun, else 0."""
        now = time.monotonic()
        late = now - self._next
        if late > self._period_s:
            self._next = now + self._period_s
            return 1
        if late < 0:
            time.sleep(-late)
        self._next += self._period_s
        return 0


def stop_event() -> threading.Event:
    """Set on SIGINT or SIGTERM, so a loop ends and its session closes cleanly."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    return stop


class AliveTracker:
    """Which processes of the team are live, from their liveliness tokens (read in the caller's loop)."""

    def __init__(self, session: zenoh.Session, keys: Keys):
        self._prefix = f"{keys.root}/alive/"
        self._subscriber = session.liveliness().declare_subscriber(
            keys.alive_all, history=True, handler=zenoh.handlers.FifoChannel(1024)
        )
        self.live: set[tuple[str, str]] = set()

    def poll(self) -> list[tuple[str, str, bool]]:
        """Apply the changes since the last poll; returns them as ``(kind, name, joined)``."""
        changes = []
        while (sample := self._subscriber.try_recv()) is not None:
            kind, _, name = str(sample.key_expr)[len(self._prefix) :].partition("/")
            joined = sample.kind == zenoh.SampleKind.PUT
            (self.live.add if joined else self.live.discard)((kind, name))
            changes.append((kind, name, joined))
        return changes

    def agents(self) -> set[int]:
        """Robot ids whose agent is live."""
        return {int(name) for kind, name in self.live if kind == "agent" and name.isdigit()}

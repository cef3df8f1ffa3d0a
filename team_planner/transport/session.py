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
it adds a watchdog thread). :class:`team_planner.transport.inbox.Latest` hands samples over without running
Python on Zenoh's threads. Together they cut the CPU of a receive-and-reply process from 0.40 to
0.27 ms a message here (``team-planner bench reply``: 3.3 kB frames at 128 Hz, 11 threads down to 7).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import socket
import sys
import threading
import time

import zenoh

from team_planner.planning.protocol import MAX_PAYLOAD_BYTES, Keys

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"  # where the team's router (or `sim`'s embedded one) listens
LOOPBACK_ANY_PORT = "tcp/127.0.0.1:0"
LEASE_MS = 1000
CONNECT_WAIT_S = 3.0  # how long a process given --connect waits for anything to answer there
MODES = ("peer", "client", "router")
MAX_MESSAGE_BYTES = 4 * MAX_PAYLOAD_BYTES  # larger messages are dropped by Zenoh on arrival (make_config)
ZENOH_MAX_MESSAGE_BYTES = 1 << 30  # Zenoh's own default: a gibibyte
# every Zenoh pool handed over to one worker thread: a small process has no use for parallel I/O,
# and each extra thread is a wake-up (and a context switch) per message
SMALL_PROCESS_RUNTIME = (
    "(app: (worker_threads: 1), rx: (handover: app), tx: (handover: app), acc: (handover: app), net: (handover: app))"
)
RUNTIME_ENV = "ZENOH_RUNTIME"  # Zenoh reads it once, when the process opens its first session


class NetworkError(Exception):
    """A Zenoh option, configuration file or endpoint that does not work, in one line."""


def _said(err: Exception) -> str:
    """Zenoh's message of ``err`` without its source locations (``at /root/.cargo/...rs:86.``)."""
    text = str(err)
    inner = re.search(r'msg: "(.*?)"', text)
    text = inner.group(1) if inner else text
    return " ".join(re.sub(r"\s+at /\S+\.rs:\d+\.?", "", text).split())  # one line


def add_arguments(parser, team: bool = True) -> None:
    """The network options shared by every long-running command."""
    g = parser.add_argument_group("network (Zenoh)")
    g.add_argument("--connect", action="append", metavar="ENDPOINT", help=f"endpoint to connect to, repeatable "
                   f"(default {DEFAULT_ENDPOINT}, the router of `team-planner router` or `sim`)")  # fmt: skip
    g.add_argument("--listen", action="append", metavar="ENDPOINT", help=f"endpoint to listen on, repeatable "
                   f"(default {LOOPBACK_ANY_PORT} for a peer)")  # fmt: skip
    g.add_argument("--mode", choices=MODES, help="Zenoh mode (default peer, or the --zenoh-config file's)")
    g.add_argument("--zenoh-config", metavar="FILE.json5", help="a Zenoh configuration file (`team-planner keys` "
                   "writes a team's); the options above override its mode and endpoints, and multicast scouting "
                   "stays off unless the file turns it on")  # fmt: skip
    if team:
        g.add_argument("--prefix", default="rc", help="key expression prefix (default rc)")
        g.add_argument("--team", default="blue", choices=("blue", "yellow"), help="team colour (default blue)")


def config_from_args(args) -> zenoh.Config:
    return make_config(args.mode, args.connect, args.listen, args.zenoh_config)


def make_config(
    mode=None, connect=None, listen=None, file=None, lease_ms: int = LEASE_MS, shared_memory: bool = False
) -> zenoh.Config:
    """A Zenoh configuration that stays on loopback unless told otherwise.

    ``mode``, ``connect``/``listen`` (endpoint lists): None keeps what ``file`` says, else the
    defaults (a peer; connect to :data:`DEFAULT_ENDPOINT`; a peer listens on a free loopback
    port, a router on the default endpoint, a client nowhere). ``shared_memory``: Zenoh's
    shared-memory transport, off unless asked for (``bench reply`` asks, to measure Zenoh's
    defaults) or a ``file`` turns it on. A message over :data:`MAX_MESSAGE_BYTES` is dropped by
    Zenoh as it arrives (unless ``file`` sets another limit): a flood of megabyte payloads
    never reaches, nor fills, a process's memory.
    """
    if mode is not None and mode not in MODES:
        raise ValueError(f"Zenoh mode must be one of {MODES}, got {mode!r}")
    try:
        config = zenoh.Config.from_file(file) if file else zenoh.Config()
    except zenoh.ZError as err:
        raise NetworkError(f"--zenoh-config {file}: {_said(err)}") from None
    if not file or _get(config, "scouting/multicast/enabled") is None:
        config.insert_json5("scouting/multicast/enabled", "false")
    if not file:  # a file that asks for shared memory gets it
        config.insert_json5("transport/shared_memory/enabled", json.dumps(shared_memory))
    if _get(config, "transport/link/rx/max_message_size") == ZENOH_MAX_MESSAGE_BYTES:
        config.insert_json5("transport/link/rx/max_message_size", str(MAX_MESSAGE_BYTES))
    if mode is None:
        mode = (_get(config, "mode") or "peer") if file else "peer"
    defaults = {"connect": [] if mode == "router" else [DEFAULT_ENDPOINT],
                "listen": {"peer": [LOOPBACK_ANY_PORT], "router": [DEFAULT_ENDPOINT], "client": []}[mode]}  # fmt: skip
    config.insert_json5("mode", json.dumps(mode))
    for option, key, endpoints in (("--connect", "connect", connect), ("--listen", "listen", listen)):
        if endpoints is None and file and _get(config, f"{key}/endpoints"):
            continue  # the file's own
        endpoints = defaults[key] if endpoints is None else endpoints
        try:
            config.insert_json5(f"{key}/endpoints", json.dumps(list(endpoints)))
        except zenoh.ZError as err:
            raise NetworkError(f"{option} {' '.join(endpoints)}: {_said(err)}") from None
    config.insert_json5("transport/link/tx/lease", str(int(lease_ms)))
    return config


def _get(config: zenoh.Config, key: str):
    return json.loads(config.get_json(key))


def open_session(config: zenoh.Config, small: bool = True) -> zenoh.Session:
    """Open a session; a peer or client that is this process's first gets :data:`SMALL_PROCESS_RUNTIME`.

    A router keeps Zenoh's thread pools (it forwards for the whole team), and so does a process
    whose environment already sets ``ZENOH_RUNTIME`` (an empty ``()`` asks for Zenoh's defaults),
    or that asks for them with ``small=False`` (``sim``'s watcher and ``bench reply``'s sender take
    every message of the team). The variable is set only while the session opens, so no child
    process inherits it.
    """
    if not small or json.loads(config.get_json("mode")) == "router" or RUNTIME_ENV in os.environ:
        return _opened(config)
    os.environ[RUNTIME_ENV] = SMALL_PROCESS_RUNTIME
    try:
        return _opened(config)
    finally:
        del os.environ[RUNTIME_ENV]


def _opened(config: zenoh.Config) -> zenoh.Session:
    """``zenoh.open``; a session that cannot open (a client with no router, a port in use) is a
    :class:`NetworkError` naming the mode and the endpoints."""
    try:
        return zenoh.open(config)
    except zenoh.ZError as err:
        mode, connect = json.loads(config.get_json("mode")), json.loads(config.get_json("connect/endpoints"))
        raise NetworkError(f"no Zenoh session ({mode}, connecting to {', '.join(connect) or 'nothing'}): "
                           f"{_said(err)}") from None  # fmt: skip


def require_connection(session: zenoh.Session, endpoints, within_s: float = CONNECT_WAIT_S) -> None:
    """Wait until ``session`` has a router or a peer, at most ``within_s``; else a
    :class:`NetworkError` naming ``endpoints``. A peer whose ``--connect`` reaches nothing keeps
    trying without a word: a team started against a router that is not there waited for its
    agents a whole minute, then failed with a traceback."""
    deadline = time.monotonic() + within_s
    while not (list(session.info.routers_zid()) or list(session.info.peers_zid())):
        if time.monotonic() > deadline:
            raise NetworkError(f"nothing answers at {', '.join(endpoints)} within {within_s:g} s "
                               "(is the router running there?)")  # fmt: skip
        time.sleep(0.02)


@contextlib.contextmanager
def session_from_args(args, stream=None):
    """The session of a long-running process's options (:func:`config_from_args`), open for the
    ``with`` block. A peer or client that reaches nobody within :data:`CONNECT_WAIT_S` says so
    once on ``stream`` (default stderr) and keeps trying: Zenoh retries without a word, and a
    process started before its router (a compose file's start order) may still be joined."""
    config = config_from_args(args)
    with open_session(config) as session:
        endpoints = _get(config, "connect/endpoints")
        watch = None
        if _get(config, "mode") != "router" and endpoints:
            watch = threading.Thread(target=_warn_unreached, args=(session, endpoints, stream), daemon=True)
            watch.start()
        yield session


def _warn_unreached(session, endpoints, stream) -> None:
    try:
        require_connection(session, endpoints)
    except NetworkError as err:
        print(f"warning: {err}; still trying", file=stream or sys.stderr, flush=True)
    except zenoh.ZError:  # the session closed first: the process is done
        pass


def open_router(endpoint: str) -> zenoh.Session:
    """A router listening on ``endpoint`` only (Zenoh's own thread pools: it forwards for the whole team)."""
    return open_session(make_config("router", listen=[endpoint]))


def publisher(session: zenoh.Session, key: str):
    """A publisher on ``key``: ``.put(payload)`` sends, ``.undeclare()`` ends it."""
    return session.declare_publisher(key)


def token(session: zenoh.Session, key: str):
    """A liveliness token on ``key``: live until ``.undeclare()`` or until the session (or process) ends."""
    return session.liveliness().declare_token(key)


def keys_from_args(args) -> Keys:
    return Keys(prefix=args.prefix, team=args.team)


def free_udp_port() -> int:
    """A UDP port of 127.0.0.1 that is free now (for the SSL protocols on one machine)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_loopback_endpoint() -> str:
    """A TCP endpoint on a port of 127.0.0.1 that is free now (for an embedded router)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"

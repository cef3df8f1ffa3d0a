"""``team-planner echo KEY`` and ``team-planner router``: the first tools for looking at a team.

``echo`` subscribes to a key expression and prints every decoded message as one JSON line (or
why it was rejected); ``router`` runs a Zenoh router for processes on other hosts or terminals.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time

import zenoh

from team_planner.cli import network
from team_planner.protocol import ProtocolError, decode

SHORTCUTS = {"world": "world", "commands": "commands", "events": "events", "assignment": "assignment"}
ECHO_BACKLOG = 256  # samples kept when printing falls behind (bounded: older ones are dropped)


def add_parser(commands) -> None:
    p = commands.add_parser("echo", help="print decoded messages on a key expression")
    p.add_argument("key", help="a key expression (e.g. rc/blue/robot/*/cmd) or a shortcut: " + ", ".join(SHORTCUTS))
    p.add_argument("--count", type=int, default=0, help="stop after this many messages (default: never)")
    p.add_argument("--timeout", type=float, default=0.0, help="stop after this many seconds (default: never)")
    network.add_arguments(p)
    p.set_defaults(run=run_echo)
    r = commands.add_parser("router", help="run a Zenoh router (loopback by default) until Ctrl-C")
    network.add_arguments(r, team=False)
    r.set_defaults(run=run_router, mode="router")


def expand(key: str, args) -> str:
    """A shortcut (``world``, ``commands``, ...) as the team's key, anything else as given."""
    if key in SHORTCUTS:
        return getattr(network.keys_from_args(args), SHORTCUTS[key])
    return key


def describe(key: str, payload: bytes) -> str:
    """One JSON line: the key, the message type and its fields, or the rejection reason."""
    try:
        message = decode(payload)
    except ProtocolError as exc:
        return json.dumps({"key": key, "rejected": str(exc), "bytes": len(payload)})
    body = {"key": key, "type": type(message).__name__, **dataclasses.asdict(message)}
    return json.dumps(body, separators=(",", ":"))


def run_echo(args) -> int:
    key = expand(args.key, args)
    stop = network.stop_event()
    deadline = time.monotonic() + args.timeout if args.timeout > 0 else float("inf")
    printed = 0
    with network.open_session(network.config_from_args(args)) as session:
        subscriber = session.declare_subscriber(key, zenoh.handlers.RingChannel(ECHO_BACKLOG))
        print(f"# listening on {key}", file=sys.stderr, flush=True)
        while not stop.is_set() and time.monotonic() < deadline and (args.count <= 0 or printed < args.count):
            sample = subscriber.try_recv()
            if sample is None:
                time.sleep(0.002)
                continue
            print(describe(str(sample.key_expr), sample.payload.to_bytes()), flush=True)
            printed += 1
    return 0


def run_router(args) -> int:
    stop = network.stop_event()
    with network.open_session(network.config_from_args(args)):
        print(f"# router listening on {', '.join(args.listen or [network.DEFAULT_ENDPOINT])}", flush=True)
        stop.wait()
    return 0

"""``team-planner echo KEY`` and ``team-planner router``: the first tools for looking at a team.

``echo`` subscribes to a key expression and prints every decoded message as one JSON line (or
why it was rejected); ``router`` runs a Zenoh router for processes on other hosts or terminals.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time

from team_planner import transport
from team_planner.planning.protocol import ProtocolError, decode
from team_planner.transport.options import number

SHORTCUTS = {"world": "world", "commands": "commands", "events": "events", "assignment": "assignment"}
ECHO_BACKLOG = 256  # samples kept when printing falls behind (bounded: older ones are dropped)


def add_parser(commands) -> None:
    p = commands.add_parser("echo", help="print decoded messages on a key expression")
    p.add_argument("key", help="a key expression (e.g. rc/blue/robot/*/cmd) or a shortcut: " + ", ".join(SHORTCUTS))
    p.add_argument(
        "--count", type=number(0, integer=True), default=0, help="stop after this many messages (default: never)"
    )
    p.add_argument("--timeout", type=number(0.0), default=0.0, help="stop after this many seconds (default: never)")
    transport.add_arguments(p)
    p.set_defaults(run=run_echo)
    r = commands.add_parser("router", help="run a Zenoh router (loopback by default) until Ctrl-C")
    transport.add_arguments(r, team=False)
    r.set_defaults(run=run_router, mode="router")


def expand(key: str, args) -> str:
    """A shortcut (``world``, ``commands``, ...) as the team's key, anything else as given."""
    if key in SHORTCUTS:
        return getattr(transport.keys_from_args(args), SHORTCUTS[key])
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
    stop = transport.stop_event()
    deadline = time.monotonic() + args.timeout if args.timeout > 0 else float("inf")
    printed = 0
    with transport.session_from_args(args) as session:
        inbox = transport.Queued(session, key, ECHO_BACKLOG, ring=True)
        print(f"# listening on {key}", file=sys.stderr, flush=True)
        while not stop.is_set() and time.monotonic() < deadline and (args.count <= 0 or printed < args.count):
            sample = inbox.take()
            if sample is None:
                time.sleep(0.002)
                continue
            print(describe(*sample), flush=True)
            printed += 1
    return 0


def run_router(args) -> int:
    stop = transport.stop_event()
    config = transport.config_from_args(args)
    with transport.open_session(config):
        print(f"# router listening on {', '.join(json.loads(config.get_json('listen/endpoints')))}", flush=True)
        stop.wait()
    return 0

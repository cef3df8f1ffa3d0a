"""``team-planner keys``: a team's deployment on a field network.

It writes the team's CA and one Zenoh config per process (:mod:`team_planner.transport.security`: mutual TLS,
and the router's access-control list). The router runs from its file (``team-planner router
--zenoh-config router.json5``, or Zenoh's own ``zenohd -c router.json5``), every other process
takes its own file with ``--zenoh-config``.
"""

from __future__ import annotations

import os
import sys

from team_planner.planning.protocol import MAX_ROBOTS_PER_TEAM, Keys
from team_planner.transport import security
from team_planner.transport.options import number

DEFAULT_TLS_ENDPOINT = "tls/127.0.0.1:7447"


def add_parser(commands) -> None:
    k = commands.add_parser("keys", help="write a team's CA, credentials and Zenoh configs (TLS and access control)")
    k.add_argument("--out", required=True, metavar="DIR", help="directory to write into (created, owner-only)")
    k.add_argument(
        "--robots", type=number(1, MAX_ROBOTS_PER_TEAM, integer=True), default=6, help="robots 0..N-1 (default 6)"
    )
    k.add_argument("--agents-per-process", type=number(1, MAX_ROBOTS_PER_TEAM, integer=True), default=1, metavar="K",
                   help="robots whose agents share one process and one credential (default 1)")  # fmt: skip
    k.add_argument("--endpoint", default=DEFAULT_TLS_ENDPOINT, help="where the members reach the router "
                   f"(default {DEFAULT_TLS_ENDPOINT}); tls/HOST:PORT, HOST one of --host")  # fmt: skip
    k.add_argument("--listen", metavar="ENDPOINT", help="where the router listens (default --endpoint; "
                   "tls/0.0.0.0:7447 in a container)")  # fmt: skip
    k.add_argument("--host", action="append", metavar="NAME_OR_IP", help="an address the router is reached at, "
                   "repeatable (default 127.0.0.1 and localhost, plus --endpoint's host)")  # fmt: skip
    k.add_argument("--days", type=number(1, 3650, integer=True), default=365, help="validity, days (default 365)")
    k.add_argument("--keep", action="store_true", help="leave DIR as it is if it already holds a team (ca.pem)")
    k.add_argument("--prefix", default="rc", help="key expression prefix (default rc)")
    k.add_argument("--team", default="blue", choices=("blue", "yellow"), help="team colour (default blue)")
    k.set_defaults(run=run_keys)


def run_keys(args) -> int:
    keys = Keys(args.prefix, args.team)
    if not args.endpoint.startswith("tls/"):
        print(f"error: --endpoint must be a tls/HOST:PORT endpoint, got {args.endpoint!r}", file=sys.stderr)
        return 2
    if args.keep and os.path.exists(os.path.join(args.out, "ca.pem")):
        print(f"kept the team in {os.path.abspath(args.out)}")
        return 0
    host = args.endpoint[len("tls/") :].rpartition(":")[0].strip("[]")
    hosts = list(dict.fromkeys([*(args.host or ["127.0.0.1", "localhost"]), host]))
    groups = [list(range(i, min(i + args.agents_per_process, args.robots)))
              for i in range(0, args.robots, args.agents_per_process)]  # fmt: skip
    team = security.new_team(keys, groups, hosts, args.days)
    paths = security.write_team(args.out, team, keys, [args.listen or args.endpoint], [args.endpoint])
    out = os.path.abspath(args.out)
    print(f"wrote {len(paths)} files to {out} (private keys: keep ca.key off the robots)")
    print(f"router:      team-planner router --zenoh-config {out}/router.json5   (or zenohd -c the same file)")
    print(f"world model: team-planner world-model --zenoh-config {out}/world-model.json5")
    for group in groups:
        robots = " ".join(f"--robot {i}" for i in group)
        print(f"agent:       team-planner agent {robots} --zenoh-config {out}/{security.agent_name(group)}.json5")
    print(f"recorder:    team-planner record --out match.rrd --zenoh-config {out}/recorder.json5")
    return 0

"""``team-planner sim``: its options, and a thin main over :func:`team_planner.team.processes.run_team`."""

from __future__ import annotations

import json
import os
import shlex
import sys

from team_planner.agents.core import MODES
from team_planner.planning.protocol import GAME_STATES, GAME_TEAMS
from team_planner.team.processes import run_team
from team_planner.team.watch import short_of_cpu, summary_line
from team_planner.transport.options import number
from team_planner.world_model.process import game_of, id_pair
from team_planner.world_model.scenarios import DEFAULT_SCENARIO, MAX_ROBOTS, SCENARIOS


def add_parser(commands) -> None:
    p = commands.add_parser("sim", help="run the team: world model, one agent per robot, over Zenoh")
    add_team_arguments(p)
    p.add_argument("--record", metavar="FILE.rrd", help="also run the recorder into this Rerun file")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON line at the end")
    p.add_argument("--quiet", action="store_true", help="no progress line every second")
    p.add_argument("--via", default="native", choices=("native", "ssl"), help="native: the simulator over Zenoh "
                   "(default); ssl: through SSL-Vision, the tracker and the bridge on loopback")  # fmt: skip
    p.add_argument("--source", default="sim", choices=("sim", "ssl-vision"), help="ssl-vision: no built-in "
                   "simulator, the world from --vision-address (a field or an external simulator)")  # fmt: skip
    p.add_argument("--vision-address", default="224.5.23.2:10006", help="--source ssl-vision: SSL-Vision HOST:PORT")
    p.add_argument("--referee-address", default="none", help="the game controller's HOST:PORT (default none)")
    p.add_argument("--bridge", choices=("sim-protocol", "grsim"), help="--source ssl-vision: send the commands so")
    p.add_argument("--bridge-address", help="--bridge: the simulator's or base station's HOST:PORT")
    p.add_argument("--game", action="store_true", dest="play_game",
                   help="play a game: the built-in referee scores goals, calls the ball out and restarts play "
                        "(placing the ball itself); the progress line and the summary show the score")  # fmt: skip
    p.add_argument("--game-state", default="RUNNING", choices=GAME_STATES,
                   help="the game state the world model publishes until a referee says otherwise")  # fmt: skip
    p.add_argument("--game-team", choices=GAME_TEAMS, help="--game-state: whose set piece it is")
    p.add_argument("--designated", metavar="X,Y", help="--game-state BALL_PLACEMENT: where the ball goes, m")
    p.add_argument(
        "--virtual-line",
        type=id_pair,
        metavar="A,B",
        help="a line between their robots A and B that ours must not touch (the world model publishes it)",
    )
    p.set_defaults(run=run)


def add_team_arguments(p) -> None:
    p.add_argument("--duration", type=number(0.0, above=True), default=10.0,
                   help="run this many wall-clock seconds once the team is up, > 0 (default 10); the world "
                   "covers --duration x --speed of its own time")  # fmt: skip
    p.add_argument("--robots", type=number(1, MAX_ROBOTS, integer=True), default=6,
                   help=f"our robots, one agent each, 1..{MAX_ROBOTS} (default 6)")  # fmt: skip
    p.add_argument("--opponents", type=number(0, MAX_ROBOTS, integer=True), default=6,
                   help=f"opponents, 0..{MAX_ROBOTS} (default 6)")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="seed of the scenario (default 0)")
    p.add_argument("--scenario", default=DEFAULT_SCENARIO, choices=list(SCENARIOS),
                   help=f"simulator scenario (default {DEFAULT_SCENARIO}): " + "; ".join(
                       f"{s.name}: {s.description}" for s in SCENARIOS.values()))  # fmt: skip
    p.add_argument("--rate", type=number(1.0, 240.0), default=60.0, help="world frames per second, 1..240 (default 60)")
    p.add_argument("--speed", type=number(0.0, 100.0, above=True), default=1.0,
                   help="world time per wall second, > 0 (default 1)")  # fmt: skip
    p.add_argument("--planner", default="robust", choices=MODES, help="planner mode (default robust; none: agents "
                   "answer every frame with a stop, the transport floor)")  # fmt: skip
    p.add_argument("--agents-per-process", type=number(1, MAX_ROBOTS, integer=True), default=None, metavar="K",
                   help="robots whose agents share one process (default by the cores: a process per robot "
                   "where half the cores cover the team, else the robots spread over cores // 2)")  # fmt: skip
    p.add_argument("--connect", metavar="ENDPOINT", help="join this router instead of embedding one")
    p.add_argument("--secure", action="store_true", help="mutual TLS and access control (a throwaway team CA); "
                   "prints `router: ENDPOINT` first; none but the team's own processes read or publish")  # fmt: skip
    p.add_argument("--prefix", default="rc", help="key expression prefix (default rc)")
    p.add_argument("--team", default="blue", choices=("blue", "yellow"), help="team colour (default blue)")


def run(args) -> int:
    if args.play_game and (args.via == "ssl" or args.source != "sim"):
        print("error: --game runs the built-in referee beside the built-in simulator (--via native)", file=sys.stderr)
        return 2
    if args.source == "ssl-vision" and args.via == "ssl":
        print("error: --via ssl runs the built-in simulator; --source ssl-vision replaces it", file=sys.stderr)
        return 2
    try:
        game_of(args)  # the world model would refuse them: say so before anything starts
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if getattr(args, "secure", False) and args.connect:
        print("error: --secure runs the team's own router; --connect joins another", file=sys.stderr)
        return 2
    if bool(args.bridge) != bool(args.bridge_address) or (args.bridge and args.source != "ssl-vision"):
        print("error: --bridge and --bridge-address go together, with --source ssl-vision", file=sys.stderr)
        return 2
    try:
        summary = run_team(args, progress=None if args.quiet else sys.stdout)
    except RuntimeError as exc:  # the team did not start (named in the message)
        print(f"team-planner sim: error: {exc}", file=sys.stderr)
        return 1
    if summary["interrupted"]:
        print("sim: stopped (Ctrl-C); the summary covers the run until then")
    print(summary_line(summary))
    if args.record:
        print(f"recording: {os.path.abspath(args.record)} (open it with: rerun {shlex.quote(args.record)})")
    if (hint := short_of_cpu(summary)) is not None:
        print(hint)
    if args.json:
        print(json.dumps(summary))
    return 0 if summary["ok"] else 1

"""``team-planner bench WHAT``: every benchmark's options, each dispatched to its module in :mod:`benchmarks`."""

from __future__ import annotations

from team_planner.agents.core import MODES
from team_planner.benchmarks import (
    agent,
    batch,
    challenge,
    curvature,
    fouls,
    game,
    goals,
    grsim,
    hosts,
    net,
    planner,
    soak,
    team,
    vision,
)
from team_planner.planning.protocol import GAME_STATES, GAME_TEAMS
from team_planner.transport.options import number
from team_planner.world_model.scenarios import DEFAULT_SCENARIO, MAX_ROBOTS, SCENARIOS


def add_parser(commands) -> None:
    p = commands.add_parser("bench", help="benchmarks that print their measured figures")
    which = p.add_subparsers(dest="bench", required=True, metavar="WHAT")
    order = (
        _planner,
        _batch,
        _agent,
        _curvature,
        _wire,
        _team,
        _soak,
        _hosts,
        _grsim,
        _vision,
        _fouls,
        _game,
        _goals,
        _challenge,
    )
    for add in order:
        add(which)


def _planner(which) -> None:
    p = which.add_parser("planner", help="median microseconds per planner step")
    p.add_argument("--calls", type=int, default=2000, help="timed calls per row (default 2000)")
    p.add_argument("--seed", type=int, default=1, help="seed of the random obstacles and poses")
    p.add_argument("--json", action="store_true", help="also print the rows as one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress bar (there is none off a terminal either)")
    p.set_defaults(run=planner.bench_planner)


def _batch(which) -> None:
    p = which.add_parser("batch", help="paper vs robust mode over random Division A scenarios")
    p.add_argument("--count", type=int, default=1000, help="scenarios (default 1000)")
    p.add_argument("--seed", type=int, default=1, help="batch seed (scenario i uses [seed, i])")
    p.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--moving", action="store_true", help="scenarios with opponents moving at 0.5-3 m/s: crossers "
                   "timed to meet the robot, head-on, overtaken, mixed, among static obstacles")  # fmt: skip
    p.add_argument("--json", action="store_true", help="also print the summary as one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress bar (there is none off a terminal either)")
    p.set_defaults(run=batch.main)


def _agent(which) -> None:
    p = which.add_parser("agent", help="one agent's compute per world frame, part by part, in one process")
    p.add_argument("--robots", type=int, default=6, help="our robots (default 6)")
    p.add_argument("--opponents", type=int, default=6, help="opponents (default 6)")
    p.add_argument("--rate", type=float, default=60.0, help="world frames per second (default 60)")
    p.add_argument("--seconds", type=float, default=5.0, help="world time of the run (default 5)")
    p.add_argument("--seed", type=int, default=0, help="seed of the kickoff run (default 0)")
    p.add_argument("--json", action="store_true", help="also print the rows as one JSON object")
    p.set_defaults(run=agent.run_bench)


def _curvature(which) -> None:
    p = which.add_parser("curvature", help="max yaw rate and min turning radius against Qs/Qe, d, V and h")
    p.add_argument("--quick", action="store_true", help="1 m scenarios and a smaller grid (a few seconds)")
    p.add_argument("--json", action="store_true", help="also print the tables as one JSON object (last line)")
    p.add_argument("--all-runs", action="store_true", help="with --json, include every run's measurements")
    p.add_argument("--jobs", type=int, default=0, help="worker processes (default: the CPU count, at most 8)")
    p.set_defaults(run=curvature.main)


def _wire(which) -> None:
    """``protocol``, ``zenoh`` and ``reply``: what the wire costs (:mod:`team_planner.benchmarks.net`)."""
    p = which.add_parser("protocol", help="encode/decode time and size of a world frame and a command")
    p.add_argument("--calls", type=int, default=2000, help="timed calls per row (default 2000)")
    p.add_argument("--json", action="store_true", help="also print the rows as one JSON object")
    p.set_defaults(run=net.bench_protocol)
    z = which.add_parser("zenoh", help="publish-to-receive latency of world frames between two processes")
    z.add_argument("--seconds", type=float, default=5.0, help="world-model run time per rate, s (default 5)")
    z.add_argument("--rates", default="60,128", help="comma-separated frame rates, Hz (default 60,128)")
    z.add_argument("--json", action="store_true", help="also print the rows as one JSON object")
    z.set_defaults(run=net.bench_zenoh)
    r = which.add_parser("reply", help="CPU per message of a process that receives a world frame and replies")
    r.add_argument("--messages", type=int, default=1000, help="timed frames per run, 1..10000 (default 1000)")
    r.add_argument("--rate", type=float, default=128.0, help="frames per second, at most 128 (default 128)")
    r.add_argument("--repeats", type=int, default=3, help="runs of each variant, taking turns (default 3)")
    r.add_argument("--json", action="store_true", help="also print the rows as one JSON object")
    r.set_defaults(run=net.bench_reply)


def _team(which) -> None:
    p = which.add_parser("team", help="frame-to-last-command latency of the whole team, separate processes")
    p.add_argument("--seconds", type=float, default=10.0, help="world time per case, s (default 10)")
    p.add_argument("--cases", default=",".join(f"{n}@{r:g}" for n, r in team.BENCH_CASES), help="AGENTS@HZ list")
    p.add_argument("--agents-per-process", default="1", metavar="K,...", help="layouts to run each case in: robots "
                   "per agent process, comma-separated (default 1: a process per robot)")  # fmt: skip
    p.add_argument("--planner", default="robust", metavar="MODE,...", help="the agents' planners, comma-separated, "
                   f"side by side in each case and layout ({', '.join(MODES)}; none: the transport floor)")  # fmt: skip
    p.add_argument("--security", default="off", metavar="off,on", help="the team plain, with mutual TLS and "
                   "access control (sim --secure), or both side by side (default off)")  # fmt: skip
    p.add_argument("--json", action="store_true", help="also print the rows as one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress bar (there is none off a terminal either)")
    p.set_defaults(run=team.run_bench)


def _soak(which) -> None:
    p = which.add_parser("soak", help="the whole team for many minutes: RSS per process over time, bounded growth")
    p.add_argument("--minutes", type=number(0.0, 24 * 60.0, above=True), default=30.0,
                   help="wall-clock minutes once the team is up (default 30)")  # fmt: skip
    p.add_argument("--speed", type=number(0.0, 100.0, above=True), default=soak.DEFAULT_SPEED,
                   help=f"world time per wall second: the world covers minutes*60*speed s "
                   f"(default {soak.DEFAULT_SPEED:g})")  # fmt: skip
    p.add_argument("--robots", type=number(1, MAX_ROBOTS, integer=True), default=6, help="our robots (default 6)")
    p.add_argument("--opponents", type=number(0, MAX_ROBOTS, integer=True), default=6, help="opponents (default 6)")
    p.add_argument("--rate", type=number(1.0, 240.0), default=60.0, help="world frames per world second (default 60)")
    p.add_argument("--seed", type=int, default=0, help="seed of the scenario (default 0)")
    p.add_argument("--scenario", default="kickoff", help="simulator scenario (default kickoff)")
    p.add_argument("--planner", default="robust", choices=MODES, help="the agents' planner (default robust)")
    p.add_argument("--sample-s", type=number(0.1, 600.0), default=10.0, help="RSS sampling period, s (default 10)")
    p.add_argument("--warm-up-s", type=number(0.0), default=60.0,
                   help="growth is counted from this long after the team is up, s (default 60)")  # fmt: skip
    p.add_argument("--max-growth-mb", type=number(0.0), default=soak.MAX_GROWTH_MB,
                   help=f"MB: a process growing more after the warm-up fails the run "
                   f"(default {soak.MAX_GROWTH_MB:g})")  # fmt: skip
    p.add_argument("--json", action="store_true", help="also print the report as one JSON object (last line)")
    p.set_defaults(run=soak.run_soak)


def _hosts(which) -> None:
    p = which.add_parser("hosts", help="the team over network namespaces joined by veth links (root), TLS and "
                         "access control; one host's link cut and restored")  # fmt: skip
    p.add_argument("--seconds", type=number(5.0, 3600.0), default=20.0, help="the world model's run, wall s "
                   "(default 20)")  # fmt: skip
    p.add_argument("--cut-at", type=number(0.0, 3600.0), default=6.0, help="team-b's link goes down this long after "
                   "the first frame, s (default 6)")  # fmt: skip
    p.add_argument("--cut-for", type=number(0.0, 3600.0), default=3.0, help="and stays down this long, s (default 3)")
    p.add_argument("--out", metavar="DIR", help="keep the run's files here: keys, logs, timeline, team.rrd "
                   "(default: a temporary directory)")  # fmt: skip
    p.set_defaults(run=hosts.main)


def _grsim(which) -> None:
    p = which.add_parser("grsim", help="the team against a real grSim (built by ../shared/tools/build-grsim.sh), "
                         "closed loop in a private network namespace (root)")  # fmt: skip
    p.add_argument("--grsim", required=True, metavar="PATH", help="grSim's executable")
    p.add_argument("--seconds", type=number(5.0, 3600.0), default=30.0, help="sim's run, wall s (default 30)")
    p.add_argument("--robots", type=number(1, MAX_ROBOTS, integer=True), default=6,
                   help="grSim's blue robots our agents drive (default 6; the others are obstacles)")  # fmt: skip
    p.add_argument("--out", metavar="DIR", help="the run's files: grSim's home and log, sim's stderr, grsim.rrd")
    p.set_defaults(run=grsim.main)


def _vision(which) -> None:
    p = which.add_parser("vision", help="CPU per SSL-Vision packet and frame: decoding and the tracker")
    p.add_argument("--rate", type=float, default=60.0, help="camera frames per second (default 60)")
    p.add_argument("--seconds", type=float, default=5.0, help="seconds of kickoff (default 5)")
    p.add_argument("--seed", type=int, default=0, help="seed of the kickoff and the detection noise")
    p.add_argument("--json", action="store_true", help="also print the rows as one JSON object")
    p.set_defaults(run=vision.run_bench)


def _fouls(which) -> None:
    p = which.add_parser("fouls", help="the team's fouls in a scenario, seed by seed (lockstep, in one process)")
    p.add_argument("--scenario", default=DEFAULT_SCENARIO, choices=list(SCENARIOS),
                   help=f"simulator scenario (default {DEFAULT_SCENARIO})")  # fmt: skip
    p.add_argument("--seeds", type=number(1, 1000, integer=True), default=16, help="seeds to run (default 16)")
    p.add_argument("--seed", type=number(0, integer=True), default=0, help="the first seed (default 0)")
    p.add_argument("--seconds", type=number(0.0, 3600.0, above=True), default=30.0,
                   help="world time per seed, s (default 30)")  # fmt: skip
    p.add_argument("--robots", type=number(1, MAX_ROBOTS, integer=True), default=6, help="our robots (default 6)")
    p.add_argument("--opponents", type=number(0, MAX_ROBOTS, integer=True), default=6, help="opponents (default 6)")
    p.add_argument("--game-state", default="RUNNING", choices=GAME_STATES,
                   help="the game state the whole run is played in (default RUNNING)")  # fmt: skip
    p.add_argument("--game-team", choices=GAME_TEAMS, help="--game-state: whose set piece it is")
    p.add_argument("--designated", metavar="X,Y", help="--game-state BALL_PLACEMENT: where the ball goes, m "
                   "(default: a seeded point per seed)")  # fmt: skip
    p.add_argument("--play-first", type=number(0.0, 3600.0), default=fouls.PLAY_FIRST_S,
                   help="--game-state: seconds of RUNNING play before it begins, the ball stopped where play left "
                   f"it (default {fouls.PLAY_FIRST_S:g})")  # fmt: skip
    p.add_argument("--latency", type=number(0.0, 0.1), default=0.0, metavar="S",
                   help="seconds from a frame's capture to its commands taking effect, agents told (default 0; "
                   "a field's vision and radio: 0.03-0.1)")  # fmt: skip
    p.add_argument("--jobs", type=number(1, 64, integer=True), default=2, help="worker processes (default 2)")
    p.add_argument("--json", action="store_true", help="also print the rows as one JSON object (last line)")
    p.set_defaults(run=fouls.main)


def _game(which) -> None:
    p = which.add_parser("game", help="seeded games against the built-in opponents with the built-in referee: "
                         "goals, shots, passes, set pieces, fouls, rule events (lockstep)")  # fmt: skip
    p.add_argument("--seeds", type=number(1, 1000, integer=True), default=16, help="games (default 16)")
    p.add_argument("--seed", type=number(0, integer=True), default=0, help="the first seed (default 0)")
    p.add_argument("--seconds", type=number(0.0, 3600.0, above=True), default=120.0,
                   help="world time per game, s (default 120)")  # fmt: skip
    p.add_argument("--robots", type=number(1, MAX_ROBOTS, integer=True), default=6, help="our robots (default 6)")
    p.add_argument("--opponents", type=number(0, MAX_ROBOTS, integer=True), default=6, help="opponents (default 6)")
    p.add_argument("--force-start", action="store_true", help="instead: our team alone, a stationary seeded ball, "
                   "a force start; seconds to the first goal (of 10)")  # fmt: skip
    p.add_argument("--placement", action="store_true", help="instead: our ball placement from the corners, the "
                   "touch lines and beside the goals to the centre and the opposite corner (20 cases, case k on seed "
                   "--seed + k), 3 opponents about")  # fmt: skip
    p.add_argument("--kickoff", choices=("kickoff", "game"), help="instead: our kickoff against this scenario's "
                   "opponents (kickoff: keeper and random walkers; game: their strikers at the centre circle too); "
                   "seconds to RUNNING (of 11) and whether the first pass was completed")  # fmt: skip
    p.add_argument("--penalty", action="store_true", help="instead: our penalty from the mark against the game "
                   "scenario's keeper (the others behind the ball); seconds to PENALTY and to our goal "
                   "(of 10)")  # fmt: skip
    p.add_argument("--jobs", type=number(1, 64, integer=True), default=2, help="worker processes (default 2)")
    p.add_argument("--json", action="store_true", help="also print the rows as one JSON object (last line)")
    p.set_defaults(run=game.main)


def _goals(which) -> None:
    p = which.add_parser("goals", help="one robot sent to seeded random goals among moving opponents (lockstep)")
    p.add_argument("--goals", type=number(1, 10000, integer=True), default=200, help="goals in all (default 200)")
    p.add_argument("--seeds", type=number(1, 1000, integer=True), default=4, help="runs the goals are shared among "
                   "(default 4)")  # fmt: skip
    p.add_argument("--seed", type=number(0, 2**31, integer=True), default=0, help="the first seed (default 0)")
    p.add_argument("--jobs", type=number(1, 64, integer=True), default=2, help="worker processes (default 2)")
    p.add_argument("--json", action="store_true", help="also print every goal's outcome as one JSON line")
    p.set_defaults(run=goals.main)


def _challenge(which) -> None:
    p = which.add_parser("challenge", help="the 2025 obstacle-avoidance challenge's example scenarios")
    p.add_argument(
        "--via",
        default="lockstep",
        choices=("lockstep", "ssl", "native"),
        help="lockstep (default): one process; ssl: team-planner sim --via ssl (SSL-Vision, tracker, "
        "bridge on loopback); native: team-planner sim",
    )
    p.add_argument("--json", action="store_true", help="also print both trials as one JSON line")
    p.set_defaults(run=challenge.main)

"""``team-planner world-model``: step the built-in simulator and publish the world over Zenoh.

The process owns the team's picture of the field. Each frame it applies the newest valid command
of each robot (:class:`transport.Latest` per robot, checked in this loop), steps the simulator,
publishes a :class:`WorldState` and the contact events, and sleeps to the next tick of a real-time
clock scaled by ``--speed``. Every bad message is counted; at most one a second per robot is
logged and published as a ``rejected_message`` event. None stops the process or displaces a good
command.
"""

from __future__ import annotations

import argparse
import json
import math
import socket
import sys
import time
from dataclasses import replace
from functools import partial

from team_planner import transport
from team_planner.planning.protocol import (
    GAME_STATES,
    GAME_TEAMS,
    Event,
    Field,
    ProtocolError,
    Senders,
    decode_command,
    encode,
    game_problem,
)
from team_planner.transport.options import DURATION_HELP, number
from team_planner.world_model.frames import DEFAULT_HORIZON_S, event_of, field_of, with_virtual_line, world_state
from team_planner.world_model.game import Match, officiate, score_text
from team_planner.world_model.referee import Game, ball_in_play
from team_planner.world_model.scenarios import DEFAULT_SCENARIO, MAX_ROBOTS, SCENARIOS, make_sim
from team_planner.world_model.ssl_io import SslIO
from team_planner.world_model.vision_source import parse_address, replay_log, serve_vision

MAX_RATE_HZ = 128.0
PHYSICS_STEP_S = 1.0 / 240.0  # the simulator never integrates coarser than this
START_TIMEOUT_S = 60.0  # --wait-agents: agents on a loaded 2-core machine take a few seconds each
SOURCES = ("sim", "ssl-vision", "ssl-tracker", "log")
VISION_ADDRESS = "224.5.23.2:10006"  # a real field's SSL-Vision multicast group (simulators: port 10020)
REFEREE_ADDRESS = "224.5.23.1:10003"  # the game controller's multicast group
TRACKER_ADDRESS = "224.5.23.2:10010"  # trackers' (autorefs') multicast group


def add_parser(commands) -> None:
    p = commands.add_parser("world-model", help="run the built-in simulator and publish the world state")
    p.add_argument(
        "--rate", type=number(1.0, 240.0), default=60.0, help="frames per second of world time (default 60, max 128)"
    )
    p.add_argument("--scenario", default=DEFAULT_SCENARIO, choices=list(SCENARIOS),
                   help=f"start positions and opponents' behaviour (default {DEFAULT_SCENARIO})")  # fmt: skip
    p.add_argument("--robots", type=number(1, MAX_ROBOTS, integer=True), default=6,
                   help=f"our robots, 1..{MAX_ROBOTS} (default 6)")  # fmt: skip
    p.add_argument("--opponents", type=number(0, MAX_ROBOTS, integer=True), default=6,
                   help=f"opponents, 0..{MAX_ROBOTS} (default 6)")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="seed of the scenario and the random walks")
    p.add_argument(
        "--speed", type=number(0.0, 100.0, above=True), default=1.0, help="world time per wall-clock second (default 1)"
    )
    p.add_argument("--duration", type=number(0.0), default=0.0, help=DURATION_HELP)
    p.add_argument("--horizon", type=number(0.0, 10.0), default=DEFAULT_HORIZON_S, help="opponent sweep horizon, s")
    p.add_argument("--latency", type=number(0.0, 1.0), default=0.0, help="simulated command latency, s")
    p.add_argument("--keeper", type=number(0, 15, integer=True), default=0, help="our keeper's id (default 0)")
    p.add_argument("--game-state", default="RUNNING", choices=GAME_STATES,
                   help="the game state to publish (until a referee message says otherwise)")  # fmt: skip
    p.add_argument("--game-team", choices=GAME_TEAMS, help="--game-state: whose set piece it is")
    p.add_argument("--designated", metavar="X,Y", help="--game-state BALL_PLACEMENT: where the ball goes, m")
    p.add_argument("--virtual-line", type=id_pair, metavar="A,B",
                   help="a line between their robots A and B (ids) that ours must not touch, published as one "
                        "more opponent (the 2025 obstacle challenge's)")  # fmt: skip
    p.add_argument("--game", action="store_true", dest="play_game",
                   help="--source sim: play a game: the built-in referee scores goals, calls the ball out and "
                        "restarts play (placing the ball itself); --game-state is where it starts")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print the final summary as one JSON line")
    p.add_argument(
        "--wait-agents",
        type=number(0, MAX_ROBOTS, integer=True),
        default=0,
        help="start once this many agents are live (default 0)",
    )
    p.add_argument("--wait-recorder", action="store_true", help="and a recorder (so it records the first frame)")
    p.add_argument(
        "--source", default="sim", choices=SOURCES, help="the built-in simulator (default), SSL-Vision or a log"
    )
    p.add_argument("--log", help="--source log: an SSL log file (.log or .log.gz) to replay at --speed")
    p.add_argument("--log-objects", default="vision", choices=("vision", "tracker"),
                   help="--source log: objects from the raw vision records (tracked here) or tracker ones")  # fmt: skip
    p.add_argument("--emit", nargs=2, metavar=("ssl-vision", "HOST:PORT"),
                   help="--source sim: send the frames as SSL-Vision packets (4 cameras, noise, dropouts) there "
                        "instead of publishing them")  # fmt: skip
    p.add_argument("--control-address", help="--source sim: take RobotControl commands on this HOST:PORT (UDP)")
    p.add_argument("--vision-address", default=VISION_ADDRESS, help=f"SSL-Vision HOST:PORT (default {VISION_ADDRESS})")
    p.add_argument("--tracker-address", default=TRACKER_ADDRESS, help=f"--source ssl-tracker: HOST:PORT "
                   f"(default {TRACKER_ADDRESS})")  # fmt: skip
    p.add_argument("--referee-address", default=REFEREE_ADDRESS,
                   help=f"game controller HOST:PORT, or none (default {REFEREE_ADDRESS})")  # fmt: skip
    p.add_argument("--interface", default="0.0.0.0", help="IP of the interface a multicast group is joined on")
    p.add_argument("--our-color", default="blue", choices=("blue", "yellow"), help="our team's colour in vision")
    p.add_argument("--our-side", default="negative", choices=("negative", "positive"),
                   help="the half of the field our goal is on in vision's frame (default negative)")  # fmt: skip
    transport.add_arguments(p)
    p.set_defaults(run=run)


def id_pair(text: str) -> tuple[int, int]:
    """``--virtual-line A,B``: two different robot ids, 0..15."""
    try:
        a, b = (int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected two robot ids A,B, got {text!r}") from None
    if not (0 <= a <= 15 and 0 <= b <= 15) or a == b:
        raise argparse.ArgumentTypeError(f"expected two different robot ids in 0..15, got {text!r}")
    return a, b


def game_of(args) -> Game:
    """The game state of ``--game-state``, ``--game-team`` and ``--designated``; ValueError if they clash."""
    designated = None
    if args.designated is not None:
        try:
            x, y = (float(v) for v in args.designated.split(","))
        except ValueError:
            raise ValueError(f"--designated: expected X,Y in metres, got {args.designated!r}") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"--designated: expected finite X,Y, got {args.designated!r}")
        designated = complex(x, y)
    if (problem := game_problem(args.game_state, args.game_team, designated)) is not None:
        raise ValueError(problem.replace("world.game_team", "--game-team").replace("world.designated_position",
                                                                                    "--designated"))  # fmt: skip
    return Game(args.game_state, args.game_team, designated)


def run(args) -> int:
    try:
        args.game = game_of(args)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.play_game and (args.emit or args.source != "sim"):
        print("error: --game: the built-in referee plays with the built-in simulator over Zenoh (no --emit)",
              file=sys.stderr)  # fmt: skip
        return 2
    if args.source != "sim":
        return _run_vision(args)
    if not 0 < args.rate <= MAX_RATE_HZ or not math.isfinite(args.speed) or args.speed <= 0:
        print(f"error: --rate must be in (0, {MAX_RATE_HZ:g}] and --speed > 0", file=sys.stderr)
        return 2
    if args.wait_agents < 0:
        print(f"error: --wait-agents must be >= 0, got {args.wait_agents}", file=sys.stderr)
        return 2
    try:
        if args.emit is not None:
            if args.emit[0] != "ssl-vision":
                raise ValueError(f"--emit: only ssl-vision is known, got {args.emit[0]!r}")
            parse_address(args.emit[1])
        if args.control_address is not None:
            parse_address(args.control_address)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        sim = make_sim(
            args.scenario, args.robots, args.opponents, args.seed, command_latency_s=args.latency, keeper_id=args.keeper
        )
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    keys = transport.keys_from_args(args)
    with transport.session_from_args(args) as session:
        summary = _serve(session, sim, keys, args)
    print(_summary_line(summary))
    if args.json:
        print(json.dumps(summary))
    return 0


def _run_vision(args) -> int:
    """``--source ssl-vision`` or ``log``: the tracked world from SSL datagrams
    (:mod:`team_planner.world_model.vision_source`)."""
    if not 0 < args.rate <= MAX_RATE_HZ or args.duration < 0 or not (math.isfinite(args.speed) and args.speed > 0):
        print(f"error: --rate must be in (0, {MAX_RATE_HZ:g}], --duration >= 0 and --speed > 0", file=sys.stderr)
        return 2
    why = _source_problem(args)
    if why:
        print(f"error: {why}", file=sys.stderr)
        return 2
    keys = transport.keys_from_args(args)
    serve = replay_log if args.source == "log" else serve_vision
    with transport.session_from_args(args) as session:
        summary = serve(session, keys, args, Field.division_a())  # until a geometry packet comes
    print(
        f"{args.source}: {summary['packets']} vision packets, {summary['frames']} world frames, "
        f"{summary['rejected']} rejected, {summary['dropped_detections']} detections dropped, "
        f"{summary['geometry']} geometry and {summary['referee']} referee packets"
    )
    if args.json:
        print(json.dumps(summary))
    return 1 if summary.get("log_error") else 0


def _source_problem(args) -> str:
    """What is wrong with the options of ``--source ssl-vision`` or ``log``, or ''."""
    if args.source == "log":
        if not args.log:
            return "--source log needs --log FILE"
        try:
            with open(args.log, "rb"):
                return ""
        except OSError as exc:
            return f"--log: {exc}"
    own = ("--tracker-address", args.tracker_address) if args.source == "ssl-tracker" else (
        "--vision-address", args.vision_address)  # fmt: skip
    for option, value in (own, ("--referee-address", args.referee_address)):
        if value != "none" or option != "--referee-address":
            try:
                parse_address(value)
            except ValueError as exc:
                return f"{option}: {exc}"
    try:
        socket.inet_aton(args.interface)
    except OSError:
        return f"--interface: expected an IPv4 address, got {args.interface!r}"
    return ""


def _serve(session, sim, keys, args) -> dict:
    stop = transport.stop_event()
    token = transport.token(session, keys.alive("world-model", "sim"))
    world_pub = transport.publisher(session, keys.world)
    events_pub = transport.publisher(session, keys.events)
    log = transport.RateLimitedLog(sys.stderr)
    rejects: list[tuple[int, Exception]] = []  # (robot, why) of each bad command since the last frame
    senders = Senders()
    inboxes = {
        int(i): transport.Latest(session, keys.command(int(i)), partial(_checked_command, int(i), senders=senders),
                                 partial(lambda robot_id, why: rejects.append((robot_id, why)), int(i)))
        for i in sim.robot_ids
    }  # fmt: skip
    ssl_io = SslIO(args, sim, field_of(sim)) if args.emit or args.control_address else None
    field = field_of(sim)
    shapes: dict = {}  # the opponents' swept shapes, solved once each (offset.swept_rows)
    dt = 1.0 / args.rate
    substeps = max(1, math.ceil(dt / PHYSICS_STEP_S - 1e-9))
    stats = {"frames": 0, "commands": 0, "rejected": 0, "overruns": 0}
    _wait_for_team(session, keys, args, stop, log)
    start = time.monotonic()
    clock = transport.Ticker(dt / args.speed)
    frame, game = 0, args.game
    match = Match(game) if args.play_game else None  # the built-in referee's game
    published_s = None  # wall time the last frame went out
    # duration x speed of world time: duration wall seconds where the machine keeps pace, and every
    # frame of it (the clock waits for an overrun, never skips a frame: a run's frames are exact)
    while not stop.is_set() and (args.duration <= 0 or sim.time_s < args.duration * args.speed - 1e-9):
        if ssl_io is not None and ssl_io.control is not None:
            ssl_io.take_commands(sim, log, stats)
        else:
            for robot_id, inbox in inboxes.items():
                _apply(sim, robot_id, inbox.take(), stats, published_s, args.speed, dt)
            _report_rejects(rejects, frame, float(sim.time_s), events_pub, log, stats)
        events = [e for _ in range(substeps) for e in sim.step(dt / substeps, game.state, game.team, game.designated_m)]
        frame += 1
        if ssl_io is not None and ssl_io.vision is not None:
            ssl_io.send_frame(sim, frame)
        else:
            if match is not None:
                match = officiate(match, sim, field)
                game = match.game
                _report_call(match, frame, float(sim.time_s), events_pub)
            else:
                game = ball_in_play(game, complex(sim.ball_position_m))
            state = with_virtual_line(world_state(sim, frame, keys.team, 0.0, args.horizon, game, field, shapes),
                                      args.virtual_line)  # fmt: skip
            published_s = time.time()  # stamped as late as it can be
            world_pub.put(encode(replace(state, publish_time_s=published_s)))
        for event in events:
            events_pub.put(encode(event_of(event, frame, keys.team)))
        stats["frames"] = frame
        stats["overruns"] += clock.sleep()
    wall = time.monotonic() - start
    token.undeclare()
    if ssl_io is not None:
        ssl_io.close()
    return {
        **stats,
        **({"score": {"ours": match.ours, "theirs": match.theirs}} if match is not None else {}),
        "world_time_s": round(float(sim.time_s), 6),
        "wall_time_s": round(wall, 3),
        "frame_rate_hz": round(frame / wall, 2) if wall > 0 else 0.0,
        "contacts": sim.totals,
    }


def _report_call(match: Match, frame: int, time_s: float, events_pub) -> None:
    """The referee's call of this frame, if any, as an event: ``goal`` or ``referee``."""
    if match.call.startswith("goal"):
        scorer = match.call.split()[1]
        events_pub.put(encode(Event("goal", frame, time_s, (), f"{scorer} scored: {score_text(match)}")))
    elif match.call:
        events_pub.put(encode(Event("referee", frame, time_s, (), match.call)))


def _wait_for_team(session, keys, args, stop, log) -> None:
    """Until ``--wait-agents`` agents (and with ``--wait-recorder`` a recorder) are live, at most
    START_TIMEOUT_S: ``sim`` starts this process beside the agents, so its own start-up overlaps
    theirs, and the first frame still finds every agent listening."""
    if args.wait_agents <= 0 and not args.wait_recorder:
        return
    alive = transport.AliveTracker(session, keys)
    deadline = time.monotonic() + START_TIMEOUT_S
    while not stop.is_set():
        alive.poll()
        recorder = any(kind == "recorder" for kind, _ in alive.live)
        if len(alive.agents()) >= args.wait_agents and (recorder or not args.wait_recorder):
            return
        if time.monotonic() > deadline:
            log("start", f"starting without the team: {len(alive.agents())} of {args.wait_agents} agents live")
            return
        time.sleep(0.005)


def _checked_command(robot_id: int, payload: bytes, senders: Senders | None = None):
    """``payload`` decoded as a command for ``robot_id`` and in order from the robot's agent
    (``senders``); ProtocolError if it is not one."""
    command = decode_command(payload)
    if command.robot_id != robot_id:
        raise ProtocolError(f"command for robot {command.robot_id} published on robot {robot_id}'s key")
    if senders is not None:
        senders.admit(command, time.monotonic())
    return command


def _apply(sim, robot_id: int, command, stats, published_s, speed, dt_s) -> None:
    """Apply one robot's newest valid command (None: none came since the last frame)."""
    if command is None:
        return
    late_s = command_delay_s(published_s, command.publish_time_s, speed, dt_s)
    sim.command(robot_id, command.forward_speed_mps, command.yaw_rate_radps, sim.time_s + late_s, command.kick_mps,
                command.chip, command.dribbler)  # fmt: skip
    stats["commands"] += 1


def _report_rejects(rejects: list, frame: int, time_s: float, events_pub, log, stats) -> None:
    """Count every rejected command; log and publish them as events at most once a second per robot
    (a flood of bad commands must not become a flood of log lines and events), then forget them."""
    for robot_id, why in rejects:
        stats["rejected"] += 1
        line = log(f"rejected {robot_id}", f"world-model: robot {robot_id} command rejected: {why}")
        if line is not None:
            events_pub.put(encode(Event("rejected_message", frame, time_s, (robot_id,), line[:256])))
    rejects.clear()


def command_delay_s(frame_sent_s: float | None, command_sent_s: float, speed: float, dt_s: float) -> float:
    """World seconds after the last frame at which a command sent at wall time ``command_sent_s``
    takes effect; the frame went out at wall time ``frame_sent_s`` (None: no frame yet).

    The simulator steps a whole frame at once, at the tick, so a command that came 8 ms after the
    frame would otherwise act from the frame's own instant: a world with no latency, while the
    agents plan from where the robot will be once the command lands (as on a real field). The
    send time stands for the arrival (on one host the trip back is well under a substep); a clock
    skew between hosts is bounded to the frame.
    """
    if frame_sent_s is None:
        return 0.0
    return min(max((command_sent_s - frame_sent_s) * speed, 0.0), dt_s)


def _summary_line(s: dict) -> str:
    contacts = ", ".join(f"{k} {v}" for k, v in s["contacts"].items()) or "none"
    return (
        f"world-model: {s['frames']} frames over {s['world_time_s']:.2f} s world time in {s['wall_time_s']:.2f} s "
        f"({s['frame_rate_hz']:.1f} frames/s), {s['commands']} commands applied, {s['rejected']} rejected, "
        f"{s['overruns']} overruns; contacts: {contacts}"
    )

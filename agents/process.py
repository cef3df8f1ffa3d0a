"""``team-planner agent --robot ID``: one robot's planner as its own process on Zenoh.

The loop takes the newest world frame from a ring channel of size 1 (never a backlog), answers
it with one :class:`RobotCommand`, and commands a stop (status STALE) while frames stay away
longer than the timeout. A malformed frame is counted and logged; the last good one is kept.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time

import numpy as np

from agents.core import MODES, Agent, AgentConfig
from team_planner import coordination
from team_planner.cli import network
from team_planner.cli.bench import percentiles
from team_planner.protocol import Event, ProtocolError, decode_assignment, decode_world, encode


def add_parser(commands) -> None:
    p = commands.add_parser("agent", help="run the planner of one robot")
    p.add_argument("--robot", type=int, required=True, help="the robot id this agent drives")
    p.add_argument("--planner", choices=MODES, default="robust", help="planner mode (default robust)")
    p.add_argument("--stale-timeout", type=float, default=0.1, help="stop when no frame came for this long, s")
    p.add_argument("--duration", type=float, default=0.0, help="exit after this many wall-clock seconds (0: never)")
    p.add_argument("--json", action="store_true", help="print the final summary as one JSON line")
    network.add_arguments(p)
    p.set_defaults(run=run)


def run(args) -> int:
    try:
        agent = Agent(AgentConfig(args.robot, args.planner, stale_timeout_s=args.stale_timeout))
        keys = network.keys_from_args(args)
        keys.command(args.robot)
    except (ValueError, ProtocolError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    with network.open_session(network.config_from_args(args)) as session:
        summary = _serve(session, agent, keys, args)
    print(
        f"agent {args.robot}: {summary['commands']} commands for {summary['frames']} frames, "
        f"{summary['stale_stops']} stale stops, {summary['rejected']} rejected frames, "
        f"compute p50 {summary['compute_ms_p50']:.2f} ms p99 {summary['compute_ms_p99']:.2f} ms "
        f"(CPU p50 {summary['cpu_ms_p50']:.2f} ms)"
    )
    if args.json:
        print(json.dumps(summary))
    return 0


def _serve(session, agent: Agent, keys, args) -> dict:
    stop = network.stop_event()
    token = session.liveliness().declare_token(keys.alive("agent", str(args.robot)))
    world = network.Latest(session, keys.world)
    alive = network.AliveTracker(session, keys)
    publisher = session.declare_publisher(keys.command(args.robot))
    team_assignment = network.Latest(session, keys.assignment)
    assignment_pub = session.declare_publisher(keys.assignment)
    team_previous = None
    events = session.declare_publisher(keys.events)
    log = network.RateLimitedLog(sys.stderr)
    stats = {"frames": 0, "commands": 0, "stale_stops": 0, "rejected": 0}
    compute_s: list[float] = []
    cpu_s: list[float] = []  # the same frames in CPU time: wall minus waiting for a core
    last_frame, last_seen = 0, time.monotonic()
    stale_sent = 0.0
    end = time.monotonic() + args.duration if args.duration > 0 else float("inf")
    timeout = agent.config.stale_timeout_s
    compute_ema = 0.0
    while not stop.is_set() and time.monotonic() < end:
        payload = world.wait(min(timeout, max(last_seen + timeout - time.monotonic(), 0.001), 0.05))
        now = time.monotonic()
        if payload is None:
            silence = now - last_seen
            if silence >= timeout and now - stale_sent >= timeout:
                publisher.put(encode(_stamped(agent.stale(last_frame, silence), 0.0)))
                stats["stale_stops"] += 1
                if not stale_sent:
                    events.put(encode(Event("stale_world", last_frame, 0.0, (args.robot,), f"{silence:.3f} s silent")))
                stale_sent = now
            continue
        start, cpu_start = time.perf_counter(), time.thread_time()
        try:
            frame = decode_world(payload)
        except ProtocolError as exc:
            stats["rejected"] += 1
            log("rejected", f"agent {args.robot}: world frame rejected: {exc}")
            continue
        alive.poll()
        team_previous = _newest_assignment(team_assignment, team_previous, log, stats)
        live = alive.agents() | {args.robot}
        # the command takes effect after the frame's trip here, our compute and the trip back
        trip = min(max(time.time() - frame.publish_time_s, 0.0), 0.05)
        command = agent.on_world(frame, live, team_previous, 2 * trip + compute_ema)
        elapsed = time.perf_counter() - start
        publisher.put(encode(_stamped(command, elapsed)))
        if agent.assignment is not None and agent.publishes(live):
            assignment_pub.put(encode(coordination.to_wire(agent.assignment, frame.frame)))
        compute_s.append(elapsed)
        cpu_s.append(time.thread_time() - cpu_start)
        compute_ema = 0.9 * compute_ema + 0.1 * elapsed
        stats["frames"] += 1
        stats["commands"] += 1
        last_frame, last_seen, stale_sent = frame.frame, now, 0.0
    token.undeclare()
    return {**stats, **_percentiles_ms(compute_s, "compute"), **_percentiles_ms(cpu_s, "cpu")}


def _newest_assignment(latest, previous, log, stats):
    """The team's newest published assignment, or ``previous`` if none (or a bad one) came."""
    payload = latest.take()
    if payload is None:
        return previous
    try:
        return coordination.from_wire(decode_assignment(payload))
    except ProtocolError as exc:
        stats["rejected"] += 1
        log("assignment", f"assignment rejected: {exc}")
        return previous


def _stamped(command, compute_s: float):
    return dataclasses.replace(command, compute_time_s=compute_s, publish_time_s=time.time())


def _percentiles_ms(samples: list[float], name: str) -> dict:
    return {f"{name}_ms_{q}": v or 0.0 for q, v in percentiles(1e3 * np.asarray(samples)).items()}

"""``team-planner agent --robot ID [--robot ID ...]``: the planners of one or several robots as one process on Zenoh.

Each robot keeps its own :class:`Agent` (its own state), its own liveliness token and its own
command publisher; the process receives each world frame once, decodes it once and answers it for
every robot it hosts, in the order given. One process for several robots saves the per-process
cost of the transport (a Zenoh session's threads and a wake-up per frame), which on a small
machine is more than a cheap planner's own.

The loop takes the newest valid world frame (:class:`transport.Latest`: never a backlog, and a
malformed frame, counted and logged, never displaces a good one), answers it with one
:class:`RobotCommand` per robot (stamped with the robot's ``source_id`` and next ``seq``), and
commands a stop (status STALE) while frames stay away longer than the timeout or come older than
``--max-age``. A team's own strategy may put a :class:`~team_planner.planning.protocol.Goal` on a robot's
goal key: the agent follows the newest valid one until its ``valid_s`` has passed since it came,
then the formation again (the command's reason says which). The numba
kernels are compiled (or loaded from the on-disk cache) before any token is declared, so a live
agent never stalls on a compilation.
"""

from __future__ import annotations

import dataclasses
import json
import secrets
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from team_planner import transport
from team_planner.agents.core import MODES, Agent, AgentConfig, answer_together
from team_planner.planning import coordination, scene
from team_planner.planning.protocol import (
    Event,
    ProtocolError,
    Senders,
    decode_assignment,
    decode_goal,
    decode_world,
    encode,
)
from team_planner.planning.stats import Samples, percentiles
from team_planner.transport.options import DURATION_HELP, number

MAX_WAIT_S = 0.1  # the longest nap between two looks at the clock (duration, stale stops)
# A frame that comes steadily but late (a slow link, a router that held it) is no fresher for it:
# past this age the robot stops instead of planning on where things were (tests/test_faults.py)
MAX_AGE_S = 0.25


def add_parser(commands) -> None:
    p = commands.add_parser("agent", help="run the planner of one robot (or of several, in one process)")
    p.add_argument("--robot", type=number(0, 15, integer=True), action="append", required=True, metavar="ID",
                   help="a robot this process drives; repeat it to host several robots in one process")  # fmt: skip
    p.add_argument("--planner", choices=MODES, default="robust", help="planner mode (default robust)")
    p.add_argument(
        "--stale-timeout", type=number(0.001, 10.0), default=0.1, help="stop when no frame came for this long, s"
    )
    p.add_argument("--max-age", type=number(0.0, 10.0), default=MAX_AGE_S, metavar="S",
                   help=f"a frame published longer ago than this is stale, not planned on (default {MAX_AGE_S:g} s; "
                        "needs the hosts' clocks in sync to well within it; 0: off)")  # fmt: skip
    p.add_argument("--duration", type=number(0.0), default=0.0, help=DURATION_HELP)
    p.add_argument("--json", action="store_true", help="print the final summary as one JSON line")
    transport.add_arguments(p)
    p.set_defaults(run=run)


@dataclass
class Hosted:
    """One robot's agent in this process: its planner, its publisher and its figures."""

    agent: Agent
    publisher: object
    compute_ema_s: float = 0.0  # frame receipt to this robot's command, smoothed: the delay it plans for
    # who sends this robot's commands (a receiver refuses a second agent) and their count (and replays)
    source_id: int = field(default_factory=lambda: secrets.randbits(63))
    seq: int = 0
    commands: int = 0
    stale_stops: int = 0
    # bounded (team_planner.planning.stats.Samples): a list per frame grew an agent ~30 MB an hour
    compute_s: Samples = field(default_factory=Samples)  # frame receipt to this robot's command published
    cpu_s: Samples = field(default_factory=Samples)  # CPU of this robot's own planning and publishing

    @property
    def robot_id(self) -> int:
        return self.agent.config.robot_id

    def summary(self) -> dict:
        return {
            "commands": self.commands,
            "stale_stops": self.stale_stops,
            **_percentiles_ms(self.compute_s, "compute"),
            **_percentiles_ms(self.cpu_s, "cpu"),
        }


def run(args) -> int:
    robots = list(args.robot)
    try:
        if len(set(robots)) != len(robots):
            raise ValueError(f"each --robot once, got {robots}")
        agents = [Agent(AgentConfig(i, args.planner, stale_timeout_s=args.stale_timeout)) for i in robots]
        keys = transport.keys_from_args(args)
        for i in robots:
            keys.command(i)
    except (ValueError, ProtocolError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    warm_up_s = warmed_up_s()  # before the session, so no token is live while kernels compile
    with transport.session_from_args(args) as session:
        summary = _serve(session, agents, keys, args)
    summary["warm_up_s"] = round(warm_up_s, 3)
    for robot, s in summary["robots"].items():
        print(
            f"agent {robot}: {s['commands']} commands for {summary['frames']} frames, "
            f"{s['stale_stops']} stale stops, {summary['rejected']} rejected and {summary['too_old']} too old frames, "
            f"compute p50 {s['compute_ms_p50']:.2f} ms p99 {s['compute_ms_p99']:.2f} ms "
            f"(CPU p50 {s['cpu_ms_p50']:.2f} ms)"
        )
    if args.json:
        print(json.dumps(summary))
    return 0


def warmed_up_s() -> float:
    """:func:`scene.warm_up` for the kernels robust agents run, timed: seconds."""
    start = time.perf_counter()
    scene.warm_up(paper=False)
    return time.perf_counter() - start


def _serve(session, agents: list[Agent], keys, args) -> dict:
    """Answer world frames until stopped; the process's figures, with one entry per robot under ``robots``."""
    stop = transport.stop_event()
    log = transport.RateLimitedLog(sys.stderr)
    stats = {"frames": 0, "rejected": 0, "too_old": 0, "goals": 0}
    decode_s = Samples()
    received = _Received(decode_s)
    ids = sorted(a.config.robot_id for a in agents)
    world = transport.Latest(session, keys.world, received.decode,
                             transport.rejecter(stats, log, "world", f"agents {ids}: world frame"))  # fmt: skip
    alive = transport.AliveTracker(session, keys)
    team_assignment = transport.Latest(session, keys.assignment, decode_assignment,
                                       transport.rejecter(stats, log, "assignment", "assignment"))  # fmt: skip
    assignment_pub = transport.publisher(session, keys.assignment)
    events = transport.publisher(session, keys.events)
    hosted = [Hosted(a, transport.publisher(session, keys.command(a.config.robot_id))) for a in agents]
    orders = Orders(session, keys, ids, stats, log)
    # the tokens last: whoever waits for them (sim starts the world model then) finds us subscribed
    tokens = [transport.token(session, keys.alive("agent", str(i))) for i in ids]
    frame_cpu_s = Samples()  # CPU of a whole frame: the decode and every robot's answer
    team_previous = None
    last_frame, last_seen, stale_sent = 0, time.monotonic(), 0.0
    end = time.monotonic() + args.duration if args.duration > 0 else float("inf")
    timeout = args.stale_timeout
    while not stop.is_set() and time.monotonic() < end:
        until_stale = last_seen + timeout - time.monotonic()
        frame = world.wait(min(until_stale if until_stale > 0 else timeout, MAX_WAIT_S))
        now = time.monotonic()
        if frame is not None and _too_old(frame, args.max_age, stats, log, ids):
            frame = None
        if frame is None:
            silence = now - last_seen
            if silence >= timeout and now - stale_sent >= timeout:
                _stale_stops(hosted, events, last_frame, silence, first=not stale_sent)
                stale_sent = now
            continue
        start, cpu_start = received.at_s, received.cpu_s  # the frame's own work from its decode on
        alive.poll()
        team_previous = _team_assignment(team_assignment.take(), team_previous)
        live = alive.agents() | set(ids)
        # a command takes effect after the frame's trip here, our work and the trip back
        trip = min(max(time.time() - frame.publish_time_s, 0.0), 0.05)
        _answer(hosted, frame, live, team_previous, 2 * trip, start, assignment_pub, orders.holding(now))
        frame_cpu_s.append(time.thread_time() - cpu_start)
        stats["frames"] += 1
        last_frame, last_seen, stale_sent = frame.frame, now, 0.0
    for token in tokens:
        token.undeclare()
    world.close()
    orders.close()
    return {
        **stats,
        "stale_stops": sum(h.stale_stops for h in hosted),
        **_percentiles_ms(decode_s, "decode"),
        **_percentiles_ms(frame_cpu_s, "frame_cpu"),
        # one robot: its figures at the top level too, as before several robots could share a process
        **(hosted[0].summary() if len(hosted) == 1 else {}),
        "robots": {str(h.robot_id): h.summary() for h in hosted},
    }


def _answer(hosted: list[Hosted], frame, live: set[int], team_previous, trips_s: float, received: float, pub,
            goals: dict | None = None) -> None:  # fmt: skip
    """Every hosted robot's command for ``frame``, published; the team's assignment too (on
    ``pub``) if one of them is its publisher. One scene for all of them, and the field players
    planned in one kernel call (:func:`team_planner.agents.core.answer_together`); ``goals``: the goals that
    hold, by robot."""
    cpu_start = time.thread_time()
    agents = [h.agent for h in hosted]
    scene = agents[0].scene(frame)
    delays = [trips_s + h.compute_ema_s for h in hosted]
    commands = answer_together(agents, frame, live, team_previous, delays, scene, goals)
    cpu_each = (time.thread_time() - cpu_start) / len(hosted)  # planned together: a share each
    for h, command in zip(hosted, commands, strict=True):
        elapsed = time.perf_counter() - received  # includes the decode and the robots published before
        h.publisher.put(encode(_stamped(h, command, elapsed)))
        if h.agent.assignment is not None and h.agent.publishes(live):
            pub.put(encode(coordination.to_wire(h.agent.assignment, frame.frame)))
        h.compute_s.append(elapsed)
        h.cpu_s.append(cpu_each)
        h.compute_ema_s = 0.9 * h.compute_ema_s + 0.1 * elapsed
        h.commands += 1


def _stale_stops(hosted: list[Hosted], events, last_frame: int, silence_s: float, first: bool) -> None:
    """A stop for every hosted robot; the first time, one event naming them all."""
    for h in hosted:
        h.publisher.put(encode(_stamped(h, h.agent.stale(last_frame, silence_s), 0.0)))
        h.stale_stops += 1
    if first:
        robots = tuple(h.robot_id for h in hosted)
        events.put(encode(Event("stale_world", last_frame, 0.0, robots, f"{silence_s:.3f} s silent")))


def _too_old(frame, max_age_s: float, stats: dict, log, ids) -> bool:
    """Whether ``frame`` was published more than ``max_age_s`` ago (0: never too old); counted and logged."""
    age_s = time.time() - frame.publish_time_s
    if max_age_s <= 0 or age_s <= max_age_s:
        return False
    stats["too_old"] += 1
    log("too old", f"agents {ids}: world frame {frame.frame} is {age_s:.3f} s old, over --max-age {max_age_s:g} "
                   "s: stopping, not planning (clocks out of sync? --max-age 0 turns this off)")  # fmt: skip
    return True


class Orders:
    """The goals of the robots a process hosts: per robot, the newest valid :class:`Goal` while
    it holds (``valid_s`` from its receipt). A goal is rejected (counted in ``stats["rejected"]``,
    logged) when it does not decode, names another robot than its key, is a replay or comes from a
    second strategy while the robot's was heard within ``protocol.SENDER_HOLD_S``."""

    def __init__(self, session, keys, ids, stats: dict, log):
        self._senders, self._stats = Senders("goal", "strategy"), stats
        self._held: dict[int, tuple] = {}  # robot -> (goal, monotonic s it holds until)
        self._inboxes = {i: transport.Latest(session, keys.goal(i), self._checker(i),
                                             transport.rejecter(stats, log, "goal", f"robot {i}: goal"))
                         for i in ids}  # fmt: skip

    def _checker(self, robot: int):
        def check(payload: bytes):
            goal = decode_goal(payload)
            if goal.robot_id != robot:
                raise ProtocolError(f"a goal for robot {goal.robot_id} on robot {robot}'s key")
            self._senders.admit(goal, time.monotonic())
            return goal

        return check

    def holding(self, now_s: float) -> dict:
        """Robot id -> the goal that holds at monotonic ``now_s``."""
        for robot, inbox in self._inboxes.items():
            goal = inbox.take()
            if goal is not None:
                self._held[robot] = (goal, now_s + goal.valid_s)
                self._stats["goals"] += 1
        self._held = {robot: held for robot, held in self._held.items() if held[1] > now_s}
        return {robot: held[0] for robot, held in self._held.items()}

    def close(self) -> None:
        for inbox in self._inboxes.values():
            inbox.close()


class _Received:
    """Decodes world frames for :class:`transport.Latest`, timing each and noting when the last
    good one began (its receipt: where a command's compute time starts)."""

    def __init__(self, decode_s: Samples):
        self._decode_s = decode_s
        self.at_s, self.cpu_s = 0.0, 0.0  # perf_counter and thread_time of the last good frame's decode

    def decode(self, payload: bytes):
        at_s, cpu_s = time.perf_counter(), time.thread_time()
        frame = decode_world(payload)
        self.at_s, self.cpu_s = at_s, cpu_s
        self._decode_s.append(time.perf_counter() - at_s)
        return frame


def _team_assignment(assignment, previous):
    """The team's newest published assignment, or ``previous`` if none (or only bad ones) came."""
    return previous if assignment is None else coordination.from_wire(assignment)


def _stamped(hosted: Hosted, command, compute_s: float):
    """``command`` as it goes out: the compute time, the send time, this agent's id and next seq."""
    hosted.seq += 1
    return dataclasses.replace(command, compute_time_s=compute_s, publish_time_s=time.time(),
                               source_id=hosted.source_id, seq=hosted.seq)  # fmt: skip


def _percentiles_ms(samples: Samples, name: str) -> dict:
    return {f"{name}_ms_{q}": v or 0.0 for q, v in percentiles(1e3 * np.asarray(samples)).items()}

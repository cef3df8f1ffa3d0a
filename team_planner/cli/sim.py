"""``team-planner sim``: the whole team as separate processes on this host, over Zenoh.

An embedded router on a free loopback port (or ``--connect`` to an existing one), one agent
process per robot (or one per ``--agents-per-process`` robots: each robot keeps its own agent,
token and publisher, the process receives and decodes each frame once), then the world model
(started once every agent is live, so no frame goes unanswered for lack of a planner), and
optionally the recorder. The numba kernels are compiled here first, so each agent only loads
them from the on-disk cache. This process watches the team like any other subscriber: every
second it prints the frame rate, commands per frame, the latency from a world frame's
publication to the last agent's command for it, and the contacts; at the end a summary. An agent
whose process exits or whose liveliness token vanishes is reported by robot. Ctrl-C or the end
of the duration stops every child; children also get SIGTERM if this process dies, so none is
left behind.

The watcher stays cheap, so it never limits the team: world frames and events wait in Zenoh's
own queues (no Python on Zenoh's threads) and are read in its loop; only commands run a Python
callback, for their arrival time. Of a world frame it reads only the frame number and the
publication time, of a command the fields its summary shows (:func:`protocol.decode_world_head`,
:func:`protocol.decode_command_head`); the newest world frame is decoded in full only when a robot's distance to
its target is asked for. So it counts as rejected only samples whose type, version or those
fields are wrong.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field

import numpy as np

import transport
from agents.core import MODES
from agents.process import warmed_up_s
from team_planner.protocol import (
    Keys,
    ProtocolError,
    decode_command_head,
    decode_event,
    decode_world,
    decode_world_head,
)
from team_planner.stats import percentiles

START_TIMEOUT_S = 60.0  # agents on a loaded 2-core machine take a few seconds to import and connect
STOP_GRACE_S = 5.0
WATCH_PERIOD_S = 0.02  # the watcher's nap: samples carry their arrival time, so it need not poll fast
PR_SET_PDEATHSIG = 1
MIN_ANSWERED = 0.1  # of the last second's frames, per robot: fewer and the team has stopped hearing it
QUEUE_DEPTH = 4096  # world frames and events waiting for the watcher's loop (it drains every WATCH_PERIOD_S)
LEFT_TEAM = "left the team (its liveliness token vanished)"


def add_parser(commands) -> None:
    p = commands.add_parser("sim", help="run the team: world model, one agent per robot, over Zenoh")
    add_team_arguments(p)
    p.add_argument("--record", metavar="FILE.rrd", help="also run the recorder into this Rerun file")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON line at the end")
    p.add_argument("--quiet", action="store_true", help="no progress line every second")
    p.set_defaults(run=run)


def add_team_arguments(p) -> None:
    p.add_argument("--duration", type=float, default=10.0, help="world time to run, s (default 10)")
    p.add_argument("--robots", type=int, default=6, help="our robots, one agent each, 1..11 (default 6)")
    p.add_argument("--opponents", type=int, default=6, help="opponents, 0..11 (default 6)")
    p.add_argument("--seed", type=int, default=0, help="seed of the scenario (default 0)")
    p.add_argument("--scenario", default="kickoff", help="simulator scenario (default kickoff)")
    p.add_argument("--rate", type=float, default=60.0, help="world frames per second (default 60)")
    p.add_argument("--speed", type=float, default=1.0, help="world time per wall second (default 1)")
    p.add_argument("--planner", default="robust", choices=MODES, help="planner mode (default robust; none: agents "
                   "answer every frame with a stop, the transport floor)")  # fmt: skip
    p.add_argument("--agents-per-process", type=int, default=1, metavar="K", help="robots whose agents share one "
                   "process (default 1: a process per robot)")  # fmt: skip
    p.add_argument("--connect", metavar="ENDPOINT", help="join this router instead of embedding one")
    p.add_argument("--prefix", default="rc", help="key expression prefix (default rc)")
    p.add_argument("--team", default="blue", choices=("blue", "yellow"), help="team colour (default blue)")


def run(args) -> int:
    if args.agents_per_process < 1:
        print(f"error: --agents-per-process must be at least 1, got {args.agents_per_process}", file=sys.stderr)
        return 2
    summary = run_team(args, progress=None if args.quiet else sys.stdout)
    print(summary_line(summary))
    if (hint := short_of_cpu(summary)) is not None:
        print(hint)
    if args.json:
        print(json.dumps(summary))
    return 0 if summary["ok"] else 1


@dataclass
class Watch:
    """What this process sees of the team, frame by frame."""

    robots: int
    published: dict[int, float] = field(default_factory=dict)  # frame -> publish wall time
    answers: dict[int, dict[int, float]] = field(default_factory=dict)  # frame -> robot -> receive time
    last_world_payload: bytes | None = None  # decoded only when asked for (last_world)
    _last_world: tuple = (None, None)  # (payload, its WorldState): the last one decoded
    contacts: dict[str, int] = field(default_factory=dict)
    rejected: int = 0
    stale_stops: int = 0
    first_gap_m: dict[int, float] = field(default_factory=dict)  # robot -> distance to its first target
    target: dict[int, complex] = field(default_factory=dict)  # robot -> its latest target
    lost: dict[int, str] = field(default_factory=dict)  # robot -> why its agent is gone
    rejoined: int = 0  # tokens that vanished and came back (a link that timed out on a starved machine)
    first_answer_s: float | None = None  # wall time of the first command for a world frame

    def gap_m(self, robot_id: int) -> float | None:
        """Distance from the robot (newest world frame) to its latest target, m."""
        world = self.last_world()
        me = next((r for r in world.robots if r.id == robot_id), None) if world is not None else None
        if me is None or robot_id not in self.target:
            return None
        return abs(complex(me.x_m, me.y_m) - self.target[robot_id])

    def last_world(self):
        """The newest world frame in full, or None (none yet, or it does not decode)."""
        payload = self.last_world_payload
        if payload is not None and self._last_world[0] is not payload:
            try:
                self._last_world = (payload, decode_world(payload))
            except ProtocolError:
                self._last_world = (payload, None)
        return self._last_world[1]

    def latencies_ms(self, frames) -> np.ndarray:
        """Publish-to-last-command latency of the frames every agent answered, ms."""
        done = [f for f in frames if len(self.answers.get(f, ())) >= self.robots]
        return np.array([1e3 * (max(self.answers[f].values()) - self.published[f]) for f in done])


def run_team(args, progress=None) -> dict:
    """Start the team, watch it for ``args.duration`` of world time, stop it; the summary dict."""
    begun = time.time()
    keys = Keys(args.prefix, args.team)
    per_process = getattr(args, "agents_per_process", 1)
    if per_process < 1:
        raise ValueError(f"--agents-per-process must be at least 1, got {per_process}")
    timing = {"warm_up_s": warmed_up_s()}  # once here: the agents then load the kernels from the on-disk cache
    router = None
    endpoint = args.connect
    if endpoint is None:
        endpoint = transport.free_loopback_endpoint()
        router = transport.open_router(endpoint)
    children: dict[str, subprocess.Popen] = {}
    hosts = agent_hosts(args.robots, per_process)
    watch = Watch(args.robots)
    died: list[str] = []
    stop = transport.stop_event()
    try:
        # Zenoh's own thread pools, not a small process's (the embedded router's process has them anyway)
        with transport.open_session(transport.make_config("peer", connect=[endpoint]), small=False) as session:
            subs = _subscribe(session, keys)
            alive = transport.AliveTracker(session, keys)
            for name, robots in hosts.items():
                argv = ["agent", *(a for i in robots for a in ("--robot", str(i))), "--planner", args.planner]
                children[name] = _spawn(argv, endpoint, keys)
            if getattr(args, "record", None):
                children["recorder"] = _spawn(["record", "--out", args.record], endpoint, keys)
            _wait_for_team(alive, args.robots, "recorder" in children, children, stop)
            timing["team_ready_s"] = time.time() - begun
            world_args = ["world-model", "--rate", str(args.rate), "--speed", str(args.speed)]
            world_args += ["--duration", str(args.duration), "--robots", str(args.robots)]
            world_args += ["--opponents", str(args.opponents), "--seed", str(args.seed), "--scenario", args.scenario]
            world = children["world model"] = _spawn(world_args, endpoint, keys)
            started = time.monotonic()
            _watch(watch, subs, alive, (children, hosts), world, stop, progress, died)
            wall = time.monotonic() - started
    finally:
        _stop_children(children)
        if router is not None:
            router.close()
    if watch.first_answer_s is not None:
        timing["first_command_s"] = watch.first_answer_s - begun
    return _summary(watch, args, wall, died, children, {k: round(v, 3) for k, v in timing.items()})


def agent_hosts(robots: int, per_process: int) -> dict[str, list[int]]:
    """Agent process name -> the robots it hosts: ``per_process`` consecutive ids each ("agent 3", "agents 0-2")."""
    groups = [list(range(first, min(first + per_process, robots))) for first in range(0, robots, per_process)]
    return {(f"agent {g[0]}" if len(g) == 1 else f"agents {g[0]}-{g[-1]}"): g for g in groups}


def _subscribe(session, keys: Keys) -> dict:
    return {
        "world": transport.Queued(session, keys.world, QUEUE_DEPTH),
        "commands": transport.Stamped(session, keys.commands),  # the latency is measured at their arrival
        "events": transport.Queued(session, keys.events, QUEUE_DEPTH),
    }


def _spawn(argv: list[str], endpoint: str, keys: Keys) -> subprocess.Popen:
    command = [sys.executable, "-m", "team_planner", *argv, "--connect", endpoint]
    command += ["--prefix", keys.prefix, "--team", keys.team]
    log = tempfile.TemporaryFile(mode="w+")  # noqa: SIM115 (a file, not a pipe: a chatty child never blocks on it)
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=log, preexec_fn=_die_with_parent)
    child.log = log
    return child


def last_words(child: subprocess.Popen, lines: int = 3) -> str:
    """The end of a child's stderr (why it died)."""
    child.log.seek(0)
    return " | ".join(child.log.read().strip().splitlines()[-lines:])


def _die_with_parent() -> None:
    """In the child: SIGTERM when the parent dies, so no orphan outlives a killed ``sim``."""
    with contextlib.suppress(OSError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def _wait_for_team(alive, robots: int, recorder: bool, children, stop) -> None:
    """Until every agent (and the recorder, if any) is live, so the first frames are all answered and recorded."""
    deadline = time.monotonic() + START_TIMEOUT_S
    while len(alive.agents()) < robots or (recorder and not any(kind == "recorder" for kind, _ in alive.live)):
        dead = [name for name, child in children.items() if child.poll() is not None]
        if dead or stop.is_set() or time.monotonic() > deadline:
            raise RuntimeError(f"agents did not start: {', '.join(dead) or 'timeout'}")
        alive.poll()
        time.sleep(0.01)


def _watch(watch: Watch, subs, alive, team, world, stop, progress, died) -> None:
    last_print = time.monotonic()
    window_start = 0
    exited: set[str] = set()
    while world.poll() is None and not stop.is_set():
        _drain(watch, subs)
        _casualties(watch, alive, team, world, exited, died)
        if progress is not None and time.monotonic() - last_print >= 1.0:
            frames = sorted(f for f in watch.published if f > window_start)
            print(progress_line(watch, frames, time.monotonic() - last_print), file=progress, flush=True)
            window_start = frames[-1] if frames else window_start
            last_print = time.monotonic()
        time.sleep(WATCH_PERIOD_S)
    time.sleep(0.2)  # the last commands are on their way
    _drain(watch, subs)


def _casualties(watch: Watch, alive, team, world, exited: set[str], died: list[str]) -> None:
    """Record, by robot, agents whose process exited or whose liveliness token vanished."""
    children, hosts = team
    for name, child in children.items():
        if child is world or name in exited or child.poll() is None:
            continue
        exited.add(name)
        reason = f"exit {child.returncode}: {last_words(child)}"
        if name not in hosts:
            died.append(f"{name}: {reason}")
        for robot in hosts.get(name, ()):
            watch.lost[robot] = reason  # says more than the vanished token that may have come first
    for kind, name, joined in alive.poll():
        if kind != "agent" or not name.isdigit():
            continue
        robot = int(name)
        if not joined:
            watch.lost.setdefault(robot, LEFT_TEAM)
        elif watch.lost.get(robot) == LEFT_TEAM:
            del watch.lost[robot]
            watch.rejoined += 1


def _drain(watch: Watch, subs) -> None:
    """Take every sample that arrived."""
    for _, payload, w in _decoded(subs["world"], decode_world_head, watch):
        watch.published[w.frame] = w.publish_time_s
        watch.last_world_payload = payload
    for arrival, _, c in _decoded(subs["commands"], decode_command_head, watch):
        if c.status == "STALE":
            # a stop for want of frames carries the last frame's number but answers nothing: counted
            # as an answer it would move that frame's latency to the stop's arrival (the last frame of
            # every run, ~0.7 s late, once the world model had gone)
            watch.stale_stops += c.frame > 0
            continue
        watch.answers.setdefault(c.frame, {}).setdefault(c.robot_id, arrival)  # the first answer counts
        if c.frame > 0 and watch.first_answer_s is None:
            watch.first_answer_s = arrival
        if c.frame > 0:
            watch.target[c.robot_id] = complex(c.target_x_m, c.target_y_m)
            if c.robot_id not in watch.first_gap_m and (gap := watch.gap_m(c.robot_id)) is not None:
                watch.first_gap_m[c.robot_id] = gap
    for _, _, e in _decoded(subs["events"], decode_event, watch):
        watch.contacts[e.kind] = watch.contacts.get(e.kind, 0) + 1


def _decoded(inbox, decode, watch: Watch):
    """``(arrival_s, payload, message)`` of each good sample in ``inbox``; bad ones are counted."""
    for arrival, payload in inbox.drain():
        try:
            yield arrival, payload, decode(payload)
        except ProtocolError:
            watch.rejected += 1


def progress_line(watch: Watch, frames: list[int], seconds: float) -> str:
    answered = sum(len(watch.answers.get(f, ())) for f in frames)
    lat = watch.latencies_ms(frames)
    p50, p99 = (np.percentile(lat, 50), np.percentile(lat, 99)) if len(lat) else (float("nan"),) * 2
    contacts = sum(v for k, v in watch.contacts.items() if k in CONTACT_KINDS)
    return (
        f"{len(frames) / seconds:6.1f} frames/s  {answered / max(len(frames), 1):4.1f} commands/frame  "
        f"latency p50 {p50:5.2f} ms p99 {p99:5.2f} ms  contacts {contacts}"
    )


CONTACT_KINDS = ("contact_robot_robot", "contact_robot_ball", "left_field", "defense_area")


def _stop_children(children: dict[str, subprocess.Popen]) -> None:
    for child in children.values():
        if child.poll() is None:
            child.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + STOP_GRACE_S
    for child in children.values():
        try:
            child.wait(timeout=max(deadline - time.monotonic(), 0.1))
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()


def _summary(watch: Watch, args, wall_s: float, died: list[str], children, timing: dict) -> dict:
    frames = sorted(watch.published)
    lat = watch.latencies_ms(frames)
    answered_all = len(lat) / max(len(frames), 1)
    per_frame = sum(len(watch.answers.get(f, ())) for f in frames) / max(len(frames), 1)
    codes = {name: child.returncode for name, child in children.items()}
    silent = _silent_robots(watch, frames[-max(int(args.rate), 1) :], args.robots)  # over the last second
    died = [f"agent {robot}: {why}" for robot, why in sorted(watch.lost.items())] + died
    ok = not died and bool(frames) and not silent and codes.get("world model") == 0
    if codes.get("world model") not in (0, None) and "world model" in children:
        died.append(f"world model: exit {codes['world model']}: {last_words(children['world model'])}")
    return {
        "ok": ok,
        "robots": args.robots,
        "agents_per_process": getattr(args, "agents_per_process", 1),
        "rate_hz": args.rate,
        "frames": len(frames),
        "wall_time_s": round(wall_s, 3),
        "frames_answered_by_all": round(answered_all, 4),
        "commands_per_frame": round(per_frame, 3),
        "latency_ms": _percentiles(lat),
        "contacts": {k: watch.contacts.get(k, 0) for k in CONTACT_KINDS},
        "stale_stops": watch.stale_stops,
        "rejected": watch.rejected,
        "died": died,
        "silent": silent,
        "rejoined": watch.rejoined,
        "startup_s": timing,
        "exit_codes": codes,
        "distance_to_target_m": {
            str(i): [round(first, 3), round(watch.gap_m(i) or 0.0, 3)] for i, first in sorted(watch.first_gap_m.items())
        },
    }


def _silent_robots(watch: Watch, frames: list[int], robots: int) -> list[int]:
    """Robots that answered fewer than :data:`MIN_ANSWERED` of ``frames``: the team stopped hearing them.

    An agent short of CPU answers the newest frame it can and skips the others, so a share well
    below 1 is a slow machine, not a dead agent; a robot with (almost) no commands is one.
    """
    counts = [sum(robot in watch.answers.get(f, ()) for f in frames) for robot in range(robots)]
    return [robot for robot, n in enumerate(counts) if n < MIN_ANSWERED * len(frames)]


def _percentiles(lat_ms: np.ndarray) -> dict:
    return percentiles(lat_ms, ("p50", "p99", "max"), 3)


def summary_line(s: dict) -> str:
    lat = s["latency_ms"]
    contacts = ", ".join(f"{k} {v}" for k, v in s["contacts"].items())
    silent = ", ".join(map(str, s["silent"])) or "none"
    verdict = (
        "ok"
        if s["ok"]
        else f"FAILED (died: {', '.join(s['died']) or 'none'}; silent robots: {silent}; exit codes {s['exit_codes']})"
    )
    layout = f" in {-(-s['robots'] // s['agents_per_process'])} processes" if s["agents_per_process"] > 1 else ""
    start = s["startup_s"]
    first = f", first command {start['first_command_s']:.1f} s after start" if "first_command_s" in start else ""
    return (
        f"sim: {s['robots']} agents{layout}, {s['frames']} frames in {s['wall_time_s']:.1f} s{first}, "
        f"{100 * s['frames_answered_by_all']:.1f}% answered by every agent, "
        f"{s['commands_per_frame']:.2f} commands/frame, "
        f"latency p50 {lat['p50']} ms p99 {lat['p99']} ms max {lat['max']} ms; contacts: {contacts}; {verdict}"
    )


def short_of_cpu(s: dict) -> str | None:
    """A hint when the agents skipped many frames though none died: the machine is short of CPU."""
    if s["died"] or s["silent"] or s["commands_per_frame"] >= 0.9 * s["robots"]:
        return None
    share = s["commands_per_frame"] / s["robots"]
    return (
        f"note: each agent answered {100 * share:.0f}% of the frames on average (it takes the newest and "
        f"skips the rest when it falls behind): this machine is short of CPU for {s['robots']} agents at "
        f"{s['rate_hz']:g} Hz; fewer robots or a lower --rate keep up (README, Benchmarks: The team)"
    )


BENCH_CASES = ((6, 60.0), (6, 128.0), (11, 60.0), (11, 128.0))


def add_bench_parser(which) -> None:
    p = which.add_parser("team", help="frame-to-last-command latency of the whole team, separate processes")
    p.add_argument("--seconds", type=float, default=10.0, help="world time per case, s (default 10)")
    p.add_argument("--cases", default=",".join(f"{n}@{r:g}" for n, r in BENCH_CASES), help="AGENTS@HZ list")
    p.add_argument("--agents-per-process", default="1", metavar="K,...", help="layouts to run each case in: robots "
                   "per agent process, comma-separated (default 1: a process per robot)")  # fmt: skip
    p.add_argument("--planner", default="robust", metavar="MODE,...", help="the agents' planners, comma-separated, "
                   f"side by side in each case and layout ({', '.join(MODES)}; none: the transport floor)")  # fmt: skip
    p.add_argument("--json", action="store_true", help="also print the rows as one JSON object")
    p.set_defaults(run=run_bench)


def run_bench(args) -> int:
    from benchmarks.measure import print_rows

    try:
        cases = [(int(n), float(r)) for n, r in (case.split("@") for case in args.cases.split(","))]
        layouts = [int(k) for k in args.agents_per_process.split(",")]
        planners = args.planner.split(",")
        if any(k < 1 for k in layouts) or any(m not in MODES for m in planners):
            raise ValueError
    except ValueError:
        print(f"error: --cases AGENTS@HZ,..., --agents-per-process K,... (K >= 1), --planner among {MODES}",
              file=sys.stderr)  # fmt: skip
        return 2
    rows = [_bench_row(n, r, k, m, args.seconds) for n, r in cases for k in layouts for m in planners]
    header = (
        f"{'agents':>6} {'rate Hz':>7} {'K':>2} {'planner':>7} {'frames':>6} {'p50 ms':>7} {'p99 ms':>7} "
        f"{'max ms':>7} {'answered by all':>15} {'commands/frame':>14} {'CPU steal':>9} {'start s':>7}"
    )

    def line(r):
        steal = "-" if r["steal_percent"] is None else f"{r['steal_percent']:.1f}%"
        start = "-" if r["first_command_s"] is None else f"{r['first_command_s']:.1f}"
        return (
            f"{r['agents']:>6} {r['rate_hz']:>7g} {r['agents_per_process']:>2} {r['planner']:>7} {r['frames']:>6} "
            f"{r['p50']:>7} {r['p99']:>7} {r['max']:>7} {100 * r['answered_by_all']:>14.1f}% "
            f"{r['commands_per_frame']:>14.2f} {steal:>9} {start:>7}"
        )

    lead = ["K: robots per agent process; start s: from the start of the run to the first command"]
    print_rows(header, rows, line, args.json, lead=lead)
    return 0 if all(r["ok"] for r in rows) else 1


def _bench_row(robots: int, rate: float, per_process: int, planner: str, seconds: float) -> dict:
    """One team run: its latency, how many frames every agent answered, and the host's CPU steal meanwhile."""
    from benchmarks.measure import cpu_ticks, steal_percent

    before = cpu_ticks()
    s = run_team(_bench_args(robots, rate, seconds, planner, per_process))
    return {"agents": robots, "rate_hz": rate, "agents_per_process": per_process, "planner": planner,
            "frames": s["frames"], **s["latency_ms"], "answered_by_all": s["frames_answered_by_all"],
            "commands_per_frame": s["commands_per_frame"], "steal_percent": steal_percent(before, cpu_ticks()),
            "first_command_s": s["startup_s"].get("first_command_s"), "ok": s["ok"]}  # fmt: skip


def _bench_args(robots: int, rate: float, seconds: float, planner: str, per_process: int = 1):
    import argparse

    return argparse.Namespace(
        duration=seconds, robots=robots, opponents=6, seed=0, scenario="kickoff", rate=rate, speed=1.0,
        planner=planner, connect=None, prefix="rc", team="blue", record=None, agents_per_process=per_process,
    )  # fmt: skip

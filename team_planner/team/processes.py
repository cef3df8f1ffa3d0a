"""The whole team as separate processes on this host, over Zenoh: what ``team-planner sim`` runs.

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

Every child is a ``team-planner`` command (``python -m team_planner agent ...``, ``world-model``,
``record``): this module starts them, and of their code imports only the agents' warm-up
(:func:`team_planner.agents.process.warmed_up_s`). What the watching sees and how it is summed up is
:mod:`team_planner.team.watch`.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import tempfile
import time

from team_planner import transport
from team_planner.agents.process import warmed_up_s
from team_planner.planning.protocol import CONTACT_KINDS, Keys
from team_planner.planning.stats import percentiles
from team_planner.team.watch import Watch, drain, field_time_s, progress_line, silent_robots
from team_planner.transport import security

START_TIMEOUT_S = 60.0  # agents on a loaded 2-core machine take a few seconds to import and connect
STOP_GRACE_S = 5.0
INTERRUPT_GRACE_S = 3.0
WATCH_PERIOD_S = 0.02  # the watcher's nap: samples carry their arrival time, so it need not poll fast
PR_SET_PDEATHSIG = 1
QUEUE_DEPTH = 4096  # world frames and events waiting for the watcher's loop (it drains every WATCH_PERIOD_S)
LEFT_TEAM = "left the team (its liveliness token vanished)"
WORLD_PROCESSES = ("world model", "vision world model")  # a run needs its world to end well


def run_team(args, progress=None) -> dict:
    """Start the team, watch it for ``args.duration`` wall seconds (the world model's), stop it; the summary dict."""
    begun = time.time()
    keys = Keys(args.prefix, args.team)
    given = getattr(args, "agents_per_process", None)
    cores = available_cores()
    per_process = given or default_agents_per_process(args.robots, cores)
    if per_process < 1:
        raise ValueError(f"--agents-per-process must be at least 1, got {per_process}")
    timing = {"warm_up_s": warmed_up_s()}  # once here: the agents then load the kernels from the on-disk cache
    hosts = agent_hosts(args.robots, per_process)
    credentials = contextlib.ExitStack()
    router, endpoint, configs = None, args.connect, {}
    if getattr(args, "secure", False):
        endpoint, configs = _secure_team(keys, hosts, credentials.enter_context(tempfile.TemporaryDirectory()))
        router = transport.open_session(transport.make_config(file=configs["router"]))
        print(f"router: {endpoint}", flush=True)  # the first line: where (and only where) the team is reachable
    elif endpoint is None:
        endpoint = transport.free_loopback_endpoint()
        router = transport.open_router(endpoint)
        print(f"router: {endpoint}", flush=True)  # where a team's own strategy connects (team-planner goal)
    if progress is not None:
        print(layout_line(args.robots, per_process, given is not None, cores), file=progress, flush=True)
    children: dict[str, subprocess.Popen] = {}
    score = {"ours": 0, "theirs": 0} if getattr(args, "play_game", False) else None  # a game: the referee's goals
    watch = Watch(args.robots, team=args.team, score=score)
    died: list[str] = []
    stop = transport.stop_event()
    # Zenoh's own thread pools, not a small process's (the embedded router's process has them anyway)
    watcher = transport.make_config(file=configs[security.WATCHER]) if configs else transport.make_config(
        "peer", connect=[endpoint])  # fmt: skip
    try:
        with transport.open_session(watcher, small=False) as session:
            if args.connect is not None or configs:  # a plain embedded router answers at once
                transport.require_connection(session, [endpoint])
            subs = _subscribe(session, keys)
            alive = transport.AliveTracker(session, keys)
            for name, robots in hosts.items():
                argv = ["agent", *(a for i in robots for a in ("--robot", str(i))), "--planner", args.planner]
                children[name] = _spawn(argv, endpoint, keys, configs.get(security.agent_name(robots)))
            if getattr(args, "record", None):
                children["recorder"] = _spawn(["record", "--out", args.record], endpoint, keys, configs.get("recorder"))
            field_side = field_processes(args, "recorder" in children)
            for name, argv in field_side.items():
                credential = "bridge" if name == "bridge" else "world-model"
                children[name] = _spawn(argv, endpoint, keys, configs.get(credential))
            world = children[next(iter(field_side))]  # the run ends when it does
            _wait_for_team(alive, args.robots, "recorder" in children, children, stop)
            timing["team_ready_s"] = time.time() - begun
            started = time.monotonic()
            _watch(watch, subs, alive, (children, hosts), world, stop, progress, died)
            wall = time.monotonic() - started
    finally:
        _stop_children(children, interrupted=stop.signum == signal.SIGINT)
        if router is not None:
            router.close()
        credentials.close()  # a throwaway team: its CA and keys go with the run
    if watch.first_answer_s is not None:
        timing["first_command_s"] = watch.first_answer_s - begun
    summary = _summary(watch, args, wall, died, children, {k: round(v, 3) for k, v in timing.items()}, per_process)
    return {**summary, "interrupted": stop.is_set()}  # Ctrl-C (or SIGTERM): the run until then


def field_processes(args, recording: bool) -> dict[str, list[str]]:
    """The processes on the field's side of the agents, by name, the one whose end ends the run first.

    ``--via native`` (default): the built-in simulator publishes the world and takes the commands
    over Zenoh. ``--via ssl``: the simulator sends SSL-Vision packets and takes RobotControl
    datagrams on loopback, and the vision world model and the bridge stand between it and the
    agents, as on a real field. ``--source ssl-vision``: no built-in simulator; the vision world
    model reads ``--vision-address`` (a field or an external simulator) for ``--duration`` s, and
    ``--bridge PROTOCOL --bridge-address HOST:PORT`` sends the commands out. The simulator starts
    beside the agents and publishes once they are live (``--wait-agents``).
    """
    via, source = getattr(args, "via", "native"), getattr(args, "source", "sim")
    game = ["--game-state", getattr(args, "game_state", "RUNNING")]
    game += ["--game-team", args.game_team] if getattr(args, "game_team", None) else []
    game += [f"--designated={args.designated}"] if getattr(args, "designated", None) else []  # "-2,-2" is no option
    if getattr(args, "virtual_line", None):
        game += ["--virtual-line", ",".join(str(i) for i in args.virtual_line)]
    vision_args = ["world-model", "--source", "ssl-vision", "--rate", str(args.rate), "--our-color", args.team,
                   "--robots", str(args.robots),  # ids 0..N-1 ours, the rest of our colour obstacles
                   "--speed", str(getattr(args, "speed", 1.0) if source == "sim" else 1.0),
                   "--referee-address", getattr(args, "referee_address", "none"), *game]  # fmt: skip
    if source == "ssl-vision":
        processes = {"vision world model": [*vision_args, "--vision-address", args.vision_address,
                                            "--duration", str(args.duration)]}  # fmt: skip
        if getattr(args, "bridge", None):
            processes["bridge"] = ["bridge", "--to", args.bridge, args.bridge_address, "--our-color", args.team]
        return processes
    sim_args = ["world-model", "--rate", str(args.rate), "--speed", str(args.speed), "--duration", str(args.duration)]
    sim_args += ["--robots", str(args.robots), "--opponents", str(args.opponents), "--seed", str(args.seed)]
    sim_args += ["--scenario", args.scenario, "--wait-agents", str(args.robots), *(["--wait-recorder"] * recording)]
    sim_args += game + ["--game"] * bool(getattr(args, "play_game", False))
    if via != "ssl":
        return {"world model": sim_args}
    vision_port, control_port = transport.free_udp_port(), transport.free_udp_port()
    sim_args += ["--emit", "ssl-vision", f"127.0.0.1:{vision_port}", "--control-address", f"127.0.0.1:{control_port}"]
    return {
        "world model": sim_args,
        "vision world model": [*vision_args, "--vision-address", f"127.0.0.1:{vision_port}"],
        "bridge": ["bridge", "--to", "sim-protocol", f"127.0.0.1:{control_port}", "--our-color", args.team],
    }


def available_cores() -> float:
    """The CPUs this process may run on: its affinity, capped by a cgroup v2 quota (a container's
    ``--cpus``), which ``os.cpu_count()`` ignores."""
    cores = float(len(os.sched_getaffinity(0)))
    try:
        with open("/sys/fs/cgroup/cpu.max") as f:
            quota, period = f.read().split()
    except (OSError, ValueError):
        return cores
    return cores if quota == "max" else max(min(cores, int(quota) / int(period)), 1.0)


def default_agents_per_process(robots: int, cores: float | None = None) -> int:
    """Robots per agent process when ``--agents-per-process`` is not given: one process per robot
    where half the cores cover the team (the other half for the world model, router, watcher and
    recorder), else the robots spread evenly over ``cores // 2`` processes (at least one). Each
    process costs its own Zenoh runtime and interpreter per frame: on 2 cores, 11 robots at 128 Hz
    are answered 97.4% with p99 11.3 ms as 11 processes, and all of them as 1 (docs/benchmarks.md)."""
    cores = available_cores() if cores is None else cores
    processes = max(1, min(robots, int(cores // 2)))
    return -(-robots // processes)


def layout_line(robots: int, per_process: int, given: bool, cores: float) -> str:
    """The line ``sim`` starts with after the router's: how the robots' agents are spread."""
    processes = -(-robots // per_process)
    how = "--agents-per-process" if given else f"the default for {cores:g} cores"
    how += "" if given else "; --agents-per-process K to choose"
    return f"layout: {robots} agents in {processes} process{'es' * (processes != 1)} ({how})"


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


def _secure_team(keys: Keys, hosts: dict[str, list[int]], out_dir: str) -> tuple[str, dict[str, str]]:
    """A throwaway team CA, credentials and configs in ``out_dir`` (:mod:`team_planner.transport.security`),
    for a router on a free loopback port: its TLS endpoint, and each config's path by name."""
    endpoint = "tls/" + transport.free_loopback_endpoint().partition("/")[2]
    team = security.new_team(keys, list(hosts.values()), days=2)
    paths = security.write_team(out_dir, team, keys, [endpoint], [endpoint])
    return endpoint, {os.path.basename(p).removesuffix(".json5"): p for p in paths if p.endswith(".json5")}


def _spawn(argv: list[str], endpoint: str, keys: Keys, config: str | None = None) -> subprocess.Popen:
    # -P: the working directory stays off sys.path, so a stray team.py or agents/ there shadows nothing
    command = [sys.executable, "-P", "-m", "team_planner", *argv, "--connect", endpoint]
    command += ["--prefix", keys.prefix, "--team", keys.team, *(["--zenoh-config", config] if config else [])]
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
            why = "; ".join(f"{name}: {last_words(children[name])}" for name in dead)
            raise RuntimeError(f"agents did not start: {why or 'timeout'}")
        alive.poll()
        time.sleep(0.01)


def _watch(watch: Watch, subs, alive, team, world, stop, progress, died) -> None:
    last_print = time.monotonic()
    window_start = 0
    exited: set[str] = set()
    while world.poll() is None and not stop.is_set():
        drain(watch, subs)
        if not stop.is_set():  # after a Ctrl-C every process leaves: that is no casualty
            _casualties(watch, alive, team, world, exited, died)
        if progress is not None and time.monotonic() - last_print >= 1.0:
            frames = sorted(f for f in watch.published if f > window_start)
            print(progress_line(watch, frames, time.monotonic() - last_print), file=progress, flush=True)
            window_start = frames[-1] if frames else window_start
            last_print = time.monotonic()
        time.sleep(WATCH_PERIOD_S)
    time.sleep(0.2)  # the last commands are on their way
    drain(watch, subs)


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


def _stop_children(children: dict[str, subprocess.Popen], interrupted: bool = False) -> None:
    """SIGTERM every child still running, then wait for it (SIGKILL after STOP_GRACE_S). After a
    Ctrl-C the children got the terminal's SIGINT too: they get INTERRUPT_GRACE_S to end on their
    own first, since a SIGTERM while Python shuts down (its handlers gone) kills with -15."""
    deadline = time.monotonic() + (INTERRUPT_GRACE_S if interrupted else 0.0)
    for child in children.values():
        with contextlib.suppress(subprocess.TimeoutExpired):
            child.wait(timeout=max(deadline - time.monotonic(), 0.0))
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


def _summary(watch: Watch, args, wall_s: float, died: list[str], children, timing: dict, per_process: int) -> dict:
    frames = sorted(watch.published)  # the newest ones (team_planner.team.watch.OPEN_FRAMES)
    whole = watch.totals()
    codes = {name: child.returncode for name, child in children.items()}
    silent = silent_robots(watch, frames[-max(int(args.rate), 1) :], args.robots)  # over the last second
    died = [f"agent {robot}: {why}" for robot, why in sorted(watch.lost.items())] + died
    worlds = [name for name in WORLD_PROCESSES if name in children]  # the built-in simulator, the vision source
    ok = not died and bool(frames) and not silent and bool(worlds) and all(codes[n] == 0 for n in worlds)
    ok = ok and not watch.fouls
    recent = frames[-int(10 * args.rate) :]  # the last 10 s, or the whole run
    died += [f"{n}: exit {codes[n]}: {last_words(children[n])}" for n in worlds if codes[n] not in (0, None)]
    return {
        "ok": ok,
        "robots": args.robots,
        "agents_per_process": per_process,
        "rate_hz": args.rate,
        "frames": whole.frames,
        "wall_time_s": round(wall_s, 3),
        "field_time_s": round(field_time_s(world, watch.first_capture_s), 3) if (world := watch.last_world()) else 0.0,
        "frames_answered_by_all": round(whole.answered_by_all / max(whole.frames, 1), 4),
        "commands_per_frame": round(whole.commands / max(whole.frames, 1), 3),
        "recent_commands_per_frame": round(sum(len(watch.answers.get(f, ())) for f in recent) / max(len(recent), 1), 3),
        "latency_ms": percentiles(whole.latency_ms, ("p50", "p99", "max"), 3),
        "contacts": {k: watch.contacts.get(k, 0) for k in CONTACT_KINDS},
        "contact_events": watch.contact_log,
        "fouls": watch.fouls,
        **({"score": watch.score, "referee_calls": watch.calls} if watch.score is not None else {}),
        "foul_events": watch.foul_log,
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

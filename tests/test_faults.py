"""Fault suite: real ``team-planner`` processes on loopback, killed, frozen, cut off and degraded.

Each test starts a small team (agents, world model, and where it matters a recorder or a router
process), watches it from a test-side Zenoh session (world frames, every command, the team's
assignment and the liveliness tokens, each stamped on arrival), injects one fault and asserts what
the team promises: robots stop (STALE stops of zero speed from the agents, braking in the world
model) and recover within a stated time. Every test prints the figures it measured in one line
(``pytest -s`` shows them) and puts them in its assertion messages.

Faults: SIGKILL and SIGSTOP of the world model, of one agent and of the recorder; SIGSTOP and
SIGKILL of the router (client mode: opened again on the same port; peer mode: not); message loss
and delay on the world-model-to-agent link through a seeded UDP relay (``tests/lossy_relay.py``).

Bounded: every wait has a deadline, every child process has a ``--duration`` and is killed at the
end; nothing leaves 127.0.0.1 and multicast scouting is off (``transport.make_config``). Rerun's
analytics are off (the ``quiet`` fixture).
"""

from __future__ import annotations

import itertools
import json
import math
import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

import pytest
import zenoh

from team_planner import transport
from team_planner.agents.process import warmed_up_s
from team_planner.planning.protocol import Keys, decode_assignment, decode_command, decode_world
from team_planner.transport.session import LEASE_MS
from tests.lossy_relay import LossyRelay

REPO = Path(__file__).resolve().parents[1]
RATE_HZ = 60.0
STALE_TIMEOUT_S = 0.1  # the agents' default --stale-timeout
LEASE_S = LEASE_MS / 1e3
SIM_COMMAND_TIMEOUT_S = (
    0.2  # team_planner.world_model.sim.SimParams.command_timeout_s: silent robots brake from then on
)
SIM_MAX_DECEL_MPS2 = 6.0  # team_planner.world_model.sim.SimParams.max_decel_mps2
START_S = 45.0  # a team's start-up on a loaded 2-core machine (6 s here when it is quiet)
LIFETIME_S = "120"  # every child's own --duration: nothing outlives a test that lost track of it
MARGIN_S = 0.25  # scheduling slack on a loaded 2-core machine, on top of each promised time
# Steady state on a 2-core machine that other work loads 4x over: frames come at 50-60/s, agents
# answer 70-100% of them, and a CPU-starved agent may miss the stale timeout once or twice. The
# bounds below catch a team held up by a fault (no frames, no answers, STALE stops every 0.1 s).
STARVED_STOPS = 3


@pytest.fixture(scope="module", autouse=True)
def compiled_kernels():
    """The planner's kernels compiled (or loaded) once here, so each agent only loads the on-disk cache."""
    warmed_up_s()


# ---------------------------------------------------------------------------------------------
# processes and the watcher


class Children:
    """``team-planner`` child processes of one test, each in its own process group; output to files.

    Teardown continues a stopped child and kills every one that is left.
    """

    def __init__(self, directory: Path):
        self._dir = directory
        self.procs: dict[str, subprocess.Popen] = {}

    def start(self, name: str, *args: str) -> subprocess.Popen:
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        with open(self._dir / f"{name}.out", "w") as out, open(self._dir / f"{name}.err", "w") as err:
            child = subprocess.Popen([sys.executable, "-m", "team_planner", *args], stdout=out, stderr=err,
                                     env=env, cwd=REPO, start_new_session=True)  # fmt: skip
        self.procs[name] = child
        return child

    def signal(self, name: str, sig: int) -> float:
        """Send ``sig`` to ``name``'s process group; the wall time it was sent (``time.time()``)."""
        sent = time.time()
        os.killpg(self.procs[name].pid, sig)
        return sent

    def kill(self, name: str) -> float:
        sent = self.signal(name, signal.SIGKILL)
        self.procs[name].wait(timeout=10)
        return sent

    def stop(self, name: str) -> dict:
        """SIGTERM (a clean end) and the child's JSON summary, its last stdout line."""
        self.signal(name, signal.SIGTERM)
        self.procs[name].wait(timeout=30)
        return json.loads(self.output(name).splitlines()[-1])

    def output(self, name: str) -> str:
        return (self._dir / f"{name}.out").read_text()

    def errors(self, name: str) -> str:
        """The tail of ``name``'s stderr."""
        return (self._dir / f"{name}.err").read_text()[-2000:]

    def close(self) -> None:
        for child in self.procs.values():
            if child.poll() is None:
                for sig in (signal.SIGCONT, signal.SIGKILL):
                    try:
                        os.killpg(child.pid, sig)
                    except ProcessLookupError:
                        break
            child.wait(timeout=10)


@pytest.fixture
def children(tmp_path):
    procs = Children(tmp_path)
    yield procs
    procs.close()


class Watch:
    """A test-side Zenoh session stamping, on arrival, what the team publishes.

    ``frames``/``commands``/``assignments``: ``(monotonic_s, wall_s, message)``; ``tokens``:
    ``(monotonic_s, wall_s, kind, name, joined)``. Lists only grow (appended on Zenoh's threads), so
    a test reads them while they fill.
    """

    def __init__(self, endpoint: str, prefix: str, mode: str = "peer"):
        self.keys = Keys(prefix)
        config = transport.make_config(mode, connect=[endpoint])
        self.session = transport.open_session(config, small=False)
        self.frames: list = []
        self.commands: list = []
        self.assignments: list = []
        self.tokens: list = []
        s = self.session
        self._subs = [
            s.declare_subscriber(self.keys.world, self._stamp(self.frames, decode_world)),
            s.declare_subscriber(self.keys.commands, self._stamp(self.commands, decode_command)),
            s.declare_subscriber(self.keys.assignment, self._stamp(self.assignments, decode_assignment)),
            s.liveliness().declare_subscriber(self.keys.alive_all, self._token, history=True),
        ]

    @staticmethod
    def _stamp(into: list, decode):
        def put(sample) -> None:
            now, now_wall = time.monotonic(), time.time()
            into.append((now, now_wall, decode(sample.payload.to_bytes())))

        return put

    def _token(self, sample) -> None:
        kind, _, name = str(sample.key_expr).removeprefix(f"{self.keys.root}/alive/").partition("/")
        self.tokens.append((time.monotonic(), time.time(), kind, name, sample.kind == zenoh.SampleKind.PUT))

    def live(self, kind: str = "agent") -> set[str]:
        names: set[str] = set()
        for _, _, k, name, joined in list(self.tokens):
            if k == kind:
                (names.add if joined else names.discard)(name)
        return names

    def token_change(self, kind: str, name: str, joined: bool, since_wall: float):
        """The wall time ``kind/name``'s token appeared (``joined``) or vanished at or after ``since_wall``."""
        for _, wall, k, n, j in list(self.tokens):
            if (k, n, j) == (kind, name, joined) and wall >= since_wall:
                return wall
        return None

    def close(self) -> None:
        self.session.close()


@pytest.fixture
def watches():
    opened: list[Watch] = []

    def open_watch(endpoint: str, prefix: str, mode: str = "peer") -> Watch:
        watch = Watch(endpoint, prefix, mode)
        opened.append(watch)
        return watch

    yield open_watch
    for watch in opened:
        watch.close()


def wait_for(condition, timeout_s: float, what: str, step_s: float = 0.002):
    """Poll ``condition()`` until it is truthy; its value. AssertionError naming ``what`` after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"{what}: not within {timeout_s:g} s")
        time.sleep(step_s)


def first_sent(items: list, since_wall: float, predicate=lambda m: True):
    """The publication time (the sender's wall clock) of the first message sent at or after
    ``since_wall`` that passes ``predicate``. Processes on one host share the clock, so these
    figures need no arrival order (the watcher may hear a frame after an agent's answer to it)."""
    for item in list(items):
        message = item[-1]
        if message.publish_time_s >= since_wall and predicate(message):
            return message.publish_time_s
    return None


def sent_between(items: list, since_wall: float, until_wall: float = math.inf, predicate=lambda m: True) -> list:
    """Messages published in ``[since_wall, until_wall)`` passing ``predicate``, in publication order."""
    got = [item[-1] for item in list(items) if since_wall <= item[-1].publish_time_s < until_wall]
    return sorted((m for m in got if predicate(m)), key=lambda m: m.publish_time_s)


def planned_for(robot: int):
    """A predicate: a command of ``robot`` that is not a STALE stop."""
    return lambda c: c.robot_id == robot and c.status != "STALE"


def prefix_for(tag: str) -> str:
    return f"flt{os.getpid()}{tag}"


def start_team(children: Children, endpoint: str, prefix: str, robots: int = 3, opponents: int = 0,
               mode: str = "peer", recorder: Path | None = None) -> None:  # fmt: skip
    """One agent process per robot (``agent0``...), with ``recorder`` a recorder writing there, and
    the world model (``world``), which starts once every agent (and the recorder) is live."""
    net = ("--connect", endpoint, "--prefix", prefix, "--mode", mode)
    for i in range(robots):
        children.start(f"agent{i}", "agent", "--robot", str(i), "--stale-timeout", str(STALE_TIMEOUT_S),
                       "--duration", LIFETIME_S, "--json", *net)  # fmt: skip
    if recorder is not None:
        children.start("recorder", "record", "--out", str(recorder), "--duration", LIFETIME_S, "--json", *net)
    start_world(children, "world", endpoint, prefix, robots, opponents, mode, wait_agents=robots,
                wait_recorder=recorder is not None)  # fmt: skip


def start_world(children: Children, name: str, endpoint: str, prefix: str, robots: int, opponents: int = 0,
                mode: str = "peer", wait_agents: int = 0, wait_recorder: bool = False,
                extra: tuple[str, ...] = ()) -> subprocess.Popen:  # fmt: skip
    args = ["world-model", "--rate", str(RATE_HZ), "--robots", str(robots), "--opponents", str(opponents),
            "--duration", LIFETIME_S, "--wait-agents", str(wait_agents), "--connect", endpoint, "--prefix", prefix,
            "--mode", mode, "--scenario", "kickoff", *extra]  # fmt: skip
    if wait_recorder:
        args.append("--wait-recorder")
    return children.start(name, *args)


def all_answering(watch: Watch, robots) -> bool:
    """Whether every robot of ``robots`` has had a command that is not a STALE stop."""
    planned = {c.robot_id for _, _, c in list(watch.commands) if c.status != "STALE"}
    return set(robots) <= planned


def team_running(watch: Watch, robots, what: str, children: Children) -> float:
    """Wait until every robot is answered; the monotonic time it was. On a timeout, the children's
    exit codes and stderr say why."""
    waited_for(children, lambda: all_answering(watch, robots), f"{what}: every robot answered")
    return time.monotonic()


def waited_for(children: Children, condition, what: str):
    """:func:`wait_for` over START_S; on a timeout, the children's exit codes and stderr say why."""
    try:
        return wait_for(condition, START_S, what)
    except AssertionError as exc:
        why = "; ".join(f"{n} (exit {c.poll()}): {children.errors(n)[-300:]!r}" for n, c in children.procs.items())
        raise AssertionError(f"{exc}; {why}") from None


def is_stop(c) -> bool:
    return c.status == "STALE" and c.forward_speed_mps == 0 == c.yaw_rate_radps and c.vx_mps == 0 == c.vy_mps


def ms(seconds: float) -> str:
    return f"{seconds * 1e3:.1f} ms" if abs(seconds) < 0.01 else f"{seconds * 1e3:.0f} ms"


def report(line: str) -> str:
    print(f"\n[faults] {line}", flush=True)
    return line


# ---------------------------------------------------------------------------------------------
# the world model


def first_frame_s(watch: Watch, since_wall: float) -> float | None:
    """When a world model started after ``since_wall`` published its first frame (wall time), from
    the frames heard since: each frame k went out at least (k - 1) ticks after frame 1, so the
    earliest of ``publish_time_s - (k - 1) / rate`` (the watcher may not hear frame 1 itself, if its
    route to the new process was not up yet; the agents may)."""
    heard = sent_between(watch.frames, since_wall)
    return min((f.publish_time_s - (f.frame - 1) / RATE_HZ for f in heard), default=None)


def test_killed_world_model_stops_every_robot_and_a_new_one_resumes_them(children, watches, router):
    """SIGKILL of the world model: every agent commands STALE stops within the stale timeout (plus
    slack) and repeats them every timeout; a new world model's first frame is answered within 0.3 s."""
    prefix, robots = prefix_for("wk"), range(2)
    watch = watches(router, prefix)
    start_team(children, router, prefix, robots=2)
    team_running(watch, robots, "team", children)
    time.sleep(1.0)
    killed = children.kill("world")
    time.sleep(0.5)  # the outage
    restarted = time.time()
    start_world(children, "world2", router, prefix, robots=2)
    wait_for(lambda: first_sent(watch.frames, restarted), 20, "the new world model's frames")
    new_frame = first_frame_s(watch, restarted)
    resumed = {r: wait_for(lambda r=r: first_sent(watch.commands, new_frame, planned_for(r)), 5,
                           f"robot {r} answering the new world model") for r in robots}  # fmt: skip

    stop_s, stops = {}, {}
    for r in robots:
        outage = sent_between(watch.commands, killed, new_frame, lambda c, r=r: c.robot_id == r)
        stale_at = next((c.publish_time_s for c in outage if c.status == "STALE"), None)
        assert stale_at is not None, f"robot {r}: no STALE stop after the world model died"
        stop_s[r] = stale_at - killed
        moving = [c for c in outage if c.publish_time_s >= stale_at and not is_stop(c)]
        assert not moving, f"robot {r}: other than a zero-speed STALE stop after the first: {moving[:2]}"
        stops[r] = sum(c.publish_time_s >= stale_at for c in outage)
    resume_s = {r: t - new_frame for r, t in resumed.items()}
    line = report(
        f"world model killed: STALE stops {', '.join(ms(s) for s in stop_s.values())} after the kill "
        f"(promised {ms(STALE_TIMEOUT_S)}), {sum(stops.values())} stops in the {ms(new_frame - killed)} outage; "
        f"new world model's first frame {ms(new_frame - restarted)} after its start, answered "
        f"{', '.join(ms(s) for s in resume_s.values())} after it"
    )
    assert max(stop_s.values()) <= STALE_TIMEOUT_S + MARGIN_S, line
    stopped_for = new_frame - killed - max(stop_s.values())
    assert min(stops.values()) >= 0.5 * stopped_for / STALE_TIMEOUT_S, f"stops repeated every timeout: {line}"
    assert max(resume_s.values()) <= 0.3, line


def test_frozen_world_model_stops_every_robot_until_it_continues(children, watches, router):
    """SIGSTOP of the world model, 0.5 s (within the 1 s transport lease) and 1.5 s (past it: its
    token vanishes, the others drop its links and it must make them again): STALE stops while it is
    frozen, plans again after SIGCONT."""
    prefix, robots = prefix_for("ws"), range(2)
    watch = watches(router, prefix)
    start_team(children, router, prefix, robots=2)
    team_running(watch, robots, "team", children)
    time.sleep(0.5)
    figures = []
    for freeze_s, resume_limit_s in ((0.5, 0.3), (1.5, 1.5)):  # freeze, the resume it is given
        frozen = children.signal("world", signal.SIGSTOP)
        time.sleep(freeze_s)
        continued = children.signal("world", signal.SIGCONT)
        resumed = {r: wait_for(lambda r=r, t=continued: first_sent(watch.commands, t, planned_for(r)), 10,
                               f"robot {r} planning after a {freeze_s:g} s freeze") for r in robots}  # fmt: skip
        stop_s = {}
        for r in robots:
            during = sent_between(watch.commands, frozen, continued, lambda c, r=r: c.robot_id == r)
            stale_at = next((c.publish_time_s for c in during if c.status == "STALE"), None)
            assert stale_at is not None, f"robot {r}: no STALE stop while the world model was frozen {freeze_s:g} s"
            assert all(is_stop(c) for c in during if c.publish_time_s >= stale_at), f"robot {r} planned on"
            stop_s[r] = stale_at - frozen
        gone = watch.token_change("world-model", "sim", False, frozen)
        back = watch.token_change("world-model", "sim", True, frozen) if gone else None
        figures.append({"freeze": freeze_s, "stop": stop_s, "frame": first_sent(watch.frames, continued) - continued,
                        "resume": {r: t - continued for r, t in resumed.items()}, "limit": resume_limit_s,
                        "gone": gone and gone - frozen, "back": back and back - continued})  # fmt: skip
        time.sleep(0.5)

    def told(f) -> str:
        token = "token kept" if f["gone"] is None else f"token gone {ms(f['gone'])} after SIGSTOP, back " + (
            "never" if f["back"] is None else f"{ms(f['back'])} after SIGCONT")  # fmt: skip
        return (f"{f['freeze']:g} s: STALE stops {', '.join(ms(s) for s in f['stop'].values())} after SIGSTOP, "
                f"frames again {ms(f['frame'])} and plans {', '.join(ms(s) for s in f['resume'].values())} after "
                f"SIGCONT, {token}")  # fmt: skip

    line = report("world model frozen: " + "; ".join(told(f) for f in figures))
    for f in figures:
        assert max(f["stop"].values()) <= STALE_TIMEOUT_S + MARGIN_S, line
        assert max(f["resume"].values()) <= f["limit"], line
    short, long = figures
    assert short["gone"] is None, f"a freeze within the lease keeps the token: {line}"
    assert long["gone"] is not None and long["gone"] <= LEASE_S + 1.0 and long["back"] is not None, line


# ---------------------------------------------------------------------------------------------
# an agent


def roles_now(watch: Watch, robots, since_wall: float) -> dict[int, str]:
    """Each robot's role in its newest planned command published since ``since_wall``."""
    roles = {}
    for c in sent_between(watch.commands, since_wall, predicate=lambda c: c.status != "STALE"):
        roles[c.robot_id] = c.role
    return {r: roles.get(r) for r in robots}


def speed_mps(frame, robot: int) -> float | None:
    return next((math.hypot(r.vx_mps, r.vy_mps) for r in frame.robots if r.id == robot), None)


def moving_robot(watch: Watch, robots, faster_than_mps: float = 1.0):
    """``(robot, speed)`` of the fastest robot other than the keeper in the newest frame, if faster than given."""
    _, _, frame = watch.frames[-1]
    v, r = max((speed_mps(frame, r), r) for r in robots if r != frame.keeper_id)
    return (r, v) if v > faster_than_mps else None


def reassigned(watch: Watch, victim: int, role: str, robots, since_wall: float) -> tuple[float, float | None]:
    """Wall times: the first assignment without ``victim`` heard since ``since_wall``, and (if
    ``victim`` was the attacker) the first command of another robot as attacker."""
    dropped = wait_for(lambda: next((w for _, w, a in list(watch.assignments) if w >= since_wall
                                     and victim not in {x[0] for x in a.roles}), None), 3,
                       f"an assignment without robot {victim}")  # fmt: skip
    if role != "attacker":
        return dropped, None
    others = [r for r in robots if r != victim]
    taken = wait_for(lambda: first_sent(watch.commands, since_wall, lambda c: c.robot_id in others
                                        and c.status != "STALE" and c.role == "attacker"), 3,
                     "another robot as attacker")  # fmt: skip
    return dropped, taken


def braking(watch: Watch, robot: int, cut_wall: float) -> tuple[float, float, float]:
    """How the world model braked ``robot`` after its commands stopped at wall time ``cut_wall``:
    ``(world_s, wall_s, top_mps)``, the world time (frames' ``capture_time_s``: the simulator's own
    clock, which a CPU-starved world model runs slower than the wall) and the wall time from the
    cut to the first frame with the robot halted, and the fastest it went in between (the speed it
    braked from). Waits at most 3 s for the halt."""
    halted = wait_for(lambda: next((f for f in sent_between(watch.frames, cut_wall) if speed_mps(f, robot) < 0.01),
                                   None), 3, f"robot {robot} halted")  # fmt: skip
    last = sent_between(watch.frames, cut_wall - 0.5, cut_wall)[-1]  # the last frame before the cut
    top = max(speed_mps(f, robot) for f in sent_between(watch.frames, cut_wall, halted.publish_time_s + 1e-6))
    return halted.capture_time_s - last.capture_time_s, halted.publish_time_s - cut_wall, top


def brake_promise_s(top_mps: float) -> float:
    """The simulator's promise: the last command for ``command_timeout_s``, then ``max_decel`` to a
    halt; one frame more, as commands land within a frame."""
    return SIM_COMMAND_TIMEOUT_S + top_mps / SIM_MAX_DECEL_MPS2 + 1 / RATE_HZ


def moving_victim(children, watches, router, prefix: str, robots):
    """A team of ``robots`` running under ``prefix``, watched: ``(watch, a robot driving faster than
    1 m/s, its speed, its role now)``."""
    watch = watches(router, prefix)
    start_team(children, router, prefix, robots=len(robots))
    team_running(watch, robots, "team", children)
    victim, v0 = wait_for(lambda: moving_robot(watch, robots), 5, "a robot driving faster than 1 m/s")
    return watch, victim, v0, roles_now(watch, robots, time.time() - 0.1)[victim]


def test_killed_agent_gives_up_its_role_and_its_robot_brakes(children, watches, router):
    """SIGKILL of a moving robot's agent: its token vanishes (the socket closes at once; at most the
    1 s lease), the team's assignment drops it (an attacker's role goes to another robot) by 0.5 s
    after the lease at the latest, the world model goes on at its rate and brakes the robot once
    its commands stop (``command_timeout_s`` 0.2 s, then ``max_decel``), on its own clock."""
    prefix, robots = prefix_for("ak"), range(3)
    watch, victim, v0, role = moving_victim(children, watches, router, prefix, robots)
    killed = children.kill(f"agent{victim}")
    gone = wait_for(lambda: watch.token_change("agent", str(victim), False, killed), LEASE_S + 2,
                    f"agent {victim}'s token vanishing")  # fmt: skip
    dropped, taken = reassigned(watch, victim, role, robots, killed)
    world_s, wall_s, top = braking(watch, victim, killed)
    time.sleep(max(0.0, killed + 2.0 - time.time()))
    frames = sent_between(watch.frames, killed, killed + 2.0)
    rate = (len(frames) - 1) / (frames[-1].publish_time_s - frames[0].publish_time_s)
    line = report(
        f"agent {victim} ({role}) killed at {v0:.2f} m/s: token gone {ms(gone - killed)}, assignment without it "
        f"{ms(dropped - killed)}"
        + ("" if taken is None else f", another attacker {ms(taken - killed)}")
        + f" after the kill; world model at {rate:.1f} frames/s; robot {victim} braked from {top:.2f} m/s, halted "
        f"{ms(world_s)} of world time ({ms(wall_s)} of wall time) after the kill (promised {ms(brake_promise_s(top))})"
    )
    assert gone - killed <= LEASE_S + MARGIN_S, line
    assert max(dropped, taken or 0.0) - killed <= LEASE_S + 0.5, line
    assert rate >= 0.8 * RATE_HZ and children.procs["world"].poll() is None, line
    assert world_s <= brake_promise_s(top) + 1 / RATE_HZ, line


def test_frozen_agent_robot_is_braked_by_the_world_model(children, watches, router):
    """SIGSTOP of a moving robot's agent: the world model applies its last command for
    ``command_timeout_s`` (0.2 s) and then brakes it to a halt at ``max_decel``, and holds it; the
    token vanishes after the lease and the assignment drops it; after SIGCONT the agent plans again."""
    prefix, robots = prefix_for("as"), range(3)
    watch, victim, v0, role = moving_victim(children, watches, router, prefix, robots)
    frozen = children.signal(f"agent{victim}", signal.SIGSTOP)
    world_s, wall_s, top = braking(watch, victim, frozen)
    gone = wait_for(lambda: watch.token_change("agent", str(victim), False, frozen), LEASE_S + 2,
                    f"agent {victim}'s token vanishing")  # fmt: skip
    dropped, taken = reassigned(watch, victim, role, robots, frozen + 0.5 * LEASE_S)
    still = [speed_mps(f, victim) for f in sent_between(watch.frames, frozen + wall_s, time.time())]
    continued = children.signal(f"agent{victim}", signal.SIGCONT)
    back = wait_for(lambda: first_sent(watch.commands, continued, planned_for(victim)), 5,
                    f"agent {victim} planning after SIGCONT")  # fmt: skip
    line = report(
        f"agent {victim} ({role}) frozen at {v0:.2f} m/s: robot braked from {top:.2f} m/s, halted {ms(world_s)} of "
        f"world time ({ms(wall_s)} of wall time) after SIGSTOP (promised {ms(brake_promise_s(top))}), held for "
        f"{len(still)} frames; token gone {ms(gone - frozen)}, assignment without it {ms(dropped - frozen)}"
        + ("" if taken is None else f", another attacker {ms(taken - frozen)}")
        + f" after SIGSTOP; planning again {ms(back - continued)} after SIGCONT"
    )
    assert world_s <= brake_promise_s(top) + 1 / RATE_HZ, line
    assert still and max(still) < 0.01, f"the halted robot stays halted: {line}"
    assert LEASE_S * 0.5 <= gone - frozen <= LEASE_S + 1.0, line
    assert max(dropped, taken or 0.0) - frozen <= LEASE_S + 1.0, line
    assert back - continued <= 1.0, line


# ---------------------------------------------------------------------------------------------
# the recorder


def rates(watch: Watch, robots, since_wall: float, until_wall: float) -> tuple[float, dict[int, float], int, float]:
    """Frames per second, planned commands per frame for each robot, STALE stops and the p99 of a
    frame's publication to a command for it (s), in a window."""
    frames = sent_between(watch.frames, since_wall, until_wall)
    rate = (len(frames) - 1) / (frames[-1].publish_time_s - frames[0].publish_time_s)
    numbers = {f.frame for f in frames}
    answered = {r: len({c.frame for c in sent_between(watch.commands, since_wall, until_wall + 0.1, planned_for(r))
                        if c.frame in numbers}) / len(numbers) for r in robots}  # fmt: skip
    stale = len(sent_between(watch.commands, since_wall, until_wall, lambda c: c.status == "STALE"))
    sent = {f.frame: f.publish_time_s for f in frames}
    latency = [c.publish_time_s - sent[c.frame] for c in sent_between(watch.commands, since_wall, until_wall + 0.1)
               if c.frame in sent and c.status != "STALE"]  # fmt: skip
    return rate, answered, stale, statistics.quantiles(latency, n=100)[98]


def test_stopped_or_killed_recorder_leaves_the_team_running(children, watches, router, quiet):
    """SIGSTOP, then SIGKILL of the recorder: frames keep their rate and every robot keeps answering
    (nothing waits for a recorder)."""
    prefix, robots = prefix_for("rk"), range(2)
    watch = watches(router, prefix)
    start_team(children, router, prefix, robots=2, recorder=quiet / "team.rrd")
    team_running(watch, robots, "team and recorder", children)
    assert watch.live("recorder"), "the recorder is live"
    phases = {}
    began = time.time()
    time.sleep(1.5)
    frozen = children.signal("recorder", signal.SIGSTOP)
    phases["before"] = (began, frozen)
    time.sleep(1.5)
    continued = children.signal("recorder", signal.SIGCONT)
    phases["stopped"] = (frozen, continued)
    time.sleep(0.5)
    killed = children.kill("recorder")
    time.sleep(1.5)
    phases["killed"] = (killed, time.time() - 0.1)
    figures = {name: rates(watch, robots, *window) for name, window in phases.items()}
    line = report("recorder: " + "; ".join(
        f"{name}: {rate:.1f} frames/s, answered {', '.join(f'{a:.0%}' for a in answered.values())}, {stale} STALE, "
        f"frame to command p99 {ms(p99)}" for name, (rate, answered, stale, p99) in figures.items()))  # fmt: skip
    for rate, answered, stale, _ in figures.values():
        assert rate >= 0.8 * RATE_HZ and min(answered.values()) >= 0.7 and stale <= STARVED_STOPS, line
    assert children.procs["world"].poll() is None, line


# ---------------------------------------------------------------------------------------------
# the router


@pytest.fixture
def restarted_routers():
    """Router sessions a test opens in its own process, closed at teardown."""
    opened: list = []
    yield opened
    for session in opened:
        session.close()


def start_router(children: Children, name: str, endpoint: str) -> float:
    """A ``team-planner router`` process on ``endpoint``; the wall time it said it listens."""
    children.start(name, "router", "--listen", endpoint)
    wait_for(lambda: "router listening" in children.output(name), 30, f"{name} listening", step_s=0.01)
    return time.time()


def frame_age_s(watch: Watch, since_wall: float, until_wall: float) -> float:
    """The oldest picture a planned command published in a window was planned on: the time from its
    frame's publication to the command's, s."""
    sent = {f.frame: f.publish_time_s for f in sent_between(watch.frames, since_wall - 2.0, until_wall)}
    ages = [c.publish_time_s - sent[c.frame] for c in sent_between(watch.commands, since_wall, until_wall)
            if c.status != "STALE" and c.frame in sent]  # fmt: skip
    return max(ages, default=0.0)


def test_router_frozen_then_killed_and_restarted_in_client_mode(children, watches, restarted_routers):
    """Client mode, everything through a ``team-planner router`` process. SIGSTOP of the router for
    0.5 s (within the lease): STALE stops, then planning again at once when it continues (on frames
    it held, at most the freeze old). SIGKILL: the team is cut off (the agents command STALE stops;
    the world model brakes robots it hears nothing from); a router opened again on the same port
    0.5 s later gets every robot planning again within 5 s (Zenoh's clients retry after 1 s, then
    back off to 4 s).

    The new router is the test's own (``transport.open_router``, what ``sim`` embeds), listening at
    once: a ``team-planner router`` process takes 2-3 s to start on a loaded 2-core machine, and
    then the clients' back-off, not the team, decides the figure."""
    prefix, robots = prefix_for("rc"), range(2)
    endpoint = transport.free_loopback_endpoint()
    start_router(children, "router", endpoint)
    watch = watches(endpoint, prefix, "client")
    start_team(children, endpoint, prefix, robots=2, mode="client")
    team_running(watch, robots, "client-mode team", children)
    time.sleep(0.5)
    frozen = children.signal("router", signal.SIGSTOP)
    time.sleep(0.5)
    continued = children.signal("router", signal.SIGCONT)
    thawed = {r: wait_for(lambda r=r: first_sent(watch.commands, continued, planned_for(r)), 5,
                          f"robot {r} planning after the router continued") for r in robots}  # fmt: skip
    frozen_stops = {r: len(sent_between(watch.commands, frozen, continued, lambda c, r=r: c.robot_id == r
                                        and is_stop(c))) for r in robots}  # fmt: skip
    time.sleep(0.5)
    thaw_age = frame_age_s(watch, continued, time.time() - 0.1)
    thaw_driven = max(planned_on_stale_s(watch, r, continued, time.time() - 0.1) for r in robots)
    killed = children.kill("router")
    time.sleep(0.5)
    restarted_routers.append(transport.open_router(endpoint))
    listening = time.time()
    frames_again = wait_for(lambda: first_sent(watch.frames, listening), 10, "frames through the new router")
    resumed = {r: wait_for(lambda r=r: first_sent(watch.commands, listening, planned_for(r)), 10,
                           f"robot {r} planning through the new router") for r in robots}  # fmt: skip
    time.sleep(1.0)
    rate, answered, _, _ = rates(watch, robots, max(resumed.values()) + 0.3, time.time() - 0.1)
    agents = {r: children.stop(f"agent{r}") for r in robots}
    line = report(
        f"router frozen 0.5 s (client mode): STALE stops heard {', '.join(map(str, frozen_stops.values()))}, plans "
        f"{', '.join(ms(t - continued) for t in thawed.values())} after SIGCONT, oldest picture planned on after it "
        f"{ms(thaw_age)} (frames it held; the world model was driven on at worst {ms(thaw_driven)} old ones); "
        f"router killed, one listening on its port {ms(listening - killed)} later: frames again "
        f"{ms(frames_again - listening)} and plans {', '.join(ms(t - listening) for t in resumed.values())} after "
        f"that ({ms(max(resumed.values()) - killed)} after the kill); then {rate:.1f} frames/s, answered "
        f"{', '.join(f'{a:.0%}' for a in answered.values())}; STALE stops in all "
        f"{', '.join(str(a['stale_stops']) for a in agents.values())}"
    )
    assert max(thawed.values()) - continued <= 0.5 and thaw_age <= 0.5 + MARGIN_S, line
    assert min(frozen_stops.values()) >= 1, line
    assert max(resumed.values()) - listening <= 5.0, line
    assert rate >= 0.8 * RATE_HZ and min(answered.values()) >= 0.6, line
    assert all(a["stale_stops"] >= 1 for a in agents.values()), f"every agent stopped its robot: {line}"


def test_frozen_or_killed_router_leaves_a_peer_mode_team_talking_directly(children, watches):
    """Peer mode (the default): each process connects to the router and, told of the others by it
    (gossip), to each other. SIGSTOP of the router for 1.5 s (past the lease), then SIGKILL (not
    restarted): the team goes on at its rate, no frame gap past 0.25 s, every robot answered (bar a
    few STALE stops of a CPU-starved agent: this 2-core machine's load alone makes 90-120 ms gaps)."""
    prefix, robots = prefix_for("rp"), range(2)
    endpoint = transport.free_loopback_endpoint()
    start_router(children, "router", endpoint)
    watch = watches(endpoint, prefix)
    start_team(children, endpoint, prefix, robots=2)
    team_running(watch, robots, "peer-mode team", children)
    time.sleep(1.0)
    frozen = children.signal("router", signal.SIGSTOP)
    time.sleep(1.5)
    children.signal("router", signal.SIGCONT)
    time.sleep(0.2)
    killed = children.kill("router")
    time.sleep(1.5)
    phases = {"frozen": rates(watch, robots, frozen, killed), "killed": rates(watch, robots, killed, time.time() - 0.1)}
    frames = sent_between(watch.frames, frozen - 0.5, time.time() - 0.1)
    gap = max(b.publish_time_s - a.publish_time_s for a, b in itertools.pairwise(frames))
    line = report("router (peer mode) " + "; ".join(
        f"{name}: {rate:.1f} frames/s, answered {', '.join(f'{a:.0%}' for a in answered.values())}, {stale} STALE, "
        f"frame to command p99 {ms(p99)}" for name, (rate, answered, stale, p99) in phases.items())
        + f"; longest gap between frames {ms(gap)}")  # fmt: skip
    for rate, answered, stale, _ in phases.values():
        assert rate >= 0.8 * RATE_HZ and min(answered.values()) >= 0.7 and stale <= STARVED_STOPS, line
    assert gap <= 0.25, line
    assert all(children.procs[n].poll() is None for n in ("world", "agent0", "agent1")), line


# ---------------------------------------------------------------------------------------------
# loss and delay


def one_way_s(watch: Watch, since_wall: float, until_wall: float) -> tuple[float, float, int]:
    """Medians of the trip of a world frame to the agent and of its command back (s), and the sample
    count, for planned commands published in a window. The agent stamps its command with its
    publication and the time since the frame came (``compute_time_s``); the watcher stamps the
    command's arrival, beside the world model."""
    sent = {f.frame: f.publish_time_s for f in sent_between(watch.frames, since_wall - 0.5, until_wall)}
    forward, back = [], []
    for _, arrived, c in list(watch.commands):
        if since_wall <= c.publish_time_s < until_wall and c.status != "STALE" and c.frame in sent:
            forward.append(c.publish_time_s - c.compute_time_s - sent[c.frame])
            back.append(arrived - c.publish_time_s)
    return statistics.median(forward), statistics.median(back), len(forward)


def planned_on_stale_s(watch: Watch, robot: int, since_wall: float, until_wall: float) -> float:
    """The oldest picture the world model drove ``robot`` on in a window: for each world frame, the
    age of the frame its newest planned command (as heard beside the world model) answered; 0 while
    the newest command is a STALE stop."""
    frames = sent_between(watch.frames, since_wall - 1.0, until_wall)
    sent = {f.frame: f.publish_time_s for f in frames}
    heard = sorted(((w, c) for _, w, c in list(watch.commands) if c.robot_id == robot), key=lambda x: x[0])
    worst, k, newest = 0.0, 0, None
    for f in frames:
        while k < len(heard) and heard[k][0] <= f.publish_time_s:
            newest = heard[k][1]
            k += 1
        if f.publish_time_s >= since_wall and newest is not None and newest.status != "STALE" and newest.frame in sent:
            worst = max(worst, f.publish_time_s - sent[newest.frame])
    return worst


def relayed_team(children: Children, watches, router: str, prefix: str) -> tuple[Watch, LossyRelay]:
    """A world model listening on UDP and one agent (robot 0, client mode) that reaches it only
    through a :class:`LossyRelay` (clean until the test degrades it), answering frames."""
    watch = watches(router, prefix)
    world_port = transport.free_udp_port()
    start_world(children, "world", router, prefix, robots=1, extra=("--listen", f"udp/127.0.0.1:{world_port}"))
    waited_for(children, lambda: watch.live("world-model"), "the world model's token")
    relay = LossyRelay(world_port, max_s=120.0)
    try:  # the agent after the world model: a client whose first connection fails gives up
        children.start("agent0", "agent", "--robot", "0", "--stale-timeout", str(STALE_TIMEOUT_S), "--duration",
                       LIFETIME_S, "--mode", "client", "--connect", relay.endpoint, "--prefix", prefix)  # fmt: skip
        team_running(watch, [0], "the agent through the relay", children)
    except BaseException:
        relay.close()
        raise
    return watch, relay


def test_loss_and_delay_between_world_model_and_agent(children, watches, router):
    """The world model listens on UDP; the agent (client mode) reaches it only through a seeded
    lossy, delaying UDP relay. 20 ms each way arrives 20 ms later each way; with 10% loss each way
    the robot still gets ~81% of the frames' commands and is never driven on a picture older than
    the simulator's command timeout (a STALE stop lost on the way back leaves the last command in
    force until then); with 30% of the frames lost (the way back clean) it is never driven on a
    picture older than the stale timeout (plus slack); with every frame lost it gets STALE stops,
    and plans again at once when frames come back. The relay's loss is switched on once the link is
    up: Zenoh does not resend over UDP, and the link's start-up under loss is not what this measures."""
    watch, relay = relayed_team(children, watches, router, prefix_for("ll"))
    try:
        figures = _degrade(watch, relay)
    finally:
        relay.close()
    line = report(
        f"relay: trips {ms(figures['clean'][0])} / {ms(figures['clean'][1])} (frame / command) clean, "
        f"{ms(figures['delayed'][0])} / {ms(figures['delayed'][1])} with 20 ms each way; "
        f"10% loss each way: {figures['loss10'][1]:.0%} of frames answered ({figures['loss10'][1] * RATE_HZ:.0f} "
        f"commands/s), oldest picture driven on {ms(figures['loss10'][2])}; 30% of frames lost: "
        f"{figures['loss30'][1]:.0%} answered ({figures['loss30'][1] * RATE_HZ:.0f}/s), oldest picture "
        f"{ms(figures['loss30'][2])}, {figures['loss30'][3]} STALE; all frames lost: STALE after "
        f"{ms(figures['cut'][0])}, {figures['cut'][1]} stops in 0.5 s, planning {ms(figures['cut'][2])} after "
        f"frames came back; relay dropped {relay.downstream.dropped} of {relay.downstream.received} datagrams to "
        f"the agent and {relay.upstream.dropped} of {relay.upstream.received} from it"
    )
    for i in (0, 1):
        assert 0.015 <= figures["delayed"][i] - figures["clean"][i] <= 0.035, line
    assert 0.5 <= figures["loss10"][1] <= 0.95 and figures["loss10"][2] <= SIM_COMMAND_TIMEOUT_S + MARGIN_S, line
    assert 0.4 <= figures["loss30"][1] <= 0.85 and figures["loss30"][2] <= STALE_TIMEOUT_S + MARGIN_S, line
    assert figures["cut"][0] <= STALE_TIMEOUT_S + MARGIN_S and figures["cut"][2] <= 0.3, line


def _degrade(watch: Watch, relay: LossyRelay) -> dict:
    """The relay's phases, one after another on one link; the figures of each."""
    figures = {}
    began = time.time()
    time.sleep(1.0)
    figures["clean"] = one_way_s(watch, began, time.time())
    relay.upstream.delay_s = relay.downstream.delay_s = 0.020
    time.sleep(0.2)  # the first delayed datagrams through
    began = time.time()
    time.sleep(1.0)
    figures["delayed"] = one_way_s(watch, began, time.time())
    relay.upstream.delay_s = relay.downstream.delay_s = 0.0
    relay.upstream.loss = relay.downstream.loss = 0.1
    time.sleep(0.1)
    began = time.time()
    time.sleep(2.0)
    _, answered, _, _ = rates(watch, [0], began, time.time() - 0.1)
    figures["loss10"] = (None, answered[0], planned_on_stale_s(watch, 0, began, time.time() - 0.1))
    relay.upstream.loss, relay.downstream.loss = 0.0, 0.3
    began = time.time()
    time.sleep(2.0)
    ended = time.time() - 0.1
    _, answered, stale, _ = rates(watch, [0], began, ended)
    figures["loss30"] = (None, answered[0], planned_on_stale_s(watch, 0, began, ended), stale)
    relay.downstream.loss = 1.0
    cut = time.time()
    time.sleep(0.5)
    relay.downstream.loss = 0.0
    restored = time.time()
    back = wait_for(lambda: first_sent(watch.commands, restored, planned_for(0)), 3, "planning after the cut")
    during = sent_between(watch.commands, cut, restored, lambda c: c.robot_id == 0)
    stale_at = next((c.publish_time_s for c in during if c.status == "STALE"), None)
    assert stale_at is not None, "no STALE stop while every frame was lost"
    assert all(is_stop(c) for c in during if c.publish_time_s >= stale_at), "drove on while every frame was lost"
    stops = sum(c.publish_time_s >= stale_at for c in during)
    figures["cut"] = (stale_at - cut, stops, back - restored)
    return figures


def test_frames_arriving_later_than_the_stale_timeout_are_not_planned_on(children, watches, router):
    """Every frame 0.5 s late (the relay delays the world model's datagrams; the way back clean):
    each is five stale timeouts old when it comes, so the robot should get STALE stops, not plans
    made on a picture 0.5 s old (the agent's --max-age, 0.25 s by default)."""
    watch, relay = relayed_team(children, watches, router, prefix_for("ld"))
    try:
        relay.downstream.delay_s = 0.5
        time.sleep(1.0)  # the frames sent before the delay are through; the late ones coming
        began = time.time()
        time.sleep(1.5)
        ended = time.time() - 0.1
    finally:
        relay.close()
    commands = sent_between(watch.commands, began, ended, lambda c: c.robot_id == 0)
    planned = [c for c in commands if c.status != "STALE"]
    age = frame_age_s(watch, began, ended)
    line = report(
        f"frames 500 ms late: {len(planned)} of {len(commands)} commands planned (the rest STALE), on pictures up "
        f"to {ms(age)} old; the stale timeout is {ms(STALE_TIMEOUT_S)}"
    )
    assert commands, line
    assert age <= STALE_TIMEOUT_S + MARGIN_S, line

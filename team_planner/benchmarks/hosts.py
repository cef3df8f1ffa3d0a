"""``team-planner bench hosts``: the team spread over several hosts, a link cut and restored.

The hosts are Linux network namespaces on this machine (``ip netns``, root only), each with
nothing but its own loopback and a veth link to a bridge in the ``field`` namespace, so no
packet leaves the machine: ``field`` (10.77.0.1) runs the router and the world model (the
built-in simulator) and this benchmark's watcher; ``team-a`` (.2) the agents of robots 0-2 in
one process, ``team-b`` (.3) those of robots 3-5, ``recorder`` (.4) the recorder. Every process
is a Zenoh client of the router with its own credentials from ``team-planner keys`` (mutual TLS,
the router's access-control list), as on a field (docs/deployment.md).

The run: the team plays ``--seconds`` of the ``play`` scenario; ``--cut-at`` s after the first
frame ``team-b``'s link goes down (its veth, as a pulled cable or a robot out of Wi-Fi range)
for ``--cut-for`` s, then comes back up. It reports: the frame-to-command latency over the links
(world frame published in ``field``, command heard back there; each host's robots), how long
after the cut the cut-off robots stood (the simulator brakes a robot whose commands stop) while
the others were still answered, how long after the link came back each cut-off robot was driven
by its agent again (nothing restarted: Zenoh's client session resumes), and the recorder's file
(every frame of the run, reviewed). Each namespace is deleted at the end, whatever happened.

The functions below the shell are pure: the timeline's figures from the watcher's records.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from team_planner.benchmarks.soak import last_json
from team_planner.planning.stats import percentiles
from team_planner.recorder.review import review
from team_planner.transport import security

NET = "10.77.0"  # the field network's /24; the bridge in `field` is .1
HOSTS = {"team-a": (2, (0, 1, 2)), "team-b": (3, (3, 4, 5)), "recorder": (4, ())}  # name: (address, robots)
PORT = 7447
RATE_HZ = 60.0
START_S = 120.0  # the team's start on a loaded 2-core machine (kernels load from the cache)
STILL_MPS = 0.02  # slower than this a robot stands
CUT_HOST = "team-b"


def ns_name(tag: str, host: str) -> str:
    """A namespace's name: this run's ``tag`` and the host, so runs side by side never collide."""
    return f"{tag}-{host}"


class Hosts:
    """The namespaces and links of one run (a context manager: deleted on exit, whatever happened)."""

    def __init__(self, tag: str):
        self.tag = tag
        self.names = {h: ns_name(tag, h) for h in ("field", *HOSTS)}
        self.made: list[str] = []

    def __enter__(self) -> Hosts:
        try:
            self._build()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _build(self) -> None:
        field_ns = self.names["field"]
        for ns in self.names.values():
            ip("netns", "add", ns)
            self.made.append(ns)
            ip("-n", ns, "link", "set", "lo", "up")
        ip("-n", field_ns, "link", "add", "br0", "type", "bridge")
        ip("-n", field_ns, "addr", "add", f"{NET}.1/24", "dev", "br0")
        ip("-n", field_ns, "link", "set", "br0", "up")
        for host, (address, _) in HOSTS.items():
            ns, near, far = self.names[host], f"v{address}", f"p{address}"
            ip("-n", ns, "link", "add", near, "type", "veth", "peer", "name", far, "netns", field_ns)
            ip("-n", ns, "addr", "add", f"{NET}.{address}/24", "dev", near)
            ip("-n", ns, "link", "set", near, "up")
            ip("-n", field_ns, "link", "set", far, "master", "br0")
            ip("-n", field_ns, "link", "set", far, "up")

    def link(self, host: str, up: bool) -> float:
        """Bring ``host``'s link up or down; the wall time it was done."""
        ip("-n", self.names[host], "link", "set", f"v{HOSTS[host][0]}", "up" if up else "down")
        return time.time()

    def wait_listening(self, host: str, port: int, within_s: float) -> None:
        """Until a TCP socket listens on ``port`` in ``host`` (read off ``/proc/net/tcp`` there)."""
        deadline, wanted = time.monotonic() + within_s, f":{port:04X} "
        while time.monotonic() < deadline:
            table = subprocess.run(["ip", "netns", "exec", self.names[host], "cat", "/proc/net/tcp"],
                                   capture_output=True, text=True, check=False).stdout  # fmt: skip
            if any(wanted in line.split("00000000:0000")[0] and " 0A " in line for line in table.splitlines()):
                return
            time.sleep(0.1)
        raise RuntimeError(f"nothing listens on port {port} in {host} within {within_s:g} s")

    def argv(self, host: str, *command: str) -> list[str]:
        """``command`` (a ``team-planner`` command's arguments) run in ``host``."""
        return ["ip", "netns", "exec", self.names[host], sys.executable, "-P", "-m", "team_planner", *command]

    def close(self) -> None:
        for ns in reversed(self.made):  # a namespace's veths go with it
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, check=False)
        self.made.clear()


def ip(*args: str) -> None:
    """``ip ARGS`` (iproute2); RuntimeError with what it said when it fails."""
    done = subprocess.run(["ip", *args], capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {done.stderr.strip() or f'exit {done.returncode}'}")


def available() -> str | None:
    """Why this machine cannot build the hosts (None: it can): root and iproute2's netns."""
    if os.geteuid() != 0:
        return "network namespaces need root"
    probe = f"tpprobe{os.getpid() % 100000}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True, check=False)
    if made.returncode != 0:
        return f"ip netns add: {made.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True, check=False)
    return None


@dataclass
class Timeline:
    """What the watcher in ``field`` heard: world frames ``(heard_s, publish_s, {robot: speed})``
    and commands ``(heard_s, robot, frame, status)``, wall seconds; frames' publish times by number."""

    frames: list = field(default_factory=list)
    commands: list = field(default_factory=list)
    published: dict = field(default_factory=dict)


def run_hosts(seconds: float, cut_at_s: float, cut_for_s: float, out_dir: str, tag: str) -> dict:
    """One run (see the module); its figures and every process's summary."""
    keys_dir, recording = os.path.join(out_dir, "keys"), os.path.join(out_dir, "team.rrd")
    endpoint = f"tls/{NET}.1:{PORT}"
    subprocess.run([sys.executable, "-P", "-m", "team_planner", "keys", "--out", keys_dir, "--robots", "6",
                    "--agents-per-process", "3", "--endpoint", endpoint, "--host", f"{NET}.1"],
                   check=True, capture_output=True)  # fmt: skip
    config = lambda name: os.path.join(keys_dir, f"{name}.json5")  # noqa: E731
    timeline_path = os.path.join(out_dir, "timeline.json")
    for stale in (timeline_path, timeline_path + ".ready", timeline_path + ".first", recording):  # an --out used before
        with contextlib.suppress(FileNotFoundError):
            os.unlink(stale)
    procs: dict[str, subprocess.Popen] = {}
    with Hosts(tag) as hosts, contextlib.ExitStack() as stack:
        stack.callback(_stop_all, procs)
        logs = Path(out_dir)

        def start(name: str, argv: list[str]) -> None:
            out = stack.enter_context(open(logs / f"{name}.out", "w"))
            err = stack.enter_context(open(logs / f"{name}.err", "w"))
            env = {**os.environ, "RERUN_ANALYTICS": "0", "PYTHONPATH": os.pathsep.join(sys.path)}
            procs[name] = subprocess.Popen(argv, stdout=out, stderr=err, env=env)

        start("router", hosts.argv("field", "router", "--zenoh-config", config("router")))
        hosts.wait_listening("field", PORT, START_S)  # a client with its config file gives up on a router not there
        watcher = ["team_planner.benchmarks.hosts", config("watcher"), timeline_path, str(seconds + START_S)]
        start("watcher", ["ip", "netns", "exec", hosts.names["field"], sys.executable, "-P", "-m", *watcher])
        _wait_file(timeline_path + ".ready", procs, START_S)  # the router takes TLS clients: the watcher is one
        for host, (_, robots) in HOSTS.items():
            if robots:
                ids = [a for r in robots for a in ("--robot", str(r))]
                start(
                    host,
                    hosts.argv(host, "agent", *ids, "--json", "--zenoh-config", config(security.agent_name(robots))),
                )
        start("recorder", hosts.argv("recorder", "record", "--out", recording, "--json", "--zenoh-config",
                                     config("recorder")))  # fmt: skip
        start("world", hosts.argv("field", "world-model", "--robots", "6", "--opponents", "6", "--rate", str(RATE_HZ),
                                  "--duration", str(seconds), "--wait-agents", "6", "--wait-recorder", "--json",
                                  "--zenoh-config", config("world-model")))  # fmt: skip
        first = float(_wait_file(timeline_path + ".first", procs, START_S))
        time.sleep(max(first + cut_at_s - time.time(), 0.0))
        cut = hosts.link(CUT_HOST, up=False)
        time.sleep(cut_for_s)
        back = hosts.link(CUT_HOST, up=True)
        procs["world"].wait(timeout=seconds + START_S)
        time.sleep(1.0)  # the last commands and frames on their way
        codes = {name: _stop(p) for name, p in procs.items() if name != "router"}
        codes["router"] = _stop(procs["router"])
    summaries = {name: last_json((Path(out_dir) / f"{name}.out").read_text().splitlines()) for name in codes
                 if name != "watcher"}  # fmt: skip
    reviewed = review(recording)
    return {"cut_s": cut, "back_s": back, **figures(_read_timeline(timeline_path), cut, back), "exit_codes": codes,
            "stale_stops": {h: (summaries.get(h) or {}).get("stale_stops") for h in HOSTS if HOSTS[h][1]},
            "world_frames": (summaries.get("world") or {}).get("frames"),
            "recorded": {k: reviewed[k] for k in ("frames", "complete", "verdict")}}  # fmt: skip


def _wait_file(path: str, procs: dict, within_s: float) -> str:
    """The text of the marker file ``path`` once the watcher has written it (every process still running)."""
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        if os.path.exists(path):
            return Path(path).read_text()
        dead = [f"{n} (exit {p.returncode})" for n, p in procs.items() if p.poll() is not None]
        if dead:
            raise RuntimeError(f"the team did not start: {', '.join(dead)} ended")
        time.sleep(0.05)
    raise RuntimeError(f"no {os.path.basename(path)} within {within_s:g} s")


def _stop(proc: subprocess.Popen) -> int | None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def _stop_all(procs: dict) -> None:
    for proc in procs.values():
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _read_timeline(path: str) -> Timeline:
    raw = json.loads(Path(path).read_text())
    return Timeline(raw["frames"], raw["commands"], {int(k): v for k, v in raw["published"].items()})


def figures(t: Timeline, cut_s: float, back_s: float) -> dict:
    """The run's figures from the watcher's timeline (wall seconds; see the module)."""
    cut_off = set(HOSTS[CUT_HOST][1])
    others = {r for _, (_, robots) in HOSTS.items() for r in robots} - cut_off
    latency: dict[str, list[float]] = {h: [] for h, (_, robots) in HOSTS.items() if robots}
    host_of = {r: h for h, (_, robots) in HOSTS.items() for r in robots}
    for heard, robot, frame, status in t.commands:
        if status != "STALE" and frame in t.published and not cut_s <= heard < back_s + 2.0:
            latency[host_of[robot]].append(heard - t.published[frame])
    stood = _stood_after(t.frames, cut_off, cut_s)
    answered = _answered(t, others, cut_s, back_s)
    rejoined = {r: _first_planned(t.commands, r, back_s) for r in sorted(cut_off)}
    return {
        "latency_ms": {h: {**percentiles(1e3 * np.asarray(v), digits=2), "n": len(v)} for h, v in latency.items()},
        "stood_after_cut_s": None if stood is None else round(stood - cut_s, 3),
        "others_answered_during_cut": answered,
        "cut_off_planned_during_cut": sum(
            1 for heard, r, _, s in t.commands if r in cut_off and s != "STALE" and cut_s + 0.5 <= heard < back_s
        ),
        "rejoined_after_s": {r: (None if v is None else round(v - back_s, 3)) for r, v in rejoined.items()},
        "frames": len(t.frames),
    }


def _stood_after(frames: list, robots: set, since_s: float) -> float | None:
    """The first frame heard after ``since_s`` from which every robot of ``robots`` stands for good
    (until the next frame in which one moves: the last such start before the link came back)."""
    standing_since = None
    for heard, _, speeds in frames:
        if heard < since_s:
            continue
        still = all(speeds.get(str(r), 0.0) < STILL_MPS for r in robots)
        if still and standing_since is None:
            standing_since = heard
        elif not still:
            standing_since = None
        if standing_since is not None and heard - standing_since > 0.5:
            return standing_since
    return None


def _answered(t: Timeline, robots: set, since_s: float, until_s: float) -> float:
    """The share of frames published in ``[since_s, until_s)`` that every robot of ``robots``
    answered with a planned command (as heard in ``field``)."""
    window = {f for f, p in t.published.items() if since_s <= p < until_s}
    got: dict[int, set] = {}
    for _, robot, frame, status in t.commands:
        if frame in window and robot in robots and status != "STALE":
            got.setdefault(frame, set()).add(robot)
    return round(sum(got.get(f, set()) >= robots for f in window) / max(len(window), 1), 4)


def _first_planned(commands: list, robot: int, since_s: float) -> float | None:
    return next((heard for heard, r, _, s in commands if r == robot and s != "STALE" and heard >= since_s), None)


def watch(config: str, out: str, seconds: float) -> None:
    """The watcher in ``field``: every world frame and command heard, with its wall time, until
    SIGINT or ``seconds``; written to ``out`` as JSON (and ``out.first``: the first frame's time)."""
    from team_planner import transport
    from team_planner.planning.protocol import Keys, decode_command, decode_world

    keys, t = Keys(), Timeline()
    stop = transport.stop_event()

    def on_world(sample) -> None:
        heard, w = time.time(), decode_world(sample.payload.to_bytes())
        if not t.frames:
            Path(out + ".first").write_text(repr(heard))
        t.published[w.frame] = w.publish_time_s
        t.frames.append(
            (heard, w.publish_time_s, {str(r.id): float(abs(complex(r.vx_mps, r.vy_mps))) for r in w.robots})
        )

    def on_command(sample) -> None:
        heard, c = time.time(), decode_command(sample.payload.to_bytes())
        t.commands.append((heard, c.robot_id, c.frame, c.status))

    with _session(config, START_S) as session:
        subs = [session.declare_subscriber(keys.world, on_world), session.declare_subscriber(keys.commands, on_command)]
        Path(out + ".ready").write_text("")
        stop.wait(seconds)
        for s in subs:
            s.undeclare()
    Path(out).write_text(json.dumps({"frames": t.frames, "commands": t.commands, "published": t.published}))


def _session(config: str, within_s: float):
    """A session of ``config``, retried until the router (started just before) listens."""
    from team_planner import transport

    deadline = time.monotonic() + within_s
    while True:
        try:
            return transport.open_session(transport.make_config(file=config), small=False)
        except transport.NetworkError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def main(args) -> int:
    why = available()
    if why is not None:
        print(f"bench hosts: {why}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="tp-hosts-") as out_dir:
        result = run_hosts(args.seconds, args.cut_at, args.cut_for, args.out or out_dir, f"tp{os.getpid() % 100000}")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":  # the watcher, started by run_hosts inside `field`
    watch(sys.argv[1], sys.argv[2], float(sys.argv[3]))

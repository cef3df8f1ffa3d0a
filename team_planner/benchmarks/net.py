"""``team-planner bench protocol``, ``bench zenoh`` and ``bench reply``: what the wire costs on this machine.

``protocol`` times the codec on a full Division A world frame (11 + 11 robots and the ball, from
the simulator's "crossing" scenario after half a second, so velocities and swept ellipses are not
trivial) and on one robot command. ``zenoh`` measures publish-to-receive latency between two
processes on loopback: this process runs a router on a free 127.0.0.1 port and subscribes to the
world key, a ``team-planner world-model`` child publishes; each frame's latency is
``time.time()`` at receipt minus its ``publish_time_s`` (one host, one clock). The publisher reads
its clock before building and encoding the frame, so the figure includes that work; the receiver
polls its channel every :data:`POLL_S`, which adds up to that much.

``reply`` measures what a small process pays per message, the cost that dominates an agent with
a cheap planner: a child receives a full world frame and publishes one command in reply (no
decoding), this process sends the next frame one period later; the child's CPU time
(``time.process_time()``, all its threads, Zenoh's included) over ``--messages`` frames after a
warm-up, divided by their number. Each variant is one way to run the child: Zenoh's defaults
with a Python callback per sample (how every process ran before), the project's runtime (one
Zenoh worker thread, no shared memory) with that callback, and the project's runtime with
:class:`transport.Latest` (Zenoh's ring channel, no Python on Zenoh's threads). The variants take
turns, ``--repeats`` times, so a busy machine hurts them alike; the row gives the median.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np

from team_planner import transport
from team_planner.benchmarks.measure import print_rows, timings_us
from team_planner.planning.protocol import Keys, RobotCommand, decode_command, decode_world, encode
from team_planner.planning.stats import percentiles
from team_planner.world_model.frames import world_state
from team_planner.world_model.process import MAX_RATE_HZ
from team_planner.world_model.scenarios import make_sim

TEAM_SIZE = 11
WARM_STEPS = 30  # simulator steps of 1/60 s before the frame is taken
POLL_S = 0.0002
STARTUP_ALLOWANCE_S = 30.0  # the child's imports and session, on a slow machine
CHANNEL_CAPACITY = 4096  # bounded FIFO; drained continuously, so it never fills at 128 Hz
REPLY_WARM_UP = 50  # frames the reply child answers before its clock starts
REPLY_KEYS = ("bench/reply/world", "bench/reply/command", "bench/reply/alive")
# variant -> (ZENOH_RUNTIME of the child, shared memory on?, how it receives)
REPLY_VARIANTS = {
    "zenoh defaults, callback": ("()", True, "callback"),
    "one worker, callback": (transport.SMALL_PROCESS_RUNTIME, False, "callback"),
    "one worker, ring (Latest)": (transport.SMALL_PROCESS_RUNTIME, False, "ring"),
}


def full_world():
    """A Division A world frame: 11 of ours driving, 11 opponents crossing with their swept ellipses, the ball."""
    sim = make_sim("crossing", robots=TEAM_SIZE, opponents=TEAM_SIZE, seed=0)
    for _ in range(WARM_STEPS):
        for robot_id in sim.robot_ids.tolist():  # ours drive curves, so their velocities are not zero either
            sim.command(robot_id, 1.0, 0.5 + 0.1 * robot_id)
        sim.step(1 / 60)
    return world_state(sim, WARM_STEPS, "blue", time.time())


def sample_command() -> RobotCommand:
    return RobotCommand(
        3, WARM_STEPS, 1.2, -0.4, -0.32, 1.26, 0.8, 0.0004, "OK", "", "attacker", 2.5, -1.0, time.time()
    )


def bench_protocol(args) -> int:
    if args.calls < 1:
        print("error: --calls must be at least 1", file=sys.stderr)
        return 2
    rows = _codec_rows("world (11 + 11)", full_world(), decode_world, args.calls)
    rows += _codec_rows("command", sample_command(), decode_command, args.calls)
    print_rows(
        f"{'message':<16} {'call':<7} {'bytes':>6} {'p50 us':>8} {'p99 us':>8}",
        rows,
        lambda r: f"{r['message']:<16} {r['call']:<7} {r['bytes']:>6} {r['p50_us']:>8.1f} {r['p99_us']:>8.1f}",
        args.json,
        calls=args.calls,
    )
    return 0


def _codec_rows(name: str, message, decoder, calls: int) -> list[dict]:
    """Encode and decode rows of one message: its size, p50 and p99 microseconds per call."""
    payload = encode(message)
    if decoder(payload) != message:
        raise RuntimeError(f"{name} does not survive a round trip")
    rows = []
    for call, fn in (("encode", lambda _: encode(message)), ("decode", lambda _: decoder(payload))):
        rows.append({"message": name, "call": call, "bytes": len(payload), **_percentiles(timings_us(fn, calls), "us")})
    return rows


def bench_zenoh(args) -> int:
    try:
        rates = [float(r) for r in args.rates.split(",")]
    except ValueError:
        rates = []
    if not rates or not all(0 < r <= MAX_RATE_HZ for r in rates) or not 0 < args.seconds <= 600:
        print(
            f"error: --rates must list rates in (0, {MAX_RATE_HZ:g}] Hz and --seconds be in (0, 600]", file=sys.stderr
        )
        return 2
    rows = [measure_latency(rate, args.seconds) for rate in rates]
    header = (f"{'rate Hz':>7} {'p50 ms':>7} {'p99 ms':>7} {'max ms':>7} {'received':>8} {'expected':>8} "
              f"{'missing':>7} {'published':>9} {'got Hz':>7}")  # fmt: skip

    def line(r):
        return (f"{r['rate_hz']:>7g} {r['p50_ms']:>7.2f} {r['p99_ms']:>7.2f} {r['max_ms']:>7.2f} {r['received']:>8} "
                f"{r['expected']:>8} {r['missing']:>7} {r['published']:>9} {r['achieved_hz']:>7.1f}")  # fmt: skip

    print_rows(header, rows, line, args.json, seconds=args.seconds)
    return 0


def measure_latency(rate_hz: float, seconds: float) -> dict:
    """One world-model child at ``rate_hz`` for ``seconds``; latency and loss of the frames received here.

    ``expected`` spans the frame numbers from the first received to the last, ``missing`` are the
    gaps in it; ``published`` is the child's own count (frames before the subscription reached the
    publisher are published but not expected).
    """
    endpoint = transport.free_loopback_endpoint()
    frames, latencies, received_at = [], [], []
    with transport.open_router(endpoint) as session:
        inbox = transport.Queued(session, Keys().world, CHANNEL_CAPACITY)
        child = _start_world_model(rate_hz, seconds, endpoint)
        try:
            deadline = time.monotonic() + seconds + STARTUP_ALLOWANCE_S
            quiet_since = None
            while time.monotonic() < deadline:
                sample = inbox.take()
                now = time.time()
                if sample is None:
                    if child.poll() is not None:  # drain what is still in flight, then stop
                        quiet_since = quiet_since or time.monotonic()
                        if time.monotonic() - quiet_since > 0.2:
                            break
                    time.sleep(POLL_S)
                    continue
                world = decode_world(sample[1])
                frames.append(world.frame)
                latencies.append(now - world.publish_time_s)
                received_at.append(now)
        finally:
            summary = _stop(child)
    if not frames:
        raise RuntimeError(f"no world frame received at {rate_hz:g} Hz")
    expected = max(frames) - min(frames) + 1
    span = received_at[-1] - received_at[0]
    return {
        "rate_hz": rate_hz,
        **_percentiles(1e3 * np.array(latencies), "ms"),
        "max_ms": 1e3 * max(latencies),
        "received": len(set(frames)),
        "expected": expected,
        "missing": expected - len(set(frames)),
        "published": summary.get("frames", -1),
        "achieved_hz": (len(frames) - 1) / span if span > 0 else 0.0,
    }


def _start_world_model(rate_hz: float, seconds: float, endpoint: str) -> subprocess.Popen:
    command = [sys.executable, "-P", "-m", "team_planner", "world-model", "--rate", f"{rate_hz:g}",
               "--scenario", "crossing", "--robots", str(TEAM_SIZE), "--opponents", str(TEAM_SIZE),
               "--duration", f"{seconds:g}", "--connect", endpoint, "--json"]  # fmt: skip
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def _stop(child: subprocess.Popen) -> dict:
    """Terminate the child if it still runs, reap it, and return its JSON summary (empty if none)."""
    if child.poll() is None:
        child.terminate()
    try:
        out, err = child.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        child.kill()
        out, err = child.communicate()
    if child.returncode != 0:
        print(f"world-model exited with {child.returncode}: {err.strip()[-500:]}", file=sys.stderr)
    try:
        return json.loads(out.strip().splitlines()[-1])
    except (IndexError, ValueError):
        return {}


def _percentiles(samples: np.ndarray, unit: str) -> dict:
    return {f"{name}_{unit}": value for name, value in percentiles(samples).items()}


def bench_reply(args) -> int:
    if not 1 <= args.messages <= 10000 or not 0 < args.rate <= MAX_RATE_HZ or not 1 <= args.repeats <= 20:
        print(f"error: --messages in 1..10000, --rate in (0, {MAX_RATE_HZ:g}], --repeats in 1..20", file=sys.stderr)
        return 2
    runs: dict[str, list[dict]] = {name: [] for name in REPLY_VARIANTS}
    for _ in range(args.repeats):
        for name in REPLY_VARIANTS:
            runs[name].append(measure_reply(name, args.messages, args.rate))
    rows = [_reply_row(name, results) for name, results in runs.items()]
    header = (
        f"{'variant':<28} {'CPU us/message':>14} {'min':>7} {'max':>7} {'RTT p50 ms':>10} {'RTT p99 ms':>10} "
        f"{'threads':>7}"
    )

    def line(r):
        return (f"{r['variant']:<28} {r['cpu_us_per_message']:>14.0f} {r['cpu_us_min']:>7.0f} {r['cpu_us_max']:>7.0f} "
                f"{r['rtt_ms_p50']:>10.2f} {r['rtt_ms_p99']:>10.2f} {r['threads']:>7}")  # fmt: skip

    lead = [f"{args.messages} frames of {len(encode(full_world()))} bytes at {args.rate:g} Hz per run, "
            f"{args.repeats} runs per variant, the median"]  # fmt: skip
    print_rows(header, rows, line, args.json, lead=lead, messages=args.messages, rate_hz=args.rate)
    return 0


def _reply_row(name: str, results: list[dict]) -> dict:
    cpu = [r["cpu_us_per_message"] for r in results]
    return {
        "variant": name,
        "cpu_us_per_message": float(np.median(cpu)),
        "cpu_us_min": min(cpu),
        "cpu_us_max": max(cpu),
        "rtt_ms_p50": float(np.median([r["rtt_ms_p50"] for r in results])),
        "rtt_ms_p99": float(np.median([r["rtt_ms_p99"] for r in results])),
        "threads": results[-1]["threads"],
        "steal_percent": [r["steal_percent"] for r in results],
    }


def measure_reply(variant: str, messages: int, rate_hz: float) -> dict:
    """One run of the reply child in ``variant``: its CPU per message, the round trips seen from here."""
    from team_planner.benchmarks.measure import cpu_ticks, steal_percent

    world_key, command_key, alive_key = REPLY_KEYS
    payload, period = encode(full_world()), 1.0 / rate_hz
    endpoint = transport.free_loopback_endpoint()
    with (
        transport.open_router(endpoint),
        transport.open_session(transport.make_config("peer", connect=[endpoint]), small=False) as session,
    ):
        replies = transport.Queued(session, command_key, CHANNEL_CAPACITY)
        alive = transport.Tokens(session, alive_key)
        publisher = transport.publisher(session, world_key)
        child = _start_reply_child(variant, endpoint, messages)
        try:
            _wait_live(alive, child)
            before = cpu_ticks()
            rtt = _ping(
                publisher, payload, replies, child, period, deadline_s=3 * (messages + REPLY_WARM_UP) * period + 30
            )
            out, err = child.communicate(timeout=30)
        finally:
            if child.poll() is None:
                child.kill()
                child.communicate()
    if child.returncode != 0:
        raise RuntimeError(f"reply child ({variant}) exited with {child.returncode}: {err.strip()[-500:]}")
    result = json.loads(out.strip().splitlines()[-1])
    q = percentiles(1e3 * np.array(rtt))
    rtt_ms = {f"rtt_ms_{name}": float("nan") if v is None else v for name, v in q.items()}
    return {**result, **rtt_ms, "steal_percent": steal_percent(before, cpu_ticks())}


def _start_reply_child(variant: str, endpoint: str, messages: int) -> subprocess.Popen:
    runtime, _, _ = REPLY_VARIANTS[variant]
    code = "import sys; from team_planner.benchmarks.net import reply_child; reply_child(*sys.argv[1:])"
    env = {**os.environ, transport.RUNTIME_ENV: runtime}
    return subprocess.Popen([sys.executable, "-P", "-c", code, variant, endpoint, str(messages)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)  # fmt: skip


def _wait_live(alive, child: subprocess.Popen) -> None:
    deadline = time.monotonic() + STARTUP_ALLOWANCE_S
    while next(alive.changes(), None) is None:
        if child.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"the reply child did not come up: {child.poll()}")
        time.sleep(0.01)
    time.sleep(0.2)  # the child's subscription reaches this side too


def _ping(publisher, payload: bytes, replies, child, period_s: float, deadline_s: float) -> list[float]:
    """Send a frame each period until the child exits; the round trip of each frame answered within it."""
    rtt, next_s, end = [], time.monotonic(), time.monotonic() + deadline_s
    while child.poll() is None and time.monotonic() < end:
        sent = time.perf_counter()
        publisher.put(payload)
        while time.perf_counter() - sent < period_s:
            if replies.take() is not None:
                rtt.append(time.perf_counter() - sent)
                break
            time.sleep(POLL_S)
        next_s += period_s
        time.sleep(max(next_s - time.monotonic(), 0.0))
    return rtt


def reply_child(variant: str, endpoint: str, messages: str) -> None:
    """The child of :func:`measure_reply`: answer ``REPLY_WARM_UP + messages`` frames, print its CPU per message."""
    _, shared_memory, receive = REPLY_VARIANTS[variant]
    world_key, command_key, alive_key = REPLY_KEYS
    count, reply = int(messages), encode(sample_command())
    config = transport.make_config("peer", connect=[endpoint], shared_memory=shared_memory)
    with transport.open_session(config) as session:
        latest = transport.Latest if receive == "ring" else transport.CallbackLatest
        inbox = latest(session, world_key)
        publisher = transport.publisher(session, command_key)
        token = transport.token(session, alive_key)
        answered, cpu_start = 0, 0.0
        while answered < REPLY_WARM_UP + count:
            if inbox.wait(1.0) is None:
                continue
            publisher.put(reply)
            answered += 1
            if answered == REPLY_WARM_UP:
                cpu_start = time.process_time()
        cpu_s = time.process_time() - cpu_start
        threads = len(os.listdir("/proc/self/task")) if os.path.isdir("/proc/self/task") else 0
        token.undeclare()
        inbox.close()
    print(json.dumps({"cpu_us_per_message": round(1e6 * cpu_s / count, 1), "threads": threads}))

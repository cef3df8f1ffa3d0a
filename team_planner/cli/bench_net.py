"""``team-planner bench protocol`` and ``bench zenoh``: what the wire costs on this machine.

``protocol`` times the codec on a full Division A world frame (11 + 11 robots and the ball, from
the simulator's "crossing" scenario after half a second, so velocities and swept ellipses are not
trivial) and on one robot command. ``zenoh`` measures publish-to-receive latency between two
processes on loopback: this process runs a router on a free 127.0.0.1 port and subscribes to the
world key, a ``team-planner world-model`` child publishes; each frame's latency is
``time.time()`` at receipt minus its ``publish_time_s`` (one host, one clock). The publisher reads
its clock before building and encoding the frame, so the figure includes that work; the receiver
polls its channel every :data:`POLL_S`, which adds up to that much.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np
import zenoh

from team_planner.cli import network
from team_planner.cli.bench import percentiles, print_rows, timings_us
from team_planner.protocol import Keys, RobotCommand, decode_command, decode_world, encode
from world_model.frames import world_state
from world_model.process import MAX_RATE_HZ
from world_model.scenarios import make_sim

TEAM_SIZE = 11
WARM_STEPS = 30  # simulator steps of 1/60 s before the frame is taken
POLL_S = 0.0002
STARTUP_ALLOWANCE_S = 30.0  # the child's imports and session, on a slow machine
CHANNEL_CAPACITY = 4096  # bounded FIFO; drained continuously, so it never fills at 128 Hz


def add_bench_parser(which) -> None:
    p = which.add_parser("protocol", help="encode/decode time and size of a world frame and a command")
    p.add_argument("--calls", type=int, default=2000, help="timed calls per row (default 2000)")
    p.add_argument("--json", action="store_true", help="also print the rows as one JSON object")
    p.set_defaults(run=bench_protocol)
    z = which.add_parser("zenoh", help="publish-to-receive latency of world frames between two processes")
    z.add_argument("--seconds", type=float, default=5.0, help="world-model run time per rate, s (default 5)")
    z.add_argument("--rates", default="60,128", help="comma-separated frame rates, Hz (default 60,128)")
    z.add_argument("--json", action="store_true", help="also print the rows as one JSON object")
    z.set_defaults(run=bench_zenoh)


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
    endpoint = network.free_loopback_endpoint()
    frames, latencies, received_at = [], [], []
    with network.open_session(network.make_config("router", listen=[endpoint])) as session:
        subscriber = session.declare_subscriber(Keys().world, zenoh.handlers.FifoChannel(CHANNEL_CAPACITY))
        child = _start_world_model(rate_hz, seconds, endpoint)
        try:
            deadline = time.monotonic() + seconds + STARTUP_ALLOWANCE_S
            quiet_since = None
            while time.monotonic() < deadline:
                sample = subscriber.try_recv()
                now = time.time()
                if sample is None:
                    if child.poll() is not None:  # drain what is still in flight, then stop
                        quiet_since = quiet_since or time.monotonic()
                        if time.monotonic() - quiet_since > 0.2:
                            break
                    time.sleep(POLL_S)
                    continue
                world = decode_world(sample.payload.to_bytes())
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
    command = [sys.executable, "-m", "team_planner", "world-model", "--rate", f"{rate_hz:g}", "--scenario", "crossing",
               "--robots", str(TEAM_SIZE), "--opponents", str(TEAM_SIZE), "--duration", f"{seconds:g}",
               "--connect", endpoint, "--json"]  # fmt: skip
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

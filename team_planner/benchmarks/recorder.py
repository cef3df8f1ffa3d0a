"""The recorder alone, fed pre-encoded payloads (no Zenoh), as its process would: CPU and file size per second of play.

No ``bench`` command runs it (docs/benchmarks.md's recorder figures come from a real team); call
:func:`bench` from Python.
"""

from __future__ import annotations

import math
import os
import time

from team_planner.planning.protocol import Keys, RobotCommand
from team_planner.recorder import import_rerun
from team_planner.recorder.layout import open_recording
from team_planner.recorder.process import FLUSH_S
from team_planner.recorder.recording import Recorder


def bench(
    seconds: float = 10.0, robots: int = 11, opponents: int = 11, rate_hz: float = 128.0, out: str | None = None
) -> dict:
    """What recording costs per second of play: CPU (this process, every thread) and file size.

    Simulates ``seconds`` of world time (the built-in simulator's ``random`` scenario, every robot
    commanded along an arc, one command per robot per frame, 2 ms after the frame), encodes every
    message first, then times ingesting them and flushing the columns every :data:`FLUSH_S` of
    world time into ``out`` (a temporary file if None). Zenoh's own receive cost is not in it.
    Returns frames, commands, ``cpu_s``, ``cpu_share`` (CPU seconds per second of play: the share
    of one core at real time), ``bytes`` and ``mb_per_min`` of play.
    """
    import tempfile

    from team_planner.planning.protocol import encode
    from team_planner.world_model.frames import world_state
    from team_planner.world_model.scenarios import make_sim

    rr = import_rerun()
    sim = make_sim("random", robots, opponents, seed=0)
    dt = 1.0 / rate_hz
    keys = Keys()
    roles = ("keeper", "attacker", "defender", "supporter")
    messages = []
    shapes: dict = {}
    t0 = time.time()
    for k in range(1, int(seconds * rate_hz) + 1):
        for i in sim.robot_ids.tolist():
            sim.command(int(i), 1.0 + 0.1 * i, 0.8 * math.sin(0.3 * k * dt + i))
        sim.step(dt)
        publish = t0 + k * dt
        messages.append(("world", None, encode(world_state(sim, k, "blue", publish, cache=shapes)), publish))
        for i in sim.robot_ids.tolist():
            i = int(i)
            command = RobotCommand(
                i, k, 1.0, 0.2, 0.1, 1.0, 0.5, 4e-4, "OK", "", roles[(i + k // 256) % 4], 1.0, -1.0, publish
            )
            messages.append(("command", keys.command(i), encode(command), publish + 0.002))
    per_flush = max(1, int(FLUSH_S * rate_hz))

    def record(path, messages):
        recorder = Recorder(rr, open_recording(rr, keys, path), keys)
        for kind, key, payload, recv in messages:
            if kind == "world":
                recorder.ingest_world(payload, recv)
                if recorder.stats["frames"] % per_flush == 0:
                    for job in recorder.flush_jobs():
                        job()
            else:
                recorder.ingest_command(key, payload, recv)
        recorder.close()
        return recorder

    with tempfile.TemporaryDirectory() as tmp:
        record(os.path.join(tmp, "warm-up.rrd"), messages[: len(messages) // 10])  # imports, first calls
        path = out or os.path.join(tmp, "bench.rrd")
        cpu0 = time.process_time()
        recorder = record(path, messages)
        cpu = time.process_time() - cpu0
        size = os.path.getsize(path)
    return {
        "frames": recorder.stats["frames"],
        "commands": recorder.stats["commands"],
        "robots": robots,
        "opponents": opponents,
        "rate_hz": rate_hz,
        "cpu_s": round(cpu, 3),
        "cpu_share": round(cpu / seconds, 4),
        "bytes": size,
        "mb_per_min": round(size / 1e6 * 60.0 / seconds, 2),
    }

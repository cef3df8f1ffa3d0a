"""The recorder's process shell: its subscriptions, its one loop, and the summary it ends with.

It subscribes like any other process of the team (bounded FIFO channels through
:class:`transport.Queued`, drained in its own loop; nothing runs in a Zenoh callback), hands each
payload with its receive time to :class:`team_planner.recorder.recording.Recorder`, and declares its own
liveliness token so ``sim`` can wait for it.
"""

from __future__ import annotations

import os
import sys
import time
from collections import deque

from team_planner import transport
from team_planner.planning.protocol import Keys
from team_planner.recorder import import_rerun
from team_planner.recorder.layout import open_recording
from team_planner.recorder.recording import Recorder

FLUSH_S = 1.0  # wall time between column flushes: what a live viewer lags by, and a kill loses, at most
QUEUE = {"world": 4096, "commands": 16384, "events": 4096}  # FIFO depths: 32 s of frames, 11 s of 11 robots at 128 Hz


def record(
    config, keys: Keys, out: str | None, spawn: bool = False, viewer: str | None = None, duration_s: float = 0.0,
    flow_robot: int | None = None,
) -> dict:  # fmt: skip
    """Record the team on ``config``'s session until SIGINT/SIGTERM or ``duration_s``; the summary.

    ``out``: the ``.rrd`` file; ``spawn``/``viewer``: also a live viewer; ``flow_robot``: also the
    flow field around this robot.
    """
    stop = transport.stop_event()  # before the slow imports: a SIGTERM meanwhile still ends cleanly
    with transport.open_session(config) as session:
        subs = subscribe(session, keys)  # first, so what is published while rerun loads waits in the FIFOs
        rr = import_rerun()
        rec = open_recording(rr, keys, out, spawn=spawn, viewer=viewer)
        recorder = Recorder(rr, rec, keys, flow_robot=flow_robot)
        summary = serve(session, recorder, subs, keys, duration_s, stop)
    if out:
        summary["out"] = out
        summary["bytes"] = os.path.getsize(out) if os.path.exists(out) else 0
    return summary


def subscribe(session, keys: Keys) -> dict:
    """The recorder's subscribers: bounded FIFO channels (read in :func:`serve`'s loop) and liveliness."""
    return {
        "world": transport.Queued(session, keys.world, QUEUE["world"]),
        "commands": transport.Queued(session, keys.commands, QUEUE["commands"]),
        "events": transport.Queued(session, keys.events, QUEUE["events"]),
        "alive": transport.AliveTracker(session, keys),
    }


def serve(session, recorder: Recorder, subs: dict, keys: Keys, duration_s: float = 0.0, stop=None) -> dict:
    """Record until ``stop`` is set (SIGINT/SIGTERM) or ``duration_s`` of wall time has passed; the summary.

    One loop does everything: drain the FIFOs, then one pending ``send_columns`` (a flush is spread
    over many turns so receive times stay fresh), or sleep 1 ms when there was nothing to do.
    """
    stop = transport.stop_event() if stop is None else stop
    token = transport.token(session, keys.alive("recorder", str(os.getpid())))
    print(f"# recording {keys.root}", file=sys.stderr, flush=True)
    started = time.monotonic()
    end = started + duration_s if duration_s > 0 else float("inf")
    jobs: deque = deque()
    last_flush = started
    drain = _Drain(recorder, subs)
    while not stop.is_set() and time.monotonic() < end:
        busy = drain()
        if jobs:
            jobs.popleft()()  # one send_columns, then back to the subscribers
        elif time.monotonic() - last_flush >= FLUSH_S:
            jobs.extend(recorder.flush_jobs())
            last_flush = time.monotonic()
        elif not busy:
            time.sleep(0.001)
    drain()
    token.undeclare()
    for job in jobs:
        job()
    recorder.close()
    summary = recorder.summary()
    summary["wall_time_s"] = round(time.monotonic() - started, 3)
    return summary


class _Drain:
    """Takes every sample waiting on the subscribers and stamps its receive time.

    A FIFO sample was received somewhere between the last time its channel was seen empty and the
    moment it is taken; that interval bounds the error of the stamp and goes with each command (the
    recorder leaves latencies with a bound above :data:`LATENCY_BOUND_S` out).
    """

    def __init__(self, recorder: Recorder, subs: dict):
        self.recorder, self.subs = recorder, subs
        self.commands_empty_at = time.time()

    def __call__(self) -> bool:
        recorder, subs = self.recorder, self.subs
        busy = False
        for kind, name, joined in subs["alive"].poll():  # first: stamped with the frames seen before them
            busy = True
            recorder.on_alive(kind, name, joined)
        while (s := subs["world"].take()) is not None:
            busy = True
            recorder.ingest_world(s[1], time.time())
        while (s := subs["commands"].take()) is not None:
            busy = True
            now = time.time()
            recorder.ingest_command(*s, now, now - self.commands_empty_at)
        self.commands_empty_at = time.time()
        while (s := subs["events"].take()) is not None:
            busy = True
            recorder.ingest_event(s[1])
        return busy


def summary_line(s: dict) -> str:
    where = f" to {s['out']} ({s.get('bytes', 0) / 1e6:.2f} MB)" if s.get("out") else ""
    return (
        f"record: {s['frames']} frames, {s['commands']} commands, {s['events']} events logged{where}; "
        f"{s['dropped_frames']} frames dropped (gaps in frame numbers), {s['rejected']} rejected payloads"
    )

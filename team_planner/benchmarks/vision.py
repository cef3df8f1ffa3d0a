"""``team-planner bench vision``: what the vision source spends per SSL-Vision packet and per frame.

The built-in simulator's ``--emit`` packets (four overlapping cameras, noise, dropouts) of a seeded
kickoff, replayed through :class:`team_planner.world_model.vision_source.VisionWorld`'s steps without the
socket: decoding (:func:`team_planner.world_model.vision.decode_packet`) and the tracker's update. Thread CPU.
"""

from __future__ import annotations

import time

import numpy as np

from team_planner.benchmarks.measure import print_rows
from team_planner.planning.stats import percentiles
from team_planner.world_model.frames import field_of
from team_planner.world_model.scenarios import make_sim
from team_planner.world_model.ssl_io import seen_of
from team_planner.world_model.tracker import Tracker
from team_planner.world_model.vision import CameraLayout, Cameras, decode_packet, detection_packets, detections_of


def run_bench(args) -> int:
    rows = [_row(n, args) for n in (6, 11)]
    print_rows(
        f"{'robots':>6} {'packets':>8} {'decode p50 us':>14} {'tracker p50 us':>15} {'packet p99 us':>14} "
        f"{'frame p50 ms':>13} {'frame p99 ms':>13}",
        rows,
        lambda r: (
            f"{r['robots']:>6} {r['packets']:>8} {r['decode_us_p50']:>14.1f} {r['tracker_us_p50']:>15.1f} "
            f"{r['packet_us_p99']:>14.1f} {r['frame_ms_p50']:>13.3f} {r['frame_ms_p99']:>13.3f}"
        ),
        args.json,
        (
            f"kickoff, N v N, 4 cameras at {args.rate:g} Hz for {args.seconds:g} s (seed {args.seed}), CPU per packet "
            "and per frame (all cameras):",
        ),
    )
    return 0


def _row(robots: int, args) -> dict:
    sim = make_sim("kickoff", robots, robots, args.seed)
    layout, rng, dt = CameraLayout.quadrants(field_of(sim)), np.random.default_rng(args.seed), 1.0 / args.rate
    frames = []
    for k in range(int(args.seconds * args.rate)):
        sim.step(dt)
        frames.append(detection_packets(seen_of(sim), k, layout, rng))
    tracker, cameras = Tracker(), Cameras()
    decode, track, per_frame = [], [], []
    for packets in frames:
        frame_cpu = 0.0
        for payload in packets:
            start = time.thread_time()
            packet = decode_packet(payload)
            middle = time.thread_time()
            if cameras.add(packet.frame):
                tracker.update(detections_of(packet.frame))
            end = time.thread_time()
            decode.append(middle - start)
            track.append(end - middle)
            frame_cpu += end - start
        per_frame.append(frame_cpu)
    both = np.add(decode, track)
    return {
        "robots": robots,
        "packets": len(decode),
        "decode_us_p50": percentiles(1e6 * np.asarray(decode), ("p50",), 1)["p50"],
        "tracker_us_p50": percentiles(1e6 * np.asarray(track), ("p50",), 1)["p50"],
        "packet_us_p99": percentiles(1e6 * both, ("p99",), 1)["p99"],
        **{f"frame_ms_{k}": v for k, v in percentiles(1e3 * np.asarray(per_frame), ("p50", "p99"), 3).items()},
    }

"""``team-planner review``: a recording made by the recorder, read back and summed up per robot.

Read with Rerun's chunk reader (``rerun.chunk.RrdReader(...).stream()``, which also reads a file
cut short by a kill); per robot: the distance driven, time in each role, closest approach,
contacts, latency p50/p99 and the world frames it left unanswered; and a verdict
(:func:`verdict`): our fouls, the faults of the run (stale worlds and stops, rejected messages,
agents that left) and robots that left many frames unanswered, each with its evidence. Start-up
(before a robot's first command) and shut-down (the last :data:`SHUTDOWN_S` of the world) are
no faults: every agent reports a stale world before the first frame and after the last. Robots of
our colour that no agent drove are no robots of ours here: the vision world model publishes them
as obstacles (opponent UNDRIVEN_ID_OFFSET + id), and the review names them (``undriven``).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from team_planner.planning.protocol import CONTACT_KINDS, is_foul
from team_planner.planning.stats import percentiles
from team_planner.recorder import import_rerun
from team_planner.recorder.layout import EVENT_LINE

FAULT_KINDS = ("stale_world", "stale_stop", "rejected_message", "agent_left", "camera_silent")
SHUTDOWN_S = 0.25  # world time before the last frame in which agents and processes may already be stopping
MAX_MISSING = 0.1  # a robot that left more of the frames in play unanswered fails the review (sim's bar too)
UNDRIVEN_ID_OFFSET = (
    16  # team_planner.world_model.vision_source's (not imported: it would load Zenoh and the SSL protocols here)
)


@dataclass
class Column:
    """The rows of one component of one entity, sorted by frame.

    ``values`` holds every instance of every row back to back ((K,), (K, 2) or strings) and
    ``lengths`` the instances per row, so row ``i`` owns ``values[offsets[i]:offsets[i + 1]]``.
    """

    frame: np.ndarray  # (R,) int
    time_s: np.ndarray  # (R,) world time, s
    values: np.ndarray
    lengths: np.ndarray  # (R,) int

    def row_of_instance(self) -> np.ndarray:
        return np.repeat(np.arange(len(self.frame)), self.lengths)

    def scalars(self) -> np.ndarray:
        """One value per row (the first instance), for Scalars."""
        starts = np.concatenate([[0], np.cumsum(self.lengths)[:-1]]).astype(int)
        return self.values[starts[self.lengths > 0]]


def load_recording(path: str | Path) -> tuple[dict[str, dict[str, Column]], bool]:
    """Every temporal component of the recording in ``path``: ``{entity: {component: Column}}``.

    Read with Rerun's own chunk reader (``rerun.chunk.RrdReader(path).stream()``), which also reads
    a file whose writer was killed before it could write the footer. Returns the columns and
    whether the footer was there (the recording was closed properly).
    """
    rr = import_rerun()
    import pyarrow as pa
    import pyarrow.compute as pc

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        reader = rr.chunk.RrdReader(str(path))
        recordings = reader.recordings()
    complete = not any("footer" in str(w.message) for w in caught)
    if not recordings:
        raise ValueError(f"{path}: no recording in this file")
    pieces: dict[tuple[str, str], list] = {}
    for chunk in reader.stream(store=recordings[0]):
        if chunk.is_static or chunk.is_empty:
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if "frame" not in names:
            continue
        frames = batch.column("frame").to_numpy(zero_copy_only=False)
        if "world_time" in names:
            times = batch.column("world_time").cast(pa.int64()).to_numpy(zero_copy_only=False) / 1e9
        else:
            times = np.full(len(frames), np.nan)
        for name in names:
            if ":" not in name:
                continue
            column = batch.column(name)
            lengths = pc.fill_null(pc.list_value_length(column), 0).to_numpy(zero_copy_only=False)
            values = column.flatten()
            if pa.types.is_fixed_size_list(values.type):
                size = values.type.list_size
                values = values.flatten().to_numpy(zero_copy_only=False).reshape(-1, size)
            elif pa.types.is_string(values.type) or pa.types.is_large_string(values.type):
                values = np.array(values.to_pylist(), dtype=object)
            elif pa.types.is_integer(values.type) or pa.types.is_floating(values.type):
                values = values.to_numpy(zero_copy_only=False)
            else:
                continue  # nested components (line strips): review does not need them
            pieces.setdefault((chunk.entity_path, name), []).append((frames, times, values, lengths))
    out: dict[str, dict[str, Column]] = {}
    for (entity, name), parts in pieces.items():
        out.setdefault(entity, {})[name] = _sorted_column(parts)
    return out, complete


def _sorted_column(parts: list) -> Column:
    frames = np.concatenate([p[0] for p in parts]).astype(np.int64)
    times = np.concatenate([p[1] for p in parts])
    values = np.concatenate([p[2] for p in parts])
    lengths = np.concatenate([p[3] for p in parts]).astype(np.int64)
    order = np.lexsort((times, frames))
    offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    lens, starts = lengths[order], offsets[order]
    first = np.cumsum(lens) - lens
    index = np.arange(lens.sum()) - np.repeat(first, lens) + np.repeat(starts, lens)
    return Column(frames[order], times[order], values[index], lens)


def review(path: str | Path) -> dict:
    """Per-robot figures of a recording made by ``record`` (see :func:`review_lines`)."""
    data, complete = load_recording(path)
    ours = data.get("/world/ours", {})
    summary: dict = {"file": str(path), "complete": complete, "frames": 0, "world_time_s": None, "robots": {}}
    if "Points2D:positions" not in ours:
        summary.update(commands=0, events=0, event_kinds={}, fouls=[], faults={})
        summary["verdict"] = verdict(summary)
        return summary
    positions, class_ids = ours["Points2D:positions"], ours["Points2D:class_ids"]
    summary["frames"] = len(positions.frame)
    summary["world_time_s"] = [round(float(positions.time_s[0]), 3), round(float(positions.time_s[-1]), 3)]
    rows = positions.row_of_instance()
    events = data.get("/events", {}).get("TextLog:text")
    parsed = [EVENT_LINE.match(text) for text in ([] if events is None else events.values)]
    contacts: dict[str, int] = {}  # robot name -> contact events naming it
    kinds: dict[str, int] = {}
    for m in parsed:
        if m is None:
            continue
        kinds[m["kind"]] = kinds.get(m["kind"], 0) + 1
        if m["kind"] in CONTACT_KINDS:
            for name in {i for i in m["ids"].split(",") if i}:
                contacts[name] = contacts.get(name, 0) + 1
    commands, letter, shut_down = 0, _our_letter(data), _shut_down_frame(positions)
    for robot_id in sorted(set(class_ids.values.tolist())):
        name = f"{letter}{robot_id}"
        mine = class_ids.values == robot_id
        xy = positions.values[mine]
        world_frames = set(positions.frame[rows[mine]].tolist())
        compute = data.get(f"/metrics/compute_ms/{name}", {}).get("Scalars:scalars")
        latency = data.get(f"/metrics/latency_ms/{name}", {}).get("Scalars:scalars")
        clearance = data.get(f"/metrics/clearance_m/{name}", {}).get("Scalars:scalars")
        labels = data.get(f"/targets/{name}", {}).get("LineStrips2D:labels")
        answered = set() if compute is None else set(compute.frame.tolist())
        in_play = {f for f in world_frames if min(answered, default=0) <= f < shut_down}
        commands += 0 if compute is None else len(compute.frame)
        end_s = float(positions.time_s[-1]) if compute is None else float(np.nanmax(compute.time_s))
        lat = np.array([]) if latency is None else latency.scalars()
        summary["robots"][str(robot_id)] = {
            "name": name,
            "distance_m": round(float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(xy) > 1 else 0.0, 3),
            "roles_s": _time_in_roles(labels, end_s),
            "min_clearance_m": None if clearance is None else round(float(np.min(clearance.scalars())), 3),
            "contacts": contacts.get(name, 0),
            "latency_ms": percentiles(lat, digits=3),
            "latency_samples": len(lat),
            "commands": 0 if compute is None else len(compute.frame),
            "frames": len(world_frames),
            "frames_missing_command": len(world_frames - answered),
            "first_command_frame": min(answered, default=None),
            "frames_in_play": len(in_play),
            "missing_in_play": len(in_play - answered),
        }
    summary.update(commands=commands, events=sum(kinds.values()), event_kinds=dict(sorted(kinds.items())))
    summary.update(_in_play(parsed, events, summary, letter, shut_down), undriven=_undriven(data, letter))
    summary["verdict"] = verdict(summary)
    return summary


def _undriven(data: dict, letter: str) -> list[str]:
    """Our colour's robots that no agent drove, by name (``B6``): the obstacles the vision world
    model published as opponent UNDRIVEN_ID_OFFSET + id. Named, never counted as unanswered: no
    agent of ours was there to answer (grSim's 11 a side against a team of six)."""
    ids = data.get("/world/opponents", {}).get("Points2D:class_ids")
    seen = [] if ids is None else sorted(set(ids.values.tolist()))
    return [f"{letter}{i - UNDRIVEN_ID_OFFSET}" for i in seen if i >= UNDRIVEN_ID_OFFSET]


def _shut_down_frame(positions: Column) -> int:
    """The first world frame of shut-down: :data:`SHUTDOWN_S` of world time before the last."""
    return int(positions.frame[positions.time_s >= positions.time_s[-1] - SHUTDOWN_S][0])


def _in_play(parsed, events: Column | None, s: dict, letter: str, end: int) -> dict:
    """Fouls, and faults between start-up and shut-down (frames ``[first command, end)``)."""
    first = min((r["first_command_frame"] for r in s["robots"].values() if r["first_command_frame"]), default=None)
    fouls, faults, edges = [], {}, 0
    for m, t in zip(parsed, [] if events is None else events.time_s, strict=True):
        if m is None:
            continue
        names, frame = [i for i in m["ids"].split(",") if i], int(m["frame"])
        if is_foul(m["kind"], bool(names) and names[0].startswith(letter)):
            fouls.append(f"t={t:.2f} s: {m.string[m.end() :]}")
        elif m["kind"] in FAULT_KINDS and (first is None or frame < first or frame >= end):
            edges += 1
        elif m["kind"] in FAULT_KINDS:
            faults[m["kind"]] = faults.get(m["kind"], 0) + 1
    return {"fouls": fouls, "faults": dict(sorted(faults.items())), "start_up_shut_down_reports": edges}


def verdict(s: dict) -> str:
    """``ok``, or ``FAILED: ...`` with each reason and its evidence."""
    why = []
    if s.get("fouls"):
        shown = "; ".join(s["fouls"][:3]) + ("; ..." if len(s["fouls"]) > 3 else "")
        why.append(f"{len(s['fouls'])} foul{'s' * (len(s['fouls']) != 1)} by our robots: {shown}")
    if s.get("faults"):
        why.append("faults in play: " + ", ".join(f"{k} {v}" for k, v in s["faults"].items()))
    for r in s["robots"].values():
        if r["frames_in_play"] and r["missing_in_play"] > MAX_MISSING * r["frames_in_play"]:
            why.append(f"{r['name']} left {r['missing_in_play']} of {r['frames_in_play']} frames in play unanswered")
    if not s["frames"]:
        why.append("no world frames in the recording")
    return "FAILED: " + "; ".join(why) if why else "ok"


def _our_letter(data: dict) -> str:
    """Our team's letter, ``B`` or ``Y``: the first of the names our speed plots go by."""
    prefix = "/metrics/speed_mps/"
    return next((entity[len(prefix)] for entity in data if entity.startswith(prefix)), "B")


def _time_in_roles(labels: Column | None, end_s: float) -> dict[str, float]:
    """World time spent in each role, from the rows where the role changed to ``end_s``."""
    if labels is None or not len(labels.frame):
        return {}
    starts = labels.time_s[labels.lengths > 0]
    roles = labels.values
    ends = np.append(starts[1:], max(end_s, float(starts[-1])))
    spent: dict[str, float] = {}
    for role, t0, t1 in zip(roles.tolist(), starts.tolist(), ends.tolist(), strict=True):
        spent[role] = spent.get(role, 0.0) + max(t1 - t0, 0.0)
    return {role: round(s, 3) for role, s in sorted(spent.items(), key=lambda kv: -kv[1])}


def review_lines(s: dict) -> list[str]:
    """The review as a table: one line per robot of ours.

    distance: path length of its positions frame to frame; roles: world time in each role, from
    the rows where its command's role changed; closest: the smallest clearance (centre distance to
    the nearest other robot minus both radii); contacts: contact events naming it; latency: p50 and
    p99 of frame-to-command latency; missing: world frames with the robot that no command of it
    answered.
    """
    span = s["world_time_s"] or [0.0, 0.0]
    state = "complete" if s["complete"] else "no footer: cut short, read up to where it stopped"
    lines = [
        f"review {s['file']}: {s['frames']} frames over {span[1] - span[0]:.2f} s of world time, "
        f"{len(s['robots'])} robots, {s['commands']} commands, {s['events']} events ({state})",
        f"{'robot':>5} {'distance m':>10} {'closest m':>9} {'contacts':>8} {'lat p50 ms':>10} {'lat p99 ms':>10} "
        f"{'missing/frames':>14}  roles (s)",
    ]

    def num(value, digits):
        return "-" if value is None else f"{value:.{digits}f}"

    for r in s["robots"].values():
        roles = ", ".join(f"{role} {t:.1f}" for role, t in r["roles_s"].items() if t >= 0.05) or "-"
        lines.append(
            f"{r['name']:>5} {r['distance_m']:>10.2f} {num(r['min_clearance_m'], 3):>9} {r['contacts']:>8} "
            f"{num(r['latency_ms']['p50'], 2):>10} {num(r['latency_ms']['p99'], 2):>10} "
            f"{r['frames_missing_command']:>6} / {r['frames']:<6}  {roles}"
        )
    if s["event_kinds"]:
        lines.append("events: " + ", ".join(f"{k} {v}" for k, v in s["event_kinds"].items()))
    if s.get("undriven"):
        lines.append(f"undriven: {', '.join(s['undriven'])} (our colour, no agent: obstacles, not robots of ours)")
    if s.get("start_up_shut_down_reports"):
        lines.append(f"start-up and shut-down: {s['start_up_shut_down_reports']} stale or leaving reports (no faults)")
    lines.append(f"verdict: {s['verdict']}")
    return lines

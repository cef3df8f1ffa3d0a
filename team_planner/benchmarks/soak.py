"""``team-planner bench soak``: the whole team for many minutes, and the memory of each of its processes.

It runs ``team-planner sim`` as a child: the real team, the watcher (with its embedded router),
one agent process per robot and the world model, on loopback. ``--minutes`` is wall-clock time
from the moment the team is up, after which the soak stops sim (SIGTERM: it stops its team and
prints its summary); the world runs at ``--speed`` meanwhile (``rate * speed`` frames a wall
second), so it covers ``minutes * 60 * speed`` s of world time where the machine keeps pace, and
the report says how much it covered. Every ``--sample-s`` it reads each process's resident memory
(``VmRSS`` in ``/proc/PID/status``), and from sim's progress lines its frames per second,
commands per frame and latency; at the end it prints the resident memory of every process over
time with its growth after ``--warm-up-s`` (MB, and MB/hour from a straight-line fit), and sim's
own summary: frames published and answered, contacts, latency percentiles.

Memory has to plateau: a process that grows more than ``--max-growth-mb`` after the warm-up fails
the run (exit code 1), as does a team that failed (``sim``'s own verdict). What fills once
(compiled kernels, Zenoh's buffers, the planners' shape caches, the watcher's window of frames,
the summaries' :class:`team_planner.planning.stats.Samples` of 128 kB each) stops early; a list that gains
an entry per frame grows for ever.

The functions below the shell are pure: reading ``/proc`` text, naming a process from its command
line, the growth of a series of samples, the table.
"""

from __future__ import annotations

import itertools
import json
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from team_planner.benchmarks.measure import cpu_ticks, machine_line, steal_percent

MB = 1e6  # bytes: the table's unit
# 120 frames a wall second at 60 Hz, twice a real run's: on 2 cores the world keeps ~90% of that pace with
# 6 agents, which answer ~90% of the frames (--speed 1 for a real run's load and latency)
DEFAULT_SPEED = 2.0
# after the warm-up, per process: the old watcher grew 17 MB in 4 min at --speed 2, the fixed one 3.6 MB in
# 29 min on a host loaded by other work (flat after the first 10), an agent 0.3-0.7 MB
MAX_GROWTH_MB = 5.0
COLUMNS = 7  # RSS columns of the table: the start, evenly spaced times, the end
POLL_S = 0.1  # how often the shell looks at sim between two samples
START_WAIT_S = 180.0  # sim's own limit is 60 s for its agents, after its kernels' warm-up
STOP_GRACE_S = 60.0  # for sim to stop its team and print its summary
WORLD_MARGIN_S = 60.0  # sim's --duration is this much longer than the soak (wall s): the soak stops it
PROGRESS = re.compile(
    r"(?P<fps>[\d.]+) frames/s\s+(?P<cpf>[\d.]+) commands/frame\s+latency p50\s+(?P<p50>[\d.]+|nan) ms "
    r"p99\s+(?P<p99>[\d.]+|nan) ms[\s|]+contacts (?P<contacts>\d+)"
)


def run_soak(args) -> int:
    """The shell: start sim, sample it until it ends, print the report; 0, or 1 if it grew or failed."""
    run_s = args.minutes * 60.0
    sim_s = run_s + WORLD_MARGIN_S  # never reached: the soak ends it at its own wall-clock time
    prefix = f"soak{os.getpid()}"  # its own key space: another team on this host is not ours
    command = [sys.executable, "-P", "-m", "team_planner", "sim", "--duration", f"{sim_s:g}",
               "--robots", str(args.robots), "--opponents", str(args.opponents), "--rate", f"{args.rate:g}",
               "--speed", f"{args.speed:g}", "--seed", str(args.seed), "--scenario", args.scenario,
               "--planner", args.planner, "--prefix", prefix, "--json"]  # fmt: skip
    before = cpu_ticks()
    sim = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = _Lines(sim)
    try:
        samples = steady(_sample(sim, lines, args.sample_s, run_s))
    finally:
        _stop(sim)
        lines.join()
    summary = last_json(lines.out)
    if summary is None:
        print(f"bench soak: sim printed no summary (exit {sim.returncode}): {lines.err()}", file=sys.stderr)
        return 1
    report = soak_report(samples, lines.progress, summary, args, steal_percent(before, cpu_ticks()))
    for line in report_lines(report):
        print(line)
    if args.json:
        print(json.dumps(report))
    return 0 if report["ok"] else 1


def _stop(sim: subprocess.Popen) -> None:
    """SIGTERM: sim stops its team and prints its summary; SIGKILL if it has not within STOP_GRACE_S
    (its children die with it: team_planner.team.processes gives them a parent-death signal)."""
    if sim.poll() is None:
        sim.terminate()
    try:
        sim.wait(timeout=STOP_GRACE_S)
    except subprocess.TimeoutExpired:
        sim.kill()
        sim.wait()


class _Lines:
    """sim's output, read on threads as it comes (a full pipe would stall it): its progress lines
    with their arrival times (the first one marks the team as up), the rest of stdout, and stderr."""

    def __init__(self, sim: subprocess.Popen):
        self.progress: list[tuple[float, dict]] = []
        self.out: list[str] = []
        self._err: list[str] = []
        self._threads = [threading.Thread(target=self._read, args=(sim.stdout,), daemon=True),
                         threading.Thread(target=self._err.extend, args=(sim.stderr,), daemon=True)]  # fmt: skip
        for thread in self._threads:
            thread.start()

    def _read(self, stream) -> None:
        for line in stream:
            figures = progress_figures(line)
            if figures is not None:
                self.progress.append((time.monotonic(), figures))
            else:
                self.out.append(line)

    def up_at(self) -> float | None:
        """Monotonic time of the first progress line (the team is watched from then), or None."""
        return self.progress[0][0] if self.progress else None

    def err(self, lines: int = 3) -> str:
        return " | ".join(line.strip() for line in self._err[-lines:])

    def join(self) -> None:
        for thread in self._threads:
            thread.join(timeout=10)


def _sample(sim: subprocess.Popen, lines: _Lines, period_s: float, run_s: float) -> list[tuple[float, dict]]:
    """``(monotonic time, {process name: RSS bytes})`` every ``period_s`` from the team's first
    progress line until ``run_s`` later (or sim's end, or no team within START_WAIT_S)."""
    samples = []
    started = time.monotonic()
    due = None  # the next sample's time, once the team is up
    while sim.poll() is None:
        now = time.monotonic()
        up = lines.up_at()
        if up is None and now - started > START_WAIT_S:
            break
        if up is not None and now - up > run_s:
            break
        due = now if due is None and up is not None else due
        if due is not None and now >= due:
            samples.append((now, team_rss(sim.pid)))
            due += period_s
        time.sleep(min(POLL_S, period_s))
    return samples


def steady(samples: list[tuple[float, dict]]) -> list[tuple[float, dict]]:
    """The samples before the first that misses a process seen before: once the world model has
    ended (or any process died) the team is stopping, and agents printing their summaries are no leak."""
    seen: set[str] = set()
    for i, (_, rss) in enumerate(samples):
        if not seen <= rss.keys():
            return samples[:i]
        seen |= rss.keys()
    return samples


def team_rss(pid: int) -> dict[str, int]:
    """RSS of ``pid`` (sim: the watcher and its router) and of each of its children, by name, bytes."""
    found = {"sim (watcher, router)": _rss(pid)}
    for child in children_of(pid):
        try:
            name = process_name(Path(f"/proc/{child}/cmdline").read_bytes())
        except OSError:
            continue  # gone since the scan
        found[name] = _rss(child)
    return {name: rss for name, rss in found.items() if rss is not None}


def children_of(pid: int) -> list[int]:
    """Pids whose parent is ``pid``, from ``/proc/*/status``."""
    kids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if status_field(Path(entry, "status").read_text(), "PPid") == pid:
                    kids.append(int(entry.name))
            except OSError:
                continue
    return sorted(kids)


def _rss(pid: int) -> int | None:
    try:
        kb = status_field(Path(f"/proc/{pid}/status").read_text(), "VmRSS")
    except OSError:
        return None
    return None if kb is None else 1024 * kb


def status_field(status: str, name: str) -> int | None:
    """The first number of field ``name`` in the text of ``/proc/PID/status`` (``VmRSS`` in kB), or None."""
    for line in status.splitlines():
        key, _, value = line.partition(":")
        if key == name:
            return int(value.split()[0])
    return None


def process_name(cmdline: bytes) -> str:
    """A team process's name from its ``/proc/PID/cmdline``: "agent 3", "agents 0-2", "world model", ...

    The names ``sim`` gives its children (``team_planner.team.processes``): an agent by its robots, the world
    model by its source; anything else by its ``team-planner`` command.
    """
    argv = [a.decode(errors="replace") for a in cmdline.split(b"\0") if a]
    if "team_planner" not in argv or argv.index("team_planner") + 1 >= len(argv):
        return " ".join(argv[:2]) or "?"
    rest = argv[argv.index("team_planner") + 1 :]
    if rest[0] == "agent":
        robots = [rest[i + 1] for i, a in enumerate(rest[:-1]) if a == "--robot"]
        return f"agent {robots[0]}" if len(robots) == 1 else f"agents {robots[0]}-{robots[-1]}"
    if rest[0] == "world-model":
        return "vision world model" if "ssl-vision" in rest else "world model"
    return {"record": "recorder"}.get(rest[0], rest[0])


def progress_figures(line: str) -> dict | None:
    """The figures of one of sim's progress lines (:func:`team_planner.team.watch.progress_line`), or None for
    another line."""
    m = PROGRESS.search(line)
    if m is None:
        return None
    return {"frames_per_s": float(m["fps"]), "commands_per_frame": float(m["cpf"]),
            "p50_ms": float(m["p50"]), "p99_ms": float(m["p99"]), "contacts": int(m["contacts"])}  # fmt: skip


def last_json(lines: list[str]) -> dict | None:
    """The last line of ``lines`` that is a JSON object (sim's ``--json`` summary), or None."""
    for line in reversed(lines):
        try:
            value = json.loads(line)
        except ValueError:
            continue
        if isinstance(value, dict):
            return value
    return None


def growth(times_s: np.ndarray, rss_b: np.ndarray, warm_up_s: float) -> dict:
    """How one process's RSS moved: at the start and end, its growth after ``warm_up_s`` (end minus
    the sample at the warm-up's end, MB) and the slope of a straight-line fit after it (MB/hour).

    ``times_s`` from the team's start, ascending; a run shorter than its warm-up is judged from its
    middle sample. The fit is what a leak looks like (a steady climb); the difference is the verdict's.
    """
    times_s, rss_b = np.asarray(times_s, dtype=float), np.asarray(rss_b, dtype=float)
    after = times_s >= min(warm_up_s, times_s[len(times_s) // 2])
    t, r = times_s[after], rss_b[after]
    slope = np.polyfit(t, r, 1)[0] if len(t) >= 2 and np.ptp(t) > 0 else 0.0
    return {
        "start_mb": round(rss_b[0] / MB, 1),
        "end_mb": round(rss_b[-1] / MB, 1),
        "peak_mb": round(rss_b.max() / MB, 1),
        "growth_mb": round((r[-1] - r[0]) / MB, 2),
        "growth_mb_per_h": round(slope * 3600.0 / MB, 1),
        "warm_up_end_s": round(float(t[0]), 1),
    }


def rss_series(samples: list[tuple[float, dict]], up_at: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per process, its sample times from ``up_at`` (s) and RSS (bytes), for the samples it appears in."""
    names = list(dict.fromkeys(name for _, rss in samples for name in rss))
    out = {}
    for name in names:
        points = [(t - up_at, rss[name]) for t, rss in samples if name in rss]
        out[name] = (np.array([p[0] for p in points]), np.array([p[1] for p in points], dtype=float))
    return out


def column_times(end_s: float, count: int = COLUMNS) -> list[float]:
    """``count`` evenly spaced times from 0 to ``end_s``, whole seconds."""
    return [float(round(t)) for t in np.linspace(0.0, end_s, count)]


def at(times_s: np.ndarray, values: np.ndarray, t: float):
    """The value of the sample nearest to ``t``."""
    return values[int(np.argmin(np.abs(times_s - t)))]


def soak_report(samples, progress, summary: dict, args, steal: float | None) -> dict:
    """Everything ``bench soak`` prints, as one dict: RSS per process over time and its growth,
    sim's figures over time (from its progress lines) and in the whole (its summary), the verdict."""
    up_at = progress[0][0] if progress else (samples[0][0] if samples else 0.0)
    series = rss_series(samples, up_at)
    end_s = max((float(t[-1]) for t, _ in series.values()), default=0.0)
    columns = column_times(end_s)
    processes = {}
    for name, (t, rss) in series.items():
        processes[name] = {**growth(t, rss, args.warm_up_s), "rss_mb": [round(at(t, rss, c) / MB, 1) for c in columns]}
    over = [name for name, p in processes.items() if p["growth_mb"] > args.max_growth_mb]
    robots = max(summary.get("robots", args.robots), 1)
    return {
        "machine": machine_line(),
        "minutes": args.minutes,
        "speed": args.speed,
        "rate_hz": args.rate,
        "robots": args.robots,
        "opponents": args.opponents,
        "planned_world_time_s": round(args.minutes * 60.0 * args.speed, 1),
        "world_time_s": round(summary.get("frames", 0) / args.rate, 1),  # what the world covered
        "wall_time_s": summary.get("wall_time_s"),
        "sample_s": args.sample_s,
        "samples": len(samples),
        "warm_up_s": args.warm_up_s,
        "max_growth_mb": args.max_growth_mb,
        "steal_percent": steal,
        "columns_s": columns,
        "processes": processes,
        "over_time": over_time([(t - up_at, f) for t, f in progress], columns),
        "frames": summary.get("frames", 0),
        "frames_answered_by_all": summary.get("frames_answered_by_all", 0.0),
        "commands_per_frame_per_robot": round(summary.get("commands_per_frame", 0.0) / robots, 3),
        "latency_ms": summary.get("latency_ms", {}),
        "contacts": summary.get("contacts", {}),
        "team_ok": bool(summary.get("ok")),
        "died": summary.get("died", []),
        "grew": over,
        "ok": bool(summary.get("ok")) and not over and bool(processes),
    }


def over_time(progress: list[tuple[float, dict]], columns: list[float]) -> dict:
    """The median of sim's per-second figures over each interval that ends at a column (None at
    the first column, and for an interval without a progress line)."""
    rows = {"frames_per_s": [None], "commands_per_frame": [None], "p99_ms": [None]}
    for lo, hi in itertools.pairwise(columns):
        seconds = [f for t, f in progress if lo < t <= hi]
        for key, row in rows.items():
            values = [f[key] for f in seconds if np.isfinite(f[key])]
            row.append(round(float(np.median(values)), 2) if values else None)
    return rows


OVER_TIME_ROWS = (("frames_per_s", "frames/s"), ("commands_per_frame", "commands/frame"), ("p99_ms", "latency p99 ms"))


def report_lines(r: dict) -> list[str]:
    """The printed report: the machine and the run, the RSS table, the team's figures, the verdict."""
    names = list(r["processes"])
    width = max(len(n) for n in [*names, "RSS MB at m:ss of the run", *(label for _, label in OVER_TIME_ROWS)]) + 1
    steal = "-" if r["steal_percent"] is None else f"{r['steal_percent']:.1f}%"
    heads = "".join(f"{_clock(c):>8}" for c in r["columns_s"])
    lines = [
        r["machine"],
        f"soak: {r['robots']} robots v {r['opponents']} at {r['rate_hz']:g} Hz, speed {r['speed']:g}: "
        f"{r['minutes']:g} min wall, {r['world_time_s']:g} s world time of {r['planned_world_time_s']:g} "
        f"planned; RSS every {r['sample_s']:g} s "
        f"({r['samples']} samples), growth after {r['warm_up_s']:g} s; CPU steal {steal}",
        f"{'RSS MB at m:ss of the run':<{width}}{heads}{'growth MB':>11}{'MB/hour':>9}",
    ]
    for name in names:
        p = r["processes"][name]
        cells = "".join(f"{v:>8.1f}" for v in p["rss_mb"])
        lines.append(f"{name:<{width}}{cells}{p['growth_mb']:>11.2f}{p['growth_mb_per_h']:>9.1f}")
    lines.append("the team, median of its seconds up to each time:")
    for key, label in OVER_TIME_ROWS:
        cells = "".join(f"{'-' if v is None else f'{v:g}':>8}" for v in r["over_time"][key])
        lines.append(f"{label:<{width}}{cells}")
    lat = r["latency_ms"]
    contacts = ", ".join(f"{k} {v}" for k, v in r["contacts"].items()) or "none"
    lines.append(
        f"frames {r['frames']}, {100 * r['frames_answered_by_all']:.1f}% answered by every agent, "
        f"{r['commands_per_frame_per_robot']:.3f} commands per frame per robot; latency p50 {lat.get('p50')} ms "
        f"p99 {lat.get('p99')} ms max {lat.get('max')} ms; contacts: {contacts}"
    )
    lines.append(_verdict(r))
    return lines


def _verdict(r: dict) -> str:
    if r["ok"]:
        return f"ok: no process grew more than {r['max_growth_mb']:g} MB after the warm-up"
    why = []
    if r["grew"]:
        grown = ", ".join(f"{n} {r['processes'][n]['growth_mb']:.1f} MB" for n in r["grew"])
        why.append(f"grew more than {r['max_growth_mb']:g} MB after the warm-up: {grown}")
    if not r["team_ok"]:
        why.append(f"the team failed (died: {', '.join(r['died']) or 'none'})")
    if not r["processes"]:
        why.append("no process was sampled")
    return "FAILED: " + "; ".join(why)


def _clock(seconds: float) -> str:
    """``m:ss``."""
    whole = round(seconds)
    return f"{whole // 60}:{whole % 60:02d}"

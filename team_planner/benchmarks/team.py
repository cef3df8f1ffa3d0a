"""``team-planner bench team``: frame-to-last-command latency of the whole team as separate processes.

Each row is one :func:`team_planner.team.processes.run_team` (what ``sim`` runs) for a case (agents and frame
rate), a layout (robots per agent process) and a planner, with the host's CPU steal meanwhile.
"""

from __future__ import annotations

import argparse
import sys

from team_planner.agents.core import MODES
from team_planner.benchmarks.measure import cpu_ticks, print_rows, progress, steal_percent
from team_planner.team.processes import run_team

BENCH_CASES = ((6, 60.0), (6, 128.0), (11, 60.0), (11, 128.0))
SECURITY = {"off": False, "on": True}  # --security: the plain team, or mutual TLS and the router's ACL


def run_bench(args) -> int:
    try:
        cases = [(int(n), float(r)) for n, r in (case.split("@") for case in args.cases.split(","))]
        layouts = [int(k) for k in args.agents_per_process.split(",")]
        planners = args.planner.split(",")
        security = [SECURITY[s] for s in getattr(args, "security", "off").split(",")]
        if any(k < 1 for k in layouts) or any(m not in MODES for m in planners):
            raise ValueError
    except (ValueError, KeyError):
        print(f"error: --cases AGENTS@HZ,..., --agents-per-process K,... (K >= 1), --planner among {MODES}, "
              "--security among off,on", file=sys.stderr)  # fmt: skip
        return 2
    runs = [(n, r, k, m, secure) for n, r in cases for k in layouts for m in planners for secure in security]
    rows = [_bench_row(n, r, k, m, args.seconds, secure)
            for n, r, k, m, secure in progress(runs, len(runs), "team runs", args.quiet)]  # fmt: skip
    header = (
        f"{'agents':>6} {'rate Hz':>7} {'K':>2} {'planner':>7} {'TLS+ACL':>7} {'frames':>6} {'p50 ms':>7} "
        f"{'p99 ms':>7} {'max ms':>7} {'answered by all':>15} {'commands/frame':>14} {'CPU steal':>9} {'start s':>7}"
    )

    def line(r):
        steal = "-" if r["steal_percent"] is None else f"{r['steal_percent']:.1f}%"
        start = "-" if r["first_command_s"] is None else f"{r['first_command_s']:.1f}"
        return (
            f"{r['agents']:>6} {r['rate_hz']:>7g} {r['agents_per_process']:>2} {r['planner']:>7} "
            f"{'on' if r['secure'] else 'off':>7} {r['frames']:>6} "
            f"{r['p50']:>7} {r['p99']:>7} {r['max']:>7} {100 * r['answered_by_all']:>14.1f}% "
            f"{r['commands_per_frame']:>14.2f} {steal:>9} {start:>7}"
        )

    lead = ["K: robots per agent process; start s: from the start of the run to the first command"]
    print_rows(header, rows, line, args.json, lead=lead)
    return 0 if all(r["ok"] for r in rows) else 1


def _bench_row(robots: int, rate: float, per_process: int, planner: str, seconds: float, secure=False) -> dict:
    """One team run: its latency, how many frames every agent answered, and the host's CPU steal meanwhile."""
    before = cpu_ticks()
    s = run_team(_bench_args(robots, rate, seconds, planner, per_process, secure))
    return {"agents": robots, "rate_hz": rate, "agents_per_process": per_process, "planner": planner,
            "secure": secure,
            "frames": s["frames"], **s["latency_ms"], "answered_by_all": s["frames_answered_by_all"],
            "commands_per_frame": s["commands_per_frame"], "steal_percent": steal_percent(before, cpu_ticks()),
            "first_command_s": s["startup_s"].get("first_command_s"), "ok": s["ok"]}  # fmt: skip


def _bench_args(robots: int, rate: float, seconds: float, planner: str, per_process: int = 1, secure=False):
    return argparse.Namespace(
        duration=seconds, robots=robots, opponents=6, seed=0, scenario="kickoff", rate=rate, speed=1.0,
        planner=planner, connect=None, prefix="rc", team="blue", record=None, agents_per_process=per_process,
        secure=secure,
    )  # fmt: skip

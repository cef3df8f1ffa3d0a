"""``team-planner plan SCENARIO.json|.jsonl``: integrate one robot through a scenario file."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from team_planner.benchmarks.measure import progress
from team_planner.planning.scenario import MODES, Scenario, ScenarioError, Trajectory, parse_scenario, run, summarize

CSV_HEADER = "t,x,y,theta,u,v"


def add_parser(commands) -> None:
    p = commands.add_parser("plan", help="integrate one robot through a scenario file and print its metrics")
    p.add_argument("scenario", type=Path, help="scenario .json, or .jsonl with one scenario per line")
    p.add_argument("--json", action="store_true", help="print one JSON object per scenario (last line(s) of stdout)")
    p.add_argument("--quiet", action="store_true", help=".jsonl: no progress bar (there is none off a terminal either)")
    p.add_argument("--out", type=Path, help="CSV path t,x,y,theta,u,v (a directory of <name>.csv for .jsonl)")
    p.add_argument(
        "--mode",
        choices=MODES,
        default="robust",
        help="planner: robust (the default: what the team runs), or paper, the method as printed",
    )
    p.add_argument(
        "--frame-rate",
        type=float,
        default=None,
        metavar="HZ",
        help="robust mode: world frames per second (default: one per planner step)",
    )
    p.set_defaults(run=main)


MAX_FILE_BYTES = 256 * 2**20  # a .jsonl of 100,000 scenarios is ~100 MB; more is a mistake
MAX_SCENARIO_BYTES = 2**20  # one scenario (a .json, or a line of a .jsonl): far above any real one


def main(args) -> int:
    try:
        size = args.scenario.stat().st_size
        if size > MAX_FILE_BYTES:
            print(f"team-planner plan: {args.scenario} is {size} bytes, over the {MAX_FILE_BYTES} a scenario "
                  "file may have", file=sys.stderr)  # fmt: skip
            return 2
        data = args.scenario.read_bytes()
    except OSError as err:
        print(f"team-planner plan: cannot read {args.scenario}: {err.strerror}", file=sys.stderr)
        return 2
    if args.frame_rate is not None and not (args.frame_rate > 0 and args.mode == "robust"):
        print("team-planner plan: --frame-rate must be > 0 and needs --mode robust", file=sys.stderr)
        return 2
    if args.scenario.suffix == ".jsonl":
        return _plan_many(data, args)
    try:
        scenario = parse_scenario(decode_json(data, "the file"))
        _plan_one(scenario, args, args.out)
    except (ScenarioError, ValueError) as err:  # robust settings are checked when the mode starts
        print(f"team-planner plan: {args.scenario}: {err}", file=sys.stderr)
        return 2
    return 0


def _plan_many(data: bytes, args) -> int:
    """Run every line; a bad line (not UTF-8, not JSON, too deep or too long, not a scenario) is
    reported with its number and the others still run."""
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
    failures, seen = 0, set()
    lines = data.splitlines()
    for number, line in progress(enumerate(lines, start=1), len(lines), "scenarios", args.quiet):
        if not line.strip():
            continue
        try:
            scenario = parse_scenario(decode_json(line, f"line {number}"))
            if scenario.name in seen:
                raise ScenarioError(f"duplicate scenario name {scenario.name!r}: its CSV would overwrite another")
            seen.add(scenario.name)
            _plan_one(scenario, args, None if args.out is None else args.out / f"{scenario.name}.csv")
        except (ScenarioError, ValueError) as err:
            failures += 1
            print(f"team-planner plan: {args.scenario}:{number}: {err}", file=sys.stderr)
            if args.json:
                print(json.dumps({"line": number, "error": str(err)}), flush=True)
    return 1 if failures else 0


def _plan_one(scenario: Scenario, args, out: Path | None) -> None:
    obstacles = None if scenario.moving else scenario.planning_obstacles()  # moving: where they are, per step
    started = time.perf_counter()
    traj = run(scenario, obstacles, mode=args.mode, frame_rate_hz=args.frame_rate)
    elapsed = time.perf_counter() - started
    report = summarize(scenario, traj, obstacles).to_dict()
    report["mode"] = args.mode
    report["compute_us_per_step"] = 1e6 * elapsed / len(traj.z)
    if out is not None:
        write_csv(out, traj)
    if args.json:
        print(json.dumps(report), flush=True)
    else:
        print(format_report(report), flush=True)


def format_report(report: dict) -> str:
    """Human-readable summary of one run's metrics."""
    arrival = (
        f"reached its goal in {report['time_to_goal_s']:.3f} s"
        if report["reached"]
        else f"did not reach its goal ({report['final_distance_m']:.3f} m short after {report['steps']} steps)"
    )
    clearance = report["min_clearance_m"]
    lines = [
        f"{report['name']}: {arrival}",
        f"  path length          {report['path_length_m']:.3f} m",
        "  min clearance        "
        + ("no obstacles" if clearance is None else f"{clearance:.4f} m to the inflated obstacles"),
        f"  inside/through       {report['inflated_violations']} steps in or across an inflated obstacle",
        f"  physical contact     {report['collisions']} steps ({report['contacts']} contacts, "
        f"{report['contacts_at_fault']} driving into the obstacle); field {report['field_violations']}, "
        f"defense area {report['defense_violations']}",
        f"  max yaw rate         {report['max_yaw_rate_radps']:.2f} rad/s",
        f"  heading jump, start  {report['heading_jump_start_deg']:.2f} deg",
        f"  compute              {report['compute_us_per_step']:.1f} us/step over {report['steps']} steps",
    ]
    return "\n".join(lines)


def write_csv(path: Path, traj: Trajectory) -> None:
    """One row per step from t = 0: ``t,x,y,theta,u,v`` (SI units, world frame)."""
    table = np.column_stack(
        [traj.t_s, traj.z.real, traj.z.imag, traj.theta_rad, traj.velocity_mps.real, traj.velocity_mps.imag]
    )
    np.savetxt(path, table, delimiter=",", header=CSV_HEADER, comments="", fmt="%.12g")


def decode_json(data: bytes, where: str):
    """The JSON value of one scenario's bytes; ScenarioError says what is wrong with them."""
    if len(data) > MAX_SCENARIO_BYTES:
        raise ScenarioError(f"{where} is {len(data)} bytes, over the {MAX_SCENARIO_BYTES} a scenario may have")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ScenarioError(f"{where} is not UTF-8 text: byte {err.start} is {data[err.start]:#04x}") from None
    try:
        return json.loads(text, parse_constant=_reject_constant)
    except RecursionError:
        raise ScenarioError(f"{where} nests its JSON too deeply to be a scenario") from None
    except (json.JSONDecodeError, ValueError) as err:
        raise ScenarioError(f"{where} is not valid JSON: {err}") from None


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number JSON allows")

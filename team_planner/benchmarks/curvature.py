"""``team-planner bench curvature``: measured yaw rate and turning radius against Qs/Qe, d, V and h.

The paper (Sect. 4, "Effects of the Path Parameters") says the ratio Qs/Qe governs the path's minimum
curvature and leaves the relation to future work. This benchmark measures it in the paper's faithful
mode: every run is ``team_planner.planning.scenario.run(..., mode="paper")`` on a fixed, deterministic set of
turning scenarios (a robot at the origin heading +x whose target lies 90 or 170 degrees to its left at
1 and 2 m, 4 m too at the defaults, without an obstacle and with a robot-sized one between start and
target, 0.1 m off the line). Exactly 180 degrees is an equilibrium of the method (ERRATA 8), hence 170.

Per run: the maximum |yaw rate| over the driven steps, excluding the first (where the heading may jump
to the flow direction), the same maximum "en route" (farther from the goal than the arrival zone), and
the minimum turning radius ``|v| / |yaw rate|`` over the driven steps after the first.

The reference is ERRATA 7's small-step law ``yaw = d sin(phi) / ((Qs/Qe) D h)`` (curvature = yaw / V),
D the distance to the goal, phi the angle from the heading to the goal direction. In free space one
step is exact: the source adds ``Qs/(2 pi d)`` along the previous heading and the sink ``|Qe|/(2 pi D)``
towards the goal, so the heading turns by ``atan2(d sin phi, (Qs/Qe) D + d cos phi)`` per step, at most
``asin(d / ((Qs/Qe) D))`` when ``(Qs/Qe) D > d``; within ``d / (Qs/Qe)`` of the goal any turn is possible.
"""

from __future__ import annotations

import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from team_planner.benchmarks.measure import machine_line
from team_planner.planning.planner import wrap_angle
from team_planner.planning.scenario import Scenario, parse_scenario, run, summarize

ANGLES_DEG = (90.0, 170.0)
DISTANCES_M = (1.0, 2.0)  # the grid; the closest target is the worst case (yaw ~ 1/D)
DEFAULT_DISTANCES_M = (1.0, 2.0, 4.0)  # the per-scenario table at the defaults
QUICK_DISTANCES_M = (1.0,)
OBSTACLE_RADIUS_M = 0.09  # a robot; the planner inflates it by the robot radius (0.09 m) to 0.18 m
OBSTACLE_OFFSET_M = 0.10  # off the start-target line (exactly on it is a symmetric trap, ERRATA 8)
MAX_TIME_S = 10.0
ARRIVAL_ZONE_M = 0.1  # the last few steps: tolerance 0.05 m, one step 0.023 m at 3 m/s and 128 Hz

DEFAULTS = {"Qs_over_Qe": 0.15, "d": 0.03, "V": 3.0, "rate_hz": 128.0}
PAPER_MODE = {"weighting": "boundary", "velocity_map": "eq6"}  # the faithful mode (one obstacle: alpha = 1)
QS_RATIOS = (0.05, 0.1, 0.15, 0.2, 0.3, 0.5)
SOURCE_DISTANCES_M = (0.015, 0.03, 0.06)
SPEEDS_MPS = (1.0, 2.0, 3.0, 3.5)
RATES_HZ = (64.0, 128.0, 256.0)
H_RATES_HZ = (64.0, 128.0, 256.0, 512.0)  # the step-size table, with and without the source
QUICK = {"ratios": (0.05, 0.15, 0.5), "d": (0.015, 0.03), "V": (1.0, 3.0), "rates": (128.0, 256.0)}
YAW_LIMITS_RADPS = (5.0, 10.0, 20.0)
GUIDANCE_DISTANCE_M = 1.0  # the closest target a full 90-degree turn starts from, in the guidance
# the law's exponents of the maximum yaw rate (rad/s); the curvature yaw / V has V^-1 on top
LAW_EXPONENTS = {"Qs_over_Qe": -1.0, "d": 1.0, "V": 0.0, "rate_hz": 1.0, "D": -1.0}
LAW_MAX_STEP_TURN = 0.2  # epsilon: beyond it atan and the first (excluded) step keep the peak below the law
LAW_MAX_TURN_LENGTH = 0.4  # Lambda: beyond it the turn does not end before the goal (overshoot, arrival peak)
OBSTACLE_TAGS = {0: "free", 1: "obstacle", -1: "near-obstacle"}


@dataclass(frozen=True, slots=True)
class Turn:
    """One turning scenario without its flow parameters."""

    angle_deg: float
    distance_m: float
    obstacle: int  # 0: none, +1: 0.1 m off the line away from the start heading, -1: towards it

    @property
    def name(self) -> str:
        return f"turn{self.angle_deg:g}-D{self.distance_m:g}-{OBSTACLE_TAGS[self.obstacle]}"

    def scenario(self, **params) -> Scenario:
        """The scenario with ``params`` (scenario-file names: Qs_over_Qe, d, V, rate_hz) over the defaults."""
        target = self.distance_m * np.exp(1j * np.radians(self.angle_deg))
        data = {
            "name": self.name,
            "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
            "targets": [{"x": float(target.real), "y": float(target.imag)}],
            "params": {**DEFAULTS, **PAPER_MODE, **params},
            "max_time": MAX_TIME_S,
        }
        if self.obstacle:
            left = 1j * np.exp(1j * np.radians(self.angle_deg))
            c = target / 2 + self.obstacle * OBSTACLE_OFFSET_M * left
            data["obstacles"] = [{"center": [float(c.real), float(c.imag)], "semi_axes": [OBSTACLE_RADIUS_M] * 2}]
        return parse_scenario(data)


def turns(distances=DISTANCES_M, angles=ANGLES_DEG, obstacles=(0, 1)) -> list[Turn]:
    """The fixed turning scenarios: every angle, distance and obstacle placement."""
    return [Turn(a, dist, o) for a in angles for dist in distances for o in obstacles]


def law_yaw_rate(d_m, phi_rad, ratio, distance_m, step_s):
    """ERRATA 7's estimate of the yaw rate, ``d sin(phi) / ((Qs/Qe) D h)``, rad/s (signed)."""
    return d_m * np.sin(phi_rad) / (ratio * distance_m * step_s)


def free_space_yaw_rate(d_m, phi_rad, ratio, distance_m, step_s):
    """The exact one-step yaw rate of the source + sink flow without obstacles, rad/s (signed)."""
    return np.arctan2(d_m * np.sin(phi_rad), ratio * distance_m + d_m * np.cos(phi_rad)) / step_s


def yaw_bound(d_m, ratio, distance_m, step_s) -> float:
    """Largest free-space yaw rate over all headings at distance D, ``asin(d / ((Qs/Qe) D)) / h``; inf inside."""
    x = d_m / (ratio * distance_m) if ratio > 0 else math.inf
    return math.asin(x) / step_s if x <= 1 else math.inf


def ratio_for_yaw(max_yaw_radps, d_m, distance_m, rate_hz) -> float:
    """Smallest Qs/Qe whose free-space yaw bound at distance D is ``max_yaw_radps``: ``d / (D sin(yaw h))``."""
    return d_m / (distance_m * math.sin(min(max_yaw_radps / rate_hz, math.pi / 2)))


def measure_turn(turn: Turn, **params) -> dict:
    """Run one scenario in the paper's mode and measure its turning. ``params`` as in :meth:`Turn.scenario`."""
    scenario = turn.scenario(**params)
    traj = run(scenario, mode="paper")
    metrics = summarize(scenario, traj)
    p = scenario.params
    target = scenario.targets[0]
    rows = np.arange(1, max(len(traj.z) - 1, 1))  # driven steps, the first one excluded
    yaw = np.abs(traj.yaw_rate_radps[rows])
    speed = np.abs(traj.velocity_mps[rows])
    zone = max(ARRIVAL_ZONE_M, p.d_m / p.Qs_over_Qe if p.Qs_over_Qe > 0 else 0.0)
    out = {
        "scenario": turn.name,
        "angle_deg": turn.angle_deg,
        "D": turn.distance_m,
        "obstacle": turn.obstacle,
        "Qs_over_Qe": p.Qs_over_Qe,
        "d": p.d_m,
        "V": p.V_mps,
        "rate_hz": p.rate_hz,
        "reached": metrics.reached,
        "time_s": float(traj.t_s[-1]),
        "steps": len(traj.z) - 1,
        "path_length_m": metrics.path_length_m,
        "min_clearance_m": metrics.min_clearance_m,
        "violations": metrics.inflated_violations,
        "max_yaw_radps": 0.0,
        "max_yaw_en_route_radps": 0.0,
        "min_radius_m": math.inf,
        "distance_at_max_m": None,
        "phi_at_max_deg": None,
        "arrival": False,
        "law_ratio": None,
        "free_ratio": None,
    }
    if not len(rows):
        return out
    k = int(rows[np.argmax(yaw)])
    with np.errstate(divide="ignore", invalid="ignore"):
        radius = np.where(yaw > 0, speed / yaw, np.inf)
    distance = abs(target - traj.z[k])
    phi = float(wrap_angle(np.angle(target - traj.z[k]) - traj.theta_rad[k]))
    out.update(
        max_yaw_radps=float(yaw.max()),
        max_yaw_en_route_radps=float(yaw[np.abs(target - traj.z[rows]) >= zone].max(initial=0.0)),
        min_radius_m=float(radius.min()),
        distance_at_max_m=float(distance),
        phi_at_max_deg=float(np.degrees(phi)),
        arrival=bool(distance < zone),
    )
    measured = abs(traj.yaw_rate_radps[k])
    if p.Qs_over_Qe > 0 and measured > 0 and math.sin(phi) != 0:
        out["law_ratio"] = float(measured / abs(law_yaw_rate(p.d_m, phi, p.Qs_over_Qe, distance, p.step_s)))
        out["free_ratio"] = float(measured / abs(free_space_yaw_rate(p.d_m, phi, p.Qs_over_Qe, distance, p.step_s)))
    return out


def _measure_task(task: tuple[Turn, dict]) -> dict:
    turn, params = task
    return measure_turn(turn, **params)


class Runs:
    """Measured runs, each scenario and parameter set computed once; :meth:`prefetch` computes in parallel."""

    def __init__(self):
        self.rows: dict[tuple, dict] = {}
        self.misses = 0  # runs computed one by one because no prefetch asked for them

    @staticmethod
    def key(turn: Turn, params: dict) -> tuple:
        return (turn, *sorted({**DEFAULTS, **params}.items()))

    def get(self, turn: Turn, **params) -> dict:
        key = self.key(turn, params)
        if key not in self.rows:
            self.misses += 1
            self.rows[key] = measure_turn(turn, **params)
        return self.rows[key]

    def over(self, scenarios: list[Turn], **params) -> list[dict]:
        return [self.get(t, **params) for t in scenarios]

    def prefetch(self, tasks: list[tuple[Turn, dict]], jobs: int = 1) -> None:
        unique = {self.key(t, p): (t, p) for t, p in tasks if self.key(t, p) not in self.rows}
        # the longest runs first, so the workers finish together
        order = sorted(unique, key=lambda k: -_cost(*unique[k]))
        todo = [unique[k] for k in order]
        if jobs > 1 and len(todo) > 1:
            with ProcessPoolExecutor(max_workers=jobs) as pool:
                results = list(pool.map(_measure_task, todo, chunksize=1))
        else:
            results = [_measure_task(t) for t in todo]
        self.rows.update(zip(order, results, strict=True))


def _cost(turn: Turn, params: dict) -> float:
    p = {**DEFAULTS, **params}
    return p["rate_hz"] * turn.distance_m / p["V"] * (1 + p["Qs_over_Qe"]) * (3 if turn.angle_deg > 90 else 1)


def worst(rows: list[dict]) -> dict:
    """Worst case over scenarios: largest maximum yaw rate (all and en route), smallest radius, reached."""
    top = max(rows, key=lambda r: r["max_yaw_radps"])
    return {
        "max_yaw_radps": top["max_yaw_radps"],
        "worst_scenario": top["scenario"],
        "worst_is_arrival": top["arrival"],
        "max_yaw_en_route_radps": max(r["max_yaw_en_route_radps"] for r in rows),
        "min_radius_m": min(r["min_radius_m"] for r in rows),
        "reached": sum(r["reached"] for r in rows),
        "runs": len(rows),
        "mean_path_over_distance": float(np.mean([r["path_length_m"] / r["D"] for r in rows])),
        "violations": sum(r["violations"] for r in rows),
    }


def loglog_slope(xs, ys) -> float:
    """Least-squares slope of log y against log x."""
    return float(np.polyfit(np.log(xs), np.log(ys), 1)[0])


def step_turn(row: dict) -> float:
    """epsilon = d / ((Qs/Qe) D0): the heading change of one step at 90 degrees from the goal, rad (small)."""
    return row["d"] / (row["Qs_over_Qe"] * row["D"])


def turn_length(row: dict) -> float:
    """Lambda = (Qs/Qe) V h / d: the law's minimum turning radius in units of the goal distance, R = Lambda D."""
    return row["Qs_over_Qe"] * row["V"] / (row["rate_hz"] * row["d"])


def in_law_regime(row: dict) -> bool:
    """Small steps of heading (epsilon <= 0.2) and a turn shorter than the approach (Lambda <= 0.4)."""
    return step_turn(row) <= LAW_MAX_STEP_TURN and turn_length(row) <= LAW_MAX_TURN_LENGTH


def power_fit(rows: list[dict], key: str = "max_yaw_en_route_radps") -> dict:
    """Fit ``yaw = C (Qs/Qe)^a d^b V^c rate^e D^f`` in log space (D: the start distance to the goal).

    Also scores ERRATA 7's law from the start geometry (phi = 90 degrees, D = D0), ``d / ((Qs/Qe) D0 h)``,
    against the measured peak, and the law's radius ``Lambda D0`` against the measured minimum radius.
    """
    names = tuple(LAW_EXPONENTS)
    x = np.log([[r[n] for n in names] for r in rows])
    keep = [i for i in range(len(names)) if np.ptp(x[:, i]) > 0]  # a parameter that never varies is not fitted
    y = np.log([r[key] for r in rows])
    design = np.column_stack([np.ones(len(rows)), x[:, keep]])
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    resid = y - design @ coef
    law = np.array([step_turn(r) * r["rate_hz"] for r in rows])
    radius = np.array([turn_length(r) * r["D"] for r in rows])
    return {
        "runs": len(rows),
        "exponents": {names[i]: float(c) for i, c in zip(keep, coef[1:], strict=True)},
        "law_prefactor": float(np.exp(np.mean(y - np.log(law)))),  # measured / law, geometric mean
        "rms_log_residual": float(np.sqrt(np.mean(resid**2))),
        "law_error_pct": error_stats(100 * (law / np.exp(y) - 1)),
        "radius_error_pct": error_stats(100 * (radius / np.array([r["min_radius_m"] for r in rows]) - 1)),
    }


def error_stats(errors) -> dict:
    """Signed errors, %: median, the one of largest size, the rms."""
    errors = np.asarray(errors, dtype=float)
    return {
        "median": float(np.median(errors)),
        "worst": float(errors[np.argmax(np.abs(errors))]),
        "rms": float(np.sqrt(np.mean(errors**2))),
    }


def ratio_stats(values) -> dict | None:
    values = [v for v in values if v is not None]
    if not values:
        return None
    q = np.percentile(values, [0, 10, 50, 90, 100])
    return {"n": len(values), "min": q[0], "p10": q[1], "median": q[2], "p90": q[3], "max": q[4]}


class Grid:
    """The parameter grid of one benchmark run (full or quick)."""

    def __init__(self, quick: bool):
        self.quick = quick
        self.distances = QUICK_DISTANCES_M if quick else DISTANCES_M
        self.main_set = turns(self.distances)
        self.default_set = turns(DISTANCES_M if quick else DEFAULT_DISTANCES_M)
        self.obstacle_set = [t for t in self.main_set if t.obstacle]
        self.near_set = [] if quick else turns(obstacles=(-1,))
        self.ratios = QUICK["ratios"] if quick else QS_RATIOS
        self.rates = QUICK["rates"] if quick else RATES_HZ
        self.h_rates = QUICK["rates"] if quick else H_RATES_HZ
        self.sweeps = {"d": QUICK["d"] if quick else SOURCE_DISTANCES_M, "V": QUICK["V"] if quick else SPEEDS_MPS}
        self.guidance_ratios = [] if quick else [round(law_ratio_for(limit), 4) for limit in YAW_LIMITS_RADPS]

    def tasks(self) -> list[tuple[Turn, dict]]:
        """Every run the report reads (any it misses is computed on demand, one by one)."""
        out = [(t, {}) for t in self.default_set]
        out += [
            (t, {"Qs_over_Qe": q, "rate_hz": r}) for t in self.main_set for q in (0.0, *self.ratios) for r in self.rates
        ]
        out += [(t, {k: v}) for t in self.main_set for k, values in self.sweeps.items() for v in values]
        out += [
            (t, {"Qs_over_Qe": q, "rate_hz": r}) for t in self.obstacle_set for q in (0.0, 0.15) for r in self.h_rates
        ]
        out += [(t, {"rate_hz": r}) for t in self.near_set for r in self.rates]
        out += [(t, {"Qs_over_Qe": q}) for t in self.main_set for q in self.guidance_ratios]
        return out


def law_ratio_for(limit_radps: float) -> float:
    """The law's Qs/Qe for a yaw limit at the defaults and the guidance distance."""
    return ratio_for_yaw(limit_radps, DEFAULTS["d"], GUIDANCE_DISTANCE_M, DEFAULTS["rate_hz"])


def measure(quick: bool = False, jobs: int = 1) -> dict:
    """Every table of the benchmark as plain data (no printing, no clock)."""
    grid = Grid(quick)
    runs = Runs()
    runs.prefetch(grid.tasks(), jobs)
    main_set = grid.main_set
    report: dict = {
        "quick": quick,
        "defaults": {**DEFAULTS, **PAPER_MODE},
        "scenarios": [t.name for t in main_set],
        "default_scenarios": [t.name for t in grid.default_set],
        "arrival_zone": f"distance to goal < max({ARRIVAL_ZONE_M} m, d/(Qs/Qe))",
    }
    report["defaults_runs"] = runs.over(grid.default_set)
    report["ratio_by_rate"] = [
        {"Qs_over_Qe": q, "rate_hz": rate, **worst(runs.over(main_set, Qs_over_Qe=q, rate_hz=rate))}
        for q in (0.0, *grid.ratios)
        for rate in grid.rates
    ]
    report["one_at_a_time"] = {
        name: [{name: v, **worst(runs.over(main_set, **{name: v}))} for v in values]
        for name, values in grid.sweeps.items()
    }
    # h dependence on the obstacle scenarios (free space without the source is a straight line, yaw 0)
    report["step_size"] = [
        {"Qs_over_Qe": q, "rate_hz": rate, **worst(runs.over(grid.obstacle_set, Qs_over_Qe=q, rate_hz=rate))}
        for q in (0.0, 0.15)
        for rate in grid.h_rates
    ]
    if grid.near_set:
        report["near_side_obstacle"] = [
            {"rate_hz": rate, **worst(runs.over(grid.near_set, rate_hz=rate))} for rate in grid.rates
        ]
    report["law"] = _law_report(runs, grid)
    report["guidance"] = _guidance(runs, grid, report["ratio_by_rate"])
    report["runs"] = len(runs.rows)
    report["steps"] = sum(r["steps"] for r in runs.rows.values())
    report["unplanned_runs"] = runs.misses
    report["all_runs"] = list(runs.rows.values())
    return report


def _law_report(runs: Runs, grid: Grid) -> dict:
    """How well ERRATA 7's law holds: slopes, a power-law fit in and out of its regime, each run's peak."""
    first = Turn(90.0, max(grid.distances), 0)
    sweeps = {"Qs_over_Qe": grid.ratios, **grid.sweeps, "rate_hz": grid.rates}
    key = "max_yaw_en_route_radps"
    slopes = {
        name: loglog_slope(values, [runs.get(first, **{name: v})[key] for v in values])
        for name, values in sweeps.items()
    }
    d_turns = [t for t in grid.default_set if t.angle_deg == 90.0 and not t.obstacle]
    if len(d_turns) > 1:
        slopes["D"] = loglog_slope([t.distance_m for t in d_turns], [runs.get(t)[key] for t in d_turns])
    sourced = [r for r in runs.rows.values() if r["Qs_over_Qe"] > 0 and r["max_yaw_radps"] > 0]
    free90 = [r for r in sourced if r["angle_deg"] == 90.0 and r["obstacle"] == 0 and r[key] > 0]
    regime = [r for r in free90 if in_law_regime(r)]
    big_steps = [r for r in free90 if step_turn(r) > LAW_MAX_STEP_TURN and turn_length(r) <= LAW_MAX_TURN_LENGTH]
    long_turns = [r for r in free90 if turn_length(r) > LAW_MAX_TURN_LENGTH]
    en_route = [r for r in sourced if not r["arrival"]]
    return {
        "exponents": LAW_EXPONENTS,
        "slope_scenario": first.name,
        "slopes": slopes,
        "regime": f"epsilon = d/((Qs/Qe) D0) <= {LAW_MAX_STEP_TURN}, Lambda = (Qs/Qe) V h / d <= {LAW_MAX_TURN_LENGTH}",
        "fit_regime": power_fit(regime) if len(regime) >= 6 else None,
        "fit_all": power_fit(free90) if len(free90) >= 6 else None,
        "big_steps": power_fit(big_steps)["law_error_pct"] if big_steps else None,
        "long_turns": power_fit(long_turns)["law_error_pct"] if long_turns else None,
        "counts": {"regime": len(regime), "big_steps": len(big_steps), "long_turns": len(long_turns)},
        "peak_free": ratio_stats([r["law_ratio"] for r in en_route if r["obstacle"] == 0]),
        "peak_obstacle": ratio_stats([r["law_ratio"] for r in en_route if r["obstacle"] != 0]),
        "peak_free_exact": ratio_stats([r["free_ratio"] for r in sourced if r["obstacle"] == 0]),
        "arrival_runs": sum(r["arrival"] for r in sourced),
        "sourced_runs": len(sourced),
    }


def _guidance(runs: Runs, grid: Grid, table: list[dict]) -> list[dict]:
    """For each yaw limit at V 3 m/s and 128 Hz: the grid's answer, the law's, and the law's measured."""
    ordered = sorted(
        (r for r in table if r["rate_hz"] == DEFAULTS["rate_hz"] and r["Qs_over_Qe"] > 0),
        key=lambda r: r["Qs_over_Qe"],
    )

    def smallest(limit, key):  # the smallest grid ratio from which every larger one also holds
        ok = [r["Qs_over_Qe"] for i, r in enumerate(ordered) if all(s[key] <= limit for s in ordered[i:])]
        return min(ok) if ok else None

    out = []
    for limit in YAW_LIMITS_RADPS:
        law = law_ratio_for(limit)
        row = {
            "max_yaw_radps": limit,
            "turn_length": DEFAULTS["V"] / (GUIDANCE_DISTANCE_M * limit),  # Lambda at the law's ratio
            "smallest_grid_ratio": smallest(limit, "max_yaw_radps"),
            "smallest_grid_ratio_en_route": smallest(limit, "max_yaw_en_route_radps"),
            "law_ratio": law,
        }
        if grid.guidance_ratios:
            row["check"] = worst(runs.over(grid.main_set, Qs_over_Qe=round(law, 4)))
        out.append(row)
    return out


# ----------------------------------------------------------------------------------------------- printing


def _fmt(value, spec=".2f") -> str:
    if value is None:
        return "-"
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    return format(value, spec)


def _yaw_cell(row: dict) -> str:
    return _fmt(row["max_yaw_radps"], ".1f") + ("*" if row["worst_is_arrival"] else "")


def print_report(report: dict) -> None:
    """The report as text: the per-scenario table, the Qs/Qe x rate tables, the d, V and step-size
    sweeps, the law's fit and the guidance, in that order."""
    _print_header(report)
    _print_defaults(report)
    _print_ratio_by_rate(report)
    _print_sweeps(report)
    _print_step_size(report)
    _print_law_exponents(report["law"])
    _print_law_errors(report["law"])
    _print_guidance(report)


def _print_header(report: dict) -> None:
    n = len(report["scenarios"])
    print(f"Curvature of the paper's faithful planner: worst case over the {n} turning scenarios per cell")
    print("defaults Qs/Qe 0.15, d 0.03 m, V 3 m/s, 128 Hz. yaw: max |yaw rate| rad/s over the driven steps after")
    print("the first; en route: the same farther than max(0.1 m, d/(Qs/Qe)) from the goal; radius: min")
    print("speed/|yaw rate| m; * the worst run peaks in that arrival zone")


def _print_defaults(report: dict) -> None:
    """Every turning scenario at the defaults, one line each."""
    print("\nPer scenario at the defaults")
    print(
        f"{'scenario':<24} {'reached':>7} {'time s':>7} {'path m':>7} {'yaw':>7} {'radius':>7} {'D@peak':>7} "
        f"{'phi@peak':>8} {'meas/law':>8}"
    )
    for r in report["defaults_runs"]:
        print(
            f"{r['scenario']:<24} {r['reached']!s:>7} {r['time_s']:>7.2f} {r['path_length_m']:>7.2f} "
            f"{r['max_yaw_radps']:>7.2f} {_fmt(r['min_radius_m'], '.3f'):>7} {_fmt(r['distance_at_max_m']):>7} "
            f"{_fmt(r['phi_at_max_deg'], '.0f'):>8} {_fmt(r['law_ratio'], '.3f'):>8}"
        )


def _yaw_law(row: dict, q: float, rate: float) -> str:
    law = "" if q == 0 else f" [{DEFAULTS['d'] * rate / q:.0f}]"
    return _yaw_cell(row) + law


# the Qs/Qe x rate tables: title, and the cell's text from the grid cell's row, Qs/Qe and the rate
RATIO_BY_RATE_TABLES = (
    ("max yaw rate, rad/s [law d/((Qs/Qe) D h) at D = 1 m]", _yaw_law),
    ("max yaw rate en route, rad/s", lambda r, q, rate: _fmt(r["max_yaw_en_route_radps"], ".1f")),
    ("min turning radius, m", lambda r, q, rate: _fmt(r["min_radius_m"], ".3f")),
    (
        "Lambda = (Qs/Qe) V h / d, the law's radius over D (law regime <= 0.4)",
        lambda r, q, rate: f"{q * DEFAULTS['V'] / (rate * DEFAULTS['d']):.3f}",
    ),
    ("runs that reached the goal in 10 s", lambda r, q, rate: f"{r['reached']}/{r['runs']}"),
    ("mean path length / straight distance", lambda r, q, rate: f"{r['mean_path_over_distance']:.2f}"),
)


def _print_ratio_by_rate(report: dict) -> None:
    """The Qs/Qe x rate grid, one table per figure of :data:`RATIO_BY_RATE_TABLES`."""
    cells = report["ratio_by_rate"]
    rates = sorted({r["rate_hz"] for r in cells})
    ratios = sorted({r["Qs_over_Qe"] for r in cells})
    cell = {(r["Qs_over_Qe"], r["rate_hz"]): r for r in cells}
    head = f"{'Qs/Qe':>6}" + "".join(f"{f'{rate:g} Hz':>13}" for rate in rates)
    for title, text in RATIO_BY_RATE_TABLES:
        print(f"\nQs/Qe x rate: {title}\n{head}")
        for q in ratios:
            print(f"{q:>6g}" + "".join(f"{text(cell[(q, rate)], q, rate):>13}" for rate in rates))


def _print_sweeps(report: dict) -> None:
    """d and V varied one at a time at the other defaults."""
    for name, unit in (("d", "m"), ("V", "m/s")):
        print(f"\n{name} sweep at the other defaults")
        print(f"{name + ' ' + unit:>8} {'yaw':>8} {'en route':>9} {'radius':>8} {'reached':>8}")
        for r in report["one_at_a_time"][name]:
            print(
                f"{r[name]:>8g} {_yaw_cell(r):>8} {r['max_yaw_en_route_radps']:>9.1f} "
                f"{_fmt(r['min_radius_m'], '.3f'):>8} {r['reached']:>5}/{r['runs']}"
            )


def _print_step_size(report: dict) -> None:
    """The step-size table, and the close passes by an obstacle on the start heading's side (full run only)."""
    print("\nStep size h = 1/rate, obstacle scenarios (free space without the source is a straight line)")
    print(f"{'Qs/Qe':>6} {'rate Hz':>8} {'yaw':>8} {'radius':>8} {'path/D':>8} {'violations':>10}")
    for r in report["step_size"]:
        print(
            f"{r['Qs_over_Qe']:>6g} {r['rate_hz']:>8g} {_yaw_cell(r):>8} {_fmt(r['min_radius_m'], '.3f'):>8} "
            f"{r['mean_path_over_distance']:>8.2f} {r['violations']:>10}"
        )
    if "near_side_obstacle" in report:
        print("\nObstacle 0.1 m off the line on the start heading's side (close passes), defaults otherwise")
        print(f"{'rate Hz':>8} {'yaw':>8} {'radius':>8} {'violations':>10}  worst scenario")
        for r in report["near_side_obstacle"]:
            print(
                f"{r['rate_hz']:>8g} {_yaw_cell(r):>8} {_fmt(r['min_radius_m'], '.3f'):>8} {r['violations']:>10}  "
                f"{r['worst_scenario']}"
            )


def _print_law_exponents(law: dict) -> None:
    """ERRATA 7's exponents against the slopes and the two power fits, then each fit's errors."""
    fits = (law["fit_regime"], law["fit_all"])
    print("\nERRATA 7 law yaw = d sin(phi) / ((Qs/Qe) D h): exponents of the max yaw rate en route, as slopes on")
    print(f"{law['slope_scenario']} and fitted over the free 90-degree runs (D = start distance) in the law's")
    print(f"regime ({law['regime']}) and over all of them")
    print(f"{'param':>11} {'law':>6} {'slope':>7} {'regime':>7} {'all':>7}")
    for name, expected in LAW_EXPONENTS.items():
        fitted = [_fmt(f["exponents"].get(name)) if f else "-" for f in fits]
        print(f"{name:>11} {expected:>6.1f} {_fmt(law['slopes'].get(name)):>7} {fitted[0]:>7} {fitted[1]:>7}")
    for label, f in zip(("regime", "all"), fits, strict=True):
        if f:
            e, r = f["law_error_pct"], f["radius_error_pct"]
            print(
                f"{label:>6}: {f['runs']} runs, measured/law {f['law_prefactor']:.3f} (geometric mean), fit rms "
                f"log residual {f['rms_log_residual']:.3f};\n        law peak d/((Qs/Qe) D0 h) error median "
                f"{e['median']:+.1f}%, worst {e['worst']:+.1f}%; radius Lambda D0 error median {r['median']:+.1f}%, "
                f"worst {r['worst']:+.1f}%"
            )


def _print_law_errors(law: dict) -> None:
    """The law's error outside its regime, and measured over law at each run's own peak."""
    for key, what in (("big_steps", "epsilon > 0.2 (Lambda <= 0.4)"), ("long_turns", "Lambda > 0.4")):
        e = law[key]
        if e:
            print(
                f"law peak error, {what}: median {e['median']:+.1f}%, worst {e['worst']:+.1f}% "
                f"({law['counts'][key]} runs)"
            )
    for key, what in (
        ("peak_free", "measured / law at each run's peak (local D, phi), free space"),
        ("peak_obstacle", "measured / law at each run's peak (local D, phi), obstacle  "),
        ("peak_free_exact", "measured / exact one-step formula at the peak, free space   "),
    ):
        st = law[key]
        if st:
            print(
                f"{what}: median {st['median']:.3f}, 10-90% {st['p10']:.3f}-{st['p90']:.3f}, "
                f"all {st['min']:.3f}-{st['max']:.3f} (n = {st['n']})"
            )
    print(f"runs with the source whose peak is in the arrival zone: {law['arrival_runs']} of {law['sourced_runs']}")


def _print_guidance(report: dict) -> None:
    """For each yaw limit: the smallest Qs/Qe that keeps to it, and the law's (checked when measured)."""
    print(f"\nGuidance at V 3 m/s, 128 Hz, d 0.03 m; law: Qs/Qe >= d / (D sin(yaw h)) at D = {GUIDANCE_DISTANCE_M:g} m")
    for g in report["guidance"]:
        line = (
            f"yaw <= {g['max_yaw_radps']:>4g}: smallest grid Qs/Qe {_fmt(g['smallest_grid_ratio'], 'g'):>4} "
            f"(en route {_fmt(g['smallest_grid_ratio_en_route'], 'g'):>4}), law {g['law_ratio']:.3f} "
            f"(Lambda {g['turn_length']:.2f})"
        )
        if "check" in g:
            c = g["check"]
            line += (
                f"\n    measured at the law's ratio: yaw {_yaw_cell(c)}, en route {c['max_yaw_en_route_radps']:.1f}, "
                f"radius {_fmt(c['min_radius_m'], '.3f')}, reached {c['reached']}/{c['runs']}, "
                f"path/D {c['mean_path_over_distance']:.2f}"
            )
        print(line)


def main(args) -> int:
    start = time.perf_counter()
    cpu_start = sum(os.times()[:4])
    jobs = max(1, args.jobs) if args.jobs else min(os.cpu_count() or 1, 8)
    report = measure(quick=args.quick, jobs=jobs)
    report["runtime_s"] = time.perf_counter() - start
    t = os.times()  # the workers have been joined, so their CPU time is in the children's fields
    report["cpu_s"] = t.user + t.system + t.children_user + t.children_system - cpu_start
    report["jobs"] = jobs
    report["machine"] = machine_line()
    report["command"] = "team-planner bench curvature" + (" --quick" if args.quick else "")
    print(report["machine"])
    print_report(report)
    print(
        f"\n{report['runs']} runs, {report['steps']} planner steps in {report['runtime_s']:.1f} s "
        f"({jobs} processes, {report['cpu_s']:.1f} s CPU)"
    )
    if args.json:
        if not args.all_runs:
            report.pop("all_runs")
        print(json.dumps(_plain(report), allow_nan=False))
    return 0


def _plain(value):
    """JSON-ready copy: numpy scalars as Python numbers, infinite radii (no turning at all) as null."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value

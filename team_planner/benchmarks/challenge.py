"""``team-planner bench challenge``: the 2025 SSL obstacle-avoidance challenge's two example scenarios.

RoboCup-SSL/technical-challenge-rules, 2025, appendix A: one robot of ours on a Division B field
during the other team's ball placement is sent to a fixed target past their robots (some moving
at up to 1 m/s), their defense area plus 0.2 m, the placement line plus 0.5 m and (scenario 2) a
virtual line between their robots 2 and 3 that must not be touched. The positions are read off the
rules' two figures (their half, mirrored into our frame: their goal at +x, the target at
(4.35, 1.35) m). The robot is told through a goal (``keep_off_their_area``: the challenge applies
rule 8.4.1 during ball placement too). The scenarios are the built-in simulator's ``challenge-1``
and ``challenge-2`` (:data:`team_planner.world_model.scenarios.CHALLENGES`: their ball carried by a simulated
robot, the virtual line published by the world model); a trial runs in lockstep
(:mod:`team_planner.team.local`) or, with ``--via ssl|native``, through ``team-planner sim``'s real processes.

A trial scores the seconds left of 30 when the robot's centre comes within 0.07 m of the target,
and 0 on any contact with their robots, any placement interference or any approach within 0.2 m
of their defense area (no grace periods), or a touch of the virtual line.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time

from team_planner.client import Team
from team_planner.planning.obstacles import segment_distance_m
from team_planner.planning.protocol import Goal
from team_planner.team.local import run_team
from team_planner.world_model.autoref import their_area_gap_m
from team_planner.world_model.frames import VIRTUAL_LINE_ID, with_virtual_line
from team_planner.world_model.scenarios import CHALLENGE_TARGET_M, CHALLENGES, make_sim

REACHED_M = 0.07
TRIAL_S = 30.0
AREA_BUFFER_M, LINE_BUFFER_M = 0.2, 0.5  # rules 8.4.1 and 8.4.3
ROBOT = 0  # ours, alone on the field
START_S = 90.0  # the team's processes start within this (a loaded 2-core machine takes a few seconds)


def _goal() -> Goal:
    """The trial's one order: the target, their area kept 0.2 m off (rule 8.4.1 in placement too)."""
    return Goal(ROBOT, CHALLENGE_TARGET_M.real, CHALLENGE_TARGET_M.imag, None, None, 1.0, None, False, False, False,
                False, 0.0, keep_off_their_area=True)  # fmt: skip


def _seen() -> dict:
    return {"reached_s": None, "violations": [], "closest_area_m": math.inf, "closest_line_m": math.inf}


def _scored(number: int, seen: dict, crashes: list[str], via: str) -> dict:
    seen["violations"] += crashes
    ok = seen["reached_s"] is not None and not seen["violations"]
    score = TRIAL_S - seen["reached_s"] if ok else 0.0
    return {"scenario": number, "via": via, "score": round(score, 2), **seen}


def trial(number: int) -> dict:
    """One trial of scenario ``number`` in lockstep: ``{"reached_s", "score", "violations", ...}``."""
    c = CHALLENGES[number]
    sim = make_sim(f"challenge-{number}", 1, len(c.theirs_m))
    events: list = []
    seen = _seen()

    def frame(k, world):
        world = with_virtual_line(world, c.line)
        _judge(world, seen, k / 60.0)
        return world

    def stop() -> bool:
        return seen["reached_s"] is not None or bool(seen["violations"])

    run_team(1, len(c.theirs_m), 0, 60.0, TRIAL_S, "empty", "BALL_PLACEMENT", "theirs", c.designated_m,
             on_frame=frame, events=events, goals=lambda _k, _w: {ROBOT: _goal()}, stop=stop, sim=sim)  # fmt: skip
    return _scored(number, seen, [e.text() for e in events if e.kind == "contact_robot_robot"], "lockstep")


def sim_command(number: int, via: str = "ssl") -> list[str]:
    """The ``team-planner sim`` that runs challenge ``number`` with real processes."""
    c = CHALLENGES[number]
    argv = [sys.executable, "-m", "team_planner", "sim", "--via", via, "--scenario", f"challenge-{number}",
            "--robots", "1", "--opponents", str(len(c.theirs_m)), "--game-state", "BALL_PLACEMENT",
            "--game-team", "theirs", f"--designated={c.designated_m.real:g},{c.designated_m.imag:g}",
            "--duration", str(TRIAL_S + 5.0), "--quiet", "--json"]  # fmt: skip
    return argv + (["--virtual-line", f"{c.line[0]},{c.line[1]}"] if c.line else [])


def process_trial(number: int, via: str = "ssl") -> dict:
    """One trial through ``team-planner sim --via VIA`` (the world over SSL-Vision, the tracker and
    the bridge with ``ssl``): the goal sent with the client library from before the first frame,
    every world frame the client receives judged (the trial's clock: world time from the first),
    the crashes from the run's own summary; the run is stopped once the trial is decided."""
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    child = subprocess.Popen(sim_command(number, via), stdout=subprocess.PIPE, text=True, env=env)
    try:
        first_line = child.stdout.readline()
        if not first_line.startswith("router:"):
            raise RuntimeError(f"team-planner sim did not start: {first_line.strip() or 'no output'}")
        endpoint = first_line.removeprefix("router:").strip()
        seen, first = _seen(), None
        goal = _goal()
        with Team(connect=[endpoint]) as team:
            deadline = time.monotonic() + START_S
            sent = 0.0
            while child.poll() is None and time.monotonic() < deadline:
                if time.monotonic() - sent >= 0.1:
                    team.send_goal(ROBOT, goal.x_m, goal.y_m, valid_s=goal.valid_s, keep_off_their_area=True)
                    sent = time.monotonic()
                world = team.wait_world(0.05)
                if world is None or world.game_state != "BALL_PLACEMENT":
                    continue
                first = world.capture_time_s if first is None else first
                deadline = min(deadline, time.monotonic() + TRIAL_S)
                _judge(world, seen, world.capture_time_s - first)
                if seen["reached_s"] is not None or seen["violations"] or world.capture_time_s - first > TRIAL_S:
                    break
        child.send_signal(signal.SIGINT)  # the summary covers the run until now
        out, _ = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    summary = json.loads(out.strip().splitlines()[-1])
    crashes = [str(e) for e in summary.get("contact_events", []) if "contact_robot_robot" in str(e)]
    return _scored(number, seen, crashes, via)


def _judge(world, seen: dict, t_s: float) -> None:
    """Note the target reached and every violation of the frame (no grace periods)."""
    me = next((r for r in world.robots if r.id == ROBOT), None)
    if me is None:  # not seen in this frame (vision)
        return
    z, radius = complex(me.x_m, me.y_m), world.field.robot_radius_m
    if abs(z - CHALLENGE_TARGET_M) <= REACHED_M and seen["reached_s"] is None:
        seen["reached_s"] = t_s
    area_m = their_area_gap_m(z, world) - radius  # body to their defense area
    seen["closest_area_m"] = min(seen["closest_area_m"], area_m)
    if area_m < AREA_BUFFER_M:
        seen["violations"].append(f"t={t_s:.2f} s: {area_m:.3f} m from their defense area")
    if world.ball is not None and world.designated_position is not None:  # vision may miss the ball a frame
        ball = complex(world.ball.x_m, world.ball.y_m)
        line_m = segment_distance_m(z, ball, complex(world.designated_position.x_m, world.designated_position.y_m))
        seen["closest_line_m"] = min(seen["closest_line_m"], line_m - radius)
        if line_m - radius < LINE_BUFFER_M:
            seen["violations"].append(f"t={t_s:.2f} s: {line_m - radius:.3f} m from their placement line")
    virtual = next((o for o in world.opponents if o.id == VIRTUAL_LINE_ID), None)
    if virtual is not None:
        s = virtual.shape
        along = complex(math.cos(s.angle_rad), math.sin(s.angle_rad)) * s.a_m
        centre = complex(s.cx_m, s.cy_m)
        if segment_distance_m(z, centre - along, centre + along) < radius:
            seen["violations"].append(f"t={t_s:.2f} s: touched the virtual line")


def main(args) -> int:
    via = getattr(args, "via", "lockstep")
    rows = [trial(n) if via == "lockstep" else process_trial(n, via) for n in sorted(CHALLENGES)]
    how = "lockstep" if via == "lockstep" else f"team-planner sim --via {via}, real processes"
    print(f"2025 obstacle-avoidance challenge, example scenarios ({how}, Division B, one robot, a goal):")
    for r in rows:
        reached = "not reached" if r["reached_s"] is None else f"reached in {r['reached_s']:.2f} s"
        print(f"  scenario {r['scenario']}: {reached}, score {r['score']:.2f} of 30, closest to their area "
              f"{r['closest_area_m']:.3f} m, to the placement line {r['closest_line_m']:.3f} m; "
              f"violations: {'; '.join(r['violations'][:3]) or 'none'}")  # fmt: skip
    if args.json:
        print(json.dumps(rows))
    return 0

"""``team-planner bench challenge``: the 2025 SSL obstacle-avoidance challenge's two example scenarios.

RoboCup-SSL/technical-challenge-rules, 2025, appendix A: one robot of ours on a Division B field
during the other team's ball placement is sent to a fixed target past their robots (some moving
at up to 1 m/s), their defense area plus 0.2 m, the placement line plus 0.5 m and (scenario 2) a
virtual line between their robots 2 and 3 that must not be touched. The positions are read off the
rules' two figures (their half, mirrored into our frame: their goal at +x, the target at
(4.35, 1.35) m). The robot is told through a goal (``keep_off_their_area``: the challenge applies
rule 8.4.1 during ball placement too), in lockstep with the built-in simulator (:mod:`team.local`).

A trial scores the seconds left of 30 when the robot's centre comes within 0.07 m of the target,
and 0 on any contact with their robots, any placement interference or any approach within 0.2 m
of their defense area (no grace periods), or a touch of the virtual line.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np

from team.local import run_team
from team_planner.obstacles import DIVISION_B
from team_planner.protocol import Ball, Goal, Opponent, Shape
from world_model.autoref import segment_distance_m, their_area_gap_m
from world_model.sim import Layout, Sim, SimParams

TARGET = complex(4.35, 1.35)  # (-4350, -1350) mm on the vision's frame, their goal on -x there
REACHED_M = 0.07
TRIAL_S = 30.0
AREA_BUFFER_M, LINE_BUFFER_M = 0.2, 0.5  # rules 8.4.1 and 8.4.3
ROBOT = 1  # ours, alone on the field
LINE_ID = 15  # the virtual line, published as one more of their robots: a plate between 2 and 3


SCENARIOS = {
    1: {  # three robots in a row across the way, their keeper in goal; the placement far off
        "start": 0.58 + 2.45j,
        "theirs": [3.10 + 2.01j, 2.96 + 1.74j, 2.86 + 1.50j, 4.34 + 0j],
        "patrols": {},
        "ball": -2.0 - 2.0j,
        "designated": -2.0 - 2.0j,
        "holder": None,
        "line": None,
        "opponent_speed_mps": 1.0,
    },
    2: {  # the placement line from a ball carried back and forth at 1 m/s, two robots 0.2 m apart,
        # the virtual line between robots 2 and 3 (2 moving)
        "start": 4.19 - 2.69j,
        "theirs": [3.93 - 1.48j, 3.09 - 0.01j, 3.18 + 1.73j, 3.18 + 1.33j, 2.71 - 0.01j],
        "patrols": {0: (3.93 - 1.48j, 1.80 - 1.48j), 2: (3.18 + 1.73j, 1.77 + 1.73j)},
        "ball": None,
        "designated": 0.52 + 0j,
        "holder": 0,
        "line": (2, 3),
        "opponent_speed_mps": 1.0,
    },
}


def make_challenge(number: int) -> tuple[Sim, dict]:
    """The simulator of example scenario ``number`` (1 or 2) and its description."""
    s = SCENARIOS[number]
    theirs = np.array(s["theirs"], complex)
    behaviours = tuple("patrol" if k in s["patrols"] else "stand" for k in range(len(theirs)))
    loops = tuple(s["patrols"].get(k, (theirs[k], theirs[k])) for k in range(len(theirs)))
    heading = math.atan2((TARGET - s["start"]).imag, (TARGET - s["start"]).real)
    far = -4.0 + 2.5j  # the simulator's own ball, out of the way (the held one is the world's)
    layout = Layout(np.array([s["start"]]), np.array([heading]), theirs, np.full(len(theirs), math.pi), behaviours,
                    loops, ball_position_m=s["ball"] if s["ball"] is not None else far, robot_ids=(ROBOT,))  # fmt: skip
    params = SimParams(division=DIVISION_B, keeper_id=0, opponent_max_speed_mps=s["opponent_speed_mps"])
    return Sim.from_layout(layout, params, 0), s


def trial(number: int) -> dict:
    """One trial of scenario ``number``: ``{"reached_s", "score", "violations", ...}``."""
    sim, s = make_challenge(number)
    goal = Goal(ROBOT, TARGET.real, TARGET.imag, None, None, 1.0, None, False, False, False, False, 0.0,
                keep_off_their_area=True)  # fmt: skip
    events: list = []
    seen: dict = {"reached_s": None, "violations": [], "closest_area_m": math.inf, "closest_line_m": math.inf}

    def frame(k, world):
        world = _challenge_world(world, s)
        _judge(world, seen, k / 60.0)
        return world

    def stop() -> bool:
        return seen["reached_s"] is not None or bool(seen["violations"])

    run_team(1, len(s["theirs"]), 0, 60.0, TRIAL_S, "empty", "BALL_PLACEMENT", "theirs", s["designated"],
             on_frame=frame, events=events, goals=lambda _k, _w: {ROBOT: goal}, stop=stop, sim=sim)  # fmt: skip
    crashes = [e.text() for e in events if e.kind == "contact_robot_robot"]
    seen["violations"] += crashes
    ok = seen["reached_s"] is not None and not seen["violations"]
    score = TRIAL_S - seen["reached_s"] if ok else 0.0
    return {"scenario": number, "score": round(score, 2), **seen}


def _challenge_world(world, s: dict):
    """The frame as the challenge sets it: the ball at the holder's front, the virtual line."""
    opponents = {o.id: o for o in world.opponents}
    ball = world.ball
    if s["holder"] is not None:
        holder = opponents[s["holder"]]
        toward = s["designated"] - complex(holder.x_m, holder.y_m)
        at = complex(holder.x_m, holder.y_m) + 0.11 * toward / abs(toward)
        ball = Ball(at.real, at.imag, holder.vx_mps, holder.vy_mps)
    extra = ()
    if s["line"] is not None:
        a, b = (complex(opponents[i].x_m, opponents[i].y_m) for i in s["line"])
        mid, half = (a + b) / 2, abs(b - a) / 2
        angle = math.atan2((b - a).imag, (b - a).real)
        extra = (Opponent(LINE_ID, mid.real, mid.imag, angle, 0.0, 0.0, Shape(mid.real, mid.imag, half, 0.0, angle)),)
    return replace(world, ball=ball, opponents=world.opponents + extra)


def _judge(world, seen: dict, t_s: float) -> None:
    """Note the target reached and every violation of the frame (no grace periods)."""
    me = next(r for r in world.robots if r.id == ROBOT)
    z, radius = complex(me.x_m, me.y_m), world.field.robot_radius_m
    if abs(z - TARGET) <= REACHED_M and seen["reached_s"] is None:
        seen["reached_s"] = t_s
    area_m = their_area_gap_m(z, world) - radius  # body to their defense area
    seen["closest_area_m"] = min(seen["closest_area_m"], area_m)
    if area_m < AREA_BUFFER_M:
        seen["violations"].append(f"t={t_s:.2f} s: {area_m:.3f} m from their defense area")
    ball, to = complex(world.ball.x_m, world.ball.y_m), complex(world.designated_position.x_m,
                                                                world.designated_position.y_m)  # fmt: skip
    line_m = segment_distance_m(z, ball, to) - radius
    seen["closest_line_m"] = min(seen["closest_line_m"], line_m)
    if line_m < LINE_BUFFER_M:
        seen["violations"].append(f"t={t_s:.2f} s: {line_m:.3f} m from their placement line")
    virtual = next((o for o in world.opponents if o.id == LINE_ID), None)
    if virtual is not None:
        s = virtual.shape
        along = complex(math.cos(s.angle_rad), math.sin(s.angle_rad)) * s.a_m
        centre = complex(s.cx_m, s.cy_m)
        if segment_distance_m(z, centre - along, centre + along) < radius:
            seen["violations"].append(f"t={t_s:.2f} s: touched the virtual line")


def main(args) -> int:
    rows = [trial(n) for n in (1, 2)]
    print("2025 obstacle-avoidance challenge, example scenarios (lockstep, Division B, one robot, a goal):")
    for r in rows:
        reached = "not reached" if r["reached_s"] is None else f"reached in {r['reached_s']:.2f} s"
        print(f"  scenario {r['scenario']}: {reached}, score {r['score']:.2f} of 30, closest to their area "
              f"{r['closest_area_m']:.3f} m, to the placement line {r['closest_line_m']:.3f} m; "
              f"violations: {'; '.join(r['violations'][:3]) or 'none'}")  # fmt: skip
    if args.json:
        print(json.dumps(rows))
    return 0

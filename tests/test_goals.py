"""A team's own strategy drives the agents through goals (protocol Goal, team_planner.agents.core, team_planner.client).

The agents' side in lockstep (``team_planner.team.local``: the simulator and every agent in one process), then
real processes: ``sim`` on a test router, the client library and ``team-planner goal``.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from team_planner import client
from team_planner.agents.core import GOAL, GOAL_MOVED, legal_goal
from team_planner.planning.planner import wrap_angle
from team_planner.planning.protocol import Ball, Field, Goal, WorldState, encode
from team_planner.team.local import run_team
from team_planner.world_model.sim import OPPONENT_ID_OFFSET


def goal(robot_id=1, x=1.0, y=1.0, heading=None, **flags) -> Goal:
    options = {"chip": False, "dribbler": False, "avoid_ball": False, "keeper_in_area": False} | flags
    return Goal(robot_id, x, y, heading, None, 30.0, None, options["chip"], options["dribbler"],
                options["avoid_ball"], options["keeper_in_area"], 0.0)  # fmt: skip


def drive(goals, seconds=6.0, scenario="kickoff", robots=6, opponents=6, seed=0, until_s=1e9):
    """Run the team with ``goals`` ({robot: Goal}) holding until ``until_s``: (log, events)."""
    events: list = []
    frames = round(until_s * 60)
    _, log = run_team(robots, opponents, seed, 60.0, seconds, scenario, events=events,
                      goals=lambda k, _w: goals if k < frames else {})  # fmt: skip
    return log, events


def pose(world, robot_id):
    r = next(r for r in world.robots if r.id == robot_id)
    return complex(r.x_m, r.y_m), r.theta_rad


def fouls(events):
    return [e for e in events if e.kind in ("defense_area", "left_field") or
            (e.kind == "contact_robot_robot" and e.robot_ids[0] < OPPONENT_ID_OFFSET)]  # fmt: skip


def test_a_goal_drives_its_robot_there_and_the_formation_takes_over_when_it_lapses():
    log, events = drive({1: goal(1, 1.5, 2.5)}, seconds=7.0, until_s=4.0)
    at_4s, _ = pose(log[4 * 60 - 1][0], 1)
    assert abs(at_4s - complex(1.5, 2.5)) < 0.07
    assert log[4 * 60 - 1][1][1].reason.startswith(GOAL)
    assert not log[-1][1][1].reason.startswith(GOAL), "the formation again"
    slot = complex(log[-1][1][1].target_x_m, log[-1][1][1].target_y_m)
    assert abs(slot - complex(1.5, 2.5)) > 0.5
    assert not log[-1][1][0].reason.startswith(GOAL), "the others never had one"
    assert not fouls(events)


@pytest.mark.parametrize("seed", [3, 11, 29])
def test_a_goal_with_a_heading_is_reached_facing_it(seed):
    rng = np.random.default_rng(seed)
    x, y, heading = rng.uniform(-3.5, 3.5), rng.uniform(-3.0, 3.0), rng.uniform(-math.pi, math.pi)
    log, events = drive({2: goal(2, x, y, heading)}, seconds=8.0)
    z, theta = pose(log[-1][0], 2)
    print(f"seed {seed}: goal ({x:.2f}, {y:.2f}, {heading:.2f}): {abs(z - complex(x, y)):.3f} m, "
          f"{abs(wrap_angle(theta - heading)):.3f} rad off")  # fmt: skip
    assert abs(z - complex(x, y)) < 0.07 and abs(wrap_angle(theta - heading)) < 0.05
    assert not fouls(events)


def test_a_goal_in_our_defense_area_is_moved_out_for_a_field_player_and_nobody_enters():
    log, events = drive({2: goal(2, -5.3, 0.4)}, seconds=6.0)
    z, _ = pose(log[-1][0], 2)
    assert z.real > -6.0 + 1.8 or abs(z.imag) > 1.8, "outside the area"
    assert abs(z - complex(-5.3, 0.4)) < 2.0, "at the nearest legal point, not elsewhere"
    assert log[-1][1][2].reason.startswith(GOAL_MOVED)
    assert not fouls(events)


def test_the_keeper_enters_our_area_for_a_goal_only_when_it_says_so():
    world = WorldState(0, 0.0, 0.0, "blue", Field.division_a(), Ball(0.0, 0.0, 0.0, 0.0), (), (), "RUNNING", 0)
    point, moved = legal_goal(goal(0, -5.0, 0.5), world, keeper=True)
    assert moved and point.real > -6.0 + 1.8 and point.imag == 0.5  # out by the front, the nearer side
    point, moved = legal_goal(goal(0, -5.0, 0.5, keeper_in_area=True), world, keeper=True)
    assert not moved and point == complex(-5.0, 0.5)
    point, moved = legal_goal(goal(0, -5.0, 0.5, keeper_in_area=True), world, keeper=False)
    assert not moved, "a field player's goal is left to the planner, which keeps it out of the area"


def test_a_goal_that_keeps_off_the_ball_is_moved_off_it():
    world = WorldState(0, 0.0, 0.0, "blue", Field.division_a(), Ball(1.0, 1.0, 0.0, 0.0), (), (), "RUNNING", 0)
    point, moved = legal_goal(goal(1, 1.2, 1.0, avoid_ball=True), world, keeper=False)
    assert moved and abs(point - complex(1.0, 1.0)) >= 0.5 + 0.09 and abs(point.imag - 1.0) < 1e-9
    assert legal_goal(goal(1, 1.2, 1.0), world, keeper=False) == (complex(1.2, 1.0), False)


# --- real processes ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def team_sim():
    """``team-planner sim`` (3 robots, no opponents, empty field) on a router of the test's own."""
    from team_planner import transport

    endpoint = transport.free_loopback_endpoint()
    router = transport.open_router(endpoint)
    sim = subprocess.Popen([sys.executable, "-m", "team_planner", "sim", "--connect", endpoint, "--scenario", "empty",
                            "--robots", "3", "--opponents", "0", "--duration", "60", "--quiet"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        with client.Team(connect=[endpoint]) as team:
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline and len(team.commands) < 3:  # every agent answers
                team.wait_world(1.0)
            assert len(team.commands) == 3, "the team came up"
            yield endpoint, team
    finally:
        sim.terminate()  # sim stops its children first (a kill left its world model waiting on the closed router)
        try:
            sim.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            sim.kill()
            sim.communicate(timeout=10)
        router.close()


def test_the_client_sends_a_goal_an_agent_follows_and_a_lapsed_one_gives_the_formation_back(team_sim):
    _, team = team_sim
    reached = team.hold(1, 2.0, -1.5, 15.0, until=lambda t: client.distance_to(t.world, 1, 2.0, -1.5) < 0.07)
    assert reached
    assert team.commands[1].reason.startswith(GOAL)
    time.sleep(client.DEFAULT_VALID_S + 0.5)  # no more goals: it lapses
    assert not team.commands[1].reason.startswith(GOAL)


def test_goals_from_a_second_strategy_or_for_another_robot_are_refused(team_sim):
    endpoint, team = team_sim
    team.hold(2, 1.0, 1.0, 1.0)
    with client.Team(connect=[endpoint]) as intruder:
        for _ in range(20):  # another strategy, while ours holds robot 2
            intruder.send_goal(2, -1.0, -3.0)
            team.send_goal(2, 1.0, 1.0)
            time.sleep(0.05)
        target = team.commands[2]
        assert (target.target_x_m, target.target_y_m) == pytest.approx((1.0, 1.0))
        wrong = encode(goal(0, -2.0, 3.0))  # robot 0's goal on robot 2's key
        publisher = intruder._session.declare_publisher(team.keys.goal(2))
        for _ in range(10):
            publisher.put(wrong)
            team.send_goal(2, 1.0, 1.0)
            time.sleep(0.05)
        assert (team.commands[2].target_x_m, team.commands[2].target_y_m) == pytest.approx((1.0, 1.0))
        assert not team.commands[0].reason.startswith(GOAL)


def test_the_goal_command_waits_for_arrival_and_fails_on_timeout(team_sim):
    endpoint, _ = team_sim
    run = [sys.executable, "-m", "team_planner", "goal", "--robot", "2", "--connect", endpoint, "--wait"]
    done = subprocess.run([*run, "--to=-1.0,2.0", "--heading", "1.0", "--timeout", "20"], capture_output=True,
                          text=True, timeout=60)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("robot 2 reached (-1, 2) in ")
    late = subprocess.run([*run, "--to=4.0,-3.0", "--timeout", "0.5"], capture_output=True, text=True, timeout=60)
    assert late.returncode == 1 and "did not reach" in late.stderr
    bad = subprocess.run([*run, "--to=1.0,1.0", "--kick", "9"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--kick" in bad.stderr


def test_the_example_strategy_walks_its_square(team_sim):
    endpoint, _ = team_sim
    example = Path(__file__).resolve().parent.parent / "examples" / "strategy.py"
    done = subprocess.run([sys.executable, str(example), "--connect", endpoint, "--robot", "1", "--side", "1.0"],
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    print(done.stdout)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert len(lines) == 4 and all(line.startswith("lap 1: corner") and "(goal" in line for line in lines)


# --- kicks -------------------------------------------------------------------------------------


def test_a_robot_told_to_kick_at_the_goal_from_a_still_ball_scores_within_10_s():
    """No opponents, the ball still at the centre: one goal on the ball, facing their goal, with a
    kick. The kick is capped at 6.2 m/s whatever the goal asks; the ball crosses their goal line
    between the posts."""
    scored = []

    def goals(k, world):
        if world.ball.x_m > 6.0 and abs(world.ball.y_m) < 0.9:
            scored.append(k / 60)
        return {1: Goal(1, 0.0, 0.0, 0.0, None, 1.0, 6.5, False, False, False, False, 0.0)}

    _, log = run_team(6, 0, 0, 60.0, 10.0, "empty", goals=goals)
    sent = [c.kick_mps for _, commands in log for c in commands.values()]
    assert scored and scored[0] < 10.0, "scored"
    before = log[: round(scored[0] * 60)]  # no referee here: after the goal the ball rolls back into play
    others = [c.kick_mps for _, commands in before for i, c in commands.items() if i != 1]
    assert max(sent) == pytest.approx(6.2) and not any(others), "capped; nobody else kicks before the goal"


def test_the_simulator_kicks_only_a_ball_that_touches_an_armed_kicker_in_front():
    from team_planner.world_model.scenarios import make_sim

    sim = make_sim("empty", robots=2, opponents=0)  # robot 1 at (-1, 0) facing +x, the ball at the centre
    for _ in range(150):  # dribbler only: it reaches the ball and holds it, no kick
        sim.command(1, 1.0, 0.0, None, 0.0, False, True)
        sim.step(1 / 60)
    held = abs(sim.ball_position_m - sim.robot_positions_m[1])
    assert held < 0.09 + 0.0215 + 0.01 and abs(sim.ball_velocity_mps - sim.robot_velocities_mps[1]) < 0.05
    for _ in range(5):
        sim.command(1, 0.0, 0.0, None, 3.0, False, False)
        sim.step(1 / 60)
    assert abs(sim.ball_velocity_mps) > 2.5, "kicked along the heading"


# --- the 2025 obstacle-avoidance challenge -----------------------------------------------------


@pytest.mark.parametrize("number", [1, 2])
def test_the_challenges_example_scenarios_score_above_half_with_no_violation(number):
    from team_planner.benchmarks.challenge import trial

    result = trial(number)
    print(result)
    assert result["violations"] == []
    assert result["reached_s"] is not None and result["reached_s"] < 15.0, "a score above 15 of 30"
    assert result["closest_area_m"] >= 0.2 and result["closest_line_m"] >= 0.5


def test_a_goal_that_keeps_off_their_area_keeps_0_2_m_from_it_while_running():
    """In RUNNING the rules leave their area's 0.2 m to STOP and free kicks; a goal may ask for it."""
    front = 6.0 - 1.8 - 0.09  # the robot's centre at their area's front, body touching
    near = Goal(1, 4.45, 0.0, None, None, 30.0, None, False, False, False, False, 0.0)
    log, events = drive({1: near}, seconds=6.0, opponents=0, scenario="empty")
    plain, _ = pose(log[-1][0], 1)
    log, events_off = drive({1: replace(near, keep_off_their_area=True)}, seconds=6.0, opponents=0, scenario="empty")
    kept, _ = pose(log[-1][0], 1)
    assert front - 0.2 < plain.real < front, "out of the area only"
    assert kept.real < front - 0.2, "and 0.2 m off it"
    assert log[-1][1][1].reason.startswith(GOAL_MOVED)
    assert not fouls(events) and not fouls(events_off)


def test_a_goal_that_avoids_the_ball_goes_round_it_all_the_way():
    """The ball between the robot and its goal, in RUNNING (where the rules let robots touch it):
    with avoid_ball the robot goes round it, its body 0.5 m clear all the way; without, through."""

    def closest(goal):
        log, events = drive({1: goal}, seconds=5.0, opponents=0, scenario="empty")
        gaps = [abs(pose(w, 1)[0] - complex(w.ball.x_m, w.ball.y_m)) - 0.09 for w, _ in log]
        return min(gaps), pose(log[-1][0], 1)[0], events

    straight = Goal(1, 1.5, 0.0, None, None, 30.0, None, False, False, False, False, 0.0)
    plain, _, _ = closest(straight)
    kept, end, events = closest(replace(straight, avoid_ball=True))
    assert plain < 0.05, "without it the robot drives into the ball"
    assert kept >= 0.5 - 0.01 and abs(end - complex(1.5, 0.0)) < 0.07 and not fouls(events)


def test_the_challenges_second_example_through_sim_via_ssl_scores_above_half_with_no_violation():
    """Real processes: the simulator's SSL-Vision packets, the tracker, the bridge's datagrams, the
    carried ball and the world model's virtual line; the goal sent with the client library."""
    from team_planner.benchmarks.challenge import process_trial

    result = process_trial(2, "ssl")
    print(result)
    assert result["violations"] == []
    assert result["reached_s"] is not None and result["reached_s"] < 15.0, "a score above 15 of 30"
    assert result["closest_area_m"] >= 0.2 and result["closest_line_m"] >= 0.5

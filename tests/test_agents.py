"""The planner agent at unit level: the simulator and one Agent per robot in one process, no Zenoh
(``team_planner.team.local.run_team``), so the outcome is deterministic."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest

from team_planner.agents.core import (
    DODGING,
    SLOT_SPEED_MPS,
    STOP_SPEED_MPS,
    TEAM_PARAMS,
    YAW_ACCEL_RADPS2,
    Agent,
    AgentConfig,
    _movers_near,
    driven_pose,
    predicted_pose,
    priority,
)
from team_planner.planning import coordination
from team_planner.planning.planner import wrap_angle
from team_planner.planning.protocol import Field, Opponent, Shape
from team_planner.planning.scene import STOP_BALL_DISTANCE_M
from team_planner.team.local import run_team
from team_planner.world_model.frames import world_state
from team_planner.world_model.scenarios import make_sim


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_team_reaches_its_slots_without_any_contact(seed):
    sim, log = run_team(seed=seed, skills=False)  # the formation: nobody plays the ball
    assert sim.totals == {"contact_robot_robot": 0, "contact_robot_ball": 0, "left_field": 0, "defense_area": 0}
    world, commands = log[-1]
    for robot in world.robots:
        c = commands[robot.id]
        gap = abs(complex(robot.x_m, robot.y_m) - complex(c.target_x_m, c.target_y_m))
        assert gap < 0.1, f"robot {robot.id} ({c.role}) is {gap:.2f} m from its target"
    roles = sorted(c.role for c in commands.values())
    assert roles.count("keeper") == 1 and roles.count("attacker") == 1


def test_frame_rates_30_60_128_give_the_same_team_outcome():
    finals = []
    for rate in (30.0, 60.0, 128.0):
        sim, _ = run_team(robots=4, opponents=3, seed=1, rate_hz=rate, seconds=5.0, skills=False)
        assert sum(sim.totals.values()) == 0
        finals.append(np.asarray(sim.robot_positions_m))
    assert np.max(np.abs(finals[0] - finals[2])) < 0.05 and np.max(np.abs(finals[1] - finals[2])) < 0.05


def test_heading_and_target_stay_continuous_when_the_slots_jump():
    def jump(k, world):  # the ball teleports to the other half after 2 s: every target jumps
        if k < 120:
            return world
        return replace(world, ball=replace(world.ball, x_m=3.0, y_m=-2.0))

    agent_limit = AgentConfig(0).params.max_yaw_rate_radps
    _, log = run_team(robots=4, opponents=2, seed=3, seconds=4.0, on_frame=jump)
    targets = np.array([[complex(c.target_x_m, c.target_y_m) for c in cmds.values()] for _, cmds in log])
    assert np.abs(targets[180] - targets[119]).max() > 1.0, "the targets did move"
    step = np.abs(targets[120] - targets[119])  # the slots jumped by metres; each robot's target slides
    assert step.max() <= SLOT_SPEED_MPS / 60.0 * 1.25 + 1e-9, step
    headings = np.array([[c.heading_rad for c in cmds.values()] for _, cmds in log])
    per_frame = np.abs(wrap_angle(np.diff(headings, axis=0)))
    assert per_frame.max() <= agent_limit / 60.0 * 1.01 + 1e-9


def test_halt_stops_at_once_and_stop_keeps_speed_and_ball_distance():
    _, halted = run_team(robots=3, opponents=0, seconds=0.5, game_state="HALT")
    assert all(c.status == "HALT" and c.forward_speed_mps == 0 for _, cmds in halted for c in cmds.values())
    sim, stopped = run_team(robots=5, opponents=2, seed=4, seconds=5.0, game_state="STOP")
    speeds = [abs(c.forward_speed_mps) for _, cmds in stopped[30:] for c in cmds.values()]
    assert max(speeds) <= STOP_SPEED_MPS + 1e-9
    ball = complex(sim.ball_position_m)
    gaps = np.abs(np.asarray(sim.robot_positions_m) - ball) - sim.params.robot_radius_m
    assert gaps.min() >= STOP_BALL_DISTANCE_M - 0.02  # the rules' 0.5 m, edge to ball centre


def test_stale_world_commands_a_stop_and_says_why():
    sim = make_sim("kickoff", 2, 0, 0)
    agent = Agent(AgentConfig(1))
    agent.on_world(world_state(sim, 1, "blue", 0.0))
    stop = agent.stale(1, 0.25)
    assert stop.status == "STALE" and stop.forward_speed_mps == 0 and stop.vx_mps == 0 == stop.vy_mps
    assert "250 ms" in stop.reason and stop.role  # it still says what it was doing


def test_a_dead_robot_gives_up_its_role_and_is_avoided():
    _, log = run_team(robots=4, opponents=0, seed=5, seconds=3.0, alive={0, 2, 3})
    world, commands = log[-1]
    assert set(commands) == {0, 2, 3} and "attacker" in {c.role for c in commands.values()}
    dead = next(r for r in world.robots if r.id == 1)
    for r in world.robots:
        if r.id != 1:
            assert abs(complex(r.x_m - dead.x_m, r.y_m - dead.y_m)) > 2 * 0.09


def test_planner_none_answers_every_frame_with_a_stop():
    """The benchmarks' transport floor: a command per frame, no planning, robots held."""
    sim = make_sim("kickoff", 3, 2, 0)
    agent = Agent(AgentConfig(1, "none"))
    for frame in (1, 2, 5):
        command = agent.on_world(world_state(sim, frame, "blue", 0.0))
        assert (command.frame, command.robot_id, command.status) == (frame, 1, "STOPPED")
        assert command.forward_speed_mps == command.yaw_rate_radps == command.vx_mps == command.vy_mps == 0
    assert agent.assignment is None
    with pytest.raises(ValueError, match="mode must be one of"):
        AgentConfig(1, "fast")


def test_a_robot_missing_from_the_frame_is_stopped():
    sim = make_sim("kickoff", 2, 0, 0)
    command = Agent(AgentConfig(7)).on_world(world_state(sim, 1, "blue", 0.0))
    assert command.status == "STOPPED" and "not in world frame" in command.reason


def test_the_team_assignment_seeds_the_hysteresis_so_agents_agree():
    """Two agents with different histories give the same roles once both start from the team's."""
    sim = make_sim("kickoff", 5, 0, 6)
    frames = [world_state(sim, 1, "blue", 0.0)]
    moved = replace(frames[0], ball=replace(frames[0].ball, x_m=-1.0, y_m=2.5), frame=2)
    a, b = Agent(AgentConfig(1)), Agent(AgentConfig(2))
    a.on_world(frames[0])  # a saw the kickoff frame, b did not (it skipped it)
    team = a.assignment
    a.on_world(moved, team_previous=team)
    b.on_world(moved, team_previous=team)
    assert a.assignment == b.assignment
    assert a.publishes({1, 2, 3}) and not b.publishes({1, 2, 3}) and b.publishes({2, 4})


def _closest_to_defense_area_m(log) -> float:
    """The smallest gap between a field player's disc and a defense area over a run, m."""
    worst = math.inf
    for world, _ in log:
        f = world.field
        half, radius = f.length_m / 2, f.robot_radius_m
        for r in world.robots:
            if r.id == world.keeper_id:
                continue
            for side in (-1, 1):
                x0, x1 = sorted((side * half, side * (half - f.defense_depth_m)))
                dx = max(x0 - r.x_m, 0.0, r.x_m - x1)
                dy = max(-f.defense_width_m / 2 - r.y_m, 0.0, r.y_m - f.defense_width_m / 2)
                worst = min(worst, math.hypot(dx, dy) - radius)
    return worst


def test_planning_from_the_predicted_pose_absorbs_command_latency():
    """50 ms between capture and effect: told of it, the defenders keep their margin from the
    defense areas (0.096 m here); not told, they brake late and come 2.6 cm closer. (Before the
    arrival profile kept a share of the braking in reserve, 30 ms untold took them inside; before
    the command's yaw rate changed at most YAW_ACCEL_RADPS2, told kept 0.108 m and untold 0.070.)"""

    def closest(delay_s):
        runs = [run_team(seed=seed, seconds=6.0, latency_s=0.05, delay_s=delay_s, skills=False) for seed in (0, 2)]
        assert all(sim.totals["defense_area"] + sim.totals["left_field"] == 0 for sim, _ in runs)
        return min(_closest_to_defense_area_m(log) for _, log in runs)

    told, untold = closest(0.05), closest(0.0)
    assert told > 0.09
    assert told > untold + 0.02, (told, untold)


def test_the_pose_in_effect_drives_the_commands_still_on_their_way():
    """50 ms from capture to effect, a robot at 1 m/s straight was sent a turn at 4 rad/s and
    1.5 m/s for the last two frames (both still on their way): the observed motion held misses
    the heading the simulator has when the next command takes effect by 0.13 rad (3 mm of
    position); the commands in flight, driven, by nothing (the speed ramps at the acceleration
    both share)."""
    latency, frame = 0.05, 1 / 60
    sim = make_sim("empty", 1, 0, 0, command_latency_s=latency)
    sent = []  # (takes effect, forward, yaw)

    def run(frames: int, forward: float, yaw: float) -> None:
        for _ in range(frames):
            now = sim.time_s
            sim.command(0, forward, yaw, received_time_s=now)
            sent.append((now + latency, forward, yaw))
            for _ in range(4):
                sim.step(frame / 4)

    run(60, 1.0, 0.0)
    run(2, 1.5, 4.0)
    capture = sim.time_s
    (me,) = world_state(sim, 1, "blue", 0.0).robots
    in_flight = tuple((e - capture, f, y) for e, f, y in sent if e > capture + 1e-9)
    assert len(in_flight) == 2
    while sim.time_s < capture + latency - 1e-9:  # no new command: the in-flight ones are all it gets
        sim.step(frame / 4)
    truth, heading = complex(sim.robot_positions_m[0]), float(sim.robot_headings_rad[0])
    z, theta, speed = driven_pose(me, latency, in_flight, TEAM_PARAMS)
    assert abs(z - truth) < 1e-4 and abs(wrap_angle(theta - heading)) < 1e-6
    assert speed == pytest.approx(float(sim.robot_forward_speeds_mps[0]), abs=0.01)
    held, held_heading = predicted_pose(me, latency)
    assert abs(held - truth) > 2e-3 and abs(wrap_angle(held_heading - heading)) > 0.1
    assert driven_pose(me, latency, (), TEAM_PARAMS)[:2] == (held, held_heading)  # none in flight: the arc


def test_predicted_pose_follows_the_arc_the_robot_drives():
    """A robot turning at 3 rad/s at 1.5 m/s: the simulator's pose 0.1 s later is where the agent
    predicts it (the arc of the observed velocity and yaw rate), not on the straight line."""
    sim = make_sim("empty", 1, 0, 0)
    for _ in range(240):  # one second at a constant command: steady speed and yaw rate
        sim.command(0, 1.5, 3.0)
        sim.step(1 / 240)
    (me,) = world_state(sim, 1, "blue", 0.0).robots
    for _ in range(24):  # 0.1 s more
        sim.command(0, 1.5, 3.0)
        sim.step(1 / 240)
    truth = complex(sim.robot_positions_m[0])
    z, theta = predicted_pose(me, 0.1)
    assert abs(z - truth) < 1e-3 and abs(wrap_angle(theta - sim.robot_headings_rad[0])) < 1e-6
    straight = complex(me.x_m + 0.1 * me.vx_mps, me.y_m + 0.1 * me.vy_mps)
    assert abs(straight - truth) > 0.01
    assert predicted_pose(replace(me, yaw_rate_radps=0.0), 0.1)[0] == pytest.approx(straight)


def test_with_the_keepers_agent_down_nobody_takes_our_defense_area():
    """SSL rules: only the referee's keeper may enter our defense area. With its agent dead the
    others take field slots (issue 15: a stand-in keeper drove into the area)."""
    sim, log = run_team(seed=0, seconds=4.0, alive={1, 2, 3, 4, 5})
    roles = {c.role for _, commands in log for c in commands.values()}
    assert "keeper" not in roles and "defender" in roles
    assert sim.totals["defense_area"] == 0, sim.totals


def test_priority_is_the_keeper_then_the_field_slots_in_order_and_a_robot_without_agent_first():
    field = Field.division_a()
    assignment = coordination.assign([0, 1, 2, 3], [-5.5 + 0j, -1 + 0j, -2 + 1j, -2 - 1j], 0j, field, 0)
    ranks = {rid: priority(assignment, rid) for rid in assignment.robot_ids}
    names = {rid: slot.name for rid, slot in zip(assignment.robot_ids, assignment.slots, strict=True)}
    assert ranks[0] == 0 and names[0] == "keeper"
    order = sorted((rid for rid in ranks if rid != 0), key=ranks.get)
    assert [names[rid] for rid in order] == [n for n in coordination.FIELD_SLOTS if n in names.values()]
    assert priority(assignment, 7) == -1 and priority(None, 1) == -1  # no agent, no slot: it cannot yield


def test_a_commands_yaw_rate_changes_at_most_its_limit_from_frame_to_frame():
    """Outside the safety check's own turns (an emergency), the yaw rate a robot is sent moves by
    at most YAW_ACCEL_RADPS2 a second: no +-12 rad/s swing from one frame to the next."""
    _, log = run_team(robots=6, opponents=6, seed=5, seconds=8.0, scenario="play")
    step = YAW_ACCEL_RADPS2 / 60.0 * 1.25 + 1e-9  # the agent's frame interval is smoothed towards 1/60 s
    for (_, before), (_, after) in itertools.pairwise(log):
        for rid, command in after.items():
            own = command.reason.split(": ", 1)[-1] if command.reason.startswith(("goal", "skill")) else command.reason
            if command.status not in ("HALT", "STALE") and not own.startswith(("turned", "braking")):
                assert abs(command.yaw_rate_radps - before[rid].yaw_rate_radps) <= step, (rid, command)


def _planned(command) -> complex | None:
    """Where the command's planner drives (its goal), None while it dodges (a dodge's aim comes and goes)."""
    dodge = command.reason.startswith("stepping out") or command.reason.endswith(DODGING)
    return None if dodge or not command.role else complex(command.target_x_m, command.target_y_m)


@pytest.mark.parametrize("seed", [41, 42])
def test_a_goal_does_not_jump_from_frame_to_frame_while_its_robot_keeps_its_role(seed):
    """Issue 26: a slot's target moved out of a shape (a team-mate's disc, our area's corner)
    flipped from side to side, 0.2-1 m from one frame to the next: 15 and 26 such jumps in 8 s
    of play on these seeds before the goal was slewed (Agent._slewed_aim), 4 and 6 after."""
    _, log = run_team(robots=6, opponents=6, seed=seed, seconds=8.0, scenario="play", skills=False)  # the slots
    jumps = []
    for (_, before), (_, after) in itertools.pairwise(log):
        for rid, c in after.items():
            a, b = _planned(before[rid]) if rid in before else None, _planned(c)
            if a is not None and b is not None and c.role == before[rid].role and abs(b - a) >= 0.2:
                jumps.append((rid, c.role, round(abs(b - a), 2)))
    assert len(jumps) <= 8, jumps


def test_an_opponent_crossing_a_standing_slot_does_not_drag_the_goal_away():
    """Opponents patrol lanes through our robots' slots: the goal moved out of one's disc stays
    by the slot (0.42 m at most on seed 0), not pushed along in front of it (2.1 m: a defender's
    goal taken along our area's front; 2.4 m before the goal was slewed)."""
    slots = []
    _, log = run_team(robots=6, opponents=6, seed=0, seconds=8.0, scenario="crossing", slots=slots, skills=False)
    worst = max(
        abs(goal - slot[rid])
        for (_, commands), slot in zip(log, slots, strict=True)
        for rid, c in commands.items()
        if rid in slot and (goal := _planned(c)) is not None
    )
    assert worst < 0.6, worst


def test_the_safety_check_keeps_clear_of_moving_opponent_robots_near_it():
    """Moving opponents of a robot's size within reach join the team-mates the check keeps clear of,
    a creeping one too (the moving view sweeps it: bench game seed 20, two strikers at 0.16 m/s);
    a standing one (a world model publishes a still one at 0), a far one and a large obstacle do not."""

    def opponent(i, x, v, b_m=0.09):
        return Opponent(i, x, 0.0, 0.0, v, 0.0, Shape(x, 0.0, max(b_m, 0.09), b_m, 0.0))

    near, creeping = opponent(16, 0.5, 1.0), opponent(20, -0.5, 0.15)
    others = [opponent(17, 0.5, 0.0), opponent(18, 2.0, 1.0), opponent(19, -0.5, 1.0, b_m=0.6)]
    assert _movers_near([near, creeping, *others], 0j, 0.09) == ((0.5 + 0j, 1.0 + 0j), (-0.5 + 0j, 0.15 + 0j))


def test_a_goal_does_not_stick_behind_an_area_while_its_target_goes_round_it():
    """random seed 1: the ball ran down the far side of their defense area and the attacker's
    goal, slewed towards it in a straight line, stood pushed back against the area's side 5 m
    from its slot for 6 s. A step the shapes push back, far from the new goal, is stuck: the
    goal goes to the target and the planner finds the way round."""
    slots: list = []
    _, log = run_team(robots=6, opponents=6, seed=1, seconds=10.0, scenario="random", slots=slots)
    run = longest = 0
    for (_, commands), slot in zip(log, slots, strict=True):
        far = any(c.role == "attacker" and (g := _planned(c)) is not None and abs(g - slot[rid]) > 1.5
                  for rid, c in commands.items())  # fmt: skip
        run = run + 1 if far else 0
        longest = max(longest, run)
    assert longest < 60, f"the attacker's goal stood over 1.5 m from its slot for {longest} frames"

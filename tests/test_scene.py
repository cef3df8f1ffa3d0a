"""The per-frame scene (team_planner.planning.scene): what each robot avoids, built once per frame."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from team_planner.agents.core import Agent, AgentConfig, answer_together
from team_planner.planning import robust
from team_planner.planning.obstacles import Obstacles
from team_planner.planning.scene import STOP_BALL_DISTANCE_M, Scene, SceneCache
from team_planner.team.local import run_team
from team_planner.world_model.frames import world_state
from team_planner.world_model.referee import Game
from team_planner.world_model.scenarios import make_sim

MARGIN_M, TRACKING_M = 0.05, 0.02


def _world(game_state="RUNNING", robots=4, opponents=3, seed=2):
    sim = make_sim("random", robots, opponents, seed)
    return world_state(sim, 1, "blue", 0.0, 0.3, Game(game_state))


def test_each_robot_avoids_opponents_and_the_others_not_itself():
    world = _world()
    scene = Scene(world, MARGIN_M, TRACKING_M)
    radius = world.field.robot_radius_m
    for me in world.robots:
        physical = scene.physical(me.id)
        assert len(physical) == len(world.opponents) + len(world.robots) - 1
        np.testing.assert_array_equal(physical.center[: len(world.opponents)],
                                      [complex(o.shape.cx_m, o.shape.cy_m) for o in world.opponents])  # fmt: skip
        others = [complex(r.x_m, r.y_m) for r in world.robots if r.id != me.id]
        np.testing.assert_array_equal(physical.center[len(world.opponents) :], others)
        np.testing.assert_array_equal(physical.a_m[len(world.opponents) :], radius)
        assert complex(me.x_m, me.y_m) not in physical.center.tolist()


def test_the_ball_is_an_obstacle_in_stop_only():
    for state, extra in (("RUNNING", 0), ("HALT", 0), ("STOP", 1)):
        world = _world(state)
        physical = Scene(world, MARGIN_M, TRACKING_M).physical(world.robots[0].id)
        assert len(physical) == len(world.opponents) + len(world.robots) - 1 + extra
    assert physical.a_m[-1] == STOP_BALL_DISTANCE_M and physical.center[-1] == complex(world.ball.x_m, world.ball.y_m)


def test_a_frame_without_obstacles_gives_an_empty_set():
    world = _world(robots=1, opponents=0)
    assert len(Scene(world, MARGIN_M, TRACKING_M).physical(world.robots[0].id)) == 0


def test_models_are_built_once_per_frame_and_match_the_robust_reference():
    """The scene's model is robust.with_obstacles of its region and physical set (compiled and
    numpy alike), kept for the frame; the keeper's region leaves our own defense area out."""
    world = _world()
    cache = SceneCache()
    scene = Scene(world, MARGIN_M, TRACKING_M, cache)
    me = world.robots[1].id
    model = scene.safety_model(me, keeper=False)
    assert scene.safety_model(me, keeper=False) is model
    reference = robust.with_obstacles(scene.region(False), scene.physical(me), {}, compiled=False)
    np.testing.assert_allclose(model.soft.a_m, reference.soft.a_m, atol=1e-12)
    np.testing.assert_allclose(model.hard.b_m, reference.hard.b_m, atol=1e-12)
    assert len(scene.region(False).defense) == 2 and len(scene.region(True).defense) == 1
    assert scene.region(True).defense[0][0] > 0  # the opponents' area stays
    later = Scene(replace(world, frame=2), MARGIN_M, TRACKING_M, cache)
    assert later.region(False) is scene.region(False)  # regions outlive the frame, in the cache
    assert later.safety_model(me, keeper=False) is not model


def test_the_assignment_is_computed_once_per_alive_set_and_previous():
    world = _world()
    scene = Scene(world, MARGIN_M, TRACKING_M)
    first = scene.assignment(None, None)
    assert scene.assignment(None, None) is first
    fewer = scene.assignment({0, 1}, None)
    assert fewer is not first and set(fewer.robot_ids) == {0, 1}
    assert scene.assignment(None, first) is not first  # hysteresis from another previous: its own answer


@pytest.mark.parametrize("state", ["RUNNING", "STOP"])
def test_agents_sharing_a_scene_answer_as_agents_with_their_own(state):
    """What --agents-per-process relies on: one scene per frame for K agents changes no command."""
    _, log = run_team(robots=5, opponents=4, seed=6, seconds=1.0, game_state=state)
    shared = {i: Agent(AgentConfig(i)) for i in range(5)}
    alone = {i: Agent(AgentConfig(i)) for i in range(5)}
    for world, _ in log:
        scene = shared[0].scene(world)
        for i in range(5):
            assert shared[i].on_world(world, scene=scene) == alone[i].on_world(world)


def test_a_scene_built_for_other_margins_is_not_used():
    world = _world()
    wide = Agent(AgentConfig(0, tracking_margin_m=0.1))
    scene = Scene(world, MARGIN_M, TRACKING_M)
    assert wide.scene(world, scene) is not scene and wide.scene(world, scene).tracking_margin_m == 0.1
    assert Agent(AgentConfig(0)).scene(world, scene) is scene


def test_plan_runs_the_robust_interval_in_the_robots_model():
    world = _world()
    scene = Scene(world, MARGIN_M, TRACKING_M)
    me = world.robots[0]
    state = robust.initial_state(np.array([complex(me.x_m, me.y_m)]), np.array([me.theta_rad]))
    params = robust.RobustParams()
    new, command = scene.plan(me.id, False, state, 0j, params, 1 / 60)
    model = scene.safety_model(me.id, False)
    ref, ref_command = robust.plan_interval(state, np.array([0j]), model, params, 1 / 60, teammates=False)
    np.testing.assert_array_equal(new.z, ref.z)
    assert command.steps == ref_command.steps == 2
    assert isinstance(model.soft, Obstacles)


@pytest.mark.parametrize("state", ["RUNNING", "STOP"])
def test_robots_planned_together_get_what_each_gets_alone(state):
    """plan_together (one kernel call, each robot's own row) against plan (one call each), over a
    whole kickoff: the same states and commands to 1e-9 m."""
    _, log = run_team(robots=6, opponents=5, seed=8, seconds=2.0, game_state=state)
    params = robust.RobustParams()
    ids = [1, 2, 3, 4, 5]  # robot 0 keeps the keeper's region
    alone = {i: None for i in ids}
    together = dict(alone)
    for world, commands in log:
        scene = Scene(world, MARGIN_M, TRACKING_M)
        robots = {r.id: r for r in world.robots}
        for i in ids:
            if alone[i] is None:
                z = np.array([complex(robots[i].x_m, robots[i].y_m)])
                alone[i] = together[i] = robust.initial_state(z, np.array([robots[i].theta_rad]), 0.0, 0.0)
        targets = [complex(commands[i].target_x_m, commands[i].target_y_m) for i in ids]
        until = float(alone[ids[0]].t_s[0]) + 1 / 60
        batch = scene.plan_together(ids, [together[i] for i in ids], targets, params, until)
        for i, target, (state_b, command_b) in zip(ids, targets, batch, strict=True):
            state_a, command_a = scene.plan(i, False, alone[i], target, params, until)
            assert np.abs(state_a.z - state_b.z).max() <= 1e-9
            assert np.abs(command_a.velocity_mps - command_b.velocity_mps).max() <= 1e-7
            np.testing.assert_array_equal(command_a.mode, command_b.mode)
            np.testing.assert_array_equal(command_a.goal_adjusted, command_b.goal_adjusted)
            assert command_a.steps == command_b.steps
            alone[i], together[i] = state_a, state_b


@pytest.mark.parametrize(("state", "mode"), [("RUNNING", "robust"), ("STOP", "robust"), ("RUNNING", "paper")])
def test_agents_answered_together_answer_as_each_alone(state, mode):
    """What an agent process with several robots runs (answer_together: the field players in one
    kernel call): every command as the agent's own on_world gives it, to float noise."""
    _, log = run_team(robots=6, opponents=4, seed=9, seconds=1.5, game_state=state)
    together = [Agent(AgentConfig(i, mode)) for i in range(6)]
    alone = [Agent(AgentConfig(i, mode)) for i in range(6)]
    delays = [0.004, 0.006, 0.005, 0.004, 0.007, 0.005]  # each robot its own, as the shell measures
    for world, _ in log:
        scene = together[0].scene(world)
        batch = answer_together(together, world, None, None, delays, scene)
        for agent, delay, b in zip(alone, delays, batch, strict=True):
            a = agent.on_world(world, delay_s=delay)
            assert (a.status, a.role, a.reason, a.frame, a.robot_id) == (
                b.status,
                b.role,
                b.reason,
                b.frame,
                b.robot_id,
            )
            for name in ("vx_mps", "vy_mps", "forward_speed_mps", "yaw_rate_radps", "target_x_m", "target_y_m"):
                assert abs(getattr(a, name) - getattr(b, name)) <= 1e-7, name


@pytest.mark.parametrize("state", ["RUNNING", "STOP"])
def test_reachable_points_are_the_same_from_the_shared_frame_and_from_each_robots_own_model(state):
    """Scene.reachable after share() (every obstacle but the robot's own circle) moves points as
    the robot's own safety model does: a process hosting several robots builds no model per robot."""
    world = _world(state, robots=6, opponents=6, seed=5)
    rng = np.random.default_rng(7)
    near = [complex(o.x_m, o.y_m) for o in world.opponents] + [complex(r.x_m, r.y_m) for r in world.robots]
    points = np.repeat(near, 8) + rng.normal(0.0, 0.15, 8 * len(near)) + 1j * rng.normal(0.0, 0.15, 8 * len(near))
    for robot in world.robots:
        shared = Scene(world, MARGIN_M, TRACKING_M)
        shared.share()
        own = Scene(world, MARGIN_M, TRACKING_M)
        got = shared.reachable(robot.id, False, points)
        (soft_c, soft_f), region, _ = own.safety_model(robot.id, False).compiled
        expected, moved = robust.jit.reachable_targets(points, soft_c, soft_f, *region)
        np.testing.assert_allclose(got, expected, atol=1e-12)
        assert moved.any() and np.array_equal(own.reachable(robot.id, False, points), expected)


def test_deep_in_our_area_the_keeper_does_not_step_out_of_an_opponents_way_outside_it():
    """A striker running at our goal behind its shot: a field player in its way gets its own
    moving view (a sweep or a dodge); the keeper deep in our area keeps its block, since the rules
    keep the striker out of the area; a striker already in the area still counts for it."""
    from team_planner.planning.protocol import Opponent, Robot, Shape

    world = _world()
    r = world.field.robot_radius_m

    def at(striker):
        shape = Shape(striker.real, striker.imag, r, r, 0.0)
        opponent = Opponent(0, striker.real, striker.imag, 3.14, -2.0, 0.0, shape)
        keeper = Robot(0, -5.5, 0.0, 0.0, 0.0, 0.0, 0.0)
        return Scene(replace(world, robots=(keeper,), opponents=(opponent,), keeper_id=0), MARGIN_M, TRACKING_M)

    target = complex(-5.5, 0.0)
    aim, model, _ = at(complex(-3.6, 0.0)).moving_view(0, True, target, 0j, target, 3.0)
    assert (aim, model) == (target, None), "the keeper's own view: nothing moving concerns it"
    aim, model, _ = at(complex(-3.6, 0.0)).moving_view(0, False, target, 0j, target, 3.0)
    assert aim != target or model is not None, "a field player there keeps out of the striker's way"
    aim, model, _ = at(complex(-4.6, 0.0)).moving_view(0, True, target, 0j, target, 3.0)
    assert aim != target or model is not None, "a striker inside our area concerns the keeper"

"""The team in one process, no Zenoh: the simulator and one :class:`Agent` per robot, frame by frame.

The same code the agent processes run, fed in lockstep (every agent answers every frame, at
once), so the outcome is deterministic: the reference the tests and ``bench agent`` use.
"""

from __future__ import annotations

from collections.abc import Callable

from team_planner.agents.core import Agent, AgentConfig
from team_planner.world_model.frames import DEFAULT_HORIZON_S, field_of, world_state
from team_planner.world_model.game import Match, officiate
from team_planner.world_model.referee import Game, ball_in_play
from team_planner.world_model.scenarios import make_sim

PHYSICS_HZ = 240  # the world model's finest integration step


def run_team(
    robots: int = 6,
    opponents: int = 6,
    seed: int = 0,
    rate_hz: float = 60.0,
    seconds: float = 6.0,
    scenario: str = "kickoff",
    game_state: str = "RUNNING",
    game_team: str | None = None,
    designated_m: complex | None = None,
    alive: set[int] | None = None,
    on_frame: Callable | None = None,
    latency_s: float = 0.0,
    delay_s: float = 0.0,
    mode: str = "robust",
    events: list | None = None,
    state_from_s: float = 0.0,
    goals: Callable | None = None,
    stop: Callable | None = None,
    sim=None,
    slots: list | None = None,
    matches: list | None = None,
    skills: bool = True,
):
    """Drive the simulator with one agent per robot; returns ``(sim, [(world, commands)] per frame)``.

    ``game_state`` (``game_team``, ``designated_m``) holds from ``state_from_s`` on, RUNNING before
    it; when it begins the ball stops where play left it (the referee's call, the ball placed).

    ``alive``: the ids whose agent runs (None: all); ``on_frame(k, world) -> world`` may alter a
    frame before the agents see it; ``latency_s``: the simulator's command latency; ``delay_s``:
    what the agents are told of it; ``events``: a list that gets the simulator's events;
    ``goals(k, world) -> {robot id: Goal}``: the goals that hold in frame ``k`` (a strategy's);
    ``stop() -> bool``: ends the run early once true (asked after each frame); ``sim``: a
    simulator of the caller's own instead of ``scenario``'s; ``slots``: a list that gets, per
    frame, ``{robot id: its slot's target}`` of the team assignment each agent computed;
    ``matches``: a list that gets, per frame, the built-in referee's :class:`team_planner.world_model.game.Match`
    (a game: goals, the ball out, restarts; ``game_state`` is where it starts); ``skills``: the
    built-in strategy plays the ball (False: the formation's slots alone).
    """
    sim = make_sim(scenario, robots, opponents, seed, command_latency_s=latency_s) if sim is None else sim
    ids = [int(i) for i in sim.robot_ids]
    agents = {i: Agent(AgentConfig(i, mode, skills=skills)) for i in ids if alive is None or i in alive}
    field, cache, log = field_of(sim), {}, []
    substeps = max(1, round(PHYSICS_HZ / rate_hz))
    start = round(state_from_s * rate_hz) if game_state != "RUNNING" else 0
    game = Game(game_state, game_team, designated_m) if start == 0 else Game()
    for k in range(int(seconds * rate_hz)):
        if k == start and start:
            sim.hold_ball()
            game = Game(game_state, game_team, designated_m)
        if matches is not None:
            match = officiate(matches[-1] if matches else Match(game), sim, field)
            matches.append(match)
            game = match.game
        else:
            game = ball_in_play(game, complex(sim.ball_position_m))
        world = world_state(sim, k + 1, "blue", 0.0, DEFAULT_HORIZON_S, game, field, cache)
        if on_frame is not None:
            world = on_frame(k, world)
        held = {} if goals is None else goals(k, world)
        commands = {i: a.on_world(world, alive, delay_s=delay_s, goal=held.get(i)) for i, a in agents.items()}
        for c in commands.values():
            sim.command(c.robot_id, c.forward_speed_mps, c.yaw_rate_radps, None, c.kick_mps, c.chip, c.dribbler)
        for _ in range(substeps):
            happened = sim.step(1.0 / rate_hz / substeps, game.state, game.team, game.designated_m)
            if events is not None:
                events.extend(happened)
        log.append((world, commands))
        if slots is not None:
            slots.append({i: s.target for i, a in agents.items() if (s := _slot_of(a)) is not None})
        if stop is not None and stop():
            break
    return sim, log


def _slot_of(agent: Agent):
    return None if agent.assignment is None else agent.assignment.slot_of(agent.config.robot_id)

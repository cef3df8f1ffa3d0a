"""``team-planner bench agent``: where one agent's time per world frame goes, in one process.

A seeded lockstep run of the team (``team_planner.team.local``) gives the frames; each robot's agent then
answers them again from their wire bytes, timed part by part: strict decoding, the team
assignment, the safety model (warm offset cache) and the whole ``on_world`` (assignment, model
and the planner steps of one frame interval). No Zenoh here: ``bench team`` adds transport and
six processes sharing two cores.

The "one period apart" rows replay the frames again one frame period apart, as a real agent
receives them: on this kind of VM a frame that follows a pause of a frame period costs several
times the CPU of the same frame back to back (caches gone cold, whatever ran meanwhile), and it
is that figure an agent process pays. The "team in one process" rows time what a process hosting
the whole team does per frame, CPU for all its robots together (``--agents-per-process``: one
decode and scene, the field players in one kernel call, :func:`team_planner.agents.core.answer_together`).
"""

from __future__ import annotations

import time

import numpy as np

from team_planner.agents.core import Agent, AgentConfig, answer_together
from team_planner.benchmarks.measure import print_rows
from team_planner.planning import robust
from team_planner.planning.protocol import decode_world, encode
from team_planner.planning.scene import assign_team
from team_planner.planning.stats import percentiles
from team_planner.team.local import run_team

PARTS = (
    "decode",
    "assignment",
    "scene (safety model)",
    "on_world (assign, scene, plan)",
    "encode",
    "frame (decode, on_world, encode)",
    "CPU of the frame",
    "on_world, planner none",
    "CPU of the frame, one period apart",
    "team in one process",
    "team in one process, period apart",
)


def run_bench(args) -> int:
    robust.warm_up()  # as an agent process does before it declares itself alive
    _, log = run_team(args.robots, args.opponents, args.seed, args.rate, args.seconds)
    payloads = [encode(world) for world, _ in log]
    samples = {part: [] for part in PARTS}
    for robot in range(args.robots):
        _replay(robot, payloads, samples)
    samples["CPU of the frame, one period apart"] = _spaced(payloads, 1.0 / args.rate)
    samples["team in one process"] = _hosted(payloads, args.robots, 0.0)
    samples["team in one process, period apart"] = _hosted(payloads, args.robots, 1.0 / args.rate)
    rows = [{"part": part, **percentiles(1e3 * np.asarray(v), ("p50", "p99", "max"), 3)} for part, v in samples.items()]
    lead = (f"{args.robots} agents x {len(payloads)} frames of a {args.robots}-against-{args.opponents} kickoff at "
            f"{args.rate:g} Hz (seed {args.seed}), ms per frame:",)  # fmt: skip
    print_rows(
        f"{'part':<34} {'p50':>7} {'p99':>7} {'max':>7}",
        rows,
        lambda r: f"{r['part']:<34} {r['p50']:>7.3f} {r['p99']:>7.3f} {r['max']:>7.3f}",
        args.json,
        lead,
    )
    return 0


def _replay(robot: int, payloads: list[bytes], samples: dict) -> None:
    """One robot's agent answers every frame again, each part timed (seconds)."""
    agent, idle = Agent(AgentConfig(robot)), Agent(AgentConfig(robot, "none"))
    for payload in payloads:
        cpu, start = time.thread_time(), time.perf_counter()
        world = _timed(samples["decode"], decode_world, payload)
        previous = agent.assignment
        command = _timed(samples["on_world (assign, scene, plan)"], agent.on_world, world)
        _timed(samples["encode"], encode, command)
        samples["frame (decode, on_world, encode)"].append(time.perf_counter() - start)
        samples["CPU of the frame"].append(time.thread_time() - cpu)
        _timed(samples["assignment"], assign_team, world, None, previous)
        _timed(samples["scene (safety model)"], agent.safety_model, world, command.role)
        _timed(samples["on_world, planner none"], idle.on_world, world)


def _spaced(payloads: list[bytes], period_s: float) -> list[float]:
    """Robot 0's frames (decode, on_world, encode), each a frame period after the last: CPU s."""
    agent, cpu = Agent(AgentConfig(0)), []
    for payload in payloads:
        time.sleep(period_s)
        start = time.thread_time()
        encode(agent.on_world(decode_world(payload)))
        cpu.append(time.thread_time() - start)
    return cpu


def _hosted(payloads: list[bytes], robots: int, period_s: float) -> list[float]:
    """Every robot's agent in one process, as ``--agents-per-process`` runs them: one decode and
    one scene per frame, the field players planned together. CPU s per frame, for all of them."""
    agents, cpu = [Agent(AgentConfig(i)) for i in range(robots)], []
    for payload in payloads:
        if period_s:
            time.sleep(period_s)
        start = time.thread_time()
        world = decode_world(payload)
        for command in answer_together(agents, world, None, None, [0.0] * robots, agents[0].scene(world)):
            encode(command)
        cpu.append(time.thread_time() - start)
    return cpu


def _timed(into: list, call, *args):
    start = time.perf_counter()
    result = call(*args)
    into.append(time.perf_counter() - start)
    return result

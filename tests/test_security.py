"""Security on: mutual TLS under a team CA and the router's ACL, with real sessions and processes (loopback).

Nobody without the team's credentials joins; a team credential publishes only its own keys; the
team still plays with security on (``sim --secure``).
"""

from __future__ import annotations

import itertools
import json
import os
import subprocess
import sys
import time

import pytest
import zenoh

from team_planner import transport
from team_planner.planning.protocol import Goal, Keys, RobotCommand, decode_world, encode
from team_planner.transport import security
from tests.zenoh_fixtures import collect

KEYS = Keys()


SEQ = itertools.count(1)


def command(robot_id: int, forward_mps: float) -> bytes:
    return encode(RobotCommand(robot_id, 0, forward_mps, 0.0, 0.0, forward_mps, 0.0, 0.001, "OK", "", "", 0, 0,
                               time.time(), 1, next(SEQ)))  # fmt: skip


@pytest.fixture(scope="module")
def team(tmp_path_factory):
    """A team of two robots' credentials, their configs on disk and its router on a free port."""
    out = str(tmp_path_factory.mktemp("keys"))
    endpoint = "tls/" + transport.free_loopback_endpoint().partition("/")[2]
    credentials = security.new_team(KEYS, [[0], [1]], days=1)
    security.write_team(out, credentials, KEYS, [endpoint], [endpoint])
    router = transport.open_session(transport.make_config(file=f"{out}/router.json5"))
    yield out, endpoint
    router.close()


def member(out: str, name: str) -> zenoh.Session:
    return transport.open_session(transport.make_config(file=f"{out}/{name}.json5"), small=False)


def test_each_credential_is_granted_only_its_own_keys():
    acl = security.access_control(KEYS, security.grants(KEYS, [[0], [1, 2]]))
    rules = {r["id"]: r for r in acl["rules"]}
    puts = {
        p["subjects"][0]: rules[f"put:{p['id']}"]["key_exprs"] for p in acl["policies"] if f"put:{p['id']}" in rules
    }
    assert acl["default_permission"] == "deny"
    assert puts["world-model"] == [KEYS.world, KEYS.events]
    assert puts["agent-0"] == [KEYS.command(0), KEYS.assignment, KEYS.events]
    assert puts["agent-1-2"] == [KEYS.command(1), KEYS.command(2), KEYS.assignment, KEYS.events]
    assert puts["strategy"] == [KEYS.goals], "goals, and nothing else"
    assert all(KEYS.goals not in keys for name, keys in puts.items() if name != "strategy")
    assert "watcher" not in puts, "read-only"
    assert all(KEYS.world not in keys for name, keys in puts.items() if name != "world-model")
    assert rules["receive"]["flows"] == ["egress"] and rules["subscribe"]["flows"] == ["ingress"]


def test_sessions_without_the_teams_credentials_cannot_join(team, tmp_path):
    _, endpoint = team
    foreign = security.new_team(KEYS, [[1]], days=1)  # another team's CA, with its own "agent-1"
    security.write_team(str(tmp_path), foreign, KEYS, [endpoint], [endpoint])
    attempts = {
        "no certificate": transport.make_config("client", connect=[endpoint], listen=[]),
        "plain tcp": transport.make_config("client", connect=["tcp/" + endpoint.partition("/")[2]], listen=[]),
        "another team's agent-1": transport.make_config(file=str(tmp_path / "agent-1.json5")),
    }
    for why, config in attempts.items():
        with pytest.raises(transport.NetworkError, match="Unable to connect"):
            transport.open_session(config).close()
        print(f"refused: {why}")


def test_a_team_credential_publishes_only_its_own_keys(team):
    out, _ = team
    with member(out, "world-model") as world, member(out, "agent-1") as agent_1, member(out, "agent-0") as agent_0:
        commands = world.declare_subscriber(KEYS.commands, zenoh.handlers.FifoChannel(64))
        frames = agent_0.declare_subscriber(KEYS.world, zenoh.handlers.FifoChannel(64))
        time.sleep(0.5)  # the subscriptions reach the router
        agent_1.put(KEYS.command(0), command(0, 2.0))  # robot 0's command from robot 1's agent
        agent_1.put(KEYS.world, b"forged world")
        own = command(1, 0.5)
        agent_1.put(KEYS.command(1), own)  # its own: allowed, and after the forged ones
        world.put(KEYS.world, b"the world")
        got = [(str(s.key_expr), s.payload.to_bytes()) for s in collect(commands, 2, 3)]
        seen = [s.payload.to_bytes() for s in collect(frames, 2, 3)]
    assert got == [(KEYS.command(1), own)]
    assert seen == [b"the world"]


def test_only_the_strategy_credential_puts_goals(team):
    out, _ = team
    goal = encode(Goal(0, 1.0, 1.0, None, None, 0.5, None, False, False, False, False, time.time(), 1, 1))
    with member(out, "agent-0") as agent_0, member(out, "strategy") as strategy, member(out, "agent-1") as agent_1:
        goals = agent_0.declare_subscriber(KEYS.goals, zenoh.handlers.FifoChannel(64))
        time.sleep(0.5)  # the subscription reaches the router
        agent_1.put(KEYS.goal(0), b"a goal from robot 1's agent")
        strategy.put(KEYS.command(0), command(0, 2.0))  # the strategy may not command a robot itself
        strategy.put(KEYS.goal(0), goal)
        got = [(str(s.key_expr), s.payload.to_bytes()) for s in collect(goals, 2, 3)]
    assert got == [(KEYS.goal(0), goal)]


def test_a_forged_command_for_a_robot_moves_nothing_its_own_agents_does(team):
    out, _ = team
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    world_model = subprocess.Popen(
        [sys.executable, "-P", "-m", "team_planner", "world-model", "--robots", "1", "--opponents", "0",
         "--duration", "6", "--json", "--zenoh-config", f"{out}/world-model.json5"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    try:
        with member(out, "agent-1") as forger, member(out, "agent-0") as own, member(out, "watcher") as watcher:
            frames = watcher.declare_subscriber(KEYS.world, zenoh.handlers.RingChannel(1))
            assert collect(frames, 1, 30), "the world model publishes under security"
            x0 = robot_x(frames)
            for _ in range(60):  # 1 s of 2 m/s for robot 0, from robot 1's credential
                forger.put(KEYS.command(0), command(0, 2.0))
                time.sleep(1 / 60)
            x_forged = robot_x(frames)
            for _ in range(60):  # then the same from robot 0's own
                own.put(KEYS.command(0), command(0, 1.0))
                time.sleep(1 / 60)
            x_own = robot_x(frames)
        out_text, err = world_model.communicate(timeout=30)
    finally:
        world_model.kill()
    print(f"robot 0 moved {abs(x_forged - x0):.3f} m on forged commands, {abs(x_own - x_forged):.3f} m on its own")
    assert world_model.returncode == 0, err
    assert abs(x_forged - x0) < 1e-6, "a forged command changes nothing"
    assert abs(x_own - x_forged) > 0.2
    assert json.loads(out_text.splitlines()[-1])["rejected"] == 0, "denied at the router, never delivered"


def robot_x(frames) -> float:
    newest = collect(frames, 1, 5)
    assert newest, "frames keep coming"
    return decode_world(newest[-1].payload.to_bytes()).robots[0].x_m


def test_sim_secure_prints_its_router_first_and_refuses_strangers():
    sim = subprocess.Popen([sys.executable, "-P", "-m", "team_planner", "sim", "--secure", "--robots", "3",
                            "--opponents", "3", "--duration", "4", "--json", "--quiet", "--scenario", "kickoff"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        first = sim.stdout.readline().strip()
        assert first.startswith("router: tls/127.0.0.1:"), first
        endpoint = first.removeprefix("router: ")
        with pytest.raises(transport.NetworkError):
            transport.open_session(transport.make_config("client", connect=[endpoint], listen=[])).close()
        out, err = sim.communicate(timeout=240)
    finally:
        sim.kill()
    summary = json.loads(out.splitlines()[-1])
    print(f"sim --secure: {summary['frames']} frames, latency p50 {summary['latency_ms']['p50']} ms")
    assert sim.returncode == 0, err
    assert summary["ok"] and summary["frames"] > 100 and summary["commands_per_frame"] > 2.5

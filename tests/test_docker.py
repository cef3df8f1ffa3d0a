"""docker/: the compose file's services checked with the CLI's own parser and the configs ``keys`` writes.

No Docker engine runs here, so the images are not built: these tests check what can be checked
without one: every service's command parses, names a config ``keys`` really writes, and the
router, volumes and images fit together.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import pathlib

import pytest
import yaml

from team_planner import transport
from team_planner.cli import build_parser

DOCKER = pathlib.Path(__file__).resolve().parent.parent / "docker"
COMPOSE = yaml.safe_load((DOCKER / "compose.yaml").read_text())
SERVICES = COMPOSE["services"]
OURS = {name: s for name, s in SERVICES.items() if s.get("image") == "team-planner:latest"}


def parsed(service: dict):
    return build_parser().parse_args(service["command"])


def mounts(service: dict) -> dict[str, str]:
    """Mount point -> volume name of a service."""
    return {v.split(":")[1]: v.split(":")[0] for v in service.get("volumes", [])}


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """The files the compose file's own ``keys`` command writes, run here into a temporary /keys."""
    out = tmp_path_factory.mktemp("keys")
    argv = [str(out) if a == "/keys" else a for a in SERVICES["keys"]["command"]]
    args = build_parser().parse_args(argv)
    assert args.run(args) == 0
    return out


def test_every_service_of_ours_parses_with_the_clis_own_parser_and_builds_from_the_dockerfile():
    assert set(OURS) == set(SERVICES) - {"router"}
    for name, service in OURS.items():
        args = parsed(service)
        assert args.command in ("keys", "world-model", "agent", "record"), name
        assert service["build"]["dockerfile"] == "docker/Dockerfile" and service["build"]["context"] == ".."
    dockerfile = (DOCKER / "Dockerfile").read_text()
    assert 'ENTRYPOINT ["team-planner"]' in dockerfile and "pip install ." in dockerfile
    assert "COPY team_planner ./team_planner" in dockerfile, "the image lacks team_planner/"
    copied = [line.split()[1] for line in dockerfile.splitlines() if line.startswith("COPY ")]
    assert copied == ["pyproject.toml", "team_planner"], "one import root: every layer is in team_planner/"


def test_one_agent_per_robot_each_with_its_own_credential_and_the_world_model_waits_for_them(written):
    robots = parsed(SERVICES["keys"]).robots
    agents = {name: parsed(s) for name, s in OURS.items() if parsed(s).command == "agent"}
    assert sorted(r for a in agents.values() for r in a.robot) == list(range(robots))
    for name, args in agents.items():
        assert args.zenoh_config == f"/keys/agent-{args.robot[0]}.json5", name
    world = parsed(SERVICES["world-model"])
    assert world.wait_agents == robots and world.robots == robots and world.wait_recorder
    for name, service in OURS.items():
        args = parsed(service)
        if args.command != "keys":
            assert mounts(service)["/keys"] == "keys" and "/keys:ro" in " ".join(service["volumes"]), name
            assert (written / os.path.basename(args.zenoh_config)).is_file(), f"{name}: keys writes no such config"
            assert args.mode is None and args.connect is None, f"{name}: the config file says where the router is"
            assert service["depends_on"]["keys"]["condition"] == "service_completed_successfully"


def test_the_configs_reach_the_router_service_over_tls_and_zenoh_accepts_them(written):
    keys = parsed(SERVICES["keys"])
    router = SERVICES["router"]
    assert router["image"] == "eclipse/zenoh:" + importlib.metadata.version("eclipse-zenoh"), "the binding's version"
    assert router["command"] == ["-c", "/keys/router.json5"] and mounts(router)["/keys"] == "keys"
    host, port = keys.endpoint.removeprefix("tls/").rsplit(":", 1)
    assert host == "router" and host in keys.host, "members reach the router by its service name, a SAN"
    assert router["ports"] == [f"{port}:{port}"]
    route = json.loads((written / "router.json5").read_text())
    assert route["listen"]["endpoints"] == [keys.listen] and route["access_control"]["default_permission"] == "deny"
    for name in ("world-model", "recorder", "agent-0"):
        member = json.loads((written / f"{name}.json5").read_text())
        assert member["mode"] == "client" and member["connect"]["endpoints"] == [keys.endpoint]
        transport.make_config(file=str(written / f"{name}.json5"))  # Zenoh itself parses it
    transport.make_config(file=str(written / "router.json5"))


def test_the_recorder_writes_onto_the_recordings_volume():
    recorder = SERVICES["recorder"]
    args = parsed(recorder)
    assert args.out.startswith("/recordings/") and mounts(recorder)["/recordings"] == "recordings"
    assert set(COMPOSE["volumes"]) == {"keys", "recordings"}


def test_keys_keeps_an_existing_team():
    args = parsed(SERVICES["keys"])
    assert args.keep, "a second `up` must not replace the team's CA under running robots"

"""The ``team-planner`` command: thin process shells around the pure ``team_planner.planning`` core.

This subpackage is the top floor: the command table, each command's options and its thin main (the
first line above is ``team-planner --help``'s description). It imports every layer below it and
none imports it. The processes' own shells live in their subpackages (``world_model``, ``agents``,
``recorder``, ``team``, ``benchmarks``; Zenoh in ``transport``): the command registers them. The
core (``planning``) reads no files, prints nothing and looks at no clock.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.metadata
import sys

from team_planner.cli.checks import Parser
from team_planner.transport import NetworkError

# each command -> the module that registers it, in --help's order; a command imports its own module
# only: every team-planner process paid 1.9 s of CPU for every command's imports (scipy through the
# benchmarks among them), a world model 0.9 of its own, and sim starts one process per robot
COMMANDS = {
    "plan": "team_planner.cli.plan",
    "plot": "team_planner.cli.plot",
    "bench": "team_planner.cli.bench",
    "echo": "team_planner.cli.echo",
    "router": "team_planner.cli.echo",
    "sim": "team_planner.cli.sim",
    "goal": "team_planner.cli.goal",
    "record": "team_planner.cli.record",
    "review": "team_planner.cli.record",
    "keys": "team_planner.cli.deploy",
    "warm-up": "team_planner.cli.warm",
    "world-model": "team_planner.world_model.process",  # the processes' shells live in their own packages
    "agent": "team_planner.agents.process",
    "bridge": "team_planner.world_model.bridge",
}


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The whole command line, or with ``only`` (a command's name) just that command's."""
    parser = Parser(prog="team-planner", description=__doc__.splitlines()[0])
    version = f"team-planner {importlib.metadata.version('team-planner')}"
    parser.add_argument("--version", action="version", version=version)
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    modules = dict.fromkeys(COMMANDS.values()) if only is None else [COMMANDS[only]]
    for module in modules:
        importlib.import_module(module).add_parser(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    named = next((a for a in argv if not a.startswith("-")), None)  # the command (no option before it takes a value)
    args = build_parser(named if named in COMMANDS else None).parse_args(argv)
    try:
        return args.run(args)
    except NetworkError as err:  # a bad endpoint or config file: one line, like a bad option
        print(f"team-planner {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # `team-planner plan ... | head` is fine
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())

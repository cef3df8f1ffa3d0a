"""The ``team-planner`` command: thin process shells around the pure ``team_planner`` core.

This subpackage is the command table, each command's options and its thin main (the first line
above is ``team-planner --help``'s description). The processes' own shells live in their packages
(``world_model``, ``agents``, ``recorder``, ``team``, ``benchmarks``; Zenoh in ``transport``): the
command registers them. Of ``team_planner``, only this subpackage reads files, prints or looks at
a clock; the core does none of it.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import sys

from team_planner.cli import bench, deploy, echo, goal, plan, plot, record, sim, warm
from team_planner.cli.checks import Parser
from transport import NetworkError


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="team-planner", description=__doc__.splitlines()[0])
    version = f"team-planner {importlib.metadata.version('team-planner')}"
    parser.add_argument("--version", action="version", version=version)
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    plan.add_parser(commands)
    plot.add_parser(commands)
    bench.add_parser(commands)
    echo.add_parser(commands)
    sim.add_parser(commands)
    goal.add_parser(commands)
    record.add_parser(commands)
    deploy.add_parser(commands)
    warm.add_parser(commands)
    from agents import process as agent  # the processes' shells live in their own packages
    from world_model import bridge
    from world_model import process as world_model

    world_model.add_parser(commands)
    agent.add_parser(commands)
    bridge.add_parser(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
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

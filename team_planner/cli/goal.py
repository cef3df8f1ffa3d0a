"""``team-planner goal --robot ID --to X,Y``: tell one robot where to go, from a shell.

The goal is sent again every ``client.RESEND_S`` (an agent drops a goal ``valid_s`` after it
came) until ``--timeout``; with ``--wait`` the command exits 0 as soon as the robot stands within
:data:`REACHED_M` of the point (and :data:`FACING_RAD` of ``--heading``), printing how long it
took, or 1 if the time runs out first. A thin shell around :class:`team_planner.client.Team`.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from team_planner import client, transport
from team_planner.planning.protocol import MAX_GOAL_SPEED_MPS, MAX_ID, MAX_KICK_MPS, ProtocolError
from team_planner.transport.options import number

REACHED_M = 0.07  # --wait: a robot this close to the point has reached it
FACING_RAD = 0.1  # and, with --heading, this close to the heading


def _point(text: str) -> complex:
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be X,Y in metres, got {text!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return complex(x, y)


def add_parser(commands) -> None:
    p = commands.add_parser("goal", help="send one robot to a point (a team's own strategy's goal, from a shell)")
    p.add_argument("--robot", type=number(0, MAX_ID, integer=True), required=True, metavar="ID")
    p.add_argument("--to", type=_point, required=True, metavar="X,Y", help="the point, world frame, m")
    p.add_argument("--heading", type=number(-math.pi, math.pi), metavar="RAD", help="arrive facing this way")
    p.add_argument("--max-speed", type=number(0.0, MAX_GOAL_SPEED_MPS, above=True), metavar="MPS")
    p.add_argument("--kick", type=number(0.0, MAX_KICK_MPS, above=True), metavar="MPS",
                   help=f"arm a kick at the goal (capped at {client.KICK_CAP_MPS} m/s)")  # fmt: skip
    p.add_argument("--chip", action="store_true", help="the kick is a chip")
    p.add_argument("--dribbler", action="store_true")
    p.add_argument("--avoid-ball", action="store_true", help="keep 0.5 m off the ball")
    p.add_argument("--keeper-in-area", action="store_true", help="the keeper may enter our defense area for it")
    p.add_argument("--keep-off-their-area", action="store_true",
                   help="0.2 m from their defense area in every game state (not only STOP and free kicks)")  # fmt: skip
    p.add_argument("--wait", action="store_true", help=f"exit 0 once the robot is within {REACHED_M} m "
                   f"(and {FACING_RAD} rad of --heading), 1 on --timeout")  # fmt: skip
    p.add_argument("--timeout", type=number(0.0, above=True), default=30.0, metavar="S",
                   help="hold the goal this long at most, s (default 30)")  # fmt: skip
    g = p.add_argument_group("network (Zenoh)")
    g.add_argument("--connect", action="append", metavar="ENDPOINT",
                   help=f"the team's router or sim (default {transport.DEFAULT_ENDPOINT})")  # fmt: skip
    g.add_argument("--zenoh-config", metavar="FILE.json5", help="a config file (`team-planner keys`' strategy.json5)")
    g.add_argument("--prefix", default="rc", help="key expression prefix (default rc)")
    g.add_argument("--team", choices=("blue", "yellow"), default="blue")
    p.set_defaults(run=run)


def run(args) -> int:
    point = args.to
    options = {"heading_rad": args.heading, "max_speed_mps": args.max_speed, "kick_mps": args.kick,
               "chip": args.chip, "dribbler": args.dribbler, "avoid_ball": args.avoid_ball,
               "keeper_in_area": args.keeper_in_area, "keep_off_their_area": args.keep_off_their_area}  # fmt: skip
    start = time.monotonic()
    with client.Team(args.team, args.prefix, args.connect, args.zenoh_config) as team:
        try:
            reached = team.hold(args.robot, point.real, point.imag, args.timeout,
                                until=_reached(args.robot, point, args.heading) if args.wait else None,
                                **options)  # fmt: skip
        except ProtocolError as exc:
            print(f"team-planner goal: error: {exc}", file=sys.stderr)
            return 2
        where = client.distance_to(team.world, args.robot, point.real, point.imag)
        last = team.commands.get(args.robot)
    took = time.monotonic() - start
    if last is not None and last.reason.startswith("goal moved"):  # the point broke a rule: say where it went
        print(f"robot {args.robot}'s agent moved the goal to ({last.target_x_m:.2f}, {last.target_y_m:.2f}): "
              f"{last.reason}", file=sys.stderr)  # fmt: skip
    if args.wait and reached:
        print(f"robot {args.robot} reached ({point.real:g}, {point.imag:g}) in {took:.2f} s ({where:.3f} m off)")
        return 0
    if args.wait:
        print(f"robot {args.robot} did not reach ({point.real:g}, {point.imag:g}) in {args.timeout:g} s "
              f"({where:.3f} m off)", file=sys.stderr)  # fmt: skip
        return 1
    print(f"held the goal of robot {args.robot} for {took:.1f} s ({where:.3f} m off at the end)")
    return 0


def _reached(robot: int, point: complex, heading: float | None):
    def until(team) -> bool:
        world = team.world
        near = client.distance_to(world, robot, point.real, point.imag) <= REACHED_M
        return near and (heading is None or client.heading_error(world, robot, heading) <= FACING_RAD)

    return until

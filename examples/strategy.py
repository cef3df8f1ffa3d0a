"""An example strategy: robot 1 walks a square, arriving at each corner facing the next one.

Run the team first (``team-planner router`` and ``team-planner sim --connect tcp/127.0.0.1:7447``,
or any team whose router you can reach), then ``python examples/strategy.py``. Everything it needs
is :class:`team_planner.client.Team`: the world, the commands, and goals on the robots' keys.
The agents do the rest: paths round everything, every game state's rules, arriving at a heading.

    python examples/strategy.py [--connect ENDPOINT] [--robot 1] [--side 1.5] [--laps 1]

Exits 0 once every corner was reached (within 0.07 m and 0.1 rad), 1 if one was not in 15 s.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from team_planner import client

REACHED_M, FACING_RAD, CORNER_TIMEOUT_S = 0.07, 0.1, 15.0


def corners(side_m: float) -> list[tuple[float, float, float]]:
    """The square's corners round the centre spot, ``(x, y, heading to the next corner)``."""
    half = side_m / 2
    points = [(-half, -half), (half, -half), (half, half), (-half, half)]
    following = points[1:] + points[:1]
    return [(x, y, math.atan2(ny - y, nx - x)) for (x, y), (nx, ny) in zip(points, following, strict=True)]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--connect", action="append", help="the team's router (default tcp/127.0.0.1:7447)")
    p.add_argument("--robot", type=int, default=1)
    p.add_argument("--side", type=float, default=1.5, help="the square's side, m")
    p.add_argument("--laps", type=int, default=1)
    args = p.parse_args(argv)
    with client.Team(connect=args.connect) as team:
        if team.wait_world(10.0) is None:
            print("no world frame in 10 s: is the team running?", file=sys.stderr)
            return 1
        for lap in range(args.laps):
            for x, y, heading in corners(args.side):
                start = time.monotonic()

                def there(t, x=x, y=y, heading=heading) -> bool:
                    near = client.distance_to(t.world, args.robot, x, y) <= REACHED_M
                    return near and client.heading_error(t.world, args.robot, heading) <= FACING_RAD

                if not team.hold(args.robot, x, y, CORNER_TIMEOUT_S, until=there, heading_rad=heading):
                    print(f"lap {lap + 1}: corner ({x:g}, {y:g}) not reached in {CORNER_TIMEOUT_S:g} s",
                          file=sys.stderr)  # fmt: skip
                    return 1
                reason = team.commands.get(args.robot)
                print(f"lap {lap + 1}: corner ({x:+.2f}, {y:+.2f}) facing {heading:+.2f} rad in "
                      f"{time.monotonic() - start:.2f} s ({reason.reason if reason else '?'})", flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())

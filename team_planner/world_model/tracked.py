"""A tracker's packets (``TrackerWrapperPacket``, e.g. an autoref's) to the estimate the world model
publishes: the same :class:`team_planner.world_model.tracker.Tracked` our own tracker gives, so raw vision and a
tracker feed drive the agents alike. Metres already; the field is turned by half a turn when our
goal is on the positive half, as for raw vision."""

from __future__ import annotations

import math

from team_planner.world_model import ssl
from team_planner.world_model.tracker import Tracked, TrackedBall, TrackedRobot

MAX_COORDINATE_M = 20.0
_TEAMS = {ssl.TrackerWrapperPacket.DESCRIPTOR.file.enum_types_by_name["Team"].values_by_name[n].number: n.lower()
          for n in ("BLUE", "YELLOW")}  # fmt: skip


class TrackerError(ValueError):
    """A datagram that is no usable tracker packet, with why."""


def decode_tracked(payload: bytes, mirror: bool = False) -> tuple[Tracked, int, list[str]]:
    """The tracked frame in ``payload``: ``(estimate, frame number, problems)`` (objects dropped and why)."""
    wrapper = ssl.parse(ssl.TrackerWrapperPacket, payload, TrackerError, "a TrackerWrapperPacket")
    if not wrapper.HasField("tracked_frame"):
        raise TrackerError("TrackerWrapperPacket without a tracked frame")
    frame, turn, problems = wrapper.tracked_frame, -1.0 if mirror else 1.0, []
    if not math.isfinite(frame.timestamp):
        raise TrackerError(f"tracked frame {frame.frame_number}: timestamp {frame.timestamp} is not finite")
    teams: dict[str, list[TrackedRobot]] = {"blue": [], "yellow": []}
    for r in frame.robots:
        team = _TEAMS.get(r.robot_id.team)
        values = (r.pos.x, r.pos.y, r.orientation, r.vel.x, r.vel.y, r.vel_angular)
        if team is None or not r.robot_id.HasField("id"):
            problems.append(f"tracked robot without a team or id: {r.robot_id}")
        elif not all(math.isfinite(v) for v in values) or max(abs(r.pos.x), abs(r.pos.y)) > MAX_COORDINATE_M:
            problems.append(f"{team} robot {r.robot_id.id} dropped: absurd values {values}")
        else:
            theta = math.remainder(r.orientation + (math.pi if mirror else 0.0), 2 * math.pi)
            teams[team].append(TrackedRobot(int(r.robot_id.id), turn * complex(r.pos.x, r.pos.y),
                                            turn * complex(r.vel.x, r.vel.y), theta, float(r.vel_angular)))  # fmt: skip
    ball = None
    for b in frame.balls[:1]:  # the first is the primary one
        values = (b.pos.x, b.pos.y, b.vel.x, b.vel.y)
        if all(math.isfinite(v) for v in values) and max(abs(b.pos.x), abs(b.pos.y)) <= MAX_COORDINATE_M:
            ball = TrackedBall(turn * complex(b.pos.x, b.pos.y), turn * complex(b.vel.x, b.vel.y))
        else:
            problems.append(f"ball dropped: absurd values {values}")
    robots = {team: tuple(sorted(found, key=lambda r: r.id)) for team, found in teams.items()}
    return Tracked(float(frame.timestamp), robots["blue"], robots["yellow"], ball), int(frame.frame_number), problems

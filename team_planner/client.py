"""A team's own strategy, talking to our planner agents: ``with Team() as team: team.send_goal(3, 1.0, -2.0)``.

:class:`Team` is one Zenoh session (loopback and no multicast scouting by default, as every
process of the team) that holds the newest world frame and every robot's newest command, and
puts :class:`~team_planner.planning.protocol.Goal` messages on the robots' goal keys, stamped with this
strategy's ``source_id`` and its ``seq`` per robot. No Zenoh knowledge needed; the wire is in
``docs/protocol.md`` for a client in another language. A shell like ``team_planner.cli``: the
planning core stays free of I/O.

An agent follows a goal for ``valid_s`` after it came, then the formation again: a strategy that
means a goal to hold sends it again, every :data:`RESEND_S` or so (:meth:`Team.hold`).
"""

from __future__ import annotations

import math
import secrets
import time
from dataclasses import dataclass, field

from team_planner import transport
from team_planner.planning.planner import wrap_angle
from team_planner.planning.protocol import (
    KICK_CAP_MPS,
    MAX_KICK_MPS,
    Goal,
    Keys,
    ProtocolError,
    RobotCommand,
    WorldState,
    decode_command,
    decode_goal,
    decode_world,
    encode,
)

RESEND_S = 0.1  # how often :meth:`Team.hold` sends a goal again
DEFAULT_VALID_S = 0.5  # a goal holds this long after it came: a few resends may be lost


@dataclass
class Team:
    """One team's world, commands and goals over Zenoh (a context manager).

    ``team``/``prefix``: the team's keys (``rc/blue/...``); ``connect``: endpoints to reach the
    team's router or ``sim`` (default ``transport.DEFAULT_ENDPOINT``); ``zenoh_config``: a config
    file (``team-planner keys`` writes a ``strategy.json5``, the one credential the router lets
    put goals).
    """

    team: str = "blue"
    prefix: str = "rc"
    connect: list[str] | None = None
    zenoh_config: str | None = None
    source_id: int = field(default_factory=lambda: secrets.randbits(63))
    rejected: int = 0  # malformed world frames and commands seen (dropped)

    def __enter__(self) -> Team:
        self.keys = Keys(self.prefix, self.team)
        mode = None if self.zenoh_config else "client"  # a team's config file says its own
        config = transport.make_config(mode, connect=self.connect or [transport.DEFAULT_ENDPOINT],
                                       file=self.zenoh_config)  # fmt: skip
        self._session = transport.open_session(config)
        self._world_inbox = transport.Latest(self._session, self.keys.world, decode_world, self._reject)
        self._commands_inbox = transport.Queued(self._session, self.keys.commands, ring=True)
        self._goal_pubs: dict[int, object] = {}
        self._seq: dict[int, int] = {}
        self._world: WorldState | None = None
        self._commands: dict[int, RobotCommand] = {}
        return self

    def __exit__(self, *exc) -> None:
        self._world_inbox.close()
        self._session.close()

    def _reject(self, _error: Exception) -> None:
        self.rejected += 1

    @property
    def world(self) -> WorldState | None:
        """The newest world frame (None before the first)."""
        newest = self._world_inbox.take()
        if newest is not None:
            self._world = newest
        return self._world

    def wait_world(self, timeout_s: float = 2.0) -> WorldState | None:
        """The next world frame, waiting up to ``timeout_s``; None if none came."""
        newest = self._world_inbox.wait(timeout_s)
        if newest is not None:
            self._world = newest
        return newest

    @property
    def commands(self) -> dict[int, RobotCommand]:
        """Every robot's newest command, by robot id."""
        while (sample := self._commands_inbox.take()) is not None:
            try:
                command = decode_command(sample[1])
            except ProtocolError:
                self.rejected += 1
                continue
            self._commands[command.robot_id] = command
        return dict(self._commands)

    def send_goal(
        self,
        robot_id: int,
        x_m: float,
        y_m: float,
        heading_rad: float | None = None,
        max_speed_mps: float | None = None,
        valid_s: float = DEFAULT_VALID_S,
        kick_mps: float | None = None,
        chip: bool = False,
        dribbler: bool = False,
        avoid_ball: bool = False,
        keeper_in_area: bool = False,
        keep_off_their_area: bool = False,
    ) -> Goal:
        """Put a :class:`Goal` for ``robot_id`` (world frame, SI units; see the protocol) and
        return it. A kick faster than :data:`KICK_CAP_MPS` is capped; a bad value (NaN, a speed
        out of range) raises :class:`ProtocolError` and sends nothing."""
        if kick_mps is not None and math.isfinite(kick_mps) and kick_mps > 0:
            kick_mps = min(kick_mps, KICK_CAP_MPS)
        key = self.keys.goal(robot_id)  # checks the id
        seq = self._seq.get(robot_id, 0) + 1
        goal = Goal(robot_id, x_m, y_m, heading_rad, max_speed_mps, valid_s, kick_mps, chip, dribbler, avoid_ball,
                    keeper_in_area, time.time(), self.source_id, seq, keep_off_their_area)  # fmt: skip
        payload = encode(goal)
        decode_goal(payload)  # the receivers' own check (the ranges encode leaves to them), before it goes
        publisher = self._goal_pubs.get(robot_id)
        if publisher is None:
            publisher = self._goal_pubs[robot_id] = transport.publisher(self._session, key)
        publisher.put(payload)
        self._seq[robot_id] = seq
        return goal

    def hold(self, robot_id: int, x_m: float, y_m: float, seconds: float, until=None, **goal) -> bool:
        """Send the goal every :data:`RESEND_S` for ``seconds``, or until ``until(team)`` is true
        (then returns True; False when the time ran out). ``goal``: :meth:`send_goal`'s options."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.send_goal(robot_id, x_m, y_m, **goal)
            if until is not None and until(self):
                return True
            time.sleep(RESEND_S)
        return until is None


def distance_to(world: WorldState | None, robot_id: int, x_m: float, y_m: float) -> float:
    """How far robot ``robot_id`` stands from ``(x_m, y_m)`` in ``world``, m (inf if unseen)."""
    robot = _robot(world, robot_id)
    return math.inf if robot is None else math.hypot(robot.x_m - x_m, robot.y_m - y_m)


def heading_error(world: WorldState | None, robot_id: int, heading_rad: float) -> float:
    """How far robot ``robot_id``'s heading is from ``heading_rad`` in ``world``, rad (inf if unseen)."""
    robot = _robot(world, robot_id)
    return math.inf if robot is None else abs(float(wrap_angle(robot.theta_rad - heading_rad)))


def _robot(world: WorldState | None, robot_id: int):
    return None if world is None else next((r for r in world.robots if r.id == robot_id), None)


__all__ = ["KICK_CAP_MPS", "MAX_KICK_MPS", "Team", "distance_to", "heading_error"]

"""The game controller's referee messages to what the team plays by: game state, keeper, side.

:func:`decode_referee` reads one ``Referee`` datagram (:mod:`world_model.ssl`) for our colour:

- the command as one of the wire's game states (``protocol.GAME_STATES``): HALT is HALT; STOP,
  ball placement, timeouts, goals and the preparation of kickoffs and penalties are STOP (robots
  keep the STOP distance from the ball: the wire has no finer state yet); NORMAL_START,
  FORCE_START and free kicks are RUNNING. The command itself is kept (``command``), so a later
  wire version can carry the set piece and whose it is;
- the keeper id from our TeamInfo;
- our side: ``blue_team_on_positive_half`` read for our colour, so the vision source turns the
  field when our goal is on the positive half (absent: unchanged);
- the ball placement's designated position, m, in the planner's frame (turned like the field).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from world_model import ssl

MM_M = 1e-3

RUNNING_COMMANDS = {"NORMAL_START", "FORCE_START", "DIRECT_FREE_YELLOW", "DIRECT_FREE_BLUE", "INDIRECT_FREE_YELLOW",
                    "INDIRECT_FREE_BLUE"}  # fmt: skip


class RefereeError(ValueError):
    """A datagram that is no usable referee message, with why."""


@dataclass(frozen=True, slots=True)
class RefereeState:
    """What a referee message says for our team."""

    command: str  # the game controller's, e.g. "PREPARE_KICKOFF_BLUE"
    game_state: str  # one of protocol.GAME_STATES
    keeper_id: int
    our_side: str | None  # "negative" or "positive": the half of vision's frame our goal is on; None: not said
    designated_m: complex | None  # the ball placement target in the planner's frame, m
    command_counter: int
    packet_time_s: float


def game_state_of(command: str) -> str:
    """The wire's game state for a game-controller command (see the module docstring)."""
    if command == "HALT":
        return "HALT"
    return "RUNNING" if command in RUNNING_COMMANDS else "STOP"


def decode_referee(payload: bytes, our_color: str) -> RefereeState:
    """The referee message in ``payload`` for team ``our_color`` ("blue" or "yellow")."""
    message = ssl.parse(ssl.Referee, payload, RefereeError, "a Referee message")
    command = ssl.Referee.Command.Name(message.command)
    ours = message.blue if our_color == "blue" else message.yellow
    side = None
    if message.HasField("blue_team_on_positive_half"):
        blue_positive = message.blue_team_on_positive_half
        side = "positive" if blue_positive == (our_color == "blue") else "negative"
    designated = None
    if message.HasField("designated_position"):
        x, y = message.designated_position.x, message.designated_position.y
        if not (math.isfinite(x) and math.isfinite(y)):
            raise RefereeError(f"designated position ({x}, {y}) mm is not finite")
        designated = complex(x, y) * MM_M * (-1 if side == "positive" else 1)
    return RefereeState(
        command, game_state_of(command), int(ours.goalkeeper), side, designated, int(message.command_counter),
        message.packet_timestamp * 1e-6,
    )  # fmt: skip

"""The game controller's referee messages to what the team plays by: game state, keeper, side.

:func:`decode_referee` reads one ``Referee`` datagram (:mod:`team_planner.world_model.ssl`) for our colour: the
command, whose it is ("ours" or "theirs"), the keeper id from our TeamInfo, our side
(``blue_team_on_positive_half`` read for our colour, so the vision source turns the field when our
goal is on the positive half; absent: unchanged) and the ball placement's designated position, m,
in the planner's frame (turned like the field).

:class:`Game` is the game state of the SSL rules (``protocol.GAME_STATES``) the commands lead to:
:func:`next_game` takes a new command, :func:`ball_in_play` ends a kickoff or free kick once the
ball has moved BALL_IN_PLAY_M, as the rules do (the game controller sends no command for that). A
penalty is not ended by the ball moving: the kicker may touch it again and again, the others stay
behind it, until the game controller calls what follows (a goal, STOP).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from team_planner.world_model import ssl

MM_M = 1e-3
BALL_IN_PLAY_M = 0.05  # SSL rules: a kicked-off or free-kicked ball is in play once it moved this far

# command -> (game state, whose: "blue"/"yellow"/None); NORMAL_START depends on what it starts
_SET_PIECES = {"PREPARE_KICKOFF": "PREPARE_KICKOFF", "PREPARE_PENALTY": "PREPARE_PENALTY", "DIRECT_FREE": "FREE_KICK",
               "INDIRECT_FREE": "FREE_KICK", "TIMEOUT": "TIMEOUT", "BALL_PLACEMENT": "BALL_PLACEMENT"}  # fmt: skip
_STATES = {"HALT": ("HALT", None), "STOP": ("STOP", None), "FORCE_START": ("RUNNING", None),
           "GOAL_YELLOW": ("STOP", None), "GOAL_BLUE": ("STOP", None)} | {
    f"{prefix}_{color}": (state, color.lower()) for prefix, state in _SET_PIECES.items() for color in ("YELLOW", "BLUE")
}  # fmt: skip
_STARTED = {"PREPARE_KICKOFF": "KICKOFF", "PREPARE_PENALTY": "PENALTY"}  # what NORMAL_START turns them into
ENDS_WHEN_BALL_MOVES = ("KICKOFF", "FREE_KICK")  # a penalty goes on till the next command (SSL rules)


class RefereeError(ValueError):
    """A datagram that is no usable referee message, with why."""


@dataclass(frozen=True, slots=True)
class RefereeState:
    """What a referee message says for our team."""

    command: str  # the game controller's, e.g. "PREPARE_KICKOFF_BLUE"
    team: str | None  # whose command it is: "ours", "theirs", or None (HALT, STOP, ...)
    keeper_id: int
    our_side: str | None  # "negative" or "positive": the half of vision's frame our goal is on; None: not said
    designated_m: complex | None  # the ball placement target in the planner's frame, m
    command_counter: int
    packet_time_s: float


@dataclass(frozen=True, slots=True)
class Game:
    """The game state on the wire: ``state`` (``protocol.GAME_STATES``), ``team`` ("ours", "theirs",
    None), the placement target, m; ``ball_m``: where the ball was when a set piece started."""

    state: str = "RUNNING"
    team: str | None = None
    designated_m: complex | None = None
    ball_m: complex | None = None
    command_counter: int = -1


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
    color = _STATES.get(command, (None, None))[1]
    team = None if color is None else ("ours" if color == our_color else "theirs")
    return RefereeState(
        command, team, int(ours.goalkeeper), side, designated, int(message.command_counter),
        message.packet_timestamp * 1e-6,
    )  # fmt: skip


def next_game(game: Game, referee: RefereeState, ball_m: complex | None) -> Game:
    """The game after ``referee`` (a repeat of the current command changes nothing); ``ball_m`` now."""
    if referee.command_counter == game.command_counter:
        return game
    if referee.command == "NORMAL_START":
        state = _STARTED.get(game.state, "RUNNING")
        team = game.team if state != "RUNNING" else None
    else:
        state, _ = _STATES.get(referee.command, ("STOP", None))  # an unknown command: the safe choice
        team = referee.team
    designated = referee.designated_m if state == "BALL_PLACEMENT" else None
    if state == "BALL_PLACEMENT" and designated is None:
        state, team = "STOP", None  # a placement with nowhere to place: the wire needs a position
    ball = ball_m if state in ENDS_WHEN_BALL_MOVES else None
    return Game(state, team, designated, ball, referee.command_counter)


def ball_in_play(game: Game, ball_m: complex | None) -> Game:
    """``game``, or RUNNING once the ball of a kickoff or free kick has moved BALL_IN_PLAY_M."""
    if game.state not in ENDS_WHEN_BALL_MOVES or ball_m is None:
        return game
    if game.ball_m is None:  # the ball was not seen when it started: from where it is first seen
        return Game(game.state, game.team, None, ball_m, game.command_counter)
    if abs(ball_m - game.ball_m) >= BALL_IN_PLAY_M:
        return Game(command_counter=game.command_counter)
    return game

"""Checked option types for the process shells and commands: a bad number is one line and exit 2.

argparse calls each type on the option's text; an ``ArgumentTypeError`` becomes ``team-planner
COMMAND: error: argument --rate: ...`` before any process starts (the one-line error is
``team_planner.cli.checks.Parser``'s).
"""

from __future__ import annotations

import argparse
import math

# one meaning in every command: wall-clock seconds, which every process can count (a bridge sees no
# world frame to take world time from); a simulator at --speed k covers k times as much world time,
# every frame of it (it runs longer where the machine cannot keep pace, rather than skip frames)
DURATION_HELP = "stop after this many wall-clock seconds (0: never); at --speed k the world covers k times that"


def number(low: float, high: float = math.inf, *, integer: bool = False, above: bool = False):
    """An option type: a finite number in ``[low, high]`` (``(low, high]`` with ``above``), an int
    with ``integer``."""
    kind = "an integer" if integer else "a finite number"
    span = f"{'above' if above else 'at least'} {low:g}" + ("" if high == math.inf else f" and at most {high:g}")

    def parse(text: str):
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {kind}, got {text!r}") from None
        if not math.isfinite(value) or value < low or (above and value == low) or value > high:
            raise argparse.ArgumentTypeError(f"must be {kind} {span}, got {text!r}")
        return value

    parse.__name__ = "integer" if integer else "number"
    return parse

"""Checked option types for the commands: a bad number is one line on stderr and exit code 2.

argparse calls each type on the option's text; a ``ValueError`` or ``ArgumentTypeError`` becomes
``team-planner COMMAND: error: argument --rate: ...`` (:class:`Parser`), before any process starts.
"""

from __future__ import annotations

import argparse
import math


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (the usage of ``sim`` alone is 20 lines)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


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

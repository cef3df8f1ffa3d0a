"""The command's argument parser: an option error is one line on stderr and exit code 2, with a
suggestion for a mistyped option or command (the checked number types are
:func:`team_planner.transport.options.number`)."""

from __future__ import annotations

import argparse
import difflib
import re


class DefaultsShown(argparse.HelpFormatter):
    """Help that shows every option's default: the help text's own ``(default 6)`` where it has
    one, else ``(default: X)`` appended (options that default to nothing or off need none)."""

    def _get_help_string(self, action):
        text = action.help or ""
        quiet = action.default in (None, False, argparse.SUPPRESS) or not action.option_strings
        return text if quiet or "default" in text else f"{text} (default: %(default)s)"


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (the usage of ``sim`` alone is 20 lines),
    that takes no abbreviations (``sim --robot 3`` was taken as ``--robots 3``), suggests the
    nearest option or command for a mistyped one and shows every default (:class:`DefaultsShown`)."""

    _deepest: Parser | None = None  # the (sub)command parser that parsed last: whose options a typo missed

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        kwargs.setdefault("formatter_class", DefaultsShown)
        super().__init__(*args, **kwargs)

    def parse_known_args(self, args=None, namespace=None):
        Parser._deepest = self
        return super().parse_known_args(args, namespace)

    def error(self, message: str):
        hint = suggestion(message, Parser._deepest or self)
        self.exit(2, f"{self.prog}: error: {message}{hint} (see {self.prog} --help)\n")


def suggestion(message: str, parser: argparse.ArgumentParser) -> str:
    """``"; did you mean X?"`` for an unknown option or an invalid choice in ``message``, or ''."""
    if message.startswith("unrecognized arguments:"):
        typed = next((w for w in message.split(":", 1)[1].split() if w.startswith("-")), None)
        known = [o for action in parser._actions for o in action.option_strings]
    elif match := re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message):
        typed, known = match.group(1), re.findall(r"'([^']*)'", match.group(2))
    else:
        return ""
    close = difflib.get_close_matches(typed.split("=")[0], known, n=1, cutoff=0.6) if typed else []
    return f"; did you mean {close[0]}?" if close else ""

"""The command's argument parser: an option error is one line on stderr and exit code 2
(the checked number types are :func:`transport.options.number`)."""

from __future__ import annotations

import argparse


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (the usage of ``sim`` alone is 20 lines)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

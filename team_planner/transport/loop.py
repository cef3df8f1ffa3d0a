"""The loop around a process's session: its real-time clock, its rate-limited log and its stop signal.

Not Zenoh, but what every long-running process of the team wraps its session in, so it lives with
the sessions: a world model ticks, an agent waits, each logs bad messages without flooding stderr,
and each ends cleanly on SIGINT or SIGTERM.
"""

from __future__ import annotations

import signal
import threading
import time


class RateLimitedLog:
    """Print at most one line per ``period_s`` per reason, with how many were suppressed."""

    def __init__(self, stream, period_s: float = 1.0):
        self._stream, self._period_s = stream, period_s
        self._last: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}

    def __call__(self, reason: str, message: str) -> str | None:
        """Print ``message`` unless ``reason`` printed within the period; the line printed, or None."""
        now = time.monotonic()
        if now - self._last.get(reason, -1e9) < self._period_s:
            self._suppressed[reason] = self._suppressed.get(reason, 0) + 1
            return None
        more = self._suppressed.pop(reason, 0)
        self._last[reason] = now
        line = message + (f" (+{more} more since the last report)" if more else "")
        print(line, file=self._stream, flush=True)
        return line


def decoded(decode, payload, stats: dict, log, reason: str, what: str, errors=(ValueError,)):
    """``decode(payload)``, or None after :func:`rejecter`'s count and log line (a bad message is
    never fatal). ``errors``: what ``decode`` raises for a bad payload (protocol.ProtocolError is a
    ValueError)."""
    try:
        return decode(payload)
    except errors as exc:
        rejecter(stats, log, reason, what)(exc)
        return None


def rejecter(stats: dict, log, reason: str, what: str):
    """A ``reject(error)`` (for :class:`transport.Latest`) that counts the message in
    ``stats["rejected"]`` and logs ``"{what} rejected: {error}"`` under ``reason``."""

    def reject(error: Exception) -> None:
        stats["rejected"] += 1
        log(reason, f"{what} rejected: {error}")

    return reject


class Ticker:
    """A real-time clock of period ``period_s``: :meth:`sleep` waits for the next tick.

    A loop that falls more than a period behind restarts the schedule from now (and reports an
    overrun) instead of bursting through the missed ticks.
    """

    def __init__(self, period_s: float):
        self._period_s = period_s
        self._next = time.monotonic() + period_s

    def sleep(self) -> int:
        """Wait for the next tick; returns 1 if this one was overrun, else 0."""
        now = time.monotonic()
        late = now - self._next
        if late > self._period_s:
            self._next = now + self._period_s
            return 1
        if late < 0:
            time.sleep(-late)
        self._next += self._period_s
        return 0


def stop_event() -> threading.Event:
    """Set on SIGINT or SIGTERM, so a loop ends and its session closes cleanly; ``.signum`` says
    which came (a terminal's Ctrl-C reaches a whole process group, a SIGTERM only its target)."""
    stop = threading.Event()
    stop.signum = None

    def stopped(signum, _frame) -> None:
        stop.signum = signum
        stop.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, stopped)
    return stop

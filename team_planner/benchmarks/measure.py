"""How every benchmark measures and reports: timing loops, the machine's CPU steal, the report's layout."""

from __future__ import annotations

import json
import os
import platform
import sys
import time

import numpy as np
from tqdm import tqdm


def progress(iterable, total: int, what: str, quiet: bool = False):
    """``iterable``, with a progress bar and the time left on stderr while stderr is a terminal
    (tqdm; none in a pipe, a log or with ``quiet``), gone once done."""
    return tqdm(iterable, total=total, desc=what, disable=True if quiet else None, leave=False, file=sys.stderr)


def timings_us(call, count: int) -> np.ndarray:
    """Microseconds of ``count`` calls of ``call(i)`` after one warm-up call, (count,)."""
    call(0)
    samples = np.empty(count)
    for i in range(count):
        start = time.perf_counter_ns()
        call(i)
        samples[i] = time.perf_counter_ns() - start
    return samples / 1e3


def cpu_ticks() -> np.ndarray | None:
    """This machine's CPU ticks so far from /proc/stat (user ... steal), or None where there is none.

    On a virtual machine ``steal`` counts the time the host gave our cores to someone else:
    benchmarks report its share so a slow run can be told from a slow program.
    """
    try:
        with open("/proc/stat", encoding="ascii") as stat:
            return np.array(stat.readline().split()[1:9], dtype=float)
    except (OSError, ValueError):
        return None


def steal_percent(before: np.ndarray | None, after: np.ndarray | None) -> float | None:
    """The share of CPU time stolen by the host between two :func:`cpu_ticks` readings, %."""
    if before is None or after is None or (after - before).sum() <= 0:
        return None
    spent = after - before
    return round(100.0 * float(spent[7] / spent.sum()), 1)


def print_rows(header: str, rows: list[dict], line, as_json: bool, lead=(), **extra) -> None:
    """A benchmark's report: the machine, ``lead`` lines, ``header`` and ``line(row)`` per row; with
    ``as_json`` a last line holding one JSON object of the machine, ``extra`` and the rows."""
    print(machine_line())
    for text in lead:
        print(text)
    print(header)
    for r in rows:
        print(line(r))
    if as_json:
        print(json.dumps({"machine": machine_line(), **extra, "rows": rows}))


def machine_line() -> str:
    """CPU model, core count, Python and numpy versions of the measuring machine."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as info:
            cpu = next(line.split(":", 1)[1].strip() for line in info if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}"

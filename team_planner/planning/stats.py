"""Summary statistics of measured samples: what the processes and the benchmarks report (numpy only)."""

from __future__ import annotations

import math

import numpy as np

SAMPLES_KEPT = 16384  # values a Samples holds: 128 kB, every value of 4.5 min at 60 Hz


class Samples:
    """One measured value per frame for a summary's percentiles, in bounded memory.

    A list of Python floats grows ~32 bytes a value: a process that keeps one per frame at 60 Hz
    for its summary grows 7 MB an hour for each such list. This keeps every value while they fit
    in ``limit`` (so a short run's percentiles are those of all its values, as with a list); when
    full it drops every other value it holds and from then on keeps every second one (then every
    fourth, ...), so what it holds is always an even stride over the whole run, never just its
    start or its end. The count and the extremes stay exact.

    ``append`` as a list's, and ``np.asarray(samples)`` gives the values held, oldest first, so it
    stands in for the list it replaces; :func:`percentiles` of it reports the exact max.
    """

    def __init__(self, limit: int = SAMPLES_KEPT):
        if limit < 2 or limit % 2:
            raise ValueError(f"Samples holds an even number of values >= 2, got {limit}")
        self._held = np.empty(limit)  # pages are touched as values come: a short run costs little
        self._size = 0
        self._stride = 1  # every stride-th value of the run is held
        self.count = 0
        self.max = -math.inf
        self.min = math.inf

    def append(self, value: float) -> None:
        value = float(value)
        index, self.count = self.count, self.count + 1
        if value > self.max:
            self.max = value
        if value < self.min:
            self.min = value
        if index % self._stride:
            return
        if self._size == len(self._held):  # full: keep every other one, and from now on every 2*stride-th value
            half = self._size // 2
            self._held[:half] = self._held[: self._size : 2]
            self._size, self._stride = half, 2 * self._stride
            if index % self._stride:
                return
        self._held[self._size] = value
        self._size += 1

    @property
    def stride(self) -> int:
        """Every how many values one is held (1 while they all fit)."""
        return self._stride

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        return np.array(self._held[: self._size], dtype=dtype)


def percentiles(values, names=("p50", "p99"), digits: int | None = None) -> dict:
    """``{"p50": ..., "p99": ..., "max": ...}`` of ``values`` for the names asked; None when empty.

    ``values`` may be a :class:`Samples`: its percentiles are those of the values it holds, its max exact.
    """
    exact_max = values.max if isinstance(values, Samples) and values.count else None
    values = np.asarray(values, dtype=float)
    out = {}
    for name in names:
        q = 100.0 if name == "max" else float(name[1:])
        value = float(np.percentile(values, q)) if values.size else None
        value = exact_max if name == "max" and exact_max is not None else value
        out[name] = value if value is None or digits is None else round(value, digits)
    return out

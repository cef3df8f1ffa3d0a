"""Summary statistics of measured samples: what the processes and the benchmarks report (numpy only)."""

from __future__ import annotations

import numpy as np


def percentiles(values, names=("p50", "p99"), digits: int | None = None) -> dict:
    """``{"p50": ..., "p99": ..., "max": ...}`` of ``values`` for the names asked; None when empty."""
    values = np.asarray(values, dtype=float)
    out = {}
    for name in names:
        q = 100.0 if name == "max" else float(name[1:])
        value = float(np.percentile(values, q)) if values.size else None
        out[name] = value if value is None or digits is None else round(value, digits)
    return out

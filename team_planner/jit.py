"""Compiled (numba) kernels of the robust planner's hot path; the numpy code stays the reference.

Filled in by the compiled-kernels work of issue 11; :func:`warm_up` compiles (or loads from the
on-disk cache) every kernel, so a process calls it before it declares itself alive.
"""

from __future__ import annotations


def warm_up() -> float:
    """Compile or load every kernel once; returns the seconds it took."""
    return 0.0

"""The planning core stays pure: numpy and the standard library's maths, no I/O, no clock."""

from __future__ import annotations

import ast
from pathlib import Path

from team_planner import planning

ALLOWED = {"__future__", "dataclasses", "math", "numpy", "typing"}
CORE = "team_planner.planning"  # of the project, the core imports only itself: every other subpackage is a shell
# the one wire-schema module owns the encoding (pure bytes in, bytes out); compiled kernels and the
# optimal assignment come from their standard libraries (numba, scipy), still no I/O
ALSO_ALLOWED = {
    "protocol.py": {"msgpack", "msgspec"},
    "jit.py": {"numba", "heapq"},  # heapq: the grid detour's Dijkstra
    "jit_paper.py": {"numba"},
    "jit_formation.py": {"numba"},
    "jit_moving.py": {"numba"},
    "jit_safety.py": {"numba"},
    "coordination.py": {"scipy"},
}


def core_modules():
    return sorted(Path(planning.__file__).parent.rglob("*.py"))


def test_core_imports_only_numpy_and_pure_stdlib():
    offenders = {}
    root = Path(planning.__file__).parent
    for path in core_modules():
        allowed = ALLOWED | ALSO_ALLOWED.get(path.relative_to(root).as_posix(), set())
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):  # `from team_planner import cli` names team_planner.cli
                names = [f"{node.module}.{alias.name}" for alias in node.names]
            else:
                continue
            bad = [n for n in names if n.split(".")[0] not in allowed and not (n == CORE or n.startswith(CORE + "."))]
            if bad:
                offenders[path.name] = bad
    assert not offenders
    assert len(core_modules()) >= 5

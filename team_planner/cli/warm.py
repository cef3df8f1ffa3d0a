"""``team-planner warm-up``: compile every planner kernel into numba's on-disk cache, once."""

from __future__ import annotations

import time


def add_parser(commands) -> None:
    p = commands.add_parser("warm-up", help="compile the planner's kernels into numba's cache (once after an "
                            "install; sim, the agents and the tests then only load them)")  # fmt: skip
    p.set_defaults(run=run)


def run(_args) -> int:
    from team_planner.planning import scene  # numba's import and the compilation are this command's whole work

    start, cpu = time.perf_counter(), time.process_time()
    scene.warm_up(paper=True)
    print(f"warm-up: the planner's kernels compiled or loaded in {time.perf_counter() - start:.1f} s "
          f"({time.process_time() - cpu:.1f} s CPU)")  # fmt: skip
    return 0

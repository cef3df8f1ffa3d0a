"""The figures of ``team-planner plot``, drawn from the project's own functions with matplotlib.

Every number drawn comes from the code it illustrates: paths from :func:`scenario.run`, flows from
:mod:`team_planner.planning.planner` (eqs. 9-15), the robust mode's shapes from :func:`robust.safety_model`,
the field from :class:`obstacles.Division`, the curvature tables from
:func:`team_planner.benchmarks.curvature.measure`. This package only draws, one module per kind of
figure (:mod:`.scenarios`, :mod:`.streamlines`, :mod:`.robust`, :mod:`.field`, :mod:`.curvature`)
over the shared marks and the PNG writer of :mod:`.draw`; here: the names, the file names and
:func:`build`. It imports matplotlib at the top, so only :mod:`team_planner.cli.plot`'s main imports
it, once it has checked that matplotlib is there and chosen the Agg backend.

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot state, no display).
Positions are complex ``x + 1j*y`` in the world frame, metres.
"""

from __future__ import annotations

from team_planner.cli.figures.curvature import curvature_figure
from team_planner.cli.figures.draw import save
from team_planner.cli.figures.field import field_figure
from team_planner.cli.figures.robust import robust_figure
from team_planner.cli.figures.scenarios import scenario_figure
from team_planner.cli.figures.streamlines import STREAMLINE_GRID, streamlines_figure
from team_planner.planning.scenario import Scenario

__all__ = ["FIGURES", "FILE_NAMES", "build", "save", "scenario_figure"]


FILE_NAMES = {  # each figure's name and its file, in --help's order
    "examples": "examples.png",
    "streamlines": "streamlines.png",
    "robust": "robust_shapes.png",
    "field": "field.png",
    "curvature": "curvature.png",
}
FIGURES = tuple(FILE_NAMES)


def build(name: str, scenarios: list[Scenario] | None = None, points: int = STREAMLINE_GRID, division: str = "A"):
    """Figure ``name`` of :data:`FIGURES` (``examples`` needs its scenarios)."""
    if name == "examples":
        return scenario_figure(scenarios)
    if name == "streamlines":
        return streamlines_figure(points)
    if name == "robust":
        return robust_figure()
    if name == "field":
        return field_figure(division)
    if name == "curvature":
        return curvature_figure()
    raise ValueError(f"unknown figure {name!r}; known: {FIGURES}")

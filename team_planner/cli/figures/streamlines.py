"""The flows the planner superposes (the ``streamlines`` figure): a sink, the following source,
the circle theorem, Joukowsky's ellipse and plate and the weighted sum, from the planner's own functions."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from matplotlib import colormaps
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

from team_planner.cli.figures.draw import PHYSICAL, add_shapes, legend_entries, robot_disc, xy
from team_planner.planning.obstacles import (
    DEFAULT_ROBOT_RADIUS_M,
    EMPTY,
    Obstacles,
    circles,
    ellipses,
    plates,
    signed_distance,
)
from team_planner.planning.planner import FlowParams, flow_velocity, free_velocity, source_position

STREAMLINE_GRID = 240  # points per axis of the streamline figure's velocity grid
STREAM_SPEEDS_MPS = (0.03, 3.0)  # colour scale of the unregulated flow speed (|Qe| = 1 m^2/s)
STREAM_CMAP = colormaps["viridis"].resampled(16)  # 8 shades a decade read well and keep the PNG small
TARGET = 1.5 + 0.2j
STREAM_EXTENT_M = (-2.0, 2.0, -1.5, 1.5)
SOURCE_ZOOM_M = 0.22  # half-width of the inset around the robot: the source is only d = 0.03 m behind it


@dataclass(frozen=True, slots=True)
class FlowPanel:
    """One panel of the streamline figure: the obstacles the flow wraps around and its sink and source."""

    title: str
    obstacles: Obstacles
    target: complex
    robot: tuple[complex, float] | None = None  # (position, heading rad): the following source sits d behind


def flow_panels() -> list[FlowPanel]:
    """The six flows: free sink, sink + source, circle, ellipse, plate, several obstacles weighted."""
    several = Obstacles.concat(
        ellipses(-0.6 + 0.45j, 0.45, 0.2, 0.5),
        circles(0.3 - 0.5j, 0.25),
        plates(0.75 + 0.05j, 0.75 + 0.95j),
    )
    return [
        FlowPanel("sink at the target", EMPTY, TARGET),
        FlowPanel("sink + source d behind the robot", EMPTY, TARGET, (-1.0 - 0.6j, math.radians(100))),
        FlowPanel("circle (circle theorem, eq. 9)", circles(0j, 0.45), TARGET),
        FlowPanel("ellipse (Joukowsky map, eqs. 4-7)", ellipses(0j, 0.7, 0.3, 0.35), TARGET),
        FlowPanel("plate (ellipse with b = 0)", plates(-0.5j, 0.6j), TARGET),
        FlowPanel("three obstacles, weighted sum (eqs. 14-15)", several, TARGET),
    ]


def flow_on_grid(panel: FlowPanel, params: FlowParams, points: int, extent_m=STREAM_EXTENT_M):
    """The panel's flow velocity on a ``points x points`` grid over ``extent_m`` (x0, x1, y0, y1).

    Returns ``x`` (P,), ``y`` (P,) and the velocity ``u + 1j*v`` (P, P), m/s, rows along y, with
    nan inside an obstacle (the flow there is not the robot's) and at singular points.
    """
    x = np.linspace(extent_m[0], extent_m[1], points)
    y = np.linspace(extent_m[2], extent_m[3], points)
    z = (x[None, :] + 1j * y[:, None]).ravel()
    target = np.full(z.shape, panel.target)
    with np.errstate(all="ignore"):  # the sink and the plate tips are singular; masked below
        if panel.robot is not None:  # one source where the robot leaves it, not one per grid point
            source = source_position(panel.robot[0], panel.robot[1], params)
            velocity = free_velocity(z, np.full(z.shape, source), target, params)
        else:  # no source (Qs = 0): the flow does not depend on the heading
            velocity, _ = flow_velocity(z, np.zeros(z.shape), target, panel.obstacles, replace(params, Qs_over_Qe=0.0))
        if len(panel.obstacles):
            inside = (signed_distance(z[:, None], panel.obstacles) < 0).any(axis=1)
            velocity = np.where(inside, np.nan, velocity)
    velocity = np.where(np.isfinite(velocity), velocity, np.nan)
    return x, y, velocity.reshape(points, points)


def streamlines_figure(points: int = STREAMLINE_GRID) -> Figure:
    """The flows the planner superposes, panel by panel (2 x 3), coloured by the unregulated speed."""
    params = FlowParams(V_mps=None)  # the paper's Qe, Qs/Qe, d; unregulated, so speeds show the flow
    fig = Figure(figsize=(13.0, 7.4), layout="constrained")
    axes = fig.subplots(2, 3, sharex=True, sharey=True).ravel()
    norm = LogNorm(*STREAM_SPEEDS_MPS)
    lines = None
    for ax, panel in zip(axes, flow_panels(), strict=True):
        lines = _streamplot(ax, panel, params, points, STREAM_EXTENT_M, norm, density=1.1)
        add_shapes(ax, panel.obstacles, label="obstacle (the flow's own shape)", zorder=3, **PHYSICAL)
        ax.plot(
            panel.target.real,
            panel.target.imag,
            marker="*",
            color="#ff7f0e",
            markeredgecolor="k",
            markersize=13,
            linestyle="none",
            label=f"sink at the target, Qe = {params.Qe:g} m²/s",
            zorder=5,
        )
        if panel.robot is not None:
            _draw_robot(ax, panel, params, arrow_m=0.35)
            _source_inset(ax, panel, params, points, norm)
        ax.set_xlim(*STREAM_EXTENT_M[:2])
        ax.set_ylim(*STREAM_EXTENT_M[2:])
        ax.set_aspect("equal")
        ax.set_title(panel.title, fontsize=10)
    for ax in axes[3:]:
        ax.set_xlabel("x (m)")
    for ax in axes[::3]:
        ax.set_ylabel("y (m)")
    fig.colorbar(lines.lines, ax=axes.tolist(), shrink=0.8, label="flow speed |u + iv| (m/s), unregulated")
    handles, labels = legend_entries(axes)
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=9, frameon=False)
    fig.suptitle(
        "Streamlines of the planner's flows (team_planner.planning.planner: eq. 6 velocity map, boundary weights)"
    )
    return fig


def _streamplot(ax, panel: FlowPanel, params: FlowParams, points: int, extent_m, norm, density: float):
    x, y, velocity = flow_on_grid(panel, params, points, extent_m)
    return ax.streamplot(
        x,
        y,
        velocity.real,
        velocity.imag,
        color=np.abs(velocity),
        norm=norm,
        cmap=STREAM_CMAP,
        density=density,
        linewidth=0.8,
        arrowsize=0.8,
    )


def _draw_robot(ax, panel: FlowPanel, params: FlowParams, arrow_m: float) -> None:
    """The robot's disc and heading, and its following source ``d`` behind it (eq. 13)."""
    z, theta = panel.robot
    source = source_position(z, theta, params)
    disc = robot_disc(z, DEFAULT_ROBOT_RADIUS_M, zorder=4)
    disc.set_facecolor("none")  # the source's flow shows through
    ax.add_patch(disc)
    ax.annotate(
        "",
        xy=xy(z + arrow_m * np.exp(1j * theta)),
        xytext=xy(z),
        arrowprops={"arrowstyle": "-|>", "color": "k"},
        zorder=6,
    )
    ax.plot(
        source.real,
        source.imag,
        marker="o",
        markersize=4,
        color="#c00000",
        linestyle="none",
        zorder=7,
        label=f"following source, Qs/Qe = {params.Qs_over_Qe:g}, d = {params.d_m:g} m",
    )


def _source_inset(ax, panel: FlowPanel, params: FlowParams, points: int, norm) -> None:
    """A zoom on the robot, where the source's own flow shows."""
    z = panel.robot[0]
    extent = (z.real - SOURCE_ZOOM_M, z.real + SOURCE_ZOOM_M, z.imag - SOURCE_ZOOM_M, z.imag + SOURCE_ZOOM_M)
    inset = ax.inset_axes((0.02, 0.56, 0.42, 0.42))
    _streamplot(inset, panel, params, max(points // 2, 20), extent, norm, density=0.7)
    _draw_robot(inset, panel, params, arrow_m=0.12)
    inset.set_xlim(*extent[:2])
    inset.set_ylim(*extent[2:])
    inset.set_aspect("equal")
    inset.set_xticks([])
    inset.set_yticks([])
    ax.indicate_inset_zoom(inset, edgecolor="k")

"""The figures of ``team-planner plot``, drawn from the project's own functions with matplotlib.

Every number drawn comes from the code it illustrates: paths from :func:`scenario.run`, flows from
:mod:`team_planner.planning.planner` (eqs. 9-15), the robust mode's shapes from :func:`robust.safety_model`,
the field from :class:`obstacles.Division`, the curvature tables from
:func:`team_planner.benchmarks.curvature.measure`. This module only draws. It imports matplotlib at the top,
so only :mod:`team_planner.cli.plot`'s main imports it, once it has checked that matplotlib is there
and chosen the Agg backend.

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot state, no display).
Positions are complex ``x + 1j*y`` in the world frame, metres.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from matplotlib.patches import Arc, Ellipse, Rectangle
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from team_planner.benchmarks import curvature
from team_planner.planning.obstacles import (
    DEFAULT_ROBOT_RADIUS_M,
    DIVISIONS,
    EMPTY,
    Obstacles,
    circles,
    ellipses,
    plates,
    signed_distance,
)
from team_planner.planning.planner import FlowParams, flow_velocity, free_velocity, source_position
from team_planner.planning.protocol import Field
from team_planner.planning.scenario import Scenario, Trajectory, parse_scenario, run, summarize
from team_planner.recorder.layout import CENTER_CIRCLE_RADIUS_M, GOAL_DEPTH_M

DPI = 100
PALETTE_COLORS = 128  # an octree palette keeps small marks' own colours (median cut merged them)
PATH_MODES = ("paper", "robust")
MODE_COLORS = {"paper": "#1f5fbf", "robust": "#d62728"}
MODE_LABELS = {"paper": "paper mode (Algorithm 1 as printed)", "robust": "robust mode (what the team runs)"}
PHYSICAL = {"facecolor": "#9a9a9a", "edgecolor": "#404040", "linewidth": 0.8}  # obstacles as they are
INFLATED = {"facecolor": "none", "edgecolor": "#404040", "linewidth": 0.8, "linestyle": (0, (3, 2))}
PLATE_WIDTH = 2.2  # points: a plate has no thickness, the line must still be seen
FIELD_GREEN = "#dcebd5"
STREAMLINE_GRID = 240  # points per axis of the streamline figure's velocity grid
STREAM_SPEEDS_MPS = (0.03, 3.0)  # colour scale of the unregulated flow speed (|Qe| = 1 m^2/s)
STREAM_CMAP = colormaps["viridis"].resampled(16)  # 8 shades a decade read well and keep the PNG small
FIGURES = ("examples", "streamlines", "robust", "field", "curvature")
FILE_NAMES = {
    "examples": "examples.png",
    "streamlines": "streamlines.png",
    "robust": "robust_shapes.png",
    "field": "field.png",
    "curvature": "curvature.png",
}


# ----------------------------------------------------------------------------------------------- shapes


def add_shapes(ax, shapes: Obstacles, label: str | None = None, zorder: float = 2, **style) -> None:
    """Draw each obstacle of ``shapes`` (M,) to scale: ellipses as patches, plates as segments.

    ``style``: patch keywords (facecolor, edgecolor, linewidth, linestyle); a plate takes the edge
    colour and line style. Only the first artist carries ``label`` (one legend entry per call).
    """
    for c, a, b, angle, turn in zip(
        shapes.center.ravel(),
        shapes.a_m.ravel(),
        shapes.b_m.ravel(),
        shapes.angle_rad.ravel(),
        shapes.turn.ravel(),
        strict=True,
    ):
        if b == 0:  # a plate: the segment centre -+ a along the major axis
            ends = np.array([c - a * turn, c + a * turn])
            solid = style.get("facecolor", "none") != "none"  # a physical plate, drawn thick to be seen
            ax.plot(
                ends.real,
                ends.imag,
                color=style.get("edgecolor", "k"),
                linestyle=style.get("linestyle", "-"),
                linewidth=PLATE_WIDTH if solid else style.get("linewidth", 1.0),
                solid_capstyle="butt",
                label=label,
                zorder=zorder,
            )
        else:
            ax.add_patch(
                Ellipse((c.real, c.imag), 2 * a, 2 * b, angle=math.degrees(angle), label=label, zorder=zorder, **style)
            )
        label = None


def add_rect(ax, x0, x1, y0, y1, label=None, zorder=1.5, **style) -> None:
    """An axis-aligned rectangle ``[x0, x1] x [y0, y1]``, m."""
    style = {"facecolor": "none", "edgecolor": "k", "linewidth": 1.0, **style}
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, label=label, zorder=zorder, **style))


def defense_rect(center: complex, depth_m: float, width_m: float):
    """``x0, x1, y0, y1`` of a scenario's defense area (centre on the goal line, depth towards x = 0)."""
    xs = sorted((center.real, center.real - math.copysign(depth_m, center.real)))
    return xs[0], xs[1], center.imag - width_m / 2, center.imag + width_m / 2


def metre_axes(ax, title: str | None = None) -> None:
    """Equal scales (the axes box adapts to the limits) and metre labels."""
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title:
        ax.set_title(title, fontsize=10)


def save(fig: Figure, path: Path, dpi: int = DPI, colors: int = PALETTE_COLORS) -> Path:
    """Write ``fig`` as a PNG of at most ``colors`` colours: line art loses nothing visible and the
    docs' figures stay small (streamlines: 650 KB as RGB, under 150 KB with 128 colours)."""
    from PIL import Image  # matplotlib's own dependency

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi, facecolor="white")
    image = Image.open(buffer).convert("RGB").quantize(colors=colors, method=Image.Quantize.FASTOCTREE)
    path.parent.mkdir(parents=True, exist_ok=True)
    image.save(path, format="PNG", optimize=True)
    return path


# -------------------------------------------------------------------------------------------- scenarios


@dataclass(frozen=True, slots=True)
class Drive:
    """One mode's run of a scenario: its trajectory and a one-line summary, or why it did not run."""

    mode: str
    trajectory: Trajectory | None
    summary: str


def drive(scenario: Scenario, mode: str) -> Drive:
    """Run ``scenario`` in ``mode`` as ``team-planner plan --mode MODE`` does; a mode the scenario
    cannot run in (the robust mode without a cruise speed) gives its reason instead of a path."""
    if mode == "robust" and not scenario.params.regulated:
        return Drive(mode, None, "robust: not run (it needs V > 0)")
    try:
        traj = run(scenario, mode=mode)
    except ValueError as err:
        return Drive(mode, None, f"{mode}: not run ({err})")
    metrics = summarize(scenario, traj)
    outcome = f"{metrics.time_to_goal_s:.2f} s" if metrics.reached else f"not reached in {scenario.max_time_s:g} s"
    return Drive(mode, traj, f"{mode}: {metrics.path_length_m:.2f} m, {outcome}")


def draw_scenario(ax, scenario: Scenario, drives: list[Drive], summary: bool = True) -> None:
    """A scenario to scale: field, defense areas, obstacles (physical and as the paper mode inflates
    them), the start pose, the targets and each mode's path, framed on where the robot goes."""
    if scenario.field_size_m is not None:
        hx, hy = scenario.field_size_m[0] / 2, scenario.field_size_m[1] / 2
        add_rect(ax, -hx, hx, -hy, hy, facecolor=FIELD_GREEN, edgecolor="#2d6a2d", label="field", zorder=0.5)
    for centre, depth, width in scenario.defense_areas:
        add_rect(ax, *defense_rect(centre, depth, width), edgecolor="#2d6a2d", label="defense area")
    physical = scenario.obstacles_at(0.0)
    add_shapes(ax, physical, label="obstacle", **PHYSICAL)
    # the paper mode's own shapes: obstacles grown by R, the field shrunk and defense areas grown by R
    add_shapes(
        ax,
        scenario.planning_obstacles(),
        label=f"paper mode's shapes (grown by R = {scenario.robot_radius_m:g} m)",
        **INFLATED,
    )
    if scenario.moving:  # where each obstacle goes in one second
        for c, v in zip(physical.center, scenario.velocities_mps, strict=True):
            ax.annotate("", xy=_xy(c + v), xytext=_xy(c), arrowprops={"arrowstyle": "->", "color": "#404040"})
    paths = [d.trajectory.z for d in drives if d.trajectory is not None]
    for d in drives:
        if d.trajectory is not None:
            z = d.trajectory.z
            ax.plot(z.real, z.imag, color=MODE_COLORS[d.mode], linewidth=1.4, label=MODE_LABELS[d.mode], zorder=4)
    x0, x1, y0, y1 = view(scenario, paths)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    _draw_pose(ax, scenario)
    metre_axes(ax)
    title = scenario.name + ("\n" + "; ".join(d.summary for d in drives) if summary and drives else "")
    ax.set_title(title, fontsize=9)


def view(scenario: Scenario, paths: list[np.ndarray], pad: float = 0.12):
    """``x0, x1, y0, y1`` around the start, the targets, the obstacles and the paths, m; within
    the field (and its surround) when there is one."""
    o = scenario.obstacles_at(0.0)
    reach = np.concatenate([o.center + o.a_m * k for k in (1, -1, 1j, -1j)]) if len(o) else np.zeros(0, complex)
    points = np.concatenate([[scenario.start_z], scenario.targets, reach, *paths])
    x0, x1, y0, y1 = points.real.min(), points.real.max(), points.imag.min(), points.imag.max()
    margin = pad * max(x1 - x0, y1 - y0) + 0.25
    x0, x1, y0, y1 = x0 - margin, x1 + margin, y0 - margin, y1 + margin
    if scenario.field_size_m is not None:  # no more than a little of the surround
        hx, hy = scenario.field_size_m[0] / 2 + 0.3, scenario.field_size_m[1] / 2 + 0.3
        x0, x1, y0, y1 = max(x0, -hx), min(x1, hx), max(y0, -hy), min(y1, hy)
    return x0, x1, y0, y1


def _draw_pose(ax, scenario: Scenario) -> None:
    """Start (a disc of the robot's radius and its heading) and the targets, numbered if several."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    arrow_m = 0.08 * max(x1 - x0, y1 - y0, 1.0)
    z, heading = scenario.start_z, np.exp(1j * scenario.start_theta_rad)
    ax.add_patch(robot_disc(z, scenario.robot_radius_m))
    ax.annotate(
        "",
        xy=_xy(z + arrow_m * heading),
        xytext=_xy(z),
        arrowprops={"arrowstyle": "-|>", "color": "k", "linewidth": 1.2},
        zorder=6,
    )
    ax.plot([], [], marker="o", color="k", linestyle="none", markerfacecolor="white", label="start and heading")
    t = scenario.targets
    ax.plot(
        t.real,
        t.imag,
        marker="*",
        color="#e69500",
        markeredgecolor="k",
        markersize=11,
        linestyle="none",
        label="target (checkpoints numbered)",
        zorder=6,
    )
    if len(t) > 1:
        for i, p in enumerate(t, start=1):
            ax.annotate(str(i), _xy(p), xytext=(5, 5), textcoords="offset points", fontsize=8, zorder=6)


def robot_disc(z: complex, radius_m: float, zorder: float = 5) -> Ellipse:
    """The robot as a white disc of its radius at ``z``."""
    return Ellipse(_xy(z), 2 * radius_m, 2 * radius_m, facecolor="white", edgecolor="k", linewidth=1.0, zorder=zorder)


def _xy(z: complex) -> tuple[float, float]:
    return float(np.real(z)), float(np.imag(z))


def scenario_figure(scenarios: list[Scenario], modes=PATH_MODES, columns: int = 4) -> Figure:
    """One panel per scenario (a grid when several) with each mode's path; a shared legend."""
    runs = [[drive(scenario, mode) for mode in modes] for scenario in scenarios]
    n = len(scenarios)
    cols = min(columns, n)
    rows = math.ceil(n / cols)
    spare = rows * cols > n  # the legend takes the first free cell, else goes below the panels
    fig = Figure(figsize=(4.6 * cols, 3.9 * rows + (0 if spare else 0.6)), layout="constrained")
    if n == 1:  # one panel: the figure takes the view's shape (a fixed-aspect axes cannot grow into it)
        x0, x1, y0, y1 = view(scenarios[0], [d.trajectory.z for d in runs[0] if d.trajectory is not None])
        fig.set_size_inches(SINGLE_WIDTH_IN, float(np.clip(6.3 * (y1 - y0) / (x1 - x0) + 2.0, 3.5, 11.0)))
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax, scenario, drives in zip(axes, scenarios, runs, strict=False):
        draw_scenario(ax, scenario, drives)
    handles, labels = _legend_entries(axes[:n])
    if spare:
        for ax in axes[n:]:
            ax.set_axis_off()
        axes[n].legend(handles, labels, loc="center", fontsize=10, frameon=False)
    else:
        fig.legend(handles, labels, loc="outside lower center", ncol=2 if n == 1 else 3, fontsize=9, frameon=False)
    return fig


SINGLE_WIDTH_IN = 7.5


LEGEND_ORDER = ("field", "defense area", "obstacle", "paper mode's shapes", "paper mode (", "robust mode (", "start",
                "target")  # fmt: skip


def _legend_entries(axes):
    """One (handle, label) per label over ``axes``, scenes' items in :data:`LEGEND_ORDER` first."""
    entries = {}
    for ax in axes:
        handles, labels = ax.get_legend_handles_labels()
        for h, label in zip(handles, labels, strict=True):
            entries.setdefault(label, h)

    def rank(label: str) -> int:
        return next((i for i, prefix in enumerate(LEGEND_ORDER) if label.startswith(prefix)), len(LEGEND_ORDER))

    labels = sorted(entries, key=rank)  # stable: the others keep the order they were drawn in
    return [entries[label] for label in labels], labels


# ------------------------------------------------------------------------------------------ streamlines


@dataclass(frozen=True, slots=True)
class FlowPanel:
    """One panel of the streamline figure: the obstacles the flow wraps around and its sink and source."""

    title: str
    obstacles: Obstacles
    target: complex
    robot: tuple[complex, float] | None = None  # (position, heading rad): the following source sits d behind


TARGET = 1.5 + 0.2j
STREAM_EXTENT_M = (-2.0, 2.0, -1.5, 1.5)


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
    handles, labels = _legend_entries(axes)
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
        xy=_xy(z + arrow_m * np.exp(1j * theta)),
        xytext=_xy(z),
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


SOURCE_ZOOM_M = 0.22  # half-width of the inset around the robot: the source is only d = 0.03 m behind it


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


# ---------------------------------------------------------------------------------------- robust shapes

ROBUST_SCENE = {  # our corner of a Division B field: a plate, an ellipse and a robot near the defense area
    "name": "robust_shapes",
    "start": {"x": -1.3, "y": -2.5, "theta": 2.6},
    "targets": [{"x": -3.0, "y": 1.4}],
    "obstacles": [
        {"center": [-2.4, -1.7], "semi_axes": [0.45, 0.0], "angle": 0.9},
        {"center": [-2.2, 0.1], "semi_axes": [0.35, 0.15], "angle": -0.4},
        {"center": [-3.05, -1.25], "semi_axes": [0.09, 0.09], "angle": 0.0},
    ],
    "field": {"length": 9.0, "width": 6.0},
    "defense_areas": [{"center": [-4.5, 0.0], "depth": 1.0, "width": 2.0}],
    "max_time": 10.0,
}
ROBUST_VIEW_M = (-4.75, -0.9, -3.25, 1.9)  # x0, x1, y0, y1 of the scene's panel
ZOOM_HALF_M = 0.3  # the zoomed panel: this far around the plate's upper tip


def robust_figure() -> Figure:
    """The robust mode's hard and soft shapes and margin bands for one scene, and a zoom at a plate tip."""
    scenario = parse_scenario(ROBUST_SCENE)
    params = scenario.robust_params()
    model = scenario.safety_model(params.margin_m)
    fig = Figure(figsize=(12.0, 8.0), layout="constrained")
    scene, zoom = fig.subplots(1, 2, width_ratios=(1.0, 0.8))
    for ax in (scene, zoom):
        _draw_safety(ax, scenario, model)
    traj = drive(scenario, "robust")
    z = traj.trajectory.z
    scene.plot(z.real, z.imag, color=MODE_COLORS["robust"], linewidth=1.4, label="robust path (robot centre)", zorder=6)
    for p in z[:: max(len(z) // 12, 1)]:  # the robot's disc now and then: its edge may reach a hard shape, not cross
        scene.add_patch(
            Ellipse(
                _xy(p),
                2 * scenario.robot_radius_m,
                2 * scenario.robot_radius_m,
                facecolor="none",
                edgecolor=MODE_COLORS["robust"],
                linewidth=0.6,
                zorder=6,
            )
        )
    _draw_pose(scene, scenario)
    scene.set_xlim(*ROBUST_VIEW_M[:2])
    scene.set_ylim(*ROBUST_VIEW_M[2:])
    metre_axes(scene, f"robust path {traj.summary.removeprefix('robust: ')}: discs of the robot's radius along it")
    tip = complex(scenario.obstacles.center[0] + scenario.obstacles.a_m[0] * scenario.obstacles.turn[0])
    zoom.set_xlim(tip.real - ZOOM_HALF_M, tip.real + ZOOM_HALF_M)
    zoom.set_ylim(tip.imag - ZOOM_HALF_M, tip.imag + ZOOM_HALF_M)
    metre_axes(
        zoom,
        "zoom at the plate's tip: the hard ellipse contains the true R-offset,\nthe paper's (a + R, b + R) "
        "ellipse misses its end cap (ERRATA 10)",
    )
    scene.indicate_inset_zoom(zoom, edgecolor="k")
    zoom.set_aspect("equal", adjustable="box")
    scene.set_aspect("equal", adjustable="box")
    handles, labels = _legend_entries((scene, zoom))
    fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize=9, frameon=False)
    fig.suptitle(
        f"Robust mode: the shapes it keeps the robot's centre out of (team_planner.planning.robust.safety_model), "
        f"R = {scenario.robot_radius_m:g} m, margin {params.margin_m:g} m"
    )
    return fig


def _draw_safety(ax, scenario: Scenario, model) -> None:
    """Physical obstacles and limits; the hard shapes (touching one is contact), the margin band up
    to the soft shapes the flow wraps around; the true offsets as contours of the signed distance."""
    hx, hy = scenario.field_size_m[0] / 2, scenario.field_size_m[1] / 2
    add_rect(
        ax, -hx, hx, -hy, hy, facecolor=FIELD_GREEN, edgecolor="#2d6a2d", linewidth=1.5, label="field line", zorder=0.5
    )
    for centre, depth, width in scenario.defense_areas:
        add_rect(ax, *defense_rect(centre, depth, width), edgecolor="#2d6a2d", linewidth=1.5, label="defense area")
    band = {"facecolor": "#ffd59a", "edgecolor": "#e08000", "linewidth": 0.9, "linestyle": (0, (4, 2))}
    hard = {"facecolor": "#f4b3b3", "edgecolor": "#c00000", "linewidth": 1.0}
    add_shapes(ax, model.soft, label=f"soft shape: hard + margin {model.margin_m:g} m (the flow's)", zorder=1.6, **band)
    add_shapes(ax, model.hard, label="hard shape: contains the R-offset (contact)", zorder=1.7, **hard)
    add_shapes(ax, scenario.obstacles, label="physical obstacle", zorder=1.9, **PHYSICAL)
    add_shapes(
        ax,
        scenario.obstacles.inflated(scenario.robot_radius_m),
        label="paper's (a + R, b + R) ellipse",
        zorder=1.95,
        facecolor="none",
        edgecolor="#1f5fbf",
        linewidth=0.9,
        linestyle=(0, (1, 1.5)),
    )
    # the region limits for the robot's centre: hard rectangles at R, the flow's plates at R + margin
    fx, fy = model.field_half.real, model.field_half.imag
    add_rect(ax, -fx, fx, -fy, fy, edgecolor="#c00000", linewidth=1.0, label="hard limit of the centre (R)")
    for x0, x1, y0, y1 in model.defense:
        add_rect(ax, x0, x1, y0, y1, edgecolor="#c00000", linewidth=1.0)
    add_shapes(
        ax,
        model.plates,
        label="plate at R + margin (the flow's)",
        zorder=1.8,
        facecolor="none",
        edgecolor="#e08000",
        linewidth=1.0,
        linestyle=(0, (4, 2)),
    )
    _offset_contour(ax, scenario.obstacles, scenario.robot_radius_m)


def _offset_contour(ax, physical: Obstacles, radius_m: float, points: int = 500) -> None:
    """The true R-offset of the obstacles (the signed distance's level R) over the axes' view."""
    x = np.linspace(ROBUST_VIEW_M[0], ROBUST_VIEW_M[1], points)
    y = np.linspace(ROBUST_VIEW_M[2], ROBUST_VIEW_M[3], points)
    z = (x[None, :] + 1j * y[:, None]).ravel()
    distance = signed_distance(z[:, None], physical).min(axis=1).reshape(points, points)
    ax.contour(x, y, distance, levels=[radius_m], colors="k", linewidths=0.7, zorder=2.2)
    ax.plot([], [], color="k", linewidth=0.7, label=f"true R-offset (distance {radius_m:g} m)")


# ----------------------------------------------------------------------------------------------- field


def division_field(name: str) -> Field:
    """The wire's :class:`Field` of a division, as the world model builds it (goal half as wide as
    the defense area, the default robot radius)."""
    d = DIVISIONS[name]
    return Field(
        d.field_length_m,
        d.field_width_m,
        d.defense_depth_m,
        d.defense_width_m,
        d.defense_width_m / 2,
        DEFAULT_ROBOT_RADIUS_M,
    )


def field_figure(division: str = "A") -> Figure:
    """The SSL field in the planner's frame: axes, our goal side, the field's and a defense area's
    dimensions, the paper mode's plates (field shrunk, defense areas grown by R)."""
    f = division_field(division)
    hx, hy = f.length_m / 2, f.width_m / 2
    fig = Figure(figsize=(11.0, 8.2), layout="constrained")
    ax = fig.subplots()
    lines = {"edgecolor": "k", "linewidth": 1.4}
    add_rect(ax, -hx, hx, -hy, hy, facecolor=FIELD_GREEN, label="field lines", zorder=0.5, **lines)
    ax.plot([0, 0], [-hy, hy], color="k", linewidth=1.0)
    ax.add_patch(Ellipse((0, 0), 2 * CENTER_CIRCLE_RADIUS_M, 2 * CENTER_CIRCLE_RADIUS_M, facecolor="none", **lines))
    for side, color, who in ((-1, OUR_COLOR, "our goal"), (1, THEIR_COLOR, "opponents' goal")):
        gx, gw = side * hx, f.goal_width_m / 2
        add_rect(ax, *sorted((gx, gx + side * GOAL_DEPTH_M)), -gw, gw, facecolor=color, edgecolor=color, zorder=2)
        area = sorted((gx, gx - side * f.defense_depth_m))
        add_rect(ax, *area, -f.defense_width_m / 2, f.defense_width_m / 2, label="defense area", **lines)
        ax.annotate(
            f"{who} (x {'<' if side < 0 else '>'} 0)",
            (gx + side * 0.6, 0),
            rotation=90,
            ha="center",
            va="center",
            color=color,
            fontsize=11,
            fontweight="bold",
        )
    plates_style = {"facecolor": "none", "edgecolor": "#e08000", "linewidth": 1.0, "linestyle": (0, (4, 2))}
    d = DIVISIONS[division]
    add_shapes(
        ax,
        Obstacles.concat(d.boundary(f.robot_radius_m), d.defense_areas(f.robot_radius_m)),
        label=f"paper mode's plates: field shrunk, defense areas grown by R = {f.robot_radius_m:g} m",
        **plates_style,
    )
    _frame_axes(ax, 0.45 * hy)
    _dimensions(ax, f)
    ax.set_xlim(-hx - 1.0, hx + 1.4)
    ax.set_ylim(-hy - 0.8, hy + 0.3)
    metre_axes(ax)
    fig.suptitle(
        f"SSL Division {division} field in the planner's frame: origin at the centre, x towards the "
        "opponents' goal, our goal at x < 0"
    )
    fig.legend(*_legend_entries([ax]), loc="outside lower center", ncol=3, fontsize=9, frameon=False)
    return fig


OUR_COLOR, THEIR_COLOR, FRAME_COLOR = "#1f5fbf", "#d62728", "#7a0099"


def _frame_axes(ax, length_m: float) -> None:
    """The world frame's x and y directions at the origin, and a heading theta measured from +x."""
    arrow = {"arrowstyle": "-|>", "color": FRAME_COLOR, "linewidth": 2.0}
    for tip, name in ((length_m, "x"), (1j * length_m, "y")):
        ax.annotate("", xy=_xy(tip), xytext=(0, 0), arrowprops=arrow, zorder=5)
        label_at = tip + length_m * (0.1 if name == "x" else 0.1 + 0.1j) * (1 if name == "x" else -1j)
        ax.annotate(name, _xy(label_at), ha="center", va="center", color=FRAME_COLOR, fontsize=13, fontweight="bold")
    ax.plot(0, 0, marker="o", color=FRAME_COLOR, zorder=6)
    ax.annotate(
        "origin (0, 0)",
        (0, 0),
        xytext=(10, -6),
        textcoords="offset points",
        ha="left",
        va="top",
        color=FRAME_COLOR,
        fontsize=9,
    )
    theta = math.radians(35)
    heading = 0.8 * length_m * np.exp(1j * theta)
    ax.annotate("", xy=_xy(heading), xytext=(0, 0), arrowprops={**arrow, "linewidth": 1.0, "linestyle": "--"})
    ax.add_patch(Arc((0, 0), length_m, length_m, theta1=0, theta2=math.degrees(theta), color=FRAME_COLOR))
    ax.annotate(
        "θ", _xy(0.58 * length_m * np.exp(0.5j * theta)), color=FRAME_COLOR, fontsize=12, ha="center", va="center"
    )
    ax.annotate(
        "heading θ (rad), from +x\ncounter-clockwise",
        _xy(heading),
        xytext=(4, 2),
        textcoords="offset points",
        color=FRAME_COLOR,
        fontsize=9,
    )


def _dimension(ax, p0: complex, p1: complex, text: str, vertical: bool = False) -> None:
    """A dimension line from ``p0`` to ``p1`` with its text in the middle."""
    ax.annotate(
        "",
        xy=_xy(p1),
        xytext=_xy(p0),
        arrowprops={"arrowstyle": "<|-|>", "color": "k", "shrinkA": 0, "shrinkB": 0, "linewidth": 0.9},
    )
    ax.annotate(
        text,
        _xy((p0 + p1) / 2),
        ha="center",
        va="center",
        fontsize=10,
        rotation=90 if vertical else 0,
        bbox={"boxstyle": "round,pad=0.2", "facecolor": "white", "edgecolor": "none"},
    )


def _dimensions(ax, f: Field) -> None:
    """Field length and width outside the lines; our defense area's depth and width; our goal's width."""
    hx, hy = f.length_m / 2, f.width_m / 2
    half_area = f.defense_width_m / 2
    _dimension(ax, complex(-hx, -hy - 0.45), complex(hx, -hy - 0.45), f"field length {f.length_m:g} m")
    _dimension(ax, complex(hx + 1.1, -hy), complex(hx + 1.1, hy), f"field width {f.width_m:g} m", vertical=True)
    front = -hx + f.defense_depth_m
    _dimension(ax, complex(-hx, -half_area - 0.3), complex(front, -half_area - 0.3), f"depth {f.defense_depth_m:g} m")
    _dimension(
        ax,
        complex(front + 0.3, -half_area),
        complex(front + 0.3, half_area),
        f"defense area width {f.defense_width_m:g} m",
        vertical=True,
    )
    _dimension(
        ax,
        complex(-hx + 0.3, -f.goal_width_m / 2),
        complex(-hx + 0.3, f.goal_width_m / 2),
        f"goal {f.goal_width_m:g} m",
        vertical=True,
    )


# ------------------------------------------------------------------------------------------- curvature


def curvature_figure(report: dict | None = None) -> Figure:
    """The tables of docs/curvature.md as plots, from :func:`team_planner.benchmarks.curvature.measure`."""
    report = curvature.measure(quick=False, jobs=1) if report is None else report
    fig = Figure(figsize=(14.0, 8.4), layout="constrained")
    axes = fig.subplots(2, 3)
    cells = report["ratio_by_rate"]
    rates = sorted({r["rate_hz"] for r in cells})
    colors = dict(zip(rates, ("#1f77b4", "#2ca02c", "#d62728", "#9467bd"), strict=False))
    d_m, speed_mps = report["defaults"]["d"], report["defaults"]["V"]
    for rate in rates:
        rows = sorted((r for r in cells if r["rate_hz"] == rate and r["Qs_over_Qe"] > 0), key=lambda r: r["Qs_over_Qe"])
        q = np.array([r["Qs_over_Qe"] for r in rows])
        law = curvature.law_yaw_rate(d_m, math.pi / 2, q, 1.0, 1.0 / rate)  # D = 1 m, 90 degrees off the goal
        no_source = next(r for r in cells if r["rate_hz"] == rate and r["Qs_over_Qe"] == 0)
        style = {"color": colors[rate], "marker": "o", "markersize": 4}
        _measured_and_law(axes[0, 0], q, [r["max_yaw_radps"] for r in rows], law, f"{rate:g} Hz", style)
        axes[0, 0].axhline(no_source["max_yaw_radps"], color=colors[rate], linestyle=":", linewidth=1.0)
        _measured_and_law(axes[0, 1], q, [r["min_radius_m"] for r in rows], speed_mps / law, f"{rate:g} Hz", style)
        axes[0, 1].axhline(no_source["min_radius_m"], color=colors[rate], linestyle=":", linewidth=1.0)
        axes[0, 2].plot(q, [r["mean_path_over_distance"] for r in rows], label=f"{rate:g} Hz", **style)
        arrival = [r for r in rows if r["worst_is_arrival"]]
        axes[0, 0].plot(
            [r["Qs_over_Qe"] for r in arrival],
            [r["max_yaw_radps"] for r in arrival],
            marker="o",
            markersize=9,
            markerfacecolor="none",
            color=colors[rate],
            linestyle="none",
        )
    _annotate_curvature(axes[0], sorted({r["Qs_over_Qe"] for r in cells if r["Qs_over_Qe"] > 0}))
    _step_size_panel(axes[1, 0], report["step_size"])
    _sweep_panel(axes[1, 1], report["one_at_a_time"]["d"], "d", "source distance d (m)", report["defaults"])
    _sweep_panel(axes[1, 2], report["one_at_a_time"]["V"], "V", "speed V (m/s)", report["defaults"])
    n = len(report["scenarios"])
    fig.suptitle(
        f"Curvature of the paper mode (team-planner bench curvature): worst case over {n} turning "
        f"scenarios per point; defaults Qs/Qe 0.15, d {d_m:g} m, V {speed_mps:g} m/s, 128 Hz"
    )
    return fig


def _measured_and_law(ax, q, measured, law, label: str, style: dict) -> None:
    ax.plot(q, measured, label=f"{label} measured", **style)
    ax.plot(q, law, color=style["color"], linestyle="--", linewidth=0.9, label=f"{label} law (D = 1 m)")


def plain_log_ticks(axis, ticks=None) -> None:
    """Log-scale ticks written as plain numbers (0.05, 20), not powers of ten; ``ticks``: where."""
    if ticks is not None:
        axis.set_ticks(ticks)
    else:  # 1-2-5 steps: a log axis spanning less than two decades still gets a few labels
        axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
    axis.set_minor_formatter(NullFormatter())


def _annotate_curvature(axes, ratios) -> None:
    yaw, radius, path = axes
    for ax in axes:
        ax.set_xscale("log")
        plain_log_ticks(ax.xaxis, ratios)
        ax.set_xlabel("source ratio Qs/Qe")
        ax.grid(True, which="both", alpha=0.3)
    yaw.set_yscale("log")
    yaw.set_ylabel("max |yaw rate| (rad/s)")
    yaw.set_title(
        "max yaw rate against Qs/Qe; law d / ((Qs/Qe) D h)\n(dotted: no source; ring: peak on arrival)", fontsize=10
    )
    radius.set_yscale("log")
    radius.set_ylabel("min turning radius (m)")
    radius.set_title("min turning radius; law (Qs/Qe) V h D / d\n(dotted: no source)", fontsize=10)
    path.set_yscale("log")
    path.set_ylabel("path length / straight distance")
    path.set_title("mean path length over the straight distance", fontsize=10)
    for ax in axes:
        plain_log_ticks(ax.yaxis)
        ax.legend(fontsize=7.5, ncol=1 if ax is path else 2)


def _step_size_panel(ax, rows) -> None:
    for ratio, color in ((0.0, "#7f7f7f"), (0.15, "#1f77b4")):
        sub = sorted((r for r in rows if r["Qs_over_Qe"] == ratio), key=lambda r: r["rate_hz"])
        label = "no source" if ratio == 0 else f"Qs/Qe {ratio:g}"
        ax.plot([r["rate_hz"] for r in sub], [r["max_yaw_radps"] for r in sub], marker="o", color=color, label=label)
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    plain_log_ticks(ax.xaxis, [r["rate_hz"] for r in rows if r["Qs_over_Qe"] == 0])
    plain_log_ticks(ax.yaxis)
    ax.set_xlabel("planner rate 1/h (Hz)")
    ax.set_ylabel("max |yaw rate| (rad/s)")
    ax.set_title(
        "step size (obstacle scenarios): with the source\nthe peak doubles with the rate (ERRATA 7)", fontsize=10
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)


def _sweep_panel(ax, rows, key: str, xlabel: str, defaults: dict) -> None:
    """One parameter at a time around the defaults: the max yaw rate (left) and min radius (right)."""
    x = [r[key] for r in rows]
    ax.plot(x, [r["max_yaw_radps"] for r in rows], marker="o", color="#1f77b4", label="max yaw rate (rad/s)")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("max |yaw rate| (rad/s)", color="#1f77b4")
    ax.set_ylim(0, 1.15 * max(r["max_yaw_radps"] for r in rows))
    twin = ax.twinx()
    twin.plot(x, [r["min_radius_m"] for r in rows], marker="s", color="#d62728", label="min radius (m)")
    twin.set_ylabel("min turning radius (m)", color="#d62728")
    twin.set_ylim(0, 1.15 * max(r["min_radius_m"] for r in rows))
    ax.axvline(defaults[key], color="k", linestyle=":", linewidth=0.8)
    ax.set_title(f"{key} alone, the rest at the defaults (dotted)", fontsize=10)
    ax.grid(True, alpha=0.3)


# ----------------------------------------------------------------------------------------------- all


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

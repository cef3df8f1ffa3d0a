"""The robust mode's hard and soft shapes and margin bands for one scene, and a zoom at a plate's tip
(the ``robust`` figure), from :meth:`Scenario.safety_model`."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse

from team_planner.cli.figures.draw import (
    FIELD_GREEN,
    PHYSICAL,
    add_rect,
    add_shapes,
    defense_rect,
    legend_entries,
    metre_axes,
    xy,
)
from team_planner.cli.figures.scenarios import MODE_COLORS, draw_pose, drive
from team_planner.planning.obstacles import Obstacles, signed_distance
from team_planner.planning.scenario import Scenario, parse_scenario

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
                xy(p),
                2 * scenario.robot_radius_m,
                2 * scenario.robot_radius_m,
                facecolor="none",
                edgecolor=MODE_COLORS["robust"],
                linewidth=0.6,
                zorder=6,
            )
        )
    draw_pose(scene, scenario)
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
    handles, labels = legend_entries((scene, zoom))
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

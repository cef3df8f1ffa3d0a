"""The SSL field in the planner's frame (the ``field`` figure): axes, our goal side, the field's and a
defense area's dimensions, the paper mode's plates."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Arc, Ellipse

from team_planner.cli.figures.draw import FIELD_GREEN, add_rect, add_shapes, legend_entries, metre_axes, xy
from team_planner.planning.obstacles import DEFAULT_ROBOT_RADIUS_M, DIVISIONS, Obstacles
from team_planner.planning.protocol import Field
from team_planner.recorder.layout import CENTER_CIRCLE_RADIUS_M, GOAL_DEPTH_M

OUR_COLOR, THEIR_COLOR, FRAME_COLOR = "#1f5fbf", "#d62728", "#7a0099"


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
    fig.legend(*legend_entries([ax]), loc="outside lower center", ncol=3, fontsize=9, frameon=False)
    return fig


def _frame_axes(ax, length_m: float) -> None:
    """The world frame's x and y directions at the origin, and a heading theta measured from +x."""
    arrow = {"arrowstyle": "-|>", "color": FRAME_COLOR, "linewidth": 2.0}
    for tip, name in ((length_m, "x"), (1j * length_m, "y")):
        ax.annotate("", xy=xy(tip), xytext=(0, 0), arrowprops=arrow, zorder=5)
        label_at = tip + length_m * (0.1 if name == "x" else 0.1 + 0.1j) * (1 if name == "x" else -1j)
        ax.annotate(name, xy(label_at), ha="center", va="center", color=FRAME_COLOR, fontsize=13, fontweight="bold")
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
    ax.annotate("", xy=xy(heading), xytext=(0, 0), arrowprops={**arrow, "linewidth": 1.0, "linestyle": "--"})
    ax.add_patch(Arc((0, 0), length_m, length_m, theta1=0, theta2=math.degrees(theta), color=FRAME_COLOR))
    ax.annotate(
        "θ", xy(0.58 * length_m * np.exp(0.5j * theta)), color=FRAME_COLOR, fontsize=12, ha="center", va="center"
    )
    ax.annotate(
        "heading θ (rad), from +x\ncounter-clockwise",
        xy(heading),
        xytext=(4, 2),
        textcoords="offset points",
        color=FRAME_COLOR,
        fontsize=9,
    )


def _dimension(ax, p0: complex, p1: complex, text: str, vertical: bool = False) -> None:
    """A dimension line from ``p0`` to ``p1`` with its text in the middle."""
    ax.annotate(
        "",
        xy=xy(p1),
        xytext=xy(p0),
        arrowprops={"arrowstyle": "<|-|>", "color": "k", "shrinkA": 0, "shrinkB": 0, "linewidth": 0.9},
    )
    ax.annotate(
        text,
        xy((p0 + p1) / 2),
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

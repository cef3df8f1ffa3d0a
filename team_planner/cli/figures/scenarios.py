"""Scenarios with each mode's path: a scenario run as ``team-planner plot`` (and ``plan``) runs it,
drawn to scale with its field, obstacles, start pose and targets (the ``examples`` figure)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from team_planner.cli.figures.draw import (
    FIELD_GREEN,
    INFLATED,
    PHYSICAL,
    add_rect,
    add_shapes,
    defense_rect,
    legend_entries,
    metre_axes,
    robot_disc,
    xy,
)
from team_planner.planning.scenario import Scenario, Trajectory, run, summarize

PATH_MODES = ("paper", "robust")
MODE_COLORS = {"paper": "#1f5fbf", "robust": "#d62728"}
MODE_LABELS = {"paper": "paper mode (Algorithm 1 as printed)", "robust": "robust mode (what the team runs)"}
SINGLE_WIDTH_IN = 7.5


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
            ax.annotate("", xy=xy(c + v), xytext=xy(c), arrowprops={"arrowstyle": "->", "color": "#404040"})
    paths = [d.trajectory.z for d in drives if d.trajectory is not None]
    for d in drives:
        if d.trajectory is not None:
            z = d.trajectory.z
            ax.plot(z.real, z.imag, color=MODE_COLORS[d.mode], linewidth=1.4, label=MODE_LABELS[d.mode], zorder=4)
    x0, x1, y0, y1 = view(scenario, paths)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    draw_pose(ax, scenario)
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


def draw_pose(ax, scenario: Scenario) -> None:
    """Start (a disc of the robot's radius and its heading) and the targets, numbered if several."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    arrow_m = 0.08 * max(x1 - x0, y1 - y0, 1.0)
    z, heading = scenario.start_z, np.exp(1j * scenario.start_theta_rad)
    ax.add_patch(robot_disc(z, scenario.robot_radius_m))
    ax.annotate(
        "",
        xy=xy(z + arrow_m * heading),
        xytext=xy(z),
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
            ax.annotate(str(i), xy(p), xytext=(5, 5), textcoords="offset points", fontsize=8, zorder=6)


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
    handles, labels = legend_entries(axes[:n])
    if spare:
        for ax in axes[n:]:
            ax.set_axis_off()
        axes[n].legend(handles, labels, loc="center", fontsize=10, frameon=False)
    else:
        fig.legend(handles, labels, loc="outside lower center", ncol=2 if n == 1 else 3, fontsize=9, frameon=False)
    return fig

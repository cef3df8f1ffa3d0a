"""The tables of docs/curvature.md as plots (the ``curvature`` figure), from
:func:`team_planner.benchmarks.curvature.measure`."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from team_planner.benchmarks import curvature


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

"""What every figure of ``team-planner plot`` draws with: obstacles and rectangles to scale, metre
axes, the robot's disc, one legend over several panels, and the small PNG writer."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse, Rectangle

from team_planner.planning.obstacles import Obstacles

DPI = 100
PALETTE_COLORS = 128  # an octree palette keeps small marks' own colours (median cut merged them)
PHYSICAL = {"facecolor": "#9a9a9a", "edgecolor": "#404040", "linewidth": 0.8}  # obstacles as they are
INFLATED = {"facecolor": "none", "edgecolor": "#404040", "linewidth": 0.8, "linestyle": (0, (3, 2))}
PLATE_WIDTH = 2.2  # points: a plate has no thickness, the line must still be seen
FIELD_GREEN = "#dcebd5"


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


def robot_disc(z: complex, radius_m: float, zorder: float = 5) -> Ellipse:
    """The robot as a white disc of its radius at ``z``."""
    return Ellipse(xy(z), 2 * radius_m, 2 * radius_m, facecolor="white", edgecolor="k", linewidth=1.0, zorder=zorder)


def xy(z: complex) -> tuple[float, float]:
    return float(np.real(z)), float(np.imag(z))


LEGEND_ORDER = ("field", "defense area", "obstacle", "paper mode's shapes", "paper mode (", "robust mode (", "start",
                "target")  # fmt: skip


def legend_entries(axes):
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

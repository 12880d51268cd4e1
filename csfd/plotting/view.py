"""The figure of `csfd view --snapshot`: the view's scene seen from above, drawn from the
same entities the Foxglove server sends (csfd.view.scene), so the figure shows what a
Foxglove 3D panel looking down on the field shows."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Final

import matplotlib.pyplot as plt
from matplotlib.axes import Axes
from matplotlib.patches import Circle, FancyArrow, Rectangle

from csfd.model.field import FieldGeometry
from csfd.plotting import save
from csfd.plotting.roles import READABLE_LABEL
from csfd.view.scene import Entity, Scene

# A line `width_m` wide is drawn this many points wide per metre (the figure's scale, about).
_POINTS_PER_M: Final = 40.0
_MIN_LINE_PT: Final = 0.6


def _line_pt(width_m: float) -> float:
    return max(_MIN_LINE_PT, width_m * _POINTS_PER_M)


def draw_entity(ax: Axes, e: Entity) -> None:
    """One entity, its primitives in Foxglove's stacking: boxes, lines, discs, arrows, text."""
    for b in e.boxes:
        corner = (b.centre[0] - b.size_x_m / 2, b.centre[1] - b.size_y_m / 2)
        ax.add_patch(Rectangle(corner, b.size_x_m, b.size_y_m, color=b.colour, zorder=1))
    for p in e.lines:
        if p.dashed:
            for (x0, y0), (x1, y1) in zip(p.points[::2], p.points[1::2], strict=False):
                ax.plot([x0, x1], [y0, y1], color=p.colour, lw=_line_pt(p.width_m), ls=":",
                        zorder=3)  # fmt: skip
            continue
        points = (*p.points, p.points[0]) if p.closed and p.points else p.points
        ax.plot([x for x, _ in points], [y for _, y in points], color=p.colour,
                lw=_line_pt(p.width_m), zorder=2 if e.id.startswith("field/") else 4)  # fmt: skip
    for d in e.discs:
        ax.add_patch(Circle(d.centre, d.radius_m, color=d.colour, zorder=5 if d.sphere else 3))
    for a in e.arrows:
        dx, dy = a.length_m * math.cos(a.heading_rad), a.length_m * math.sin(a.heading_rad)
        ax.add_patch(FancyArrow(a.start[0], a.start[1], dx, dy, width=0.03, head_width=0.12,
                                head_length=0.1, length_includes_head=True, color=a.colour,
                                zorder=6))  # fmt: skip
    above = e.id.startswith("truth/")  # the true pose's name above, the belief's below
    for t in e.labels:
        ax.text(t.position[0], t.position[1] + (0.3 if above else -0.32), t.text,
                ha="center", va="bottom" if above else "top", fontsize=6 if above else 7,
                zorder=7, clip_on=False, **READABLE_LABEL)  # fmt: skip


def plot_scene(scene: Scene, fg: FieldGeometry, path: Path, title: str = "") -> None:
    """`scene` from above, on the field's extent, written to `path`."""
    fig, ax = plt.subplots(figsize=(10, 6.4))
    for e in scene.entities:
        draw_entity(ax, e)
    margin = fg.goal_depth_m + 0.2
    ax.set_xlim(-fg.half_length_m - margin, fg.half_length_m + margin)
    ax.set_ylim(-fg.half_width_m - 0.3, fg.half_width_m + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, towards the opponent goal)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or "csfd view: the scene as the Foxglove server sends it", loc="left")
    fig.tight_layout()
    save(fig, path, dpi=110, bbox_inches="tight")

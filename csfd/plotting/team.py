"""The figure of `csfd team watch --plot`: the team as its messages show it."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
from matplotlib.patches import Circle

from csfd.model.field import FieldGeometry
from csfd.plotting import save
from csfd.plotting.roles import ROLE_COLOURS, draw_field


def plot_team(snap: dict[str, Any], fg: FieldGeometry, path: Path) -> None:
    """The team as its messages show it: each robot in its role's colour with its heading,
    and the ball where each robot believes it is."""
    fig, ax = plt.subplots(figsize=(9, 5.6))
    draw_field(ax, fg)
    colours = {role.value: colour for role, colour in ROLE_COLOURS.items()}
    for name, r in snap["robots"].items():
        if r["pose"] is None:
            continue
        x, y, th = r["pose"]
        colour = colours.get(r["role"] or "", "black")
        ax.add_patch(Circle((x, y), fg.robot_radius_m, color=colour, alpha=0.8))
        ax.annotate("", (x + 0.45 * math.cos(th), y + 0.45 * math.sin(th)), (x, y),
                    arrowprops={"arrowstyle": "->", "color": "k"})  # fmt: skip
        ax.text(x, y - fg.robot_radius_m - 0.18, f"{name}\n{r['role'] or '-'}", ha="center",
                va="top", fontsize=8)  # fmt: skip
        if r["ball"] is not None:
            bx, by = r["ball"]
            ax.plot([x, bx], [y, by], color=colour, lw=0.6, ls=":")
            ax.add_patch(Circle((bx, by), fg.ball_radius_m, color="orange", alpha=0.6))
    ax.set_title(f"team {snap['team']}: roles and ball sightings from the team's messages")
    fig.tight_layout()
    save(fig, path, dpi=110)

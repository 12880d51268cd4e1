"""The figure of `csfd team watch --plot`: the team as its messages show it."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
from matplotlib.patches import Circle

from csfd.model.field import FieldGeometry
from csfd.plotting import save
from csfd.plotting.roles import READABLE_LABEL, ROLE_COLOURS, draw_field


def plot_team(snap: dict[str, Any], fg: FieldGeometry, opponent_goal: str, path: Path) -> None:
    """The team as its messages show it: each robot in its role's colour with its heading,
    and the ball where each robot believes it is."""
    fig, ax = plt.subplots(figsize=(9, 5.6))
    draw_field(ax, fg, opponent_goal)
    colours = {role.value: colour for role, colour in ROLE_COLOURS.items()}
    sightings = 0
    for name, r in snap["robots"].items():
        if r["pose"] is None:
            continue
        x, y, th = r["pose"]
        colour = colours.get(r["role"] or "", "black")
        ax.add_patch(Circle((x, y), fg.robot_radius_m, color=colour, alpha=0.8))
        ax.annotate("", (x + 0.45 * math.cos(th), y + 0.45 * math.sin(th)), (x, y),
                    arrowprops={"arrowstyle": "->", "color": "k"})  # fmt: skip
        ax.text(x, y - fg.robot_radius_m - 0.18, f"{name}\n{r['role'] or '-'}", ha="center",
                va="top", fontsize=8, clip_on=False, **READABLE_LABEL)  # fmt: skip
        if r["ball"] is not None:
            bx, by = r["ball"]
            sightings += 1
            ax.plot([x, bx], [y, by], color=colour, lw=0.8, ls=":")
            ax.add_patch(Circle((bx, by), fg.ball_radius_m, color="orange", ec="k", lw=0.5))
    if sightings:
        ax.plot([], [], "o", color="orange", mec="k", label="ball, where a robot sees it")
        ax.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
    else:
        ax.text(0.0, fg.half_width_m - 0.3, "no ball seen", ha="center", va="top", fontsize=10,
                **READABLE_LABEL)  # fmt: skip
    ax.set_xlabel("x (m, towards the opponent goal)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"team {snap['team']}: roles and ball sightings from the team's messages",
                 loc="left")  # fmt: skip
    fig.tight_layout()
    save(fig, path, dpi=110, bbox_inches="tight")

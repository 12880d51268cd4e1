"""Pictures for `csfd roles`: the potential fields of the three field roles (like the
paper's figures 7-9: dark cells undesirable, light cells desirable, the resulting position
marked white); the role colours and the field drawing the other role pictures share."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import patheffects
from matplotlib.axes import Axes
from matplotlib.patches import Circle, Rectangle

from csfd.config import load_layers
from csfd.coordination.scenario import Scenario, ScenarioResult
from csfd.errors import ConfigError
from csfd.model.field import FieldGeometry
from csfd.model.roles import FIELD_ROLES, Role
from csfd.plotting import save

ROLE_COLOURS = {
    Role.GOALKEEPER: "tab:gray",
    Role.ACTIVE: "tab:red",
    Role.STRATEGIC: "tab:blue",
    Role.SUPPORT: "tab:green",
}


# A label readable on any background (the grey field, a goal's colour): black on a white halo.
READABLE_LABEL: dict[str, Any] = {
    "color": "k",
    "path_effects": [patheffects.withStroke(linewidth=2.5, foreground="w")],
}
# How each goal colour is drawn.
GOAL_COLOURS = {"yellow": "gold", "blue": "royalblue"}


def configured_opponent_goal(config_dir: Path) -> str:
    """The colour of the goal we attack, `[vision] opponent_goal`: the one source of which
    goal is whose (the camera and the synthetic renderer read it too). Our frame always has
    the opponent goal at +x."""
    merged, origin = load_layers(config_dir, None)
    colour = merged.get("vision", {}).get("opponent_goal")
    if colour not in GOAL_COLOURS:
        file = origin.get("vision.opponent_goal", str(config_dir / "defaults.toml"))
        raise ConfigError(file, "vision.opponent_goal", f"one of {', '.join(GOAL_COLOURS)}")
    return str(colour)


def draw_field(ax: Axes, fg: FieldGeometry, opponent_goal: str) -> None:
    """The walled field with its goals: the opponent goal (`opponent_goal`'s colour) at +x,
    our own goal (the other colour) at -x."""
    hx, hy = fg.half_length_m, fg.half_width_m
    ax.add_patch(Rectangle((-hx, -hy), fg.length_m, fg.width_m, fill=False, lw=1.5))
    ax.plot([0, 0], [-hy, hy], color="k", lw=0.5)
    ax.add_patch(Circle((0, 0), fg.centre_circle_radius_m, fill=False, lw=0.5))
    (own,) = (c for c in GOAL_COLOURS if c != opponent_goal)
    for sign, goal in ((-1, own), (1, opponent_goal)):
        colour = GOAL_COLOURS[goal]
        ax.add_patch(
            Rectangle(
                (sign * hx if sign > 0 else -hx - fg.goal_depth_m, -fg.goal_width_m / 2),
                fg.goal_depth_m,
                fg.goal_width_m,
                color=colour,
            )
        )
    ax.set_xlim(-hx - fg.goal_depth_m - 0.1, hx + fg.goal_depth_m + 0.1)
    ax.set_ylim(-hy - 0.1, hy + 0.1)
    ax.set_aspect("equal")


def plot_fields(
    res: ScenarioResult, scn: Scenario, fg: FieldGeometry, opponent_goal: str, path: Path
) -> None:
    """Three panels, one per field role, from the view robot's perspective."""
    fig, axes = plt.subplots(1, 3, figsize=(18, 4.6), constrained_layout=True)
    for ax, role in zip(axes, FIELD_ROLES, strict=True):
        f = res.fields[role]
        # Log scale, so the desirable region shows detail next to the steep repulsion.
        shade = -np.log1p(f.cost - float(np.min(f.cost)))
        ax.imshow(
            shade,
            origin="lower",
            extent=(
                float(f.xs[0]) - 0.05,
                float(f.xs[-1]) + 0.05,
                float(f.ys[0]) - 0.05,
                float(f.ys[-1]) + 0.05,
            ),
            cmap="gray",
            interpolation="nearest",
        )
        draw_field(ax, fg, opponent_goal)
        for r in scn.robot:
            d = res.decisions.get(r.name)
            colour = ROLE_COLOURS.get(d.role, "k") if d is not None else "k"
            ax.add_patch(Circle((r.x_m, r.y_m), fg.robot_radius_m, color=colour, alpha=0.9))
            ax.annotate(
                r.name + ("*" if r.name == scn.view else ""),
                (r.x_m, r.y_m + fg.robot_radius_m + 0.05),
                ha="center",
                fontsize=8,
                annotation_clip=False,
                **READABLE_LABEL,
            )
        for o in scn.opponent:
            ax.add_patch(Circle((o.x_m, o.y_m), fg.robot_radius_m, color="k", ec="w"))
        ax.add_patch(Circle((scn.ball.x_m, scn.ball.y_m), fg.ball_radius_m, color="orange"))
        ax.plot(f.target.x_m, f.target.y_m, "s", ms=9, mfc="white", mec="black")
        holder = [n for n, d in res.decisions.items() if d.role is role]
        ax.set_title(f"{role.value} position (holder: {', '.join(holder) or 'nobody'})")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    fig.suptitle(f"{scn.description} -- fields as {scn.view} sees them (light = desirable)")
    save(fig, path, dpi=90, bbox_inches="tight")

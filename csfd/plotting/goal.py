"""A goal scored: the trajectories of every robot and the ball in the seconds before it
(`python -m csfd.sim.skills_bench --match-figure`, docs/skills.md)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
from matplotlib.patches import Circle

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.plotting import save
from csfd.plotting.roles import draw_field

TEAM_COLOURS = {"us": "tab:blue", "them": "tab:red"}


@dataclass(frozen=True, slots=True)
class Frame:
    """The ground truth at one moment: each robot's (name, team, pose), and the ball."""

    t_s: float
    robots: tuple[tuple[str, str, Pose2D], ...]
    ball: Point


def plot_goal(
    frames: Sequence[Frame], fg: FieldGeometry, title: str, path: Path, opponent_goal: str
) -> None:
    """Each robot's path in its team's colour (a dot where it starts, its disc where it
    ends), the ball's in black."""
    if not frames:
        raise ValueError("no frames to plot")
    fig, ax = plt.subplots(figsize=(9, 5.6))
    draw_field(ax, fg, opponent_goal)
    names = [(name, team) for name, team, _ in frames[0].robots]
    for i, (name, team) in enumerate(names):
        poses = [f.robots[i][2] for f in frames if len(f.robots) > i and f.robots[i][0] == name]
        colour = TEAM_COLOURS.get(team, "grey")
        xs, ys = [p.x_m for p in poses], [p.y_m for p in poses]
        ax.plot(xs, ys, color=colour, lw=1.2, alpha=0.8)
        ax.plot(xs[0], ys[0], "o", color=colour, ms=3)
        ax.add_patch(Circle((xs[-1], ys[-1]), fg.robot_radius_m, color=colour, alpha=0.35))
        ax.annotate(name, (xs[-1], ys[-1]), fontsize=7, ha="center", va="center")
    ax.plot([f.ball.x_m for f in frames], [f.ball.y_m for f in frames], color="black", lw=2.0)
    ax.plot(frames[0].ball.x_m, frames[0].ball.y_m, "ko", ms=4)
    hl, hw = fg.half_length_m, fg.half_width_m
    ax.set_aspect("equal")
    ax.set_xlim(-hl - 0.7, hl + 0.7)
    ax.set_ylim(-hw - 0.3, hw + 0.3)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x (m), we attack towards +x")
    ax.set_ylabel("y (m)")
    fig.tight_layout()
    save(fig, path, dpi=110)

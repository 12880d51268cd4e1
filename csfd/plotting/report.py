"""Pictures for `csfd report --plot DIR`: each match's role timelines, a heat map of each
role's (true) positions over all matches, and the trajectories around each goal."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import PowerNorm

from csfd.coordination.stats import Tick
from csfd.gamelog.reader import MatchLog
from csfd.model.field import FieldGeometry
from csfd.model.roles import Role
from csfd.plotting import save
from csfd.plotting.roles import ROLE_COLOURS, draw_field

# Heat map cells (m).
HEAT_CELL_M = 0.25
# "Around a goal": within this distance of the goal line's centre.
GOAL_AREA_M = 2.0
_ROLES = (Role.GOALKEEPER, Role.ACTIVE, Role.STRATEGIC, Role.SUPPORT)


def role_timelines(ticks: Sequence[Tick], title: str, path: Path) -> None:
    """One row per robot: the role it held over the match (blank: down or no role)."""
    robots = sorted({s.robot for t in ticks for s in t.robots})
    fig, ax = plt.subplots(figsize=(12, 0.6 + 0.45 * max(1, len(robots))), layout="constrained")
    if ticks:
        t0 = ticks[0].t_s
        period = ticks[1].t_s - ticks[0].t_s if len(ticks) > 1 else 0.1
        for row, name in enumerate(robots):
            for role in _ROLES:
                spans = [
                    (t.t_s - t0, period)
                    for t in ticks
                    if any(s.robot == name and s.role is role for s in t.robots)
                ]
                if spans:
                    ax.broken_barh(spans, (row - 0.4, 0.8), color=ROLE_COLOURS[role],
                                   label=role.value)  # fmt: skip
    ax.set_yticks(range(len(robots)), robots)
    ax.set_xlabel("time since kick-off (s)")
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles, strict=True))
    if unique:
        ax.legend(unique.values(), unique.keys(), loc="upper right", fontsize=8, ncols=4)
    ax.set_title(title)
    save(fig, path, dpi=90)


def role_heat_maps(
    ticks: Sequence[Tick], fg: FieldGeometry, opponent_goal: str, path: Path
) -> None:
    """Where each role's holder stood (true positions), as a share of the role's time."""
    fig, axes = plt.subplots(1, len(_ROLES), figsize=(5 * len(_ROLES), 3.4), layout="constrained")
    hx, hy = fg.half_length_m, fg.half_width_m
    bins = (np.arange(-hx, hx + 1e-9, HEAT_CELL_M), np.arange(-hy, hy + 1e-9, HEAT_CELL_M))
    for ax, role in zip(axes, _ROLES, strict=True):
        xy = np.array([(s.position.x_m, s.position.y_m) for t in ticks for s in t.robots
                       if s.role is role]).reshape(-1, 2)  # fmt: skip
        counts, _, _ = np.histogram2d(xy[:, 0], xy[:, 1], bins=bins)
        share = counts / counts.sum() if counts.sum() else counts
        # A power scale: the few cells where a holder stood still do not hide the rest.
        ax.imshow(share.T, origin="lower", extent=(-hx, hx, -hy, hy), cmap="magma",
                  norm=PowerNorm(0.4), interpolation="nearest")  # fmt: skip
        draw_field(ax, fg, opponent_goal)
        ax.set_title(f"{role.value} ({len(xy) / 10.0:.0f} robot-s)")
        ax.set_xlabel("x (m)")
    axes[0].set_ylabel("y (m)")
    fig.suptitle("where each role was held (true positions; brighter = more of the time)")
    save(fig, path, dpi=90)


def goal_trajectories(
    logs: Sequence[MatchLog], fg: FieldGeometry, opponent_goal: str, path: Path
) -> None:
    """The ball's and the robots' true paths within GOAL_AREA_M of each goal."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 5), layout="constrained")
    hx = fg.half_length_m
    for ax, (sign, title) in zip(axes, ((-1.0, "our goal"), (1.0, "the opponent goal")),
                                 strict=True):  # fmt: skip
        goal = np.array([sign * hx, 0.0])
        for log in logs:
            if not log.truth:
                continue
            names = sorted({n for s in log.truth for n in s.robots})
            for name in names:
                rows = [(s.robots[name][0], s.robots[name][1]) for s in log.truth
                        if name in s.robots]  # fmt: skip
                _near_segments(ax, np.array(rows), goal,
                               "tab:red" if log.truth[0].robots[name][2] == "us" else "0.3",
                               0.6)  # fmt: skip
            ball = np.array([s.ball for s in log.truth])
            _near_segments(ax, ball, goal, "orange", 1.2)
        draw_field(ax, fg, opponent_goal)
        ax.set_xlim(sign * hx - GOAL_AREA_M - 0.2 if sign > 0 else -hx - 0.7,
                    hx + 0.7 if sign > 0 else -hx + GOAL_AREA_M + 0.2)  # fmt: skip
        ax.set_title(f"around {title}: ball (orange), ours (red), theirs (grey)")
        ax.set_xlabel("x (m)")
    axes[0].set_ylabel("y (m)")
    save(fig, path, dpi=90)


def _near_segments(ax: Axes, xy: np.ndarray, goal: np.ndarray, colour: str, lw: float) -> None:
    if xy.size == 0:
        return
    near = np.hypot(xy[:, 0] - goal[0], xy[:, 1] - goal[1]) <= GOAL_AREA_M
    # Break the line where it leaves the area (NaN rows are not drawn).
    shown = np.where(near[:, None], xy, np.nan)
    ax.plot(shown[:, 0], shown[:, 1], color=colour, lw=lw, alpha=0.7)

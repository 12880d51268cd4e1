"""Pictures for `csfd plan`, like the paper's figures 4-6: the potential in grey levels
(lower potentials darker), the obstacles, the path, and the cells the search visited
(light: steepest descent; dark: best-first search in local minima). With both planners the
visibility graph's path is dashed (figure 6b), and a second panel shows the motion model's
speed along each path."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Circle, Rectangle

from csfd.plotting import save
from planners.potential_field.planner import PotentialFieldSearch, potential_grid
from planners.registry import PLANNER_NAMES, PLANNERS

if TYPE_CHECKING:
    from csfd.scenarios.planner import Outcome, Scenario
    from planners.snapshot import PlanningSnapshot

# Colour and line style of each planner, in the registry's order.
_STYLE = dict(zip(PLANNER_NAMES, itertools.cycle((("tab:red", "-"), ("tab:blue", "--")))))
_LABEL = {name: entry.label for name, entry in PLANNERS.items()}


def draw_scenario(sc: Scenario, outcomes: list[Outcome], path: Path) -> None:
    snap = sc.snapshot
    f = snap.field
    drives = [o for o in outcomes if o.drive is not None]
    rows = 2 if drives else 1
    fig, axes = plt.subplots(
        rows,
        1,
        figsize=(9, 6.2 if rows == 2 else 4.6),
        squeeze=False,
        gridspec_kw={"height_ratios": [3, 1.3][:rows]},
    )
    ax = axes[0][0]
    _draw_potential(ax, sc, outcomes)
    _draw_scene(ax, snap)
    _draw_paths(ax, outcomes)
    _draw_robot_and_target(ax, sc)
    ax.set_xlim(-f.half_length_m - 0.1, f.half_length_m + 0.1)
    ax.set_ylim(-f.half_width_m - 0.1, f.half_width_m + 0.1)
    ax.set_aspect("equal")
    ax.set_title(
        f"{sc.name}\nlight cells: steepest descent; dark cells: best-first search", fontsize=9
    )
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), fontsize=8, ncol=1, frameon=False)
    if drives:
        _draw_speeds(axes[1][0], drives)
    fig.tight_layout()
    save(fig, path, dpi=110)


def _draw_potential(ax: Axes, sc: Scenario, outcomes: list[Outcome]) -> None:
    """The potential in grey levels and the cells the potential field's search visited."""
    snap = sc.snapshot
    grid, u, lethal = potential_grid(snap, sc.target, sc.config.potential)
    free = u[lethal == 0]
    hi = float(np.percentile(free, 97)) if free.size else float(u.max())
    lo = float(free.min()) if free.size else float(u.min())
    extent = (
        grid.x0_m,
        grid.x0_m + grid.nx * grid.cell_m,
        grid.y0_m,
        grid.y0_m + grid.ny * grid.cell_m,
    )
    ax.imshow(np.clip(u, lo, hi), origin="lower", extent=extent, cmap="gray", vmin=lo, vmax=hi)
    pf = next(
        (
            o.plan.search
            for o in outcomes
            if o.plan is not None and isinstance(o.plan.search, PotentialFieldSearch)
        ),
        None,
    )
    if pf is not None:
        overlay = np.zeros((grid.ny, grid.nx, 4))
        for cells, rgba in (
            (pf.gradient_cells, (1.0, 0.95, 0.6, 0.55)),
            (pf.wavefront_cells, (0.1, 0.1, 0.45, 0.75)),
        ):
            if cells:
                idx = np.array(cells)
                overlay[idx // grid.nx, idx % grid.nx] = rgba
        ax.imshow(overlay, origin="lower", extent=extent, interpolation="nearest")


def _draw_scene(ax: Axes, snap: PlanningSnapshot) -> None:
    """The field, the obstacles with their robot-radius margins, the ball."""
    f = snap.field
    ax.add_patch(
        Rectangle((-f.half_length_m, -f.half_width_m), f.length_m, f.width_m, fill=False, lw=1.5)
    )
    for ob in snap.obstacles:
        ax.add_patch(Circle((ob.x_m, ob.y_m), ob.radius_m, color="k", zorder=3))
        ax.add_patch(
            Circle(
                (ob.x_m, ob.y_m),
                ob.radius_m + f.robot_radius_m,
                fill=False,
                ls=":",
                lw=0.8,
                color="k",
                zorder=3,
            )
        )
    if snap.ball is not None:
        ax.add_patch(
            Circle((snap.ball.x_m, snap.ball.y_m), f.ball_radius_m, color="orange", zorder=4)
        )


def _draw_paths(ax: Axes, outcomes: list[Outcome]) -> None:
    """Each planner's path (or its error, in the legend), its raw search path and its
    adjusted target."""
    for o in outcomes:
        colour, ls = _STYLE[o.algorithm]
        if o.error is not None:
            ax.plot(
                [],
                [],
                color=colour,
                ls=ls,
                label=f"{_LABEL[o.algorithm]}: {type(o.error).__name__}",
            )
            continue
        pts = o.plan.waypoints if o.plan is not None else ()
        xy = np.array([(p.x_m, p.y_m) for p in pts])
        label = f"{_LABEL[o.algorithm]}: planned in {o.time_ms:.2f} ms"
        if o.drive is not None:
            label += f", {o.drive.length_m:.2f} m, drives in {o.drive.time_s:.1f} s"
        ax.plot(xy[:, 0], xy[:, 1], color=colour, ls=ls, lw=2, label=label, zorder=5)
        if o.plan is not None and isinstance(o.plan.search, PotentialFieldSearch):
            raw = np.array(o.plan.search.raw_xy)
            ax.plot(raw[:, 0], raw[:, 1], color=colour, lw=0.6, alpha=0.8, zorder=5)
        if o.plan is not None and o.plan.target != o.plan.requested_target:
            ax.plot(
                o.plan.target.x_m,
                o.plan.target.y_m,
                "o",
                color=colour,
                mfc="none",
                ms=9,
                zorder=6,
            )


def _draw_robot_and_target(ax: Axes, sc: Scenario) -> None:
    """The robot with its heading, the target, the previous path."""
    snap = sc.snapshot
    r, f = snap.robot, snap.field
    ax.add_patch(
        Circle((r.x_m, r.y_m), f.robot_radius_m, fill=False, color="tab:green", lw=1.5, zorder=6)
    )
    ax.arrow(
        r.x_m,
        r.y_m,
        0.35 * np.cos(r.theta_rad),
        0.35 * np.sin(r.theta_rad),
        width=0.03,
        color="tab:green",
        zorder=6,
    )
    ax.plot(sc.target.x_m, sc.target.y_m, "*", color="tab:green", ms=14, zorder=6)
    if snap.previous_path:
        prev = np.array([(p.x_m, p.y_m) for p in snap.previous_path])
        # Magenta: visible on the grey levels and in the legend (white was neither).
        ax.plot(prev[:, 0], prev[:, 1], color="m", ls="-.", lw=1.3, label="previous path", zorder=4)


def _draw_speeds(sp: Axes, drives: list[Outcome]) -> None:
    """The motion model's speed along each path."""
    for o in drives:
        assert o.drive is not None
        colour, ls = _STYLE[o.algorithm]
        sp.plot(
            o.drive.arc_length_m,
            o.drive.speed_m_s,
            color=colour,
            ls=ls,
            label=f"{_LABEL[o.algorithm]} ({o.drive.time_s:.1f} s)",
        )
    sp.set_xlabel("distance along the path (m)")
    sp.set_ylabel("speed (m/s)")
    sp.legend(fontsize=8, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=2, frameon=False)
    sp.grid(alpha=0.3)

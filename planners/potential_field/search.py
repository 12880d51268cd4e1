"""The search over one cycle's fields: steepest descent from the target to the robot, with
best-first escapes from local minima, and what surrounds it.

- `compiled_search` follows the negative gradient from the target with a visited flag per
  cell and a priority queue of (potential, cell). Arriving at a visited (or lethal) cell is a
  local minimum: a best-first wave-front search (4 neighbours in the paper; 8 by default here)
  expands the lowest cells until a cell's negative gradient leads to an unvisited cell, where
  steepest descent resumes. It runs compiled (planners.potential_field.kernels.search); a
  readable Python version of the same search lives with the tests, which check that both
  give identical plans.
- `nearest_free` moves a target that lies inside an obstacle to the nearest free cell;
  `nearest_reachable` answers an enclosed target with the reachable cell nearest to it;
  `open_escape` lets a robot that stands inside an obstacle out; `smooth` shortcuts the
  search's trace along lines of sight.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from csfd.model.geometry import Point, Pose2D
from planners.errors import NoPathFound, PlanIterationLimit
from planners.params import PotentialFieldParams
from planners.potential_field import kernels
from planners.potential_field.fields import Fields
from planners.potential_field.grid import FloatArray

# The nearest free cell to a blocked target is first looked for this many cells around it.
_NEAR_WINDOW_CELLS = 10


@dataclass(frozen=True, slots=True)
class SearchTrace:
    """What one search found: the trace robot -> target and how it got there."""

    raw_xy: tuple[tuple[float, float], ...]
    local_minima: int
    gradient_steps: int
    wavefront_expansions: int
    # Flat cell indices in the order the two modes visited them (descent, best-first).
    gradient_cells: tuple[int, ...]
    wavefront_cells: tuple[int, ...]


# A search from the target (in its cell) down to the robot's cell (goal_cell), given the
# fields, the flat collision grid, the robot's pose, the target, target_cell, goal_cell and
# the parameters. It returns None when the target's free region does not contain the robot
# and raises PlanIterationLimit past `params.max_iterations`.
Search = Callable[
    [Fields, npt.NDArray[np.uint8], Pose2D, Point, int, int, PotentialFieldParams],
    SearchTrace | None,
]


def heading_cutoff_m(params: PotentialFieldParams) -> float:
    """Beyond 6 decay lengths the heading term is below 0.25 % of k_heading: left out."""
    return 6.0 * params.heading_decay_m if params.k_heading > 0.0 else 0.0


def compiled_search(
    fields: Fields,
    lethal: npt.NDArray[np.uint8],
    robot: Pose2D,
    target: Point,
    target_cell: int,
    goal_cell: int,
    params: PotentialFieldParams,
) -> SearchTrace | None:
    """The search in machine code (kernels.search); `lethal` is the flat collision grid."""
    p = params
    g = fields.grid
    n = g.nx * g.ny
    parent = np.full(n, kernels.UNVISITED, dtype=np.int64)
    posx = np.empty(n)
    posy = np.empty(n)
    order = np.empty(n, dtype=np.int64)
    mode = np.empty(n, dtype=np.uint8)
    status, minima, steps, expansions, count = kernels.search(
        fields.static[0].ravel(),
        fields.static[1].ravel(),
        fields.static[2].ravel(),
        lethal,
        g.nx,
        g.ny,
        g.cell_m,
        g.x0_m,
        g.y0_m,
        robot.x_m,
        robot.y_m,
        math.cos(robot.theta_rad),
        math.sin(robot.theta_rad),
        p.k_att,
        p.k_heading,
        p.heading_decay_m,
        heading_cutoff_m(p),
        p.same_cell_steps,
        p.max_iterations,
        p.wavefront_neighbours,
        target.x_m,
        target.y_m,
        target_cell,
        goal_cell,
        parent,
        posx,
        posy,
        order,
        mode,
    )
    if status == kernels.ITERATION_LIMIT:
        raise PlanIterationLimit(f"the search exceeded {p.max_iterations} iterations")
    if status == kernels.EXHAUSTED:
        return None
    visited = order[:count]
    kinds = mode[:count]
    return SearchTrace(
        _trace(parent, posx, posy, robot, target, target_cell, goal_cell),
        minima,
        steps,
        expansions,
        tuple(visited[kinds == 0].tolist()),
        tuple(visited[kinds == 1].tolist()),
    )


def _trace(
    parent: npt.NDArray[np.int64],
    posx: FloatArray,
    posy: FloatArray,
    robot: Pose2D,
    target: Point,
    target_cell: int,
    goal_cell: int,
) -> tuple[tuple[float, float], ...]:
    """The search's positions robot -> target: parent pointers run from the robot's cell
    back to the target."""
    out = [(robot.x_m, robot.y_m)]
    k = int(parent[goal_cell]) if goal_cell != target_cell else -1
    while k >= 0:
        out.append((float(posx[k]), float(posy[k])))
        k = int(parent[k])
    if goal_cell == target_cell or out[-1] != (target.x_m, target.y_m):
        out.append((target.x_m, target.y_m))
    return tuple(out)


def open_escape(fields: Fields, robot: Point, escape_radius_m: float) -> None:
    """A robot in collision may leave through cells no deeper in than its own: opens them in
    `fields.lethal` (which belongs to this cycle)."""
    g = fields.grid
    si, sj = divmod(g.cell_of(robot.x_m, robot.y_m), g.nx)
    own = fields.clearance[si, sj]
    h = math.ceil(escape_radius_m / g.cell_m) + 1
    i0, i1 = max(si - h, 0), min(si + h + 1, g.ny)
    j0, j1 = max(sj - h, 0), min(sj + h + 1, g.nx)
    near = np.hypot(fields.x_m[i0:i1, j0:j1] - robot.x_m, fields.y_m[i0:i1, j0:j1] - robot.y_m)
    ok = (near <= escape_radius_m) & (fields.clearance[i0:i1, j0:j1] >= own - 1e-9)
    window = fields.lethal[i0:i1, j0:j1]
    window[ok] = 0
    fields.lethal[si, sj] = 0


def nearest_free(fields: Fields, target: Point) -> int:
    """The free cell whose centre is nearest to the target (which lies inside an obstacle
    or the wall band): looked for in a window around it, then on the whole grid."""
    g = fields.grid
    lethal = fields.lethal
    ti, tj = divmod(g.cell_of(target.x_m, target.y_m), g.nx)
    for h in (_NEAR_WINDOW_CELLS, max(g.nx, g.ny)):
        i0, i1 = max(ti - h, 0), min(ti + h + 1, g.ny)
        j0, j1 = max(tj - h, 0), min(tj + h + 1, g.nx)
        free = lethal[i0:i1, j0:j1] == 0
        if not free.any():
            continue
        d = np.hypot(fields.x_m[i0:i1, j0:j1] - target.x_m, fields.y_m[i0:i1, j0:j1] - target.y_m)
        k = int(np.argmin(np.where(free, d, np.inf)))
        wi, wj = divmod(k, j1 - j0)
        # A nearer free cell outside the window would be farther than the window's edge.
        if h >= max(g.nx, g.ny) or d.flat[k] <= h * g.cell_m:
            return (i0 + wi) * g.nx + (j0 + wj)
    raise NoPathFound("no cell of the field is free")


def nearest_reachable(
    fields: Fields, start_cell: int, robot: Point, goal: Point, wavefront_neighbours: int
) -> int:
    """The cell of the robot's free region nearest to an unreachable goal."""
    g = fields.grid
    structure = np.ones((3, 3), dtype=bool) if wavefront_neighbours == 8 else None
    labels, _ = ndimage.label(fields.lethal == 0, structure=structure)
    si, sj = divmod(start_cell, g.nx)
    mine = labels == labels[si, sj]
    d = np.hypot(fields.x_m - goal.x_m, fields.y_m - goal.y_m)
    d = np.where(mine, d, np.inf)
    k = int(np.argmin(d))
    own = robot.distance_to(goal)
    if k == start_cell or float(d.flat[k]) >= own - 1e-9:
        raise NoPathFound("the robot is boxed in: no free cell nearer to the target can be reached")
    return k


def smooth(raw: FloatArray, discs: FloatArray, clearance_m: float) -> FloatArray:
    """Greedy line-of-sight shortcutting (kernels.smooth).

    From each kept vertex jump to the farthest later vertex whose straight segment keeps
    at least min(clearance_m, the raw path's smallest clearance in between) from every
    contact disc; the walls need no test (the free area is a convex rectangle).
    """
    n = raw.shape[0]
    if discs.shape[0] == 0:
        return raw[[0, n - 1]]
    keep = np.empty(n, dtype=np.int64)
    count = kernels.smooth(raw, discs, clearance_m, keep)
    result: FloatArray = raw[keep[:count]]
    return result

"""The benchmark's baseline: Dijkstra on the same 10 cm grid (scipy.sparse.csgraph).

8-connected, edge lengths cell and cell * sqrt(2), over the cells the potential-field planner
considers free (obstacles grown to contact plus the cell margin). It gives the grid's shortest
path, against which the potential-field paths are measured, and a time to compare with.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from csfd.model.geometry import Point
from planners.errors import NoPathFound
from planners.potential_field.grid import GridShape
from planners.potential_field.planner import PotentialFieldPlanner
from planners.snapshot import PlanningSnapshot

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class GridPath:
    waypoints: tuple[Point, ...]  # robot, cell centres, target
    length_m: float  # along the cell centres, robot and target joined to their cells


@functools.lru_cache(maxsize=8)
def _lattice(grid: GridShape) -> tuple[IntArray, IntArray, FloatArray]:
    """All 8-neighbour edges (u < v) of the grid and their lengths."""
    nx, ny, c = grid.nx, grid.ny, grid.cell_m
    idx = np.arange(nx * ny).reshape(ny, nx)
    us, vs, ws = [], [], []
    for di, dj in ((0, 1), (1, 0), (1, 1), (1, -1)):
        i0, i1 = max(0, -di), ny - max(0, di)
        j0, j1 = max(0, -dj), nx - max(0, dj)
        a = idx[i0:i1, j0:j1]
        b = idx[i0 + di : i1 + di, j0 + dj : j1 + dj]
        us.append(a.ravel())
        vs.append(b.ravel())
        ws.append(np.full(a.size, c * math.hypot(di, dj)))
    return np.concatenate(us), np.concatenate(vs), np.concatenate(ws)


def grid_dijkstra(
    planner: PotentialFieldPlanner, snapshot: PlanningSnapshot, target: Point
) -> GridPath:
    """The shortest 8-connected grid path from the robot to `target` (free cells only)."""
    g = planner.grid
    fl = planner.fields(snapshot, target)
    free = fl.lethal.ravel() == 0
    start = g.cell_of(snapshot.robot.x_m, snapshot.robot.y_m)
    goal = g.cell_of(target.x_m, target.y_m)
    free[start] = True
    if not free[goal]:
        raise NoPathFound("the target cell is not free")
    u, v, w = _lattice(g)
    keep = free[u] & free[v]
    n = g.nx * g.ny
    graph = csr_matrix((w[keep], (u[keep], v[keep])), shape=(n, n))
    dist, pred = dijkstra(graph, directed=False, indices=start, return_predecessors=True)
    if not math.isfinite(dist[goal]):
        raise NoPathFound("the grid has no path from the robot to the target")
    cells = [goal]
    while cells[-1] != start:
        cells.append(int(pred[cells[-1]]))
    cells.reverse()
    pts = [snapshot.robot.point] + [g.centre(k) for k in cells[1:-1]] + [target]
    length = sum(a.distance_to(b) for a, b in zip(pts, pts[1:], strict=False))
    return GridPath(tuple(pts), length)

"""The CS Freiburg 2001 path planner: potential fields combined with cell decomposition.

Paper section 4 (after A. Topor's method), made concrete by
shared/reference/planning_team.md sections 2.1-2.6 (the paper gives no shapes or gains):

- The field is cut into square cells (10 cm); positions stay floating point.
- The potential is a sum of attraction (conic, centred on the ROBOT: the search runs from the
  target down to the robot), repulsion from the other players, optionally from the ball, from
  the walls, a field that prefers the robot's current heading, and a virtual lane ahead of a
  ball-owning teammate.
- The object-fixed parts are summed from precomputed per-object tables (potential and
  gradient, tabulated per 5 mm sub-cell offset and pasted into the grid); the
  robot-centred parts (attraction, heading) are evaluated in closed form at the few points the
  search visits.
- The search follows the negative gradient from the target with a visited flag per cell and a
  priority queue of (potential, cell). Arriving at a visited (or lethal) cell is a local
  minimum: a best-first wave-front search (4 neighbours in the paper; 8 by default here)
  expands the lowest cells until
  a cell's negative gradient leads to an unvisited cell, where steepest descent resumes.
- The hysteresis shift moves each obstacle's potential centre away from last cycle's path, so
  the search keeps passing on the same side; the collision test uses the true centre.
- Around the paper: greedy line-of-sight smoothing, a start inside an obstacle (escape), a
  target inside one (moved to the nearest free cell), an enclosed target (the reachable cell
  nearest to it), and typed failures (planners.errors).

The search, the pasting and the smoothing run compiled (planners._kernels, numba); the
Python search `_search_reference` is the readable specification and gives identical plans.

Pure: no I/O, no clock, no logging. A `PotentialFieldPlanner` keeps its precomputed tables
between calls; `plan()` is a convenience that caches one planner per (field, params).
"""

from __future__ import annotations

import functools
import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point
from planners import _kernels
from planners.errors import (
    NoPathFound,
    PlanIterationLimit,
    StartOutsideField,
    TargetOutsideField,
)
from planners.geometry import (
    closest_points_on_polyline,
    discs_array,
    points_array,
    polyline_clearance,
)
from planners.params import PotentialFieldParams
from planners.snapshot import Obstacle, Plan, PlanningSnapshot

FloatArray = npt.NDArray[np.float64]

# Sub-cell resolution of the precomputed per-object tables: an object's offset inside its
# cell is rounded to cell/_SUB, i.e. 5 mm for 10 cm cells.
_SUB = 20
# The steep linear wall inside a contact disc has this many times the slope of the
# exponential at contact, so the gradient always points out of an obstacle.
_INSIDE_SLOPE = 10.0
# Extra collision margin beyond the cell's half diagonal: with it a segment between points of
# two neighbouring free cells cannot dip into a contact disc of radius >= 0.3 m (sagitta).
_SEGMENT_MARGIN_M = 0.015
_EPS = 1e-12
# The nearest free cell to a blocked target is first looked for this many cells around it.
_NEAR_WINDOW_CELLS = 10
_OFFSETS_4 = ((0, 1), (0, -1), (1, 0), (-1, 0))
_OFFSETS_8 = _OFFSETS_4 + ((1, 1), (1, -1), (-1, 1), (-1, -1))


@dataclass(frozen=True, slots=True)
class GridShape:
    """The cell decomposition of a field: cell (row i, column j) has flat index i * nx + j."""

    nx: int
    ny: int
    cell_m: float
    x0_m: float
    y0_m: float

    def centre(self, k: int) -> Point:
        i, j = divmod(k, self.nx)
        return Point(self.x0_m + (j + 0.5) * self.cell_m, self.y0_m + (i + 0.5) * self.cell_m)

    def cell_of(self, x_m: float, y_m: float) -> int:
        j = min(max(int((x_m - self.x0_m) / self.cell_m), 0), self.nx - 1)
        i = min(max(int((y_m - self.y0_m) / self.cell_m), 0), self.ny - 1)
        return i * self.nx + j

    def centres(self) -> tuple[FloatArray, FloatArray]:
        """(ny, nx) arrays of the cell centres' x and y."""
        xs = self.x0_m + (np.arange(self.nx) + 0.5) * self.cell_m
        ys = self.y0_m + (np.arange(self.ny) + 0.5) * self.cell_m
        gx, gy = np.meshgrid(xs, ys)
        return gx, gy


def grid_shape(field: FieldGeometry, cell_m: float) -> GridShape:
    nx = max(1, math.ceil(field.length_m / cell_m - 1e-9))
    ny = max(1, math.ceil(field.width_m / cell_m - 1e-9))
    return GridShape(nx, ny, cell_m, -field.half_length_m, -field.half_width_m)


def _repulsion(s: FloatArray, k: float, decay: float, rng: float) -> tuple[FloatArray, FloatArray]:
    """Potential and its derivative by clearance s: exponential within range, steep inside."""
    floor = math.exp(-rng / decay)
    e = np.exp(-np.clip(s, 0.0, None) / decay)
    u = np.where(s < 0.0, k * (1.0 - _INSIDE_SLOPE * s / decay), k * (e - floor))
    du = np.where(s < 0.0, -_INSIDE_SLOPE * k / decay, -k / decay * e)
    u = np.where(s > rng, 0.0, u)
    du = np.where(s > rng, 0.0, du)
    return u, du


@dataclass(frozen=True, slots=True)
class _Tables:
    """The precomputed fields of one contact distance, for every sub-cell offset."""

    half: int  # the potential tables cover cells -half..half around the object's cell
    half_c: int  # the clearance tables cover -half_c..half_c
    field: FloatArray  # (SUB, SUB, 3, 2h+1, 2h+1): potential, d/dx, d/dy by (qy, qx)
    clearance: FloatArray  # (SUB, SUB, 2hc+1, 2hc+1): clearance from the contact disc


@dataclass(frozen=True, slots=True)
class Fields:
    """The object-fixed part of one cycle's potential, on the grid (for search and figures)."""

    grid: GridShape
    static: FloatArray  # (3, ny, nx): potential, gradient x, gradient y
    clearance: FloatArray  # (ny, nx) clearance of each cell centre (true obstacle centres)
    lethal: npt.NDArray[np.uint8]  # (ny, nx) 1 where the robot must not go
    lane_applied: bool


class PotentialFieldPlanner:
    """The planner for one field geometry and one parameter set (tables built lazily)."""

    def __init__(
        self, field: FieldGeometry, params: PotentialFieldParams, *, compiled: bool = True
    ) -> None:
        self.field = field
        self.params = params
        # The compiled search (numba) or the reference Python search: the same plans.
        self._search = self._search_compiled if compiled else self._search_reference
        self.grid = grid_shape(field, params.cell_m)
        c = params.cell_m
        # A free cell centre keeps this clearance, so every point of the cell keeps some.
        self.lethal_margin_m = c * math.sqrt(0.5) + _SEGMENT_MARGIN_M + c / _SUB
        self._tables: dict[int, _Tables] = {}
        gx, gy = self.grid.centres()
        hl, hw, r = field.half_length_m, field.half_width_m, field.robot_radius_m
        u = np.zeros_like(gx)
        dx = np.zeros_like(gx)
        dy = np.zeros_like(gx)
        # The four walls: distance to each minus the robot radius; gradient along the normal.
        for s, sign_x, sign_y in (
            (hl - gx - r, 1.0, 0.0),
            (hl + gx - r, -1.0, 0.0),
            (hw - gy - r, 0.0, 1.0),
            (hw + gy - r, 0.0, -1.0),
        ):
            wu, wdu = _repulsion(s, params.k_wall, params.wall_decay_m, 1e9)
            u += wu
            # s decreases as the point moves towards the wall: ds/dx = -sign_x.
            dx += -sign_x * wdu
            dy += -sign_y * wdu
        self._wall_field = np.stack([u, dx, dy])
        self._wall_clearance = (
            np.minimum(np.minimum(hl - gx, hl + gx), np.minimum(hw - gy, hw + gy)) - r
        )
        self._gx, self._gy = gx, gy

    # -- the precomputed per-object tables ---------------------------------------------------

    def prepare(self, contact_m: float) -> None:
        """Build the tables of one contact distance now (else on its first use, ~10 ms)."""
        self._tables_for(contact_m)

    def _tables_for(self, contact_m: float) -> _Tables:
        """The potential, gradient and clearance of an object of this contact distance whose
        centre lies at each sub-cell offset (qy, qx) of its cell, at the centres of the
        cells around it: the paper's precomputed per-object fields."""
        key = round(contact_m * 1000.0)
        t = self._tables.get(key)
        if t is not None:
            return t
        p = self.params
        c = p.cell_m
        half = math.ceil((contact_m + p.rep_range_m) / c) + 1
        half_c = math.ceil((contact_m + self.lethal_margin_m) / c) + 2
        off = np.arange(-half, half + 1, dtype=np.float64)
        sub = (np.arange(_SUB) + 0.5) / _SUB
        # (SUB, SUB, w, w): [qy, qx, row, column]
        dx = np.broadcast_to(
            ((off[None, :] + 0.5 - sub[:, None]) * c)[None, :, None, :],
            (_SUB, _SUB, off.size, off.size),
        )
        dy = np.broadcast_to(
            ((off[None, :] + 0.5 - sub[:, None]) * c)[:, None, :, None],
            (_SUB, _SUB, off.size, off.size),
        )
        d = np.hypot(dx, dy)
        u, du = _repulsion(d - contact_m, p.k_rep, p.rep_decay_m, p.rep_range_m)
        inv = np.where(d > _EPS, 1.0 / np.where(d > _EPS, d, 1.0), 0.0)
        fieldt = np.ascontiguousarray(np.stack([u, du * dx * inv, du * dy * inv], axis=2))
        mid = half - half_c
        clear = np.ascontiguousarray(
            d[:, :, mid : mid + 2 * half_c + 1, mid : mid + 2 * half_c + 1] - contact_m
        )
        t = _Tables(half, half_c, fieldt, clear)
        self._tables[key] = t
        return t

    def _add_objects(
        self,
        static: FloatArray,
        clearance: FloatArray,
        obstacles: list[Obstacle],
        shifts: list[tuple[float, float]],
    ) -> None:
        """Paste every object: potential on its (shifted) centre, clearance on its centre."""
        r = self.field.robot_radius_m
        g = self.grid
        groups: dict[float, list[int]] = {}
        for k, o in enumerate(obstacles):
            groups.setdefault(o.radius_m + r, []).append(k)
        for contact, members in groups.items():
            t = self._tables_for(contact)
            xy = np.array(
                [(obstacles[k].x_m, obstacles[k].y_m, shifts[k][0], shifts[k][1]) for k in members]
            )
            _kernels.paste_objects(
                static,
                clearance,
                t.field,
                t.clearance,
                t.half,
                t.half_c,
                g.x0_m,
                g.y0_m,
                g.cell_m,
                _SUB,
                xy,
            )

    def _add_lane(self, static: FloatArray, owner_x: float, owner_y: float, psi: float) -> None:
        p = self.params
        g = self.grid
        c, s = math.cos(psi), math.sin(psi)
        reach = p.lane_length_m / 2.0 + 3.0 * p.lane_sigma_u_m
        side = 3.0 * p.lane_sigma_v_m
        corners = [(0.0, -side), (0.0, side), (reach, -side), (reach, side)]
        xs = [owner_x + c * u - s * v for u, v in corners]
        ys = [owner_y + s * u + c * v for u, v in corners]
        j0 = max(int((min(xs) - g.x0_m) / g.cell_m), 0)
        j1 = min(int((max(xs) - g.x0_m) / g.cell_m) + 1, g.nx)
        i0 = max(int((min(ys) - g.y0_m) / g.cell_m), 0)
        i1 = min(int((max(ys) - g.y0_m) / g.cell_m) + 1, g.ny)
        if i0 >= i1 or j0 >= j1:
            return
        dx = self._gx[i0:i1, j0:j1] - owner_x
        dy = self._gy[i0:i1, j0:j1] - owner_y
        u = c * dx + s * dy
        v = -s * dx + c * dy
        a = (u - p.lane_length_m / 2.0) / p.lane_sigma_u_m
        b = v / p.lane_sigma_v_m
        val = np.where(u > 0.0, p.k_lane * np.exp(-(a * a + b * b)), 0.0)
        du = -2.0 * a / p.lane_sigma_u_m * val
        dv = -2.0 * b / p.lane_sigma_v_m * val
        static[0, i0:i1, j0:j1] += val
        static[1, i0:i1, j0:j1] += c * du - s * dv
        static[2, i0:i1, j0:j1] += s * du + c * dv

    def lane_value(self, owner_x: float, owner_y: float, psi: float, x: float, y: float) -> float:
        p = self.params
        dx, dy = x - owner_x, y - owner_y
        u = math.cos(psi) * dx + math.sin(psi) * dy
        v = -math.sin(psi) * dx + math.cos(psi) * dy
        if u <= 0.0:
            return 0.0
        a = (u - p.lane_length_m / 2.0) / p.lane_sigma_u_m
        b = v / p.lane_sigma_v_m
        return p.k_lane * math.exp(-(a * a + b * b))

    # -- one cycle ---------------------------------------------------------------------------

    def _discs(self, snapshot: PlanningSnapshot) -> list[Obstacle]:
        obstacles = list(snapshot.obstacles)
        if snapshot.avoid_ball and snapshot.ball is not None:
            obstacles.append(
                Obstacle(snapshot.ball.x_m, snapshot.ball.y_m, snapshot.field.ball_radius_m)
            )
        return obstacles

    def fields(self, snapshot: PlanningSnapshot, target: Point) -> Fields:
        """The object-fixed potential, the clearance and the collision grid of one cycle."""
        p = self.params
        static = self._wall_field.copy()
        clearance = self._wall_clearance.copy()
        obstacles = self._discs(snapshot)
        shifts = self._hysteresis(snapshot, obstacles)
        if obstacles:
            self._add_objects(static, clearance, obstacles, shifts)
        lane = False
        owner = snapshot.ball_owner
        if owner is not None and p.k_lane > 0.0:
            inside = (
                p.lane_off_if_target_inside
                and self.lane_value(owner.x_m, owner.y_m, owner.theta_rad, target.x_m, target.y_m)
                >= 0.5 * p.k_lane
            )
            if not inside:
                self._add_lane(static, owner.x_m, owner.y_m, owner.theta_rad)
                lane = True
        lethal = (clearance < self.lethal_margin_m).astype(np.uint8)
        return Fields(self.grid, static, clearance, lethal, lane)

    def _hysteresis(
        self, snapshot: PlanningSnapshot, obstacles: list[Obstacle]
    ) -> list[tuple[float, float]]:
        """Each obstacle's potential centre, moved away from the previous cycle's path."""
        p = self.params
        centres = [(o.x_m, o.y_m) for o in obstacles]
        if p.hysteresis_shift_m <= 0.0 or len(snapshot.previous_path) < 2 or not obstacles:
            return centres
        path = points_array(snapshot.previous_path)
        q = np.array(centres, dtype=np.float64)
        closest = closest_points_on_polyline(path, q)
        r = self.field.robot_radius_m
        out = []
        for (ox, oy), (cx, cy), o in zip(centres, closest.tolist(), obstacles, strict=True):
            dx, dy = ox - cx, oy - cy
            d = math.hypot(dx, dy)
            contact = o.radius_m + r
            if d < _EPS or d >= p.rep_range_m + contact:
                out.append((ox, oy))
                continue
            shift = min(p.hysteresis_shift_m, 0.5 * contact)
            out.append((ox + shift * dx / d, oy + shift * dy / d))
        return out

    def plan(self, snapshot: PlanningSnapshot, target: Point) -> Plan:
        """A path from the robot to `target`, or a typed PlannerError."""
        f = self.field
        g = self.grid
        robot = snapshot.robot
        if not (math.isfinite(target.x_m) and math.isfinite(target.y_m)):
            raise TargetOutsideField(f"target ({target.x_m}, {target.y_m}) is not a number")
        if abs(robot.x_m) > f.half_length_m or abs(robot.y_m) > f.half_width_m:
            raise StartOutsideField(
                f"robot at ({robot.x_m:.3f}, {robot.y_m:.3f}) m is outside the "
                f"{f.length_m} x {f.width_m} m field"
            )
        if abs(target.x_m) > f.half_length_m or abs(target.y_m) > f.half_width_m:
            raise TargetOutsideField(
                f"target ({target.x_m:.3f}, {target.y_m:.3f}) m is outside the "
                f"{f.length_m} x {f.width_m} m field"
            )
        fl = self.fields(snapshot, target)
        lethal = fl.lethal
        start_cell = g.cell_of(robot.x_m, robot.y_m)
        si, sj = divmod(start_cell, g.nx)
        start_in_collision = bool(lethal[si, sj])
        if start_in_collision:
            self._open_escape(fl, robot.x_m, robot.y_m, si, sj)
        goal = target
        target_cell = g.cell_of(target.x_m, target.y_m)
        adjusted = False
        ti, tj = divmod(target_cell, g.nx)
        if lethal[ti, tj]:
            target_cell = self._nearest_free(lethal, target)
            goal = g.centre(target_cell)
            adjusted = True
        flat_lethal = lethal.ravel()
        free_target = goal
        result = self._search(fl, snapshot, goal, target_cell, start_cell, flat_lethal)
        reached = True
        if result is None:
            reached = False
            target_cell = self._nearest_reachable(lethal, start_cell, robot.point, goal)
            goal = g.centre(target_cell)
            result = self._search(fl, snapshot, goal, target_cell, start_cell, flat_lethal)
            if result is None:  # pragma: no cover - the cell is reachable by construction
                raise NoPathFound("the reachable cell nearest to the target was not reached")
        raw, minima, steps, expansions, gcells, wcells = result
        obstacles = self._discs(snapshot)
        discs = discs_array(obstacles, f.robot_radius_m)
        raw_arr = np.array(raw, dtype=np.float64)
        if self.params.smoothing and raw_arr.shape[0] > 2:
            smooth_arr = self._smooth(raw_arr, discs)
        else:
            smooth_arr = raw_arr
        waypoints = tuple(Point(x, y) for x, y in smooth_arr.tolist())
        seg = polyline_clearance(smooth_arr, discs, f)
        length = float(np.hypot(*np.diff(smooth_arr, axis=0).T).sum()) if len(raw) > 1 else 0.0
        return Plan(
            waypoints=waypoints,
            raw_xy=raw,
            requested_target=target,
            free_target=free_target,
            target=goal,
            reached_target=reached,
            target_adjusted=adjusted,
            start_in_collision=start_in_collision,
            length_m=length,
            min_clearance_m=float(seg.min()) if seg.size else float("inf"),
            local_minima=minima,
            gradient_steps=steps,
            wavefront_expansions=expansions,
            gradient_cells=gcells,
            wavefront_cells=wcells,
            lane_applied=fl.lane_applied,
        )

    def free_target(self, snapshot: PlanningSnapshot, target: Point) -> Point:
        """The target, or the free cell nearest to it if its cell is not free (what `plan`
        starts its search from)."""
        fl = self.fields(snapshot, target)
        g = self.grid
        k = g.cell_of(target.x_m, target.y_m)
        if fl.lethal.flat[k]:
            return g.centre(self._nearest_free(fl.lethal, target))
        return target

    def _open_escape(self, fl: Fields, x: float, y: float, si: int, sj: int) -> None:
        """A robot in collision may leave through cells no deeper in than its own."""
        g = self.grid
        own = fl.clearance[si, sj]
        h = math.ceil(self.params.escape_radius_m / g.cell_m) + 1
        i0, i1 = max(si - h, 0), min(si + h + 1, g.ny)
        j0, j1 = max(sj - h, 0), min(sj + h + 1, g.nx)
        near = np.hypot(self._gx[i0:i1, j0:j1] - x, self._gy[i0:i1, j0:j1] - y)
        ok = (near <= self.params.escape_radius_m) & (fl.clearance[i0:i1, j0:j1] >= own - 1e-9)
        window = fl.lethal[i0:i1, j0:j1]
        window[ok] = 0
        fl.lethal[si, sj] = 0

    def _nearest_free(self, lethal: npt.NDArray[np.uint8], target: Point) -> int:
        """The free cell whose centre is nearest to the target (which lies inside an obstacle
        or the wall band): looked for in a window around it, then on the whole grid."""
        g = self.grid
        ti, tj = divmod(g.cell_of(target.x_m, target.y_m), g.nx)
        for h in (_NEAR_WINDOW_CELLS, max(g.nx, g.ny)):
            i0, i1 = max(ti - h, 0), min(ti + h + 1, g.ny)
            j0, j1 = max(tj - h, 0), min(tj + h + 1, g.nx)
            free = lethal[i0:i1, j0:j1] == 0
            if not free.any():
                continue
            d = np.hypot(self._gx[i0:i1, j0:j1] - target.x_m, self._gy[i0:i1, j0:j1] - target.y_m)
            k = int(np.argmin(np.where(free, d, np.inf)))
            wi, wj = divmod(k, j1 - j0)
            # A nearer free cell outside the window would be farther than the window's edge.
            if h >= max(g.nx, g.ny) or d.flat[k] <= h * g.cell_m:
                return (i0 + wi) * g.nx + (j0 + wj)
        raise NoPathFound("no cell of the field is free")

    def _nearest_reachable(
        self, lethal: npt.NDArray[np.uint8], start_cell: int, robot: Point, goal: Point
    ) -> int:
        """The cell of the robot's free region (4-connected) nearest to an unreachable goal."""
        g = self.grid
        eight = self.params.wavefront_neighbours == 8
        structure = np.ones((3, 3), dtype=bool) if eight else None
        labels, _ = ndimage.label(lethal == 0, structure=structure)
        si, sj = divmod(start_cell, g.nx)
        mine = labels == labels[si, sj]
        d = np.hypot(self._gx - goal.x_m, self._gy - goal.y_m)
        d = np.where(mine, d, np.inf)
        k = int(np.argmin(d))
        own = robot.distance_to(goal)
        if k == start_cell or float(d.flat[k]) >= own - 1e-9:
            raise NoPathFound(
                "the robot is boxed in: no free cell nearer to the target can be reached"
            )
        return k

    def _search_compiled(
        self,
        fl: Fields,
        snapshot: PlanningSnapshot,
        target: Point,
        target_cell: int,
        goal_cell: int,
        lethal: npt.NDArray[np.uint8],
    ) -> (
        tuple[tuple[tuple[float, float], ...], int, int, int, tuple[int, ...], tuple[int, ...]]
        | None
    ):
        """`_search_reference` in machine code (planners._kernels.search)."""
        p = self.params
        g = self.grid
        n = g.nx * g.ny
        parent = np.full(n, _kernels.UNVISITED, dtype=np.int64)
        posx = np.empty(n)
        posy = np.empty(n)
        order = np.empty(n, dtype=np.int64)
        mode = np.empty(n, dtype=np.uint8)
        robot = snapshot.robot
        kh = p.k_heading
        status, minima, steps, expansions, count = _kernels.search(
            fl.static[0].ravel(),
            fl.static[1].ravel(),
            fl.static[2].ravel(),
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
            kh,
            p.heading_decay_m,
            6.0 * p.heading_decay_m if kh > 0.0 else 0.0,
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
        if status == _kernels.ITERATION_LIMIT:
            raise PlanIterationLimit(f"the search exceeded {p.max_iterations} iterations")
        if status == _kernels.EXHAUSTED:
            return None
        out = [(robot.x_m, robot.y_m)]
        k = int(parent[goal_cell]) if goal_cell != target_cell else -1
        while k >= 0:
            out.append((float(posx[k]), float(posy[k])))
            k = int(parent[k])
        if goal_cell == target_cell or out[-1] != (target.x_m, target.y_m):
            out.append((target.x_m, target.y_m))
        visited = order[:count]
        kinds = mode[:count]
        gcells = tuple(visited[kinds == 0].tolist())
        wcells = tuple(visited[kinds == 1].tolist())
        return tuple(out), minima, steps, expansions, gcells, wcells

    def _search_reference(
        self,
        fl: Fields,
        snapshot: PlanningSnapshot,
        target: Point,
        target_cell: int,
        goal_cell: int,
        lethal: npt.NDArray[np.uint8],
    ) -> (
        tuple[tuple[tuple[float, float], ...], int, int, int, tuple[int, ...], tuple[int, ...]]
        | None
    ):
        """Steepest descent from the target to the robot, with best-first escapes.

        The readable specification of `_kernels.search` (which the planner runs; tests check
        that both give identical plans). Returns None when the target's region does not
        contain the robot.
        """
        p = self.params
        g = self.grid
        nx, ny, c, x0, y0 = g.nx, g.ny, g.cell_m, g.x0_m, g.y0_m
        # Memoryviews index faster than numpy arrays and give plain Python floats.
        su = cast("Sequence[float]", fl.static[0].ravel().data)
        sgx = cast("Sequence[float]", fl.static[1].ravel().data)
        sgy = cast("Sequence[float]", fl.static[2].ravel().data)
        leth = cast("Sequence[int]", lethal.data)
        robot = snapshot.robot
        rx, ry = robot.x_m, robot.y_m
        hx, hy = math.cos(robot.theta_rad), math.sin(robot.theta_rad)
        katt = p.k_att
        kh = p.k_heading
        lam = p.heading_decay_m
        # Beyond 6 decay lengths the heading term is below 0.25 % of k_heading: left out.
        hcut = 6.0 * lam if kh > 0.0 else 0.0
        exp = math.exp
        sqrt = math.sqrt
        push = heapq.heappush
        pop = heapq.heappop
        same_limit = p.same_cell_steps
        max_it = p.max_iterations
        offsets = _OFFSETS_8 if p.wavefront_neighbours == 8 else _OFFSETS_4

        def field_at(px: float, py: float, k: int) -> tuple[float, float, float]:
            """Potential and gradient at (px, py) in cell k: the cell's object-fixed part plus
            the robot-centred attraction and heading terms in closed form."""
            dx, dy = px - rx, py - ry
            d = sqrt(dx * dx + dy * dy)
            u, gx, gy = su[k], sgx[k], sgy[k]
            if d > _EPS:
                ux, uy = dx / d, dy / d
                u += katt * d
                gx += katt * ux
                gy += katt * uy
                if d < hcut:
                    e = exp(-d / lam)
                    cphi = ux * hx + uy * hy
                    u += kh * (1.0 - cphi) * e
                    w = (1.0 - cphi) * e / lam
                    gx -= kh * ((hx - cphi * ux) / d * e + w * ux)
                    gy -= kh * ((hy - cphi * uy) / d * e + w * uy)
            return u, gx, gy

        parent: dict[int, int] = {target_cell: -1}
        pos: dict[int, tuple[float, float]] = {target_cell: (target.x_m, target.y_m)}
        heap: list[tuple[float, int]] = []
        gcells: list[int] = [target_cell]
        wcells: list[int] = []
        cur = target_cell
        px, py = target.x_m, target.y_m
        gradient_mode = True
        pending = True  # the current cell still has to enter the queue
        same = 0
        minima = 0
        steps = 0
        expansions = 0
        it = 0
        found = cur == goal_cell
        while not found:
            it += 1
            if it > max_it:
                raise PlanIterationLimit(f"the search exceeded {max_it} iterations")
            if gradient_mode:
                u, gx, gy = field_at(px, py, cur)
                if pending:
                    push(heap, (u, cur))
                    pending = False
                norm = sqrt(gx * gx + gy * gy)
                if norm < _EPS:
                    gradient_mode = False
                    minima += 1
                    continue
                qx = px - c * gx / norm
                qy = py - c * gy / norm
                fj = (qx - x0) / c
                fi = (qy - y0) / c
                if fj < 0.0 or fi < 0.0 or fj >= nx or fi >= ny:
                    gradient_mode = False
                    minima += 1
                    continue
                k = int(fi) * nx + int(fj)
                steps += 1
                if k == cur:
                    same += 1
                    if same > same_limit:
                        gradient_mode = False
                        minima += 1
                    else:
                        px, py = qx, qy
                    continue
                if k in parent or leth[k]:
                    gradient_mode = False
                    minima += 1
                    continue
                parent[k] = cur
                pos[k] = (qx, qy)
                gcells.append(k)
                cur, px, py, same, pending = k, qx, qy, 0, True
                found = k == goal_cell
            else:
                if not heap:
                    return None
                _, m = pop(heap)
                expansions += 1
                mi, mj = divmod(m, nx)
                resume = -1
                for di, dj in offsets:
                    ni, nj = mi + di, mj + dj
                    if ni < 0 or nj < 0 or ni >= ny or nj >= nx:
                        continue
                    n = ni * nx + nj
                    if n in parent or leth[n]:
                        continue
                    parent[n] = m
                    cx = x0 + (nj + 0.5) * c
                    cy = y0 + (ni + 0.5) * c
                    pos[n] = (cx, cy)
                    u, gx, gy = field_at(cx, cy, n)
                    push(heap, (u, n))
                    wcells.append(n)
                    if n == goal_cell:
                        found = True
                        break
                    if resume < 0:
                        norm = sqrt(gx * gx + gy * gy)
                        if norm > _EPS:
                            fj = (cx - c * gx / norm - x0) / c
                            fi = (cy - c * gy / norm - y0) / c
                            if 0.0 <= fj < nx and 0.0 <= fi < ny:
                                k = int(fi) * nx + int(fj)
                                if k != n and k not in parent and not leth[k]:
                                    resume = n
                if not found and resume >= 0:
                    gradient_mode = True
                    cur = resume
                    px, py = pos[resume]
                    same = 0
                    pending = False  # it is in the queue already
        # Parent pointers run from the robot's cell back to the target: robot -> target order.
        out = [(rx, ry)]
        k = parent[goal_cell] if goal_cell != target_cell else -1
        while k >= 0:
            out.append(pos[k])
            k = parent[k]
        if goal_cell == target_cell or out[-1] != (target.x_m, target.y_m):
            out.append((target.x_m, target.y_m))
        raw = tuple(out)
        return raw, minima, steps, expansions, tuple(gcells), tuple(wcells)

    def _smooth(self, raw: FloatArray, discs: FloatArray) -> FloatArray:
        """Greedy line-of-sight shortcutting (reference 2.6 step 5, planners._kernels.smooth).

        From each kept vertex jump to the farthest later vertex whose straight segment keeps
        at least min(smoothing_clearance_m, the raw path's smallest clearance in between) from
        every contact disc; the walls need no test (the free area is a convex rectangle).
        """
        n = raw.shape[0]
        if discs.shape[0] == 0:
            return raw[[0, n - 1]]
        keep = np.empty(n, dtype=np.int64)
        count = _kernels.smooth(raw, discs, self.params.smoothing_clearance_m, keep)
        result: FloatArray = raw[keep[:count]]
        return result


@functools.lru_cache(maxsize=8)
def planner_for(field: FieldGeometry, params: PotentialFieldParams) -> PotentialFieldPlanner:
    """One planner (with its precomputed tables) per field and parameter set."""
    return PotentialFieldPlanner(field, params)


def plan(snapshot: PlanningSnapshot, target: Point, params: PotentialFieldParams) -> Plan:
    """Plan from the snapshot's robot pose to `target` (the daemon's entry point)."""
    return planner_for(snapshot.field, params).plan(snapshot, target)


def potential_grid(
    snapshot: PlanningSnapshot, target: Point, params: PotentialFieldParams
) -> tuple[GridShape, FloatArray, npt.NDArray[np.uint8]]:
    """The total potential at every cell centre and the collision grid (for figures)."""
    planner = planner_for(snapshot.field, params)
    fl = planner.fields(snapshot, target)
    gx, gy = planner._gx, planner._gy
    r = snapshot.robot
    dx, dy = gx - r.x_m, gy - r.y_m
    d = np.hypot(dx, dy)
    u = fl.static[0] + params.k_att * d
    if params.k_heading > 0.0:
        cphi = np.where(d > _EPS, (dx * math.cos(r.theta_rad) + dy * math.sin(r.theta_rad)), 0.0)
        cphi = cphi / np.where(d > _EPS, d, 1.0)
        u = u + params.k_heading * (1.0 - cphi) * np.exp(-d / params.heading_decay_m)
    return fl.grid, u, fl.lethal

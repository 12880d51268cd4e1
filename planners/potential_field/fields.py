"""The potential's object-fixed part on the grid, and which cells the robot must not enter.

The potential is a sum of
- repulsion from each wall and each other player (and the ball when it is avoided):
  k * (exp(-s / decay) - exp(-range / decay)) for a clearance 0 <= s <= range, zero beyond,
  and a steep linear wall inside the contact disc (s < 0), so the gradient always points out;
- a virtual lane (an anisotropic Gaussian) ahead of a ball-owning teammate;
- the robot-centred terms, attraction and heading, which the search evaluates in closed form
  at the points it visits (planners.potential_field.kernels); `total_potential` adds them on
  the whole grid for figures.
The players' fields are precomputed once per contact distance, as tables of potential and
gradient per 5 mm sub-cell offset of the player's centre (the paper's precomputed per-object
fields), and pasted into the grid each cycle. The hysteresis shift moves each player's
potential centre away from last cycle's path, so the search keeps passing on the same side;
the collision test (`Fields.clearance`, `Fields.lethal`) keeps the true centre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from planners.geometry import closest_points_on_polyline, obstacles_to_avoid, points_array
from planners.params import PotentialFieldParams
from planners.potential_field import kernels
from planners.potential_field.grid import FloatArray, GridShape, grid_shape
from planners.snapshot import Obstacle, PlanningSnapshot

# Sub-cell resolution of the precomputed per-object tables: an object's offset inside its
# cell is rounded to cell/SUB, i.e. 5 mm for 10 cm cells.
SUB = 20
# The steep linear wall inside a contact disc has this many times the slope of the
# exponential at contact, so the gradient always points out of an obstacle.
_INSIDE_SLOPE = 10.0
# Extra collision margin beyond the cell's half diagonal: with it a segment between points of
# two neighbouring free cells cannot dip into a contact disc of radius >= 0.3 m (sagitta).
_SEGMENT_MARGIN_M = 0.015
EPS = 1e-12


def repulsion(s: FloatArray, k: float, decay: float, rng: float) -> tuple[FloatArray, FloatArray]:
    """Potential and its derivative by clearance s: exponential within range, steep inside."""
    floor = math.exp(-rng / decay)
    e = np.exp(-np.clip(s, 0.0, None) / decay)
    u = np.where(s < 0.0, k * (1.0 - _INSIDE_SLOPE * s / decay), k * (e - floor))
    du = np.where(s < 0.0, -_INSIDE_SLOPE * k / decay, -k / decay * e)
    u = np.where(s > rng, 0.0, u)
    du = np.where(s > rng, 0.0, du)
    return u, du


@dataclass(frozen=True, slots=True)
class ObjectTables:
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
    # (ny, nx) cell centres, shared by every cycle: read only.
    x_m: FloatArray
    y_m: FloatArray


class FieldModel:
    """The fields of one field geometry and parameter set: walls once, player tables lazily."""

    def __init__(self, field: FieldGeometry, params: PotentialFieldParams) -> None:
        self.field = field
        self.params = params
        self.grid = grid_shape(field, params.cell_m)
        c = params.cell_m
        # A free cell centre keeps this clearance, so every point of the cell keeps some.
        self.lethal_margin_m = c * math.sqrt(0.5) + _SEGMENT_MARGIN_M + c / SUB
        self._tables: dict[int, ObjectTables] = {}
        gx, gy = self.grid.centres()
        gx.flags.writeable = False
        gy.flags.writeable = False
        self.x_m, self.y_m = gx, gy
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
            wu, wdu = repulsion(s, params.k_wall, params.wall_decay_m, 1e9)
            u += wu
            # s decreases as the point moves towards the wall: ds/dx = -sign_x.
            dx += -sign_x * wdu
            dy += -sign_y * wdu
        self._wall_field = np.stack([u, dx, dy])
        self._wall_clearance = (
            np.minimum(np.minimum(hl - gx, hl + gx), np.minimum(hw - gy, hw + gy)) - r
        )

    @property
    def tables_built(self) -> int:
        """How many contact distances have their tables (each is built once, in ~10-50 ms)."""
        return len(self._tables)

    def tables_for(self, contact_m: float) -> ObjectTables:
        """The potential, gradient and clearance of an object of this contact distance whose
        centre lies at each sub-cell offset (qy, qx) of its cell, at the centres of the
        cells around it (built on first use, ~10 ms, then kept)."""
        key = round(contact_m * 1000.0)
        t = self._tables.get(key)
        if t is not None:
            return t
        p = self.params
        c = p.cell_m
        half = math.ceil((contact_m + p.rep_range_m) / c) + 1
        half_c = math.ceil((contact_m + self.lethal_margin_m) / c) + 2
        off = np.arange(-half, half + 1, dtype=np.float64)
        sub = (np.arange(SUB) + 0.5) / SUB
        # (SUB, SUB, w, w): [qy, qx, row, column]
        dx = np.broadcast_to(
            ((off[None, :] + 0.5 - sub[:, None]) * c)[None, :, None, :],
            (SUB, SUB, off.size, off.size),
        )
        dy = np.broadcast_to(
            ((off[None, :] + 0.5 - sub[:, None]) * c)[:, None, :, None],
            (SUB, SUB, off.size, off.size),
        )
        d = np.hypot(dx, dy)
        u, du = repulsion(d - contact_m, p.k_rep, p.rep_decay_m, p.rep_range_m)
        inv = np.where(d > EPS, 1.0 / np.where(d > EPS, d, 1.0), 0.0)
        fieldt = np.ascontiguousarray(np.stack([u, du * dx * inv, du * dy * inv], axis=2))
        mid = half - half_c
        clear = np.ascontiguousarray(
            d[:, :, mid : mid + 2 * half_c + 1, mid : mid + 2 * half_c + 1] - contact_m
        )
        t = ObjectTables(half, half_c, fieldt, clear)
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
            t = self.tables_for(contact)
            xy = np.array(
                [(obstacles[k].x_m, obstacles[k].y_m, shifts[k][0], shifts[k][1]) for k in members]
            )
            kernels.paste_objects(
                static,
                clearance,
                t.field,
                t.clearance,
                t.half,
                t.half_c,
                g.x0_m,
                g.y0_m,
                g.cell_m,
                SUB,
                xy,
            )

    def _add_lane(self, static: FloatArray, owner: Pose2D) -> None:
        p = self.params
        g = self.grid
        c, s = math.cos(owner.theta_rad), math.sin(owner.theta_rad)
        reach = p.lane_length_m / 2.0 + 3.0 * p.lane_sigma_u_m
        side = 3.0 * p.lane_sigma_v_m
        corners = [(0.0, -side), (0.0, side), (reach, -side), (reach, side)]
        xs = [owner.x_m + c * u - s * v for u, v in corners]
        ys = [owner.y_m + s * u + c * v for u, v in corners]
        j0 = max(int((min(xs) - g.x0_m) / g.cell_m), 0)
        j1 = min(int((max(xs) - g.x0_m) / g.cell_m) + 1, g.nx)
        i0 = max(int((min(ys) - g.y0_m) / g.cell_m), 0)
        i1 = min(int((max(ys) - g.y0_m) / g.cell_m) + 1, g.ny)
        if i0 >= i1 or j0 >= j1:
            return
        dx = self.x_m[i0:i1, j0:j1] - owner.x_m
        dy = self.y_m[i0:i1, j0:j1] - owner.y_m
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

    def lane_value(self, owner: Pose2D, point: Point) -> float:
        """The lane's potential at `point` for a ball owner at `owner`."""
        p = self.params
        dx, dy = point.x_m - owner.x_m, point.y_m - owner.y_m
        u = math.cos(owner.theta_rad) * dx + math.sin(owner.theta_rad) * dy
        v = -math.sin(owner.theta_rad) * dx + math.cos(owner.theta_rad) * dy
        if u <= 0.0:
            return 0.0
        a = (u - p.lane_length_m / 2.0) / p.lane_sigma_u_m
        b = v / p.lane_sigma_v_m
        return p.k_lane * math.exp(-(a * a + b * b))

    def fields(self, snapshot: PlanningSnapshot, target: Point) -> Fields:
        """The object-fixed potential, the clearance and the collision grid of one cycle."""
        p = self.params
        static = self._wall_field.copy()
        clearance = self._wall_clearance.copy()
        obstacles = obstacles_to_avoid(snapshot)
        shifts = self._hysteresis(snapshot, obstacles)
        if obstacles:
            self._add_objects(static, clearance, obstacles, shifts)
        lane = False
        owner = snapshot.ball_owner
        if owner is not None and p.k_lane > 0.0:
            # No lane when the target lies in it: a pass receiver must be able to get there.
            inside = p.lane_off_if_target_inside and self.lane_value(owner, target) >= (
                0.5 * p.k_lane
            )
            if not inside:
                self._add_lane(static, owner)
                lane = True
        lethal = (clearance < self.lethal_margin_m).astype(np.uint8)
        return Fields(self.grid, static, clearance, lethal, lane, self.x_m, self.y_m)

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
            if d < EPS or d >= p.rep_range_m + contact:
                out.append((ox, oy))
                continue
            shift = min(p.hysteresis_shift_m, 0.5 * contact)
            out.append((ox + shift * dx / d, oy + shift * dy / d))
        return out


def total_potential(fields: Fields, robot: Pose2D, params: PotentialFieldParams) -> FloatArray:
    """The whole potential at every cell centre: the object-fixed part plus attraction and
    heading, as the search sees them (for figures)."""
    dx, dy = fields.x_m - robot.x_m, fields.y_m - robot.y_m
    d = np.hypot(dx, dy)
    u: FloatArray = fields.static[0] + params.k_att * d
    if params.k_heading > 0.0:
        along = dx * math.cos(robot.theta_rad) + dy * math.sin(robot.theta_rad)
        cphi = np.where(d > EPS, along, 0.0) / np.where(d > EPS, d, 1.0)
        u = u + params.k_heading * (1.0 - cphi) * np.exp(-d / params.heading_decay_m)
    return u

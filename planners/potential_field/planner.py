"""The potential-field planner: one cycle from the snapshot to a `Plan`.

It checks the input, builds the cycle's fields (fields.FieldModel), lets a robot standing in
an obstacle out and moves a target lying in one to the nearest free cell, runs the search
from the target down to the robot (search.compiled_search), answers an enclosed target with
the reachable cell nearest to it, and smooths the trace.

Pure: no I/O, no clock, no logging. A `PotentialFieldPlanner` keeps its precomputed tables
between calls; `planner_for` caches one planner per (field, parameters).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from planners.base import Plan, require_field, require_finite_target
from planners.errors import NoPathFound, StartOutsideField, TargetOutsideField
from planners.geometry import discs_array, obstacles_to_avoid, polyline_clearance
from planners.params import PotentialFieldParams
from planners.potential_field.fields import FieldModel, Fields, total_potential
from planners.potential_field.grid import FloatArray, GridShape
from planners.potential_field.search import (
    Search,
    compiled_search,
    nearest_free,
    nearest_reachable,
    open_escape,
    smooth,
)
from planners.snapshot import Obstacle, PlanningSnapshot


@dataclass(frozen=True, slots=True)
class PotentialFieldSearch:
    """How the potential-field planner found its plan (`Plan.search`)."""

    # The search's trace as (x_m, y_m) pairs, robot -> target, before smoothing.
    raw_xy: tuple[tuple[float, float], ...]
    # Where the search started: the requested target, or the free cell nearest to it when it
    # lay inside an obstacle or the wall band.
    free_target: Point
    local_minima: int
    gradient_steps: int
    wavefront_expansions: int
    # Flat cell indices (row * columns + column) in the order the two search modes visited
    # them: for the figures (light: steepest descent; dark: best-first search).
    gradient_cells: tuple[int, ...]
    wavefront_cells: tuple[int, ...]
    lane_applied: bool

    @property
    def raw_path(self) -> tuple[Point, ...]:
        return tuple(Point(x, y) for x, y in self.raw_xy)

    def counters(self) -> Mapping[str, int | float | bool]:
        return {
            "local_minima": self.local_minima,
            "gradient_steps": self.gradient_steps,
            "wavefront_expansions": self.wavefront_expansions,
            "lane_applied": self.lane_applied,
            "raw_path_points": len(self.raw_xy),
        }


def search_of(plan: Plan) -> PotentialFieldSearch:
    """The potential-field record of a plan this planner made (TypeError for another's)."""
    if not isinstance(plan.search, PotentialFieldSearch):
        raise TypeError(f"not a potential-field plan: {type(plan.search).__name__}")
    return plan.search


class PotentialFieldPlanner:
    """The planner for one field geometry and one parameter set (tables built lazily).

    `search` is the search to run (the compiled one; the tests pass the reference search).
    """

    def __init__(
        self,
        field: FieldGeometry,
        params: PotentialFieldParams,
        *,
        search: Search = compiled_search,
    ) -> None:
        self.field = field
        self.params = params
        self.model = FieldModel(field, params)
        self.grid: GridShape = self.model.grid
        self._search = search

    def prepare(self, contact_m: float) -> None:
        """Build the tables of one contact distance now (else on its first use, ~10 ms)."""
        self.model.tables_for(contact_m)

    def warm_up(self) -> None:
        """Build the tables of a player and load the compiled code (the first plan of a
        process takes a few hundred ms), so that no control cycle pays for it."""
        f = self.field
        self.prepare(2.0 * f.robot_radius_m)
        # The ball is an obstacle too: its tables took a daemon's first plan past a period.
        self.prepare(f.robot_radius_m + f.ball_radius_m)
        mate = Obstacle(0.0, 0.1, f.robot_radius_m)
        self.plan(PlanningSnapshot(f, Pose2D(-1.0, 0.0, 0.0), (mate,)), Point(1.0, 0.0))

    def fields(self, snapshot: PlanningSnapshot, target: Point) -> Fields:
        """The object-fixed potential, the clearance and the collision grid of one cycle."""
        return self.model.fields(snapshot, target)

    def lane_value(self, owner: Pose2D, point: Point) -> float:
        return self.model.lane_value(owner, point)

    def _check(self, snapshot: PlanningSnapshot, target: Point) -> None:
        f = self.field
        robot = snapshot.robot
        require_field(snapshot, f)
        require_finite_target(target)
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

    def plan(self, snapshot: PlanningSnapshot, target: Point) -> Plan:
        """A path from the robot to `target`, or a typed PlannerError."""
        self._check(snapshot, target)
        g = self.grid
        p = self.params
        robot = snapshot.robot
        fl = self.fields(snapshot, target)
        lethal = fl.lethal
        start_cell = g.cell_of(robot.x_m, robot.y_m)
        start_in_collision = bool(lethal.flat[start_cell])
        if start_in_collision:
            open_escape(fl, robot.point, p.escape_radius_m)
        goal = target
        target_cell = g.cell_of(target.x_m, target.y_m)
        adjusted = bool(lethal.flat[target_cell])
        if adjusted:
            target_cell = nearest_free(fl, target)
            goal = g.centre(target_cell)
        flat_lethal = lethal.ravel()
        free_target = goal
        trace = self._search(fl, flat_lethal, robot, goal, target_cell, start_cell, p)
        reached = trace is not None
        if trace is None:
            target_cell = nearest_reachable(
                fl, start_cell, robot.point, goal, p.wavefront_neighbours
            )
            goal = g.centre(target_cell)
            trace = self._search(fl, flat_lethal, robot, goal, target_cell, start_cell, p)
            if trace is None:  # pragma: no cover - the cell is reachable by construction
                raise NoPathFound("the reachable cell nearest to the target was not reached")
        discs = discs_array(obstacles_to_avoid(snapshot), self.field.robot_radius_m)
        raw = np.array(trace.raw_xy, dtype=np.float64)
        path = smooth(raw, discs, p.smoothing_clearance_m) if p.smoothing and len(raw) > 2 else raw
        seg = polyline_clearance(path, discs, self.field)
        length = float(np.hypot(*np.diff(path, axis=0).T).sum()) if len(raw) > 1 else 0.0
        return Plan(
            waypoints=tuple(Point(x, y) for x, y in path.tolist()),
            requested_target=target,
            target=goal,
            reached_target=reached,
            target_adjusted=adjusted,
            start_in_collision=start_in_collision,
            length_m=length,
            min_clearance_m=float(seg.min()) if seg.size else math.inf,
            search=PotentialFieldSearch(
                raw_xy=trace.raw_xy,
                free_target=free_target,
                local_minima=trace.local_minima,
                gradient_steps=trace.gradient_steps,
                wavefront_expansions=trace.wavefront_expansions,
                gradient_cells=trace.gradient_cells,
                wavefront_cells=trace.wavefront_cells,
                lane_applied=fl.lane_applied,
            ),
        )

    def free_target(self, snapshot: PlanningSnapshot, target: Point) -> Point:
        """The target, or the free cell nearest to it if its cell is not free (where `plan`
        starts its search)."""
        fl = self.fields(snapshot, target)
        if fl.lethal.flat[self.grid.cell_of(target.x_m, target.y_m)]:
            return self.grid.centre(nearest_free(fl, target))
        return target


@functools.lru_cache(maxsize=8)
def planner_for(field: FieldGeometry, params: PotentialFieldParams) -> PotentialFieldPlanner:
    """One planner (with its precomputed tables) per field and parameter set."""
    return PotentialFieldPlanner(field, params)


def potential_grid(
    snapshot: PlanningSnapshot, target: Point, params: PotentialFieldParams
) -> tuple[GridShape, FloatArray, npt.NDArray[np.uint8]]:
    """The total potential at every cell centre and the collision grid (for figures)."""
    fl = planner_for(snapshot.field, params).fields(snapshot, target)
    return fl.grid, total_potential(fl, snapshot.robot, params), fl.lethal

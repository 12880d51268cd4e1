"""The planner contract: a `Planner` turns one cycle's snapshot and a target into a `Plan`.

Every planner of the registry (planners.registry) satisfies `Planner` and returns `Plan`, or
raises a `planners.errors.PlannerError`. What is common to every plan (the polyline to drive,
where it ends, its length and clearance) is a field of `Plan`; what only one algorithm knows
about its search (local minima, visited cells, graph size) is in `Plan.search`, a record of
that planner's own type, whose `counters()` name the figures a report prints.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point
from planners.errors import InvalidSnapshot, TargetOutsideField
from planners.snapshot import PlanningSnapshot


class SearchRecord(Protocol):
    """What one planner reports about how it found a plan (its own frozen dataclass)."""

    def counters(self) -> Mapping[str, int | float | bool]:
        """The record's scalar figures by name (for JSON output and reports)."""
        ...


@dataclass(frozen=True, slots=True)
class Plan:
    """A collision-free polyline from the robot to the target, and how it was found.

    When the requested target cannot be reached (enclosed by players) the plan ends at the
    reachable point nearest to it and `reached_target` is False; when the target lay inside
    an obstacle it was moved to the nearest free point and `target_adjusted` is True.
    """

    # What to drive, robot -> target (the robot's position first, `target` last).
    waypoints: tuple[Point, ...]
    requested_target: Point
    # Where the plan ends: the requested target, or the point that replaced it.
    target: Point
    reached_target: bool
    target_adjusted: bool
    # The robot stood inside an obstacle's contact disc and was let out of it.
    start_in_collision: bool
    length_m: float
    # Smallest distance between the path and any contact disc or wall (robot centre terms).
    min_clearance_m: float
    search: SearchRecord


class Planner(Protocol):
    """A path planner for one field and one parameter set (built by planners.registry)."""

    def plan(self, snapshot: PlanningSnapshot, target: Point) -> Plan:
        """A path from the snapshot's robot pose to `target`, or a typed PlannerError."""
        ...

    def warm_up(self) -> None:
        """Do now what the first plan would do (tables, compiled code), so that no control
        cycle pays for it."""
        ...


def require_field(snapshot: PlanningSnapshot, field: FieldGeometry) -> None:
    """A planner made for one field refuses a snapshot of another."""
    if snapshot.field is not field and snapshot.field != field:
        raise InvalidSnapshot(
            f"the snapshot's field ({snapshot.field.length_m} x {snapshot.field.width_m} m) "
            f"is not the planner's ({field.length_m} x {field.width_m} m)"
        )


def require_finite_target(target: Point) -> None:
    """A target that is not a number lies on no field."""
    if not (math.isfinite(target.x_m) and math.isfinite(target.y_m)):
        raise TargetOutsideField(f"target ({target.x_m}, {target.y_m}) is not a number")

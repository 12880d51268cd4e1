"""The planners package's exception tree (after nav2's planner failure taxonomy).

Every planner raises only these on purpose. A caller that cannot use a plan catches
`PlannerError`; one that wants to react differently (e.g. stop instead of replanning)
catches the specific class. The message always says what was wrong and with which value.
"""

from __future__ import annotations


class PlannerError(Exception):
    """Root of every error a planner raises on purpose."""


class InvalidSnapshot(PlannerError, ValueError):
    """The input cannot be planned on at all: NaN or infinite coordinates, a negative radius."""


class StartOutsideField(PlannerError):
    """The robot's position lies outside the field rectangle."""


class TargetOutsideField(PlannerError):
    """The requested target lies outside the field rectangle."""


class StartOccupied(PlannerError):
    """The robot stands inside an obstacle's grown disc (planners that cannot escape from it:
    the visibility graph; the potential-field planner escapes instead and flags the plan)."""


class TargetOccupied(PlannerError):
    """The target lies inside an obstacle's grown disc (visibility graph; the potential-field
    planner moves the target to the nearest free cell instead and flags the plan)."""


class NoPathFound(PlannerError):
    """Not even a point nearer to the target than the robot's own cell can be reached:
    the robot is boxed in by obstacles and walls."""


class PlanIterationLimit(PlannerError):
    """The search ran into its iteration cap (a bug guard: a correct search on a finite grid
    stops long before it)."""


class UnknownPlanner(PlannerError, ValueError):
    """A planner name that planners.registry does not know."""

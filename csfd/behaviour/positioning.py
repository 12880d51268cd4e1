"""Positioning at the goal: drive to the target, and once there hold the place and face the
ball until the target moves on.

Holding matters: turning to face the ball changes the angle to a target a few cm away, and
with it the coordination's angle-dependent tolerance, which must not send the robot driving
in circles.
"""

from __future__ import annotations

from dataclasses import dataclass

from csfd.model.control import Goal, Manoeuvre, MotionRequest
from csfd.model.geometry import Point

# Once arrived, the robot holds its place until its target moves farther than this.
HOLD_RADIUS_M = 0.3


@dataclass(frozen=True, slots=True)
class Hold:
    """Where the robot arrived and stays (None while it drives)."""

    at: Point | None = None


def step(goal: Goal, hold: Hold) -> tuple[MotionRequest, Hold]:
    """Face the ball (the target's heading) while holding, else drive to the target."""
    target = goal.target
    if goal.at_target:
        hold = Hold(target.point)
    elif hold.at is not None and hold.at.distance_to(target.point) > HOLD_RADIUS_M:
        hold = Hold(None)
    manoeuvre = Manoeuvre.FACE if hold.at is not None else Manoeuvre.DRIVE
    return MotionRequest(manoeuvre, target), hold

"""Field-frame geometry: the one module that owns poses and frame transforms.

Field frame: origin at the centre spot, x towards the opponent goal, y to the left,
angles counter-clockwise in radians. Robot frame: x forward, y to the left.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


def wrap_angle(theta_rad: float) -> float:
    """The same angle in [-pi, pi)."""
    return (theta_rad + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True, slots=True)
class Point:
    """A position in metres."""

    x_m: float
    y_m: float

    def distance_to(self, other: Point) -> float:
        return math.hypot(other.x_m - self.x_m, other.y_m - self.y_m)

    def bearing_to(self, other: Point) -> float:
        """Direction from this point to the other, in the frame both are in."""
        return math.atan2(other.y_m - self.y_m, other.x_m - self.x_m)


@dataclass(frozen=True, slots=True)
class Pose2D:
    """A position in metres and a heading in radians (counter-clockwise from +x)."""

    x_m: float
    y_m: float
    theta_rad: float

    @property
    def point(self) -> Point:
        return Point(self.x_m, self.y_m)

    def to_local(self, p: Point) -> Point:
        """A field-frame point seen in this pose's (robot) frame."""
        dx, dy = p.x_m - self.x_m, p.y_m - self.y_m
        c, s = math.cos(self.theta_rad), math.sin(self.theta_rad)
        return Point(c * dx + s * dy, -s * dx + c * dy)

    def to_field(self, p: Point) -> Point:
        """A point given in this pose's (robot) frame, in the field frame."""
        c, s = math.cos(self.theta_rad), math.sin(self.theta_rad)
        return Point(self.x_m + c * p.x_m - s * p.y_m, self.y_m + s * p.x_m + c * p.y_m)

    def compose(self, delta: Pose2D) -> Pose2D:
        """This pose moved by `delta`, which is given in this pose's frame (odometry step)."""
        moved = self.to_field(Point(delta.x_m, delta.y_m))
        return Pose2D(moved.x_m, moved.y_m, wrap_angle(self.theta_rad + delta.theta_rad))

"""Field geometry of the 2001 walled middle-size field. Values come from etc/defaults.toml [field].

Config dataclasses declare allowed ranges as plain `field(metadata={"min": .., "max": ..})`
so that any package can declare them without importing the loader (csfd.config reads them).
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True, slots=True)
class FieldGeometry:
    """The playing area inside the walls, centred on the centre spot; all lengths in metres.

    The 2001 rule text is lost; these numbers are the reference's recommendation
    (docs/reference/planning_team.md section 6.1), not verified values.
    """

    length_m: float = field(metadata={"min": 1.0, "max": 30.0})
    width_m: float = field(metadata={"min": 1.0, "max": 20.0})
    goal_width_m: float = field(metadata={"min": 0.2, "max": 5.0})
    goal_depth_m: float = field(metadata={"min": 0.1, "max": 2.0})
    goal_height_m: float = field(metadata={"min": 0.1, "max": 3.0})
    wall_height_m: float = field(metadata={"min": 0.05, "max": 2.0})
    line_width_m: float = field(metadata={"min": 0.01, "max": 0.5})
    centre_circle_radius_m: float = field(metadata={"min": 0.1, "max": 5.0})
    penalty_area_depth_m: float = field(metadata={"min": 0.1, "max": 5.0})
    penalty_area_width_m: float = field(metadata={"min": 0.1, "max": 10.0})
    ball_radius_m: float = field(metadata={"min": 0.01, "max": 0.5})
    robot_radius_m: float = field(metadata={"min": 0.05, "max": 1.0})

    @property
    def half_length_m(self) -> float:
        return self.length_m / 2.0

    @property
    def half_width_m(self) -> float:
        return self.width_m / 2.0

    def __post_init__(self) -> None:
        if self.goal_width_m >= self.width_m:
            raise ValueError("goal_width_m must be smaller than width_m")
        if self.penalty_area_width_m > self.width_m:
            raise ValueError("penalty_area_width_m must not exceed width_m")

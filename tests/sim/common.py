"""What the match-world tests share: the shipped field and match configuration."""

from __future__ import annotations

import math

from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D
from csfd.sim.match_config import load_match_config
from csfd.sim.world import World
from tests.conftest import ETC

FIELD = load_config(ETC, "alpha").field  # 9 x 5 m, goals 2 m wide and 0.5 m deep
MATCH = load_match_config(ETC)
PHYSICS = MATCH.physics
R = FIELD.robot_radius_m
BR = FIELD.ball_radius_m


def physics_world() -> World:
    return World(FIELD, PHYSICS)


def seated_ball(pose: Pose2D, gap_m: float = 0.002) -> Point:
    """The ball resting against the front of a robot at `pose`."""
    d = R + BR + gap_m
    return Point(pose.x_m + d * math.cos(pose.theta_rad), pose.y_m + d * math.sin(pose.theta_rad))


def speed(p: Point) -> float:
    return math.hypot(p.x_m, p.y_m)

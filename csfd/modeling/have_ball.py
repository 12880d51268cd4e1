"""haveBall: whether the ball is between the flippers, from the ball sensor on a P2OS digital
input (an assumption about the hardware, docs/skills.md: a light barrier across the flippers'
mouth, wired to DIGIN `ball_sensor_bit`, active low by default). The camera cannot tell: its
view meets the floor ~0.6 m ahead.

    held = sensed(digin, stamp_s, now_s, bit, active_low)
    ball = held_ball(pose, field, now_s)      # the world model's ball while it is held

The reading comes with the SIP that carried it; a SIP older than HAVE_BALL_MAX_AGE_S says
nothing (the ball may have gone meanwhile), so haveBall is then false.
"""

from __future__ import annotations

import math

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point
from csfd.model.world import BallEstimate, PoseEstimate

# Three SIP cycles: older, the base link is failing, and the ball counts as not held.
HAVE_BALL_MAX_AGE_S = 0.3
# Where a held ball is known to lie: within the flippers' play of the front.
HELD_BALL_GAP_M = 0.01
HELD_BALL_SIGMA_M = 0.03


def sensed(digin: int | None, stamp_s: float, now_s: float, bit: int, *, active_low: bool) -> bool:
    """The ball sensor's reading in a SIP's DIGIN byte (None: no SIP)."""
    if digin is None or not now_s - stamp_s <= HAVE_BALL_MAX_AGE_S:
        return False
    level = bool(digin >> bit & 1)
    return level is not active_low


def held_ball(pose: PoseEstimate, field: FieldGeometry, now_s: float) -> BallEstimate:
    """The ball in the flippers: just in front of the robot, moving with it (the pose's
    uncertainty carries over)."""
    p = pose.pose
    d = field.robot_radius_m + field.ball_radius_m + HELD_BALL_GAP_M
    c, s = math.cos(p.theta_rad), math.sin(p.theta_rad)
    sigma = math.hypot(HELD_BALL_SIGMA_M, pose.sigma_xy_m + d * pose.sigma_theta_rad)
    return BallEstimate(Point(p.x_m + d * c, p.y_m + d * s), 0.0, 0.0, sigma, now_s)

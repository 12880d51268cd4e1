"""The kicker's guard: a requested kick fires only with the ball in the flippers (the ball
sensor) and the robot facing its aim within the request's tolerance. Anything else would
kick the air, or the ball somewhere it was not meant to go."""

from __future__ import annotations

from csfd.model.control import KickRequest
from csfd.model.geometry import Pose2D, wrap_angle


def aim_error_rad(request: KickRequest, pose: Pose2D) -> float:
    """How far the heading is from the bearing to the kick's aim (radians, >= 0)."""
    return abs(wrap_angle(pose.point.bearing_to(request.aim) - pose.theta_rad))


def fires(request: KickRequest | None, pose: Pose2D, have_ball: bool) -> bool:
    """Whether this cycle's kick request becomes a pulse."""
    if request is None or not have_ball:
        return False
    return aim_error_rad(request, pose) <= request.tolerance_rad

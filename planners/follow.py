"""A path follower for the 100 ms control cycle: a plan in, one velocity command out.

The same rules as the motion model of the comparison (planners.motion, reference 2.9): the
speed is set by the smallest obstacle clearance over the next `lookahead_m` of path, scaled
by cos(heading error), limited so that the robot can stop at the target; headings off by more
than `turn_in_place_rad` are first turned on the spot. The steering is pure pursuit towards
the path point `pursuit_m` ahead. Pure: no state, no clock; call it every cycle with the
newest plan and pose.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D, wrap_angle
from planners.geometry import discs_array, point_wall_clearance, points_array
from planners.params import MotionModelParams
from planners.snapshot import Obstacle

# Pure-pursuit look-ahead: far enough to smooth the 10 cm grid's corners, near enough to
# follow a path that passes an obstacle at the 0.3 m the planner keeps.
PURSUIT_M = 0.4
# Within this distance of the target the command is "stop, arrived".
ARRIVED_M = 0.05
# Turning rate per radian of heading error when turning on the spot (capped at omega_max).
TURN_GAIN_PER_S = 3.0


@dataclass(frozen=True, slots=True)
class MotionCommand:
    v_m_s: float
    omega_rad_s: float
    arrived: bool
    clearance_m: float  # the clearance that set the speed


def _points_along(pts: np.ndarray, dists: np.ndarray) -> np.ndarray:
    """The points `dists` metres along the polyline from its start (n x 2; beyond its end,
    its end), the polyline's lengths computed once for all of them."""
    seg = np.diff(pts, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    s = np.minimum(dists, cum[-1])
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(lengths) - 1)
    safe = np.where(lengths[k] > 0.0, lengths[k], 1.0)
    t = np.where(lengths[k] > 0.0, (s - cum[k]) / safe, 0.0)
    out: np.ndarray = pts[k] + t[:, None] * seg[k]
    return out


def _point_along(pts: np.ndarray, dist: float) -> tuple[float, float]:
    """The point `dist` metres along the polyline from its start."""
    x, y = _points_along(pts, np.array([dist]))[0]
    return float(x), float(y)


def follow_path(
    pose: Pose2D,
    waypoints: Sequence[Point],
    obstacles: Sequence[Obstacle],
    field: FieldGeometry,
    params: MotionModelParams,
) -> MotionCommand:
    """The velocity command that drives `pose` along `waypoints` (robot -> target)."""
    if not waypoints:
        return MotionCommand(0.0, 0.0, True, math.inf)
    goal = waypoints[-1]
    to_goal = pose.point.distance_to(goal)
    if to_goal < ARRIVED_M:
        return MotionCommand(0.0, 0.0, True, math.inf)
    pts = (
        points_array([pose.point, *waypoints[1:]])
        if len(waypoints) > 1
        else points_array([pose.point, goal])
    )
    # Samples along the next `lookahead_m` of path for the clearance that sets the speed.
    n = max(2, math.ceil(params.lookahead_m / params.step_m) + 1)
    ahead = _points_along(pts, np.linspace(0.0, params.lookahead_m, n))
    discs = discs_array(obstacles, field.robot_radius_m)
    clear = math.inf
    if discs.shape[0]:
        d = np.hypot(ahead[:, None, 0] - discs[None, :, 0], ahead[:, None, 1] - discs[None, :, 1])
        clear = float((d - discs[None, :, 2]).min())
    if params.walls_slow_down:
        clear = min(clear, float(point_wall_clearance(ahead, field).min()))
    span = params.clearance_fast_m - params.clearance_slow_m
    frac = min(max((clear - params.clearance_slow_m) / span, 0.0), 1.0)
    v = params.v_min_m_s + (params.v_max_m_s - params.v_min_m_s) * frac
    # Stop at the target: v^2 <= 2 * decel * distance.
    v = min(v, math.sqrt(2.0 * params.decel_m_s2 * to_goal))
    px, py = _point_along(pts, min(PURSUIT_M, to_goal))
    alpha = wrap_angle(math.atan2(py - pose.y_m, px - pose.x_m) - pose.theta_rad)
    if abs(alpha) > params.turn_in_place_rad:
        omega = math.copysign(min(params.omega_max_rad_s, TURN_GAIN_PER_S * abs(alpha)), alpha)
        return MotionCommand(0.0, omega, False, clear)
    v *= max(0.0, math.cos(alpha))
    look = math.hypot(px - pose.x_m, py - pose.y_m)
    curvature = 2.0 * math.sin(alpha) / look if look > 1e-9 else 0.0
    omega = v * curvature
    if abs(omega) > params.omega_max_rad_s:
        scale = params.omega_max_rad_s / abs(omega)
        v *= scale
        omega *= scale
    return MotionCommand(v, omega, False, clear)

"""Utilities of the field roles for one robot (paper section 5.2).

"Basically a heuristic for the time it would take the player to reach the position": the
weighted sum of the paper's five criteria, each turned into seconds, negated so that larger
is better (docs/reference/planning_team.md 5.4):

    u = -( w_d * d / v_nom + w_1 * |a1| / w_nom + w_2 * |a2| / w_nom
           + w_b * |b| / w_nom + w_n * n * t_block )

d: Euclidean distance to the target; a1: the turn towards the target; a2: the turn at the
target to face the ball; b: the angle between the robot's heading and the ball; n: objects
(other players) within block_radius_m of the straight line to the target.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from csfd.coordination.params import CoordinationConfig
from csfd.model.geometry import Point, Pose2D, wrap_angle
from csfd.model.roles import Role

# Below this distance the robot is at its target: there is no turn "towards" it.
_AT_TARGET_M = 0.05


@dataclass(frozen=True, slots=True)
class Criteria:
    """The paper's five criteria for one robot and one target."""

    distance_m: float
    turn_to_target_rad: float
    turn_at_target_rad: float
    ball_angle_rad: float
    blocking: int


def blocking_count(start: Point, end: Point, objects: Iterable[Point], radius_m: float) -> int:
    """Objects within radius_m of the segment start-end, not counting ones at `start`."""
    dx, dy = end.x_m - start.x_m, end.y_m - start.y_m
    length2 = dx * dx + dy * dy
    n = 0
    for o in objects:
        ox, oy = o.x_m - start.x_m, o.y_m - start.y_m
        t = 0.0 if length2 == 0.0 else min(1.0, max(0.0, (ox * dx + oy * dy) / length2))
        if t == 0.0:
            continue  # beside or behind the robot: not in between
        if math.hypot(ox - t * dx, oy - t * dy) <= radius_m:
            n += 1
    return n


def criteria(
    me: Pose2D, target: Point, ball: Point, objects: Iterable[Point], radius_m: float
) -> Criteria:
    d = me.point.distance_to(target)
    to_ball_at_target = target.bearing_to(ball)
    if d < _AT_TARGET_M:
        a1 = 0.0
        a2 = wrap_angle(to_ball_at_target - me.theta_rad)
    else:
        travel = me.point.bearing_to(target)
        a1 = wrap_angle(travel - me.theta_rad)
        a2 = wrap_angle(to_ball_at_target - travel)
    b = wrap_angle(me.point.bearing_to(ball) - me.theta_rad)
    return Criteria(
        d, abs(a1), abs(a2), abs(b), blocking_count(me.point, target, objects, radius_m)
    )


def utility(c: Criteria, role: Role, config: CoordinationConfig) -> float:
    """The role's utility (negated seconds; larger is better)."""
    w = config.weights(role)
    turn = config.nominal_turn_rate_rad_s
    seconds = (
        w.distance * c.distance_m / config.nominal_speed_m_s
        + w.turn_to_target * c.turn_to_target_rad / turn
        + w.turn_at_target * c.turn_at_target_rad / turn
        + w.ball_angle * c.ball_angle_rad / turn
        + w.blocking * c.blocking * config.blocking_s
    )
    return -seconds


def with_hysteresis(u: float, config: CoordinationConfig) -> float:
    """The utility of a role its robot already holds: the time cost shrunk by the hysteresis
    factor and bonus, so the robot gives the role up only if clearly worse at it."""
    return u * config.hysteresis_factor + config.hysteresis_bonus_s

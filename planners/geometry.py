"""Vectorised clearance geometry shared by the planners, the motion model and the tests.

Clearance is measured for the robot's centre: the distance to an obstacle's centre minus the
contact distance (obstacle radius + own robot radius), and the distance to a wall minus the own
robot radius. Negative clearance means collision.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point
from planners.snapshot import Obstacle, PlanningSnapshot

FloatArray = npt.NDArray[np.float64]


def points_array(points: Sequence[Point]) -> FloatArray:
    return np.array([(p.x_m, p.y_m) for p in points], dtype=np.float64).reshape(-1, 2)


def obstacles_to_avoid(snapshot: PlanningSnapshot) -> list[Obstacle]:
    """The snapshot's players, and the ball when the robot has to go around it."""
    obstacles = list(snapshot.obstacles)
    if snapshot.avoid_ball and snapshot.ball is not None:
        ball = snapshot.ball
        obstacles.append(Obstacle(ball.x_m, ball.y_m, snapshot.field.ball_radius_m))
    return obstacles


def discs_array(obstacles: Sequence[Obstacle], robot_radius_m: float) -> FloatArray:
    """(m, 3) array of obstacle centre x, y and contact distance."""
    return np.array(
        [(o.x_m, o.y_m, o.radius_m + robot_radius_m) for o in obstacles], dtype=np.float64
    ).reshape(-1, 3)


def segment_disc_clearance(a: FloatArray, b: FloatArray, discs: FloatArray) -> FloatArray:
    """(n, m) clearance of each segment a[i] -> b[i] from each disc (x, y, r)."""
    if discs.shape[0] == 0:
        return np.full((a.shape[0], 0), np.inf)
    d = b - a  # (n, 2)
    len2 = np.einsum("ij,ij->i", d, d)[:, None]  # (n, 1)
    rel = discs[None, :, :2] - a[:, None, :]  # (n, m, 2)
    t = np.einsum("nmk,nk->nm", rel, d) / np.where(len2 > 0.0, len2, 1.0)
    t = np.clip(t, 0.0, 1.0)
    closest = a[:, None, :] + t[:, :, None] * d[:, None, :]
    dist = np.hypot(closest[..., 0] - discs[None, :, 0], closest[..., 1] - discs[None, :, 1])
    result: FloatArray = dist - discs[None, :, 2]
    return result


def point_wall_clearance(p: FloatArray, field: FieldGeometry) -> FloatArray:
    """(n,) clearance of points from the field's walls (the rectangle, goal mouths closed)."""
    hl, hw = field.half_length_m, field.half_width_m
    r = field.robot_radius_m
    result: FloatArray = (
        np.minimum(np.minimum(hl - p[:, 0], hl + p[:, 0]), np.minimum(hw - p[:, 1], hw + p[:, 1]))
        - r
    )
    return result


def polyline_clearance(
    points: FloatArray, discs: FloatArray, field: FieldGeometry | None
) -> FloatArray:
    """(n-1,) clearance of each segment of a polyline from all discs (and the walls).

    A wall's distance is linear along a segment, so the endpoints give its minimum.
    """
    if points.shape[0] < 2:
        return np.zeros(0)
    a, b = points[:-1], points[1:]
    c = segment_disc_clearance(a, b, discs)
    seg: FloatArray = c.min(axis=1) if c.shape[1] else np.full(a.shape[0], np.inf)
    if field is not None:
        w = point_wall_clearance(points, field)
        seg = np.minimum(seg, np.minimum(w[:-1], w[1:]))
    return seg


def closest_points_on_polyline(points: FloatArray, queries: FloatArray) -> FloatArray:
    """(m, 2) the closest point of the polyline to each query point."""
    if points.shape[0] == 1:
        return np.repeat(points, queries.shape[0], axis=0)
    a, b = points[:-1], points[1:]
    d = b - a
    len2 = np.einsum("ij,ij->i", d, d)
    rel = queries[:, None, :] - a[None, :, :]  # (m, n, 2)
    t = np.einsum("mnk,nk->mn", rel, d) / np.where(len2 > 0.0, len2, 1.0)[None, :]
    t = np.clip(t, 0.0, 1.0)
    closest = a[None, :, :] + t[:, :, None] * d[None, :, :]  # (m, n, 2)
    dist2 = ((closest - queries[:, None, :]) ** 2).sum(axis=2)
    best = dist2.argmin(axis=1)
    result: FloatArray = closest[np.arange(queries.shape[0]), best]
    return result

"""Obstacles from a laser scan: the points the walled field does not explain, as discs.

The 2001 field was walled, so every return that does not lie on a wall or in a goal is a
player (or the ball, which the size filter keeps out). Scan points are put into
the field frame with the robot's pose and the laser's mount, points near the boundary are
dropped, the rest are split into clusters where consecutive points jump apart, and each
cluster of player size becomes a disc whose centre lies one radius behind the cluster's
centroid, as seen from the laser.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.model.world import ObstacleEstimate

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class ObstacleDetectionParams:
    # Returns closer than this to a wall or goal outline belong to the boundary.
    wall_margin_m: float = 0.15
    # Consecutive points farther apart than this start a new cluster.
    cluster_gap_m: float = 0.2
    # A player shows at least this many points, and its silhouette spans about its diameter
    # (0.5 m) from any side. The lower bound keeps the ball (0.22 m) out.
    min_points: int = 3
    max_extent_m: float = 0.7
    min_extent_m: float = 0.28
    # The disc reported for a player (the 2001 robots: about 0.25 m).
    radius_m: float = 0.25
    sigma_m: float = 0.1


def scan_points_in_field(
    pose: Pose2D, mount: Pose2D, range_m: FloatArray, angle_rad: FloatArray
) -> tuple[Point, FloatArray]:
    """The laser's position and its valid returns (N x 2, field frame, in scan order)."""
    laser = pose.compose(mount)
    ok = np.isfinite(range_m)
    r, a = range_m[ok], angle_rad[ok] + laser.theta_rad
    pts = np.stack([laser.x_m + r * np.cos(a), laser.y_m + r * np.sin(a)], axis=1)
    return laser.point, pts


def _inside_boundary(
    pts: FloatArray, field: FieldGeometry, margin_m: float
) -> npt.NDArray[np.bool_]:
    hl, hw = field.half_length_m - margin_m, field.half_width_m - margin_m
    return (np.abs(pts[:, 0]) < hl) & (np.abs(pts[:, 1]) < hw)


def detect_obstacles(
    pose: Pose2D,
    mount: Pose2D,
    range_m: FloatArray,
    angle_rad: FloatArray,
    field: FieldGeometry,
    stamp_s: float,
    params: ObstacleDetectionParams = ObstacleDetectionParams(),  # noqa: B008 (frozen)
) -> tuple[ObstacleEstimate, ...]:
    laser, pts = scan_points_in_field(pose, mount, range_m, angle_rad)
    if len(pts) == 0:
        return ()
    keep = _inside_boundary(pts, field, params.wall_margin_m)
    # Cluster boundaries: a jump between neighbours or a dropped (boundary) point between them.
    index = np.flatnonzero(keep)
    if len(index) == 0:
        return ()
    inner = pts[index]
    jumps = np.hypot(*np.diff(inner, axis=0).T) > params.cluster_gap_m
    breaks = jumps | (np.diff(index) > 1)
    starts = np.concatenate([[0], np.flatnonzero(breaks) + 1])
    ends = np.concatenate([starts[1:], [len(inner)]])
    found = []
    for s, e in zip(starts, ends, strict=True):
        cluster = inner[s:e]
        extent = float(np.hypot(*(cluster[-1] - cluster[0])))
        if e - s < params.min_points or not params.min_extent_m <= extent <= params.max_extent_m:
            continue
        cx, cy = cluster.mean(axis=0)
        bearing = math.atan2(cy - laser.y_m, cx - laser.x_m)
        # The laser sees the near half of the disc; the mean of points spread evenly over a
        # half circle lies 2/pi of a radius in front of the centre.
        back_m = params.radius_m * 2.0 / math.pi
        centre = Point(
            float(cx + back_m * math.cos(bearing)), float(cy + back_m * math.sin(bearing))
        )
        found.append(ObstacleEstimate(centre, params.radius_m, params.sigma_m, stamp_s))
    return tuple(found)

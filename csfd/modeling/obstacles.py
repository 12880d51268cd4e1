"""Obstacles from a laser scan: the points the walled field does not explain, as discs.

The 2001 field was walled, so every return that does not lie on a wall or in a goal is a
player (or the ball, which the size filter keeps out). Scan points are put into
the field frame with the laser's pose (the robot's pose composed with the laser's mount,
once per cycle, by `step`), points near the boundary are
dropped, the rest are split into clusters where consecutive points jump apart, and each
cluster of player size becomes a disc whose centre lies one radius behind the cluster's
nearest return, as seen from the laser. A cluster too small for a player counts when a
nearer cluster right beside it hides the rest (a player behind the ball).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.model.sensing import LaserScan
from csfd.model.world import ObstacleEstimate, PoseEstimate
from csfd.modeling._disc_fit import refine_disc

FloatArray = npt.NDArray[np.float64]

# A scan comes every 27 ms; one older than this is missing: no obstacles from it (and the
# motion stage allows no driving on it, see csfd.motion.blind).
SCAN_MAX_AGE_S = 0.2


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
    laser: Pose2D, range_m: FloatArray, angle_rad: FloatArray
) -> tuple[Point, FloatArray]:
    """The laser's position and its valid returns (N x 2, field frame, in scan order), given
    the laser's pose in the field."""
    ok = np.isfinite(range_m)
    r, a = range_m[ok], angle_rad[ok] + laser.theta_rad
    pts = np.stack([laser.x_m + r * np.cos(a), laser.y_m + r * np.sin(a)], axis=1)
    return laser.point, pts


def _inside_boundary(
    pts: FloatArray, field: FieldGeometry, margin_m: float
) -> npt.NDArray[np.bool_]:
    hl, hw = field.half_length_m - margin_m, field.half_width_m - margin_m
    return (np.abs(pts[:, 0]) < hl) & (np.abs(pts[:, 1]) < hw)


# Gauss-Newton steps of the disc fit; it converges in a handful from its start.
DISC_FIT_ITERATIONS = 8


def refine_disc_reference(
    points: FloatArray, start: FloatArray, radius_m: float, iterations: int
) -> FloatArray:
    """Gauss-Newton on |p - c| - r from `start`: the readable version of the compiled
    `_disc_fit.refine_disc` the match runs (the tests hold that one to this)."""
    c = start.copy()
    for _ in range(iterations):
        d = points - c
        norm = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)
        residual = norm - radius_m
        jac = -d / norm[:, None]
        step, *_ = np.linalg.lstsq(jac, -residual, rcond=None)
        c = c + step
    return c


def _fit_disc(points: FloatArray, dist: FloatArray, laser: Point, radius_m: float) -> Point:
    """The centre of a disc of known radius through the points, on their far side.

    Starts one radius behind the nearest return (exact for a disc seen whole) and refines by
    least squares on |p - c| - r, which also places a disc seen only in part (its edge
    peeking out behind the ball) where it is.
    """
    k = int(np.argmin(dist))
    bearing = math.atan2(points[k, 1] - laser.y_m, points[k, 0] - laser.x_m)
    reach = float(dist[k]) + radius_m
    sx, sy = laser.x_m + reach * math.cos(bearing), laser.y_m + reach * math.sin(bearing)
    cx, cy = refine_disc(points, sx, sy, radius_m, DISC_FIT_ITERATIONS)
    # A circle fits on either side of an arc; ours lies beyond the points, never before them.
    beyond = math.hypot(cx - laser.x_m, cy - laser.y_m) > float(dist.min())
    ok = beyond and math.isfinite(cx) and math.isfinite(cy)
    return Point(cx, cy) if ok and math.hypot(cx - sx, cy - sy) < 2 * radius_m else Point(sx, sy)


def _occluded(
    clusters: list[tuple[int, int]], k: int, dist: FloatArray, margin_m: float = 0.1
) -> bool:
    """Whether cluster k is cut off by a nearer cluster right beside it (a player partly
    hidden behind the ball or another player), so that its small extent says nothing."""
    s, e = clusters[k]
    before = k > 0 and clusters[k - 1][1] == s and dist[s - 1] < dist[s] - margin_m
    after = k + 1 < len(clusters) and clusters[k + 1][0] == e and dist[e] < dist[e - 1] - margin_m
    return bool(before or after)


def detect_obstacles(
    laser_pose: Pose2D,
    range_m: FloatArray,
    angle_rad: FloatArray,
    field: FieldGeometry,
    stamp_s: float,
    params: ObstacleDetectionParams = ObstacleDetectionParams(),  # noqa: B008 (frozen)
) -> tuple[ObstacleEstimate, ...]:
    """The players in one scan taken from `laser_pose` (field frame), stamped `stamp_s`."""
    laser, pts = scan_points_in_field(laser_pose, range_m, angle_rad)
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
    dist = np.hypot(inner[:, 0] - laser.x_m, inner[:, 1] - laser.y_m)
    clusters = list(zip(starts, ends, strict=True))
    found = []
    for k, (s, e) in enumerate(clusters):
        cluster = inner[s:e]
        extent = float(np.hypot(*(cluster[-1] - cluster[0])))
        if e - s < params.min_points or extent > params.max_extent_m:
            continue
        if extent < params.min_extent_m and not _occluded(clusters, k, dist):
            continue  # too small for a player, and nothing in front cuts it: the ball, noise
        centre = _fit_disc(cluster, dist[s:e], laser, params.radius_m)
        found.append(ObstacleEstimate(centre, params.radius_m, params.sigma_m, stamp_s))
    return tuple(found)


# An obstacle out of the laser's view is remembered this long: the laser sees 180 degrees,
# and a robot turning away from a player must not forget it and plan straight through it.
OBSTACLE_MEMORY_S = 3.0
# A new sighting this close to a remembered obstacle is the same obstacle.
SAME_OBSTACLE_M = 0.5
# The laser sees +-90 degrees; a remembered obstacle wholly this far inside the edge, and
# nearer than this range, would have been seen if it were still there.
VIEW_EDGE_MARGIN_RAD = math.radians(10.0)
VIEW_RANGE_M = 6.0


@dataclass(frozen=True, slots=True)
class ObstacleMemory:
    """Short-term memory of obstacles: what the laser saw, kept while it is out of view."""

    known: tuple[ObstacleEstimate, ...] = ()


def remember(
    memory: ObstacleMemory, laser: Pose2D, seen: tuple[ObstacleEstimate, ...], now_s: float
) -> ObstacleMemory:
    """Merge one scan's obstacles (`laser` = the laser's pose); `known` is what to plan with."""
    kept = list(seen)
    for old in memory.known:
        if now_s - old.stamp_s > OBSTACLE_MEMORY_S:
            continue  # too old
        if any(s.position.distance_to(old.position) < SAME_OBSTACLE_M for s in seen):
            continue  # seen again: the new sighting replaces it
        local = laser.to_local(old.position)
        distance = math.hypot(local.x_m, local.y_m)
        # The whole disc must be in view (a player half out of the scan is not detected).
        half_width = math.asin(min(1.0, old.radius_m / max(distance, 1e-6)))
        bearing = abs(math.atan2(local.y_m, local.x_m)) + half_width
        if bearing < math.pi / 2 - VIEW_EDGE_MARGIN_RAD and distance < VIEW_RANGE_M:
            continue  # in plain view and not seen: it has gone
        kept.append(old)
    return ObstacleMemory(tuple(kept))


def scan_age_s(scan: LaserScan | None, now_s: float) -> float:
    """How old the newest scan is (infinite when there is none)."""
    return math.inf if scan is None else now_s - scan.stamp_s


def step(
    scan: LaserScan | None,
    pose: PoseEstimate,
    mount: Pose2D,
    memory: ObstacleMemory,
    field: FieldGeometry,
    now_s: float,
) -> tuple[tuple[ObstacleEstimate, ...], ObstacleMemory]:
    """This cycle's obstacles and the new memory. A missing or stale scan (older than
    SCAN_MAX_AGE_S) gives no obstacles and leaves the memory as it was."""
    if scan is None or scan_age_s(scan, now_s) > SCAN_MAX_AGE_S:
        return (), memory
    laser = pose.pose.compose(mount)
    seen = detect_obstacles(laser, scan.range_m, scan.angle_rad, field, scan.stamp_s)
    memory = remember(memory, laser, seen, now_s)
    return memory.known, memory

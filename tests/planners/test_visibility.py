"""The extended visibility graph: shortest among the paths that keep the clearance."""

from __future__ import annotations

import math
import random
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from csfd.model.geometry import Point, Pose2D
from planners.errors import NoPathFound, StartOccupied, TargetOccupied, TargetOutsideField
from planners.geometry import points_array, polyline_clearance
from planners.snapshot import Obstacle, PlanningSnapshot
from planners.visibility import plan_visibility
from tests.planners.helpers import FIELD, PLANNER

VG = PLANNER.visibility
R = FIELD.robot_radius_m


def grown(obstacles: tuple[Obstacle, ...]) -> np.ndarray:
    return np.array([(o.x_m, o.y_m, o.radius_m + R + VG.clearance_m) for o in obstacles]).reshape(
        -1, 3
    )


def fine_grid_length(snap: PlanningSnapshot, target: Point, cell: float) -> float:
    """Shortest 16-connected path on a fine grid of free points: an upper bound of the truth
    (each of its edges is a feasible straight segment), within ~3 % of it."""
    hx, hy = FIELD.half_length_m - R, FIELD.half_width_m - R
    xs = np.arange(-hx, hx + 1e-9, cell)
    ys = np.arange(-hy, hy + 1e-9, cell)
    gx, gy = np.meshgrid(xs, ys)
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    pts = np.vstack([pts, [[snap.robot.x_m, snap.robot.y_m], [target.x_m, target.y_m]]])
    n = pts.shape[0]
    discs = grown(snap.obstacles)
    free = (
        np.hypot(pts[:, None, 0] - discs[None, :, 0], pts[:, None, 1] - discs[None, :, 1])
        >= discs[None, :, 2]
    ).all(axis=1)
    from scipy.spatial import cKDTree

    tree = cKDTree(pts)
    pairs = tree.query_pairs(cell * math.sqrt(5) + 1e-9, output_type="ndarray")
    a, b = pts[pairs[:, 0]], pts[pairs[:, 1]]
    ok = free[pairs[:, 0]] & free[pairs[:, 1]]
    ok &= polyline_free(a, b, discs)
    w = np.hypot(*(b - a).T)
    graph = csr_matrix((w[ok], (pairs[ok, 0], pairs[ok, 1])), shape=(n, n))
    dist = dijkstra(graph, directed=False, indices=n - 2)
    return float(dist[n - 1])


def polyline_free(a: np.ndarray, b: np.ndarray, discs: np.ndarray) -> np.ndarray:
    from planners.geometry import segment_disc_clearance

    free: np.ndarray = segment_disc_clearance(a, b, discs).min(axis=1) >= 0.0
    return free


def test_free_field_gives_the_straight_line() -> None:
    snap = PlanningSnapshot(FIELD, Pose2D(-3.0, -1.0, 0.0), ())
    p = plan_visibility(snap, Point(3.0, 1.0), VG)
    assert p.waypoints == (Point(-3.0, -1.0), Point(3.0, 1.0))
    assert p.length_m == pytest.approx(math.hypot(6.0, 2.0))


def test_one_disc_gives_tangent_arc_tangent() -> None:
    snap = PlanningSnapshot(FIELD, Pose2D(-2.0, 0.0, 0.0), (Obstacle(0.0, 0.0, 0.25),))
    p = plan_visibility(snap, Point(2.0, 0.0), VG)
    r = 0.25 + R + VG.clearance_m
    tangent = math.sqrt(2.0**2 - r**2)
    arc = r * (math.pi - 2.0 * math.acos(r / 2.0))
    assert p.length_m == pytest.approx(2.0 * tangent + arc, rel=1e-9)
    seg = polyline_clearance(points_array(p.waypoints), grown(snap.obstacles), None)
    assert seg.min() >= -1e-3  # the drawn arc is a polyline inside the exact arc's hull


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_property_shortest_among_paths_with_the_clearance(seed: int) -> None:
    rnd = random.Random(seed)
    obstacles = tuple(
        Obstacle(rnd.uniform(-2.5, 2.5), rnd.uniform(-2.0, 2.0), 0.25) for _ in range(5)
    )
    discs = grown(obstacles)

    def free() -> Point:
        while True:
            x, y = rnd.uniform(-3.6, 3.6), rnd.uniform(-2.1, 2.1)
            if (np.hypot(discs[:, 0] - x, discs[:, 1] - y) > discs[:, 2] + 0.05).all():
                return Point(x, y)

    start, target = free(), free()
    snap = PlanningSnapshot(FIELD, Pose2D(start.x_m, start.y_m, 0.0), obstacles)
    try:
        p = plan_visibility(snap, target, VG)
    except NoPathFound:
        assert math.isinf(fine_grid_length(snap, target, 0.05))
        return
    pts = points_array(p.waypoints)
    # Drawn arcs are chords inside the exact arc; their sagitta is tiny at 20 points/rad.
    assert polyline_clearance(pts, discs, None).min() >= -r_sagitta(discs)
    assert p.length_m >= start.distance_to(target) - 1e-9
    upper = fine_grid_length(snap, target, 0.05)
    assert p.length_m <= upper + 1e-6


def r_sagitta(discs: np.ndarray) -> float:
    step = 1.0 / VG.arc_points_per_rad
    return float(discs[:, 2].max() * (1.0 - math.cos(step / 2.0))) + 1e-9


def test_small_clearance_passes_a_gap_a_large_one_does_not() -> None:
    gap = (Obstacle(0.0, 0.6, 0.25), Obstacle(0.0, -0.6, 0.25))
    walls = tuple(Obstacle(0.0, y, 0.25) for y in (-1.7, -2.5, 1.7, 2.5))
    snap = PlanningSnapshot(FIELD, Pose2D(-2.0, 0.0, 0.0), gap + walls)
    p = plan_visibility(snap, Point(2.0, 0.0), replace(VG, clearance_m=0.05))
    assert p.length_m == pytest.approx(4.0)
    with pytest.raises(NoPathFound, match="clearance"):
        plan_visibility(snap, Point(2.0, 0.0), replace(VG, clearance_m=0.2))


def test_failures_are_typed() -> None:
    o = (Obstacle(0.0, 0.0, 0.25),)
    snap = PlanningSnapshot(FIELD, Pose2D(0.3, 0.0, 0.0), o)
    with pytest.raises(StartOccupied, match="inside"):
        plan_visibility(snap, Point(2.0, 0.0), VG)
    snap = PlanningSnapshot(FIELD, Pose2D(-2.0, 0.0, 0.0), o)
    with pytest.raises(TargetOccupied):
        plan_visibility(snap, Point(0.2, 0.2), VG)
    with pytest.raises(TargetOutsideField):
        plan_visibility(snap, Point(5.0, 0.0), VG)

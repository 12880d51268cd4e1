"""The potential-field planner: its test oracles and the paper's features."""

from __future__ import annotations

import itertools
import math
import random
from collections import deque
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from csfd.model.geometry import Point, Pose2D
from planners.base import Plan
from planners.errors import (
    InvalidSnapshot,
    NoPathFound,
    PlanIterationLimit,
    StartOutsideField,
    TargetOutsideField,
)
from planners.geometry import discs_array, points_array, polyline_clearance
from planners.potential_field.planner import (
    PotentialFieldPlanner,
    planner_for,
    potential_grid,
    search_of,
)
from planners.snapshot import Obstacle, PlanningSnapshot
from tests.planners.helpers import FIELD, PF
from tests.planners.helpers import pf_plan as plan
from tests.planners.reference_search import reference_search

R = FIELD.robot_radius_m
# A second planner with its own tables (building them takes ~0.1 s, so only once).
OTHER = PotentialFieldPlanner(FIELD, PF)


def clearance_of(path: tuple[Point, ...], obstacles: tuple[Obstacle, ...]) -> float:
    seg = polyline_clearance(points_array(path), discs_array(obstacles, R), FIELD)
    return float(seg.min()) if seg.size else math.inf


def side_of(p: Plan, o: Obstacle) -> int:
    """+1 if the path passes the obstacle on its left (seen from the robot), -1 on its right."""
    pts = points_array(p.waypoints)
    k = int(np.argmin(np.hypot(pts[:, 0] - o.x_m, pts[:, 1] - o.y_m)))
    # The y of the path where it crosses the obstacle's x.
    xs, ys = pts[:, 0], pts[:, 1]
    order = np.argsort(xs)
    y_at = float(np.interp(o.x_m, xs[order], ys[order])) if k >= 0 else 0.0
    return 1 if y_at > o.y_m else -1


def test_free_field_gives_the_straight_line() -> None:
    params = replace(PF, k_heading=0.0)
    snap = PlanningSnapshot(FIELD, Pose2D(-3.0, -1.0, 2.0), ())
    p = plan(snap, Point(2.5, 1.5), params)
    assert p.reached_target
    assert p.waypoints == (Point(-3.0, -1.0), Point(2.5, 1.5))
    straight = math.hypot(5.5, 2.5)
    trace = search_of(p).raw_path
    raw = sum(a.distance_to(b) for a, b in zip(trace, trace[1:], strict=False))
    assert raw == pytest.approx(straight, abs=PF.cell_m)
    assert search_of(p).local_minima == 0


def test_search_runs_from_target_to_robot_and_path_runs_robot_to_target() -> None:
    snap = PlanningSnapshot(FIELD, Pose2D(-3.0, 0.0, 0.0), (Obstacle(0.0, 0.05, 0.25),))
    p = plan(snap, Point(3.0, 0.0), PF)
    assert search_of(p).raw_path[0] == Point(-3.0, 0.0)
    assert search_of(p).raw_path[-1] == Point(3.0, 0.0)
    g = PotentialFieldPlanner(FIELD, PF).grid
    # The first cell the gradient descent left is the target's.
    assert search_of(p).gradient_cells[0] == g.cell_of(3.0, 0.0)
    assert clearance_of(p.waypoints, snap.obstacles) >= 0.0
    assert len(p.waypoints) >= 3  # it went around, not through


def test_positions_stay_floating_point() -> None:
    snap = PlanningSnapshot(FIELD, Pose2D(-3.03, 0.017, 0.0), ())
    p = plan(snap, Point(2.987, -0.0312), PF)
    assert p.waypoints[0] == Point(-3.03, 0.017)
    assert p.waypoints[-1] == Point(2.987, -0.0312)
    off_centre = [
        q for q in search_of(p).raw_path[1:-1] if abs((q.x_m / PF.cell_m) % 1.0 - 0.5) > 1e-6
    ]
    assert off_centre, "gradient steps are not snapped to cell centres"


def _random_case(rnd: random.Random, n: int) -> tuple[PlanningSnapshot, Point]:
    obstacles = tuple(
        Obstacle(rnd.uniform(-3.8, 3.8), rnd.uniform(-2.3, 2.3), 0.25) for _ in range(n)
    )
    margin = 0.1  # starts and targets this clear of every contact disc and wall

    def free() -> tuple[float, float]:
        while True:
            x, y = rnd.uniform(-3.8 + margin, 3.8 - margin), rnd.uniform(-2.2, 2.2)
            if all(math.hypot(x - o.x_m, y - o.y_m) > 0.5 + margin for o in obstacles):
                return x, y

    sx, sy = free()
    tx, ty = free()
    snap = PlanningSnapshot(FIELD, Pose2D(sx, sy, rnd.uniform(-math.pi, math.pi)), obstacles)
    return snap, Point(tx, ty)


def reachable_cells(snap: PlanningSnapshot, target: Point) -> list[int]:
    """The free cells other than its own that an 8-connected walk from the robot's cell
    reaches (breadth first, on the planner's collision grid): an oracle apart from the
    planner's own search."""
    planner = planner_for(FIELD, PF)
    free = planner.fields(snap, target).lethal == 0
    g = planner.grid
    start = divmod(g.cell_of(snap.robot.x_m, snap.robot.y_m), g.nx)
    seen = {start}
    queue = deque([start])
    while queue:
        i, j = queue.popleft()
        for di, dj in itertools.product((-1, 0, 1), repeat=2):
            n = (i + di, j + dj)
            if 0 <= n[0] < g.ny and 0 <= n[1] < g.nx and n not in seen and free[n]:
                seen.add(n)
                queue.append(n)
    return [i * g.nx + j for i, j in seen - {start}]


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(0, 10))
# A robot boxed in by three players and the wall (hypothesis found it).
@example(seed=12522, n=8)
def test_property_collision_free_reached_or_best_point_deterministic(seed: int, n: int) -> None:
    snap, target = _random_case(random.Random(seed), n)
    try:
        p = plan(snap, target, PF)
    except NoPathFound:
        # Only right when no cell the robot can reach is nearer to the target than it is.
        own = snap.robot.point.distance_to(target)
        grid = planner_for(FIELD, PF).grid
        cells = reachable_cells(snap, target)
        nearest = min((grid.centre(k).distance_to(target) for k in cells), default=math.inf)
        assert nearest >= own - 1e-9
        return
    # No segment of the smoothed path nor of the raw path enters a contact disc or a wall.
    assert clearance_of(p.waypoints, snap.obstacles) >= 0.0
    assert clearance_of(search_of(p).raw_path, snap.obstacles) >= 0.0
    assert p.min_clearance_m >= 0.0
    assert p.waypoints[0] == snap.robot.point
    assert p.waypoints[-1] == p.target
    if p.target_adjusted:
        # A target this close to a disc has its cell centre in the collision margin.
        assert p.target.distance_to(target) < 2.0 * PF.cell_m
    elif p.reached_target:
        assert p.target == target
    else:
        # The best reachable point is nearer to the target than the robot is.
        assert p.target.distance_to(target) < snap.robot.point.distance_to(target)
    # The same input gives the same plan, also from another planner instance.
    assert plan(snap, target, PF) == p
    assert OTHER.plan(snap, target) == p


def test_u_shaped_trap_is_escaped_by_best_first_search() -> None:
    # A U of players around the target, open away from the robot: the descent from the
    # target towards the robot runs into the bottom of the U.
    cup = [(1.0, y) for y in (-1.0, -0.5, 0.0, 0.5, 1.0)]
    cup += [(x, s) for x in (1.5, 2.0) for s in (-1.0, 1.0)]
    obstacles = tuple(Obstacle(x, y, 0.25) for x, y in cup)
    snap = PlanningSnapshot(FIELD, Pose2D(-3.0, 0.0, 0.0), obstacles)
    p = plan(snap, Point(1.8, 0.0), PF)
    assert p.reached_target
    assert search_of(p).local_minima >= 1
    assert search_of(p).wavefront_expansions > 10
    assert search_of(p).wavefront_cells
    assert clearance_of(p.waypoints, obstacles) >= 0.0
    # The path leaves the U through its open side (x > 2.0).
    assert max(q.x_m for q in p.waypoints) > 2.0


def test_enclosed_target_gives_the_nearest_reachable_point() -> None:
    ring = tuple(
        Obstacle(1.5 + 0.9 * math.cos(a), 0.9 * math.sin(a), 0.25)
        for a in np.linspace(0.0, 2.0 * math.pi, 9)[:-1]
    )
    snap = PlanningSnapshot(FIELD, Pose2D(-3.0, 0.0, 0.0), ring)
    target = Point(1.5, 0.0)
    p = plan(snap, target, PF)
    assert not p.reached_target
    assert p.target != target
    # The substitute lies just outside the ring (in a notch between two players).
    assert 0.9 < p.target.distance_to(target) < 0.9 + 0.5 + 0.3
    assert not p.target_adjusted
    assert clearance_of(p.waypoints, ring) >= 0.0


def test_target_inside_an_obstacle_moves_to_the_nearest_free_cell() -> None:
    o = Obstacle(1.0, 0.0, 0.25)
    snap = PlanningSnapshot(FIELD, Pose2D(-3.0, 0.0, 0.0), (o,))
    p = plan(snap, Point(1.1, 0.1), PF)
    assert p.target_adjusted
    assert p.reached_target
    d = math.hypot(p.target.x_m - o.x_m, p.target.y_m - o.y_m)
    assert 0.5 < d < 0.5 + 0.2
    assert clearance_of(p.waypoints, (o,)) >= 0.0


def test_target_in_the_wall_band_moves_inside() -> None:
    snap = PlanningSnapshot(FIELD, Pose2D(0.0, 0.0, 0.0), ())
    p = plan(snap, Point(4.0, 2.45), PF)
    assert p.target_adjusted
    assert p.target.x_m <= FIELD.half_length_m - R
    assert p.target.y_m <= FIELD.half_width_m - R


def test_start_inside_an_obstacle_escapes_without_going_deeper() -> None:
    o = Obstacle(0.3, 0.0, 0.25)  # the robot at the origin overlaps it by 0.2 m
    snap = PlanningSnapshot(FIELD, Pose2D(0.0, 0.0, 0.0), (o,))
    p = plan(snap, Point(3.0, 0.0), PF)
    assert p.start_in_collision
    assert p.reached_target
    dist = [math.hypot(q.x_m - o.x_m, q.y_m - o.y_m) for q in search_of(p).raw_path]
    assert min(dist) >= dist[0] - 1e-9
    # Once it is out, it stays out.
    out = [i for i, d in enumerate(dist) if d > 0.5 + 0.1]
    assert out
    assert all(d > 0.5 for d in dist[out[0] :])


def test_failures_are_typed() -> None:
    snap = PlanningSnapshot(FIELD, Pose2D(0.0, 0.0, 0.0), ())
    with pytest.raises(TargetOutsideField, match="outside"):
        plan(snap, Point(4.2, 0.0), PF)
    with pytest.raises(TargetOutsideField):
        plan(snap, Point(math.nan, 0.0), PF)
    with pytest.raises(StartOutsideField):
        plan(PlanningSnapshot(FIELD, Pose2D(0.0, 2.6, 0.0), ()), Point(1.0, 0.0), PF)
    with pytest.raises(InvalidSnapshot):
        PlanningSnapshot(FIELD, Pose2D(0.0, math.inf, 0.0), ())
    with pytest.raises(InvalidSnapshot):
        PlanningSnapshot(FIELD, Pose2D(0.0, 0.0, 0.0), (Obstacle(1.0, 1.0, -0.1),))
    box = tuple(
        Obstacle(0.55 * math.cos(a), 0.55 * math.sin(a), 0.25)
        for a in np.linspace(0.0, 2.0 * math.pi, 11)[:-1]
    )
    with pytest.raises(NoPathFound, match="boxed in"):
        plan(PlanningSnapshot(FIELD, Pose2D(0.0, 0.0, 0.0), box), Point(3.0, 0.0), PF)
    tiny = replace(PF, max_iterations=100)
    cup = tuple(Obstacle(1.0, y, 0.25) for y in (-1.0, -0.5, 0.0, 0.5, 1.0))
    trapped = PlanningSnapshot(FIELD, Pose2D(-3.0, 0.0, 0.0), cup)
    with pytest.raises(PlanIterationLimit):
        plan(trapped, Point(1.8, 0.0), tiny)


def test_virtual_lane_keeps_the_path_out_of_the_ball_owners_way() -> None:
    owner = Pose2D(-1.0, 0.0, 0.0)  # a teammate with the ball, heading for the goal at +x
    mate = Obstacle(owner.x_m, owner.y_m, 0.25, "bravo", owner.theta_rad)
    robot = Pose2D(0.8, -1.8, math.pi / 2)
    target = Point(0.8, 1.8)  # straight across the owner's lane
    base = PlanningSnapshot(FIELD, robot, (mate,))
    with_lane = replace(base, ball_owner=owner)
    planner = PotentialFieldPlanner(FIELD, PF)

    def lane_exposure(p: Plan) -> float:
        return max(planner.lane_value(owner, q) for q in search_of(p).raw_path)

    p0 = planner.plan(base, target)
    p1 = planner.plan(with_lane, target)
    assert search_of(p1).lane_applied
    assert not search_of(p0).lane_applied
    assert lane_exposure(p1) < lane_exposure(p0)
    # Without the lane it crosses straight (x = 0.8); with it, farther from the owner.
    assert all(abs(q.x_m - 0.8) < 0.05 for q in search_of(p0).raw_path)
    crossing = [q.x_m for q in search_of(p1).raw_path if abs(q.y_m) < 0.2]
    assert min(crossing) > 0.8 + 0.4
    # A target inside the lane (a pass receiver) switches the lane off.
    p2 = planner.plan(with_lane, Point(0.0, 0.0))
    assert not search_of(p2).lane_applied


def test_ball_is_avoided_only_when_asked() -> None:
    ball = Point(0.0, 0.0)
    snap = PlanningSnapshot(FIELD, Pose2D(-2.0, 0.0, 0.0), (), ball=ball)
    direct = plan(snap, Point(2.0, 0.0), PF)
    assert direct.waypoints == (Point(-2.0, 0.0), Point(2.0, 0.0))
    around = plan(replace(snap, avoid_ball=True), Point(2.0, 0.0), PF)
    contact = FIELD.ball_radius_m + R
    pts = points_array(around.waypoints)
    seg = polyline_clearance(pts, np.array([[0.0, 0.0, contact]]), None)
    assert seg.min() >= 0.0


def _flips(shift_m: float, seed: int) -> int:
    """Replan 20 times while the robot advances towards a noisy obstacle on the line."""
    params = replace(PF, hysteresis_shift_m=shift_m, k_heading=0.0)
    rnd = random.Random(seed)
    robot = Pose2D(-3.0, 0.0, 0.0)
    target = Point(3.0, 0.0)
    previous: tuple[Point, ...] = ()
    sides = []
    for _ in range(20):
        o = Obstacle(0.0 + rnd.gauss(0.0, 0.02), rnd.gauss(0.0, 0.03), 0.25)
        snap = PlanningSnapshot(FIELD, robot, (o,), previous_path=previous)
        p = plan(snap, target, params)
        sides.append(side_of(p, Obstacle(0.0, 0.0, 0.25)))
        previous = p.waypoints
        # Advance 0.1 m along the plan (one 100 ms cycle at 1 m/s).
        a, b = p.waypoints[0], p.waypoints[1]
        d = a.distance_to(b)
        step = min(0.1, d)
        robot = Pose2D(a.x_m + (b.x_m - a.x_m) * step / d, a.y_m + (b.y_m - a.y_m) * step / d, 0.0)
    return sum(1 for s0, s1 in zip(sides, sides[1:], strict=False) if s0 != s1)


def test_hysteresis_shift_stops_left_right_flips() -> None:
    seeds = range(5)
    assert sum(_flips(PF.hysteresis_shift_m, s) for s in seeds) == 0
    assert sum(_flips(0.0, s) for s in seeds) > 0


def test_smoothing_shortens_the_raw_path() -> None:
    cup = tuple(Obstacle(1.0, y, 0.25) for y in (-1.0, -0.5, 0.0, 0.5, 1.0))
    snap = PlanningSnapshot(FIELD, Pose2D(-3.0, 0.0, 0.0), cup)
    p = plan(snap, Point(2.5, 0.2), PF)
    trace = search_of(p).raw_path
    raw = sum(a.distance_to(b) for a, b in zip(trace, trace[1:], strict=False))
    assert p.length_m < raw
    assert len(p.waypoints) < len(trace)


def test_potential_grid_is_lowest_at_the_robot() -> None:
    snap = PlanningSnapshot(FIELD, Pose2D(-2.0, 1.0, 0.0), (Obstacle(0.0, 0.0, 0.25),))
    grid, u, lethal = potential_grid(snap, Point(2.0, 0.0), PF)
    k = int(np.argmin(np.where(lethal == 0, u, np.inf)))
    assert grid.centre(k).distance_to(Point(-2.0, 1.0)) < 2 * PF.cell_m
    assert u.shape == (grid.ny, grid.nx) == (50, 81)


def test_compiled_search_equals_the_reference_search() -> None:
    compiled = PotentialFieldPlanner(FIELD, PF)
    reference = PotentialFieldPlanner(FIELD, PF, search=reference_search)
    rnd = random.Random(7)
    cases = [_random_case(rnd, 8) for _ in range(150)]
    cup = tuple(Obstacle(1.0, y, 0.25) for y in (-1.0, -0.5, 0.0, 0.5, 1.0))
    cases.append((PlanningSnapshot(FIELD, Pose2D(-3.0, 0.0, 0.0), cup), Point(1.8, 0.0)))
    inside = (Obstacle(0.3, 0.0, 0.25),)
    cases.append((PlanningSnapshot(FIELD, Pose2D(0.0, 0.0, 0.0), inside), Point(3.0, 0.0)))
    owner = Pose2D(-1.0, 0.0, 0.0)
    lane = PlanningSnapshot(
        FIELD, Pose2D(0.8, -1.8, 1.6), (Obstacle(-1.0, 0.0, 0.25, "b", 0.0),), ball_owner=owner
    )
    cases.append((lane, Point(0.8, 1.8)))
    minima = 0
    for snap, target in cases:
        a = compiled.plan(snap, target)
        assert reference.plan(snap, target) == a
        minima += search_of(a).local_minima
    assert minima > 50  # the cases exercise the best-first search, not only the descent
    # The default expands 8 neighbours; the paper's variant expands 4.
    assert PF.wavefront_neighbours == 8
    four = replace(PF, wavefront_neighbours=4)
    compiled4 = PotentialFieldPlanner(FIELD, four)
    reference4 = PotentialFieldPlanner(FIELD, four, search=reference_search)
    for snap, target in cases[:40]:
        assert compiled4.plan(snap, target) == reference4.plan(snap, target)

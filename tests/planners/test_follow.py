"""Closed loop: replan every 100 ms cycle and follow the plan with a unicycle robot."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from csfd.model.geometry import Point, Pose2D, wrap_angle
from planners.follow import _points_along, follow_path
from planners.potential_field.planner import PotentialFieldPlanner
from planners.snapshot import Obstacle, PlanningSnapshot
from tests.planners.helpers import FIELD, PLANNER

PERIOD_S = 0.1


def drive(
    start: Pose2D, target: Point, obstacles: tuple[Obstacle, ...], cycles: int
) -> tuple[bool, float, int, float]:
    """(arrived, smallest clearance on the way, cycles used, distance driven)."""
    planner = PotentialFieldPlanner(FIELD, PLANNER.potential)
    m = PLANNER.motion
    pose = start
    v_now = 0.0
    previous: tuple[Point, ...] = ()
    worst = math.inf
    driven = 0.0
    for k in range(cycles):
        snap = PlanningSnapshot(FIELD, pose, obstacles, previous_path=previous)
        p = planner.plan(snap, target)
        previous = p.waypoints
        cmd = follow_path(pose, p.waypoints, obstacles, FIELD, m)
        if cmd.arrived:
            return True, worst, k, driven
        # The base: acceleration-limited speed, integrated in 10 steps per cycle.
        v = min(cmd.v_m_s, v_now + m.accel_m_s2 * PERIOD_S)
        v_now = v
        x, y, th = pose.x_m, pose.y_m, pose.theta_rad
        for _ in range(10):
            dt = PERIOD_S / 10
            x += v * math.cos(th) * dt
            y += v * math.sin(th) * dt
            th = wrap_angle(th + cmd.omega_rad_s * dt)
            driven += v * dt
            for o in obstacles:
                worst = min(worst, math.hypot(x - o.x_m, y - o.y_m) - o.radius_m - 0.25)
        pose = Pose2D(x, y, th)
    return False, worst, cycles, driven


def test_robot_reaches_the_target_around_players_without_touching_them() -> None:
    obstacles = (Obstacle(0.0, 0.05, 0.25), Obstacle(1.5, -0.8, 0.25), Obstacle(-1.5, 0.9, 0.25))
    arrived, worst, cycles, driven = drive(Pose2D(-3.0, 0.0, 0.0), Point(3.0, 0.0), obstacles, 300)
    assert arrived
    assert worst > 0.0
    assert driven < 1.3 * 6.0
    assert cycles < 150  # about 10 s at <= 1.5 m/s


def test_robot_turns_round_first_when_the_target_is_behind() -> None:
    arrived, worst, cycles, _ = drive(Pose2D(0.0, 0.0, math.pi), Point(2.0, 0.5), (), 200)
    assert arrived
    assert worst == math.inf
    assert cycles < 60


def test_commands_respect_the_speed_by_clearance() -> None:
    m = PLANNER.motion
    path = (Point(-2.0, 0.0), Point(2.0, 0.0))
    near = follow_path(Pose2D(-2.0, 0.0, 0.0), path, (Obstacle(-1.8, 0.6, 0.25),), FIELD, m)
    free = follow_path(Pose2D(-2.0, 0.0, 0.0), path, (), FIELD, m)
    assert np.isclose(near.v_m_s, m.v_min_m_s, atol=0.05)
    assert free.v_m_s == m.v_max_m_s
    assert free.omega_rad_s == 0.0
    behind = follow_path(Pose2D(-2.0, 0.0, math.pi), path, (), FIELD, m)
    assert behind.v_m_s == 0.0
    assert abs(behind.omega_rad_s) == m.omega_max_rad_s


def _point_along_one_at_a_time(pts: np.ndarray, dist: float) -> tuple[float, float]:
    """The follower's point along a polyline as it was computed before it took all its
    samples in one call: one at a time."""
    seg = np.diff(pts, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    s = min(dist, float(cum[-1]))
    k = int(np.searchsorted(cum, s, side="right") - 1)
    k = min(max(k, 0), len(lengths) - 1)
    t = 0.0 if lengths[k] <= 0.0 else (s - cum[k]) / lengths[k]
    x, y = pts[k] + t * seg[k]
    return float(x), float(y)


@settings(max_examples=60, deadline=None)
@given(
    pts=st.lists(st.tuples(st.floats(-4.0, 4.0), st.floats(-2.0, 2.0)), min_size=2, max_size=8),
    repeat=st.booleans(),
)
def test_the_samples_along_the_path_are_those_taken_one_at_a_time(
    pts: list[tuple[float, float]], repeat: bool
) -> None:
    if repeat:
        pts = [pts[0], *pts]  # a zero-length segment
    a = np.array(pts)
    dists = np.linspace(0.0, 3.0, 31)
    want = np.array([_point_along_one_at_a_time(a, d) for d in dists])
    assert np.array_equal(_points_along(a, dists), want)

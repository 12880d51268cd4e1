"""The clearance-dependent motion model of the paper's comparison."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from csfd.model.geometry import Point
from planners.motion import drive_time
from planners.snapshot import Obstacle
from tests.planners.helpers import FIELD, PLANNER

M = PLANNER.motion


def test_free_straight_path_matches_the_trapezoid_profile() -> None:
    d = 6.0
    prof = drive_time([Point(-3.0, 0.0), Point(3.0, 0.0)], [], FIELD, 0.0, M)
    v, a, b = M.v_max_m_s, M.accel_m_s2, M.decel_m_s2
    expected = d / v + v / (2 * a) + v / (2 * b)
    assert prof.time_s == pytest.approx(expected, rel=0.01)
    assert prof.length_m == pytest.approx(d)
    assert prof.turn_time_s == 0.0


def test_speed_follows_the_clearance() -> None:
    path = [Point(-3.0, 0.0), Point(3.0, 0.0)]
    near = drive_time(path, [Obstacle(0.0, 0.6, 0.25)], FIELD, 0.0, M)  # clearance 0.1 m
    far = drive_time(path, [Obstacle(0.0, 1.6, 0.25)], FIELD, 0.0, M)  # clearance 1.1 m
    free = drive_time(path, [], FIELD, 0.0, M)
    assert near.min_clearance_m == pytest.approx(0.1)
    assert near.time_s > far.time_s
    assert far.time_s == pytest.approx(free.time_s)
    assert near.speed_m_s.min() == 0.0  # at rest at both ends
    mid = near.speed_m_s[near.arc_length_m.searchsorted(3.0)]
    assert mid == pytest.approx(M.v_min_m_s)


def test_walls_count_only_when_configured() -> None:
    path = [Point(-3.0, 2.1), Point(3.0, 2.1)]  # 0.15 m from the wall
    a = drive_time(path, [], FIELD, 0.0, M)
    b = drive_time(path, [], FIELD, 0.0, replace(M, walls_slow_down=True))
    assert b.time_s > a.time_s


def test_sharp_corners_and_heading_cost_turning_time() -> None:
    square = [Point(0.0, 0.0), Point(1.0, 0.0), Point(1.0, 1.0)]
    prof = drive_time(square, [], FIELD, math.pi, M)
    assert prof.turn_time_s == pytest.approx((math.pi + math.pi / 2) / M.omega_max_rad_s)
    straight = drive_time([Point(0.0, 0.0), Point(2.0, 0.0)], [], FIELD, 0.0, M)
    assert prof.time_s > straight.time_s + prof.turn_time_s


def test_empty_and_single_point_paths_take_no_time() -> None:
    assert drive_time([Point(1.0, 1.0)], [], FIELD, 0.0, M).time_s == 0.0
    assert drive_time([Point(1.0, 1.0), Point(1.0, 1.0)], [], FIELD, 0.0, M).time_s == 0.0

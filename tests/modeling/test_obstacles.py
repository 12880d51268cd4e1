"""Obstacles found in scans ray-cast from the ground-truth world."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D
from csfd.model.sensing import LaserScan
from csfd.model.world import ObstacleEstimate, PoseEstimate
from csfd.modeling._disc_fit import refine_disc
from csfd.modeling.obstacles import (
    DISC_FIT_ITERATIONS,
    SCAN_MAX_AGE_S,
    ObstacleMemory,
    detect_obstacles,
    refine_disc_reference,
    remember,
    scan_age_s,
    step,
)
from csfd.sim.world import World
from tests.conftest import ETC

FIELD = load_config(ETC, "alpha").field
ANGLES = np.radians(np.arange(-90.0, 90.25, 0.5))
MOUNT = Pose2D(0.1, 0.0, 0.0)


def scan(world: World, pose: Pose2D, noise_m: float = 0.0, seed: int = 0) -> np.ndarray:
    laser = pose.compose(MOUNT)
    hits = world.cast_rays(laser.point, ANGLES + laser.theta_rad, 8.0, ignore="me",
                           include_ball=False)  # fmt: skip
    r = hits.range_m.copy()
    r[np.isinf(r)] = np.nan
    return r + np.random.default_rng(seed).normal(0.0, noise_m, r.shape)


def test_an_empty_field_has_no_obstacles() -> None:
    w = World(FIELD)
    pose = Pose2D(-2.0, 0.5, 0.3)
    w.add_robot("me", pose)
    assert detect_obstacles(pose.compose(MOUNT), scan(w, pose, 0.01), ANGLES, FIELD, 1.0) == ()


@settings(max_examples=40, deadline=None)
@given(
    x=st.floats(-1.0, 3.5),
    y=st.floats(-1.8, 1.8),
    heading=st.floats(-0.3, 0.3),
)
def test_a_robot_in_view_is_found_where_it_is(x: float, y: float, heading: float) -> None:
    w = World(FIELD)
    me = Pose2D(-2.5, 0.0, heading)
    w.add_robot("me", me)
    bearing = math.atan2(y, x + 2.5) - heading
    if abs(bearing) > math.radians(80) or math.hypot(x + 2.5, y) < 0.8:
        return  # out of the laser's view or touching us
    w.add_robot("other", Pose2D(x, y, 0.0))
    found = detect_obstacles(me.compose(MOUNT), scan(w, me, 0.005, seed=1), ANGLES, FIELD, 2.0)
    assert len(found) == 1
    assert found[0].position.distance_to(Point(x, y)) < 0.1
    assert found[0].stamp_s == 2.0


def test_two_robots_side_by_side_are_two_obstacles() -> None:
    w = World(FIELD)
    me = Pose2D(-3.0, 0.0, 0.0)
    w.add_robot("me", me)
    w.add_robot("a", Pose2D(0.0, 0.4, 0.0))
    w.add_robot("b", Pose2D(0.0, -0.4, 0.0))
    found = detect_obstacles(me.compose(MOUNT), scan(w, me), ANGLES, FIELD, 0.0)
    assert len(found) == 2
    ys = sorted(o.position.y_m for o in found)
    assert abs(ys[0] + 0.4) < 0.1
    assert abs(ys[1] - 0.4) < 0.1


def test_the_ball_is_no_obstacle_but_a_player_behind_it_is() -> None:
    w = World(FIELD)
    me = Pose2D(-2.0, 0.0, 0.0)
    w.add_robot("me", me)
    w.ball = Point(-1.0, 0.0)
    laser = me.compose(MOUNT)
    with_ball = w.cast_rays(laser.point, ANGLES + laser.theta_rad, 8.0, ignore="me")
    r = with_ball.range_m.copy()
    r[np.isinf(r)] = np.nan
    assert detect_obstacles(me.compose(MOUNT), r, ANGLES, FIELD, 0.0) == ()
    w.add_robot("hidden", Pose2D(0.0, 0.05, 0.0))  # mostly behind the ball
    hits = w.cast_rays(laser.point, ANGLES + laser.theta_rad, 8.0, ignore="me")
    r = hits.range_m.copy()
    r[np.isinf(r)] = np.nan
    found = detect_obstacles(me.compose(MOUNT), r, ANGLES, FIELD, 0.0)
    assert found
    assert all(o.position.distance_to(Point(0.0, 0.05)) < 0.15 for o in found)


def test_nearest_point_gives_an_unbiased_centre_up_close() -> None:
    w = World(FIELD)
    me = Pose2D(0.0, 0.0, 0.0)
    w.add_robot("me", me)
    w.ball = Point(-3.0, 2.0)
    w.add_robot("close", Pose2D(0.62, 0.0, 0.0))  # just clear of our own disc
    found = detect_obstacles(me.compose(MOUNT), scan(w, me), ANGLES, FIELD, 0.0)
    assert len(found) == 1
    assert found[0].position.distance_to(Point(0.62, 0.0)) < 0.02


def test_memory_keeps_what_is_out_of_view_and_drops_what_is_gone() -> None:
    seen = (ObstacleEstimate(Point(1.0, 0.0), 0.25, 0.1, 0.0),)
    laser = Pose2D(0.0, 0.0, 0.0)
    away = Pose2D(0.0, 0.0, math.pi)
    memory = remember(ObstacleMemory(), laser, seen, 0.0)
    assert memory.known == seen
    # Turned away: the obstacle is behind the laser, so it is kept though not seen.
    memory = remember(memory, away, (), 1.0)
    assert memory.known == seen
    # ... but not for ever.
    assert remember(memory, away, (), 3.5).known == ()
    # In plain view and not seen: gone at once.
    memory = remember(memory, laser, seen, 4.0)
    assert remember(memory, laser, (), 4.1).known == ()
    # Seen again nearby: the new sighting replaces the old one.
    memory = remember(memory, laser, seen, 5.0)
    moved = (ObstacleEstimate(Point(1.2, 0.1), 0.25, 0.1, 5.1),)
    assert remember(memory, laser, moved, 5.1).known == moved


def _laser_scan(world: World, pose: Pose2D, stamp_s: float) -> LaserScan:
    return LaserScan(scan(world, pose), ANGLES, stamp_s)


def test_the_step_puts_the_laser_at_its_mount_once() -> None:
    # A mount turned by 90 degrees to the left: composed twice, the robot straight ahead would
    # be looked for behind the robot's left side and not found where it stands.
    mount = Pose2D(0.1, 0.0, math.pi / 2)
    w = World(FIELD)
    me = Pose2D(-2.0, -1.0, -math.pi / 2)  # facing -y, the laser looks along +x
    w.add_robot("me", me)
    w.add_robot("other", Pose2D(0.0, -1.0, 0.0))
    laser = me.compose(mount)
    hits = w.cast_rays(laser.point, ANGLES + laser.theta_rad, 8.0, ignore="me", include_ball=False)
    r = hits.range_m.copy()
    r[np.isinf(r)] = np.nan
    pose = PoseEstimate(me, 0.02, 0.01, 3.0)
    found, memory = step(LaserScan(r, ANGLES, 3.0), pose, mount, ObstacleMemory(), FIELD, 3.05)
    assert len(found) == 1
    assert found[0].position.distance_to(Point(0.0, -1.0)) < 0.1
    assert memory.known == found


def test_a_stale_or_missing_scan_gives_no_obstacles_and_keeps_the_memory() -> None:
    w = World(FIELD)
    me = Pose2D(-2.0, 0.0, 0.0)
    w.add_robot("me", me)
    w.add_robot("other", Pose2D(0.0, 0.0, 0.0))
    pose = PoseEstimate(me, 0.02, 0.01, 1.0)
    fresh = _laser_scan(w, me, 1.0)
    found, memory = step(fresh, pose, MOUNT, ObstacleMemory(), FIELD, 1.0)
    assert len(found) == 1
    # At its age limit a scan still counts; just beyond, it gives nothing.
    at_limit, _ = step(fresh, pose, MOUNT, memory, FIELD, 1.0 + SCAN_MAX_AGE_S)
    assert len(at_limit) == 1
    stale, kept = step(fresh, pose, MOUNT, memory, FIELD, 1.0 + SCAN_MAX_AGE_S + 0.01)
    assert stale == ()
    assert kept is memory
    missing, kept = step(None, pose, MOUNT, memory, FIELD, 1.0)
    assert missing == ()
    assert kept is memory
    assert scan_age_s(None, 1.0) == math.inf
    assert scan_age_s(fresh, 1.25) == pytest.approx(0.25)


@settings(max_examples=80, deadline=None)
@given(
    cx=st.floats(-3.0, 3.0),
    cy=st.floats(-2.0, 2.0),
    first=st.floats(0.0, 2 * math.pi),
    span=st.floats(0.05, math.pi),
    n=st.integers(3, 30),
    noise=st.floats(0.0, 0.03),
    off=st.floats(-0.3, 0.3),
    seed=st.integers(0, 2**16),
)
def test_the_compiled_disc_fit_matches_the_numpy_one(
    cx: float, cy: float, first: float, span: float, n: int, noise: float, off: float, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    a = first + np.linspace(0.0, span, n)
    r = 0.25 + rng.normal(0.0, noise, n)
    points = np.stack([cx + r * np.cos(a), cy + r * np.sin(a)], axis=1)
    start = np.array([cx + off, cy - off])
    want = refine_disc_reference(points, start, 0.25, DISC_FIT_ITERATIONS)
    got = refine_disc(points, float(start[0]), float(start[1]), 0.25, DISC_FIT_ITERATIONS)
    assert np.allclose(got, want, rtol=0.0, atol=1e-9)


@pytest.mark.parametrize("points", [
    [(1.0, 0.0), (2.0, 0.0), (3.0, 0.0)],  # on one ray from the start: rank one
    [(0.0, 1.0), (0.0, 1.5), (0.0, 2.5)],
    [(1.0, 1.0), (2.0, 2.0), (3.0, 3.0)],
    [(0.0, 0.0), (0.0, 0.0), (0.0, 0.0)],  # at the start itself: no direction
])  # fmt: skip
def test_the_compiled_disc_fit_solves_a_degenerate_step_as_lstsq(
    points: list[tuple[float, float]],
) -> None:
    p = np.array(points)
    want = refine_disc_reference(p, np.zeros(2), 0.25, 1)
    assert np.allclose(refine_disc(p, 0.0, 0.0, 0.25, 1), want, rtol=0.0, atol=1e-12)

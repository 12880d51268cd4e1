"""The shared ground-truth world: ray casting against walls, goals, robots and the ball."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D
from csfd.sim.world import HitKind, World
from tests.conftest import ETC

FIELD = load_config(ETC, "alpha").field  # 9 x 5 m, goals 2 m wide and 0.5 m deep


def world() -> World:
    return World(FIELD)


def cast(w: World, x: float, y: float, angle: float, **kw: object) -> tuple[float, HitKind]:
    hits = w.cast_rays(Point(x, y), np.array([angle]), 20.0, **kw)  # type: ignore[arg-type]
    return float(hits.range_m[0]), HitKind(int(hits.kind[0]))


def test_rays_hit_side_walls_and_end_walls() -> None:
    w = world()
    w.ball = Point(10.0, 10.0)  # out of the way
    assert cast(w, 0.0, 0.0, math.pi / 2) == (pytest.approx(2.5), HitKind.WALL)
    assert cast(w, 0.0, 0.0, -math.pi / 2) == (pytest.approx(2.5), HitKind.WALL)
    # Beside the goal mouth the end wall stops the ray at x = 4.5.
    assert cast(w, 0.0, 1.5, 0.0) == (pytest.approx(4.5), HitKind.WALL)


def test_rays_into_the_goal_mouth_hit_the_goal_back() -> None:
    w = world()
    w.ball = Point(10.0, 10.0)
    assert cast(w, 0.0, 0.0, 0.0) == (pytest.approx(5.0), HitKind.OPPONENT_GOAL)
    assert cast(w, 0.0, 0.0, math.pi) == (pytest.approx(5.0), HitKind.OWN_GOAL)


def test_robots_and_ball_are_discs_and_the_sensor_ignores_its_own_body() -> None:
    w = world()
    w.add_robot("me", Pose2D(0.0, 0.0, 0.0))
    w.add_robot("other", Pose2D(2.0, 0.0, 0.0))
    w.ball = Point(0.0, 1.0)
    assert cast(w, 0.0, 0.0, 0.0, ignore="me") == (pytest.approx(1.75), HitKind.ROBOT)
    assert cast(w, 0.0, 0.0, math.pi / 2, ignore="me") == (pytest.approx(0.89), HitKind.BALL)
    r, kind = cast(w, 0.0, 0.0, math.pi / 2, ignore="me", include_ball=False)
    assert (r, kind) == (pytest.approx(2.5), HitKind.WALL)
    hits = w.cast_rays(Point(0.0, 0.0), np.array([0.0]), 20.0, ignore="me")
    assert w.robots()[int(hits.body_index[0])].name == "other"


def test_max_range_reports_nothing() -> None:
    w = world()
    w.ball = Point(10.0, 10.0)
    hits = w.cast_rays(Point(0.0, 0.0), np.array([math.pi / 2]), 2.0)
    assert math.isinf(hits.range_m[0])
    assert hits.kind[0] == HitKind.NOTHING


@given(
    x=st.floats(-4.2, 4.2),
    y=st.floats(-2.2, 2.2),
    angle=st.floats(-math.pi, math.pi),
)
def test_every_ray_from_inside_ends_on_the_boundary(x: float, y: float, angle: float) -> None:
    w = world()
    w.ball = Point(100.0, 100.0)
    r, kind = cast(w, x, y, angle)
    assert kind in (HitKind.WALL, HitKind.OWN_GOAL, HitKind.OPPONENT_GOAL)
    end = Point(x + r * math.cos(angle), y + r * math.sin(angle))
    on_side = abs(abs(end.y_m) - 2.5) < 1e-6
    on_end = abs(abs(end.x_m) - 4.5) < 1e-6 and abs(end.y_m) >= 1.0 - 1e-6
    in_goal = abs(end.x_m) <= 5.0 + 1e-6 and abs(end.y_m) <= 1.0 + 1e-6
    assert on_side or on_end or in_goal
    assert w.inside_walls(Point(x + 0.99 * r * math.cos(angle), y + 0.99 * r * math.sin(angle)))


def test_free_space_queries() -> None:
    w = world()
    w.add_robot("a", Pose2D(0.0, 0.0, 0.0))
    assert not w.disc_is_free(Point(0.4, 0.0), 0.25)  # overlaps robot a
    assert w.disc_is_free(Point(0.4, 0.0), 0.25, ignore="a")
    assert w.disc_is_free(Point(0.6, 0.0), 0.25)
    assert not w.disc_is_free(Point(0.0, 2.4), 0.25)  # through the side wall
    assert w.disc_is_free(Point(4.7, 0.0), 0.25)  # inside the goal box
    assert not w.disc_is_free(Point(4.7, 0.9), 0.25)  # into the goal's side
    assert not w.inside_walls(Point(6.0, 0.0))
    w.ball = Point(0.5, 0.0)
    assert w.objects_within(Point(0.3, 0.0), 0.1) == ["a", "ball"]
    with pytest.raises(ValueError, match="already"):
        w.add_robot("a", Pose2D(1.0, 1.0, 0.0))

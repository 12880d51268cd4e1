"""The compiled ray cast of the simulated laser (csfd.sim._raycast.cast_kernel) against the
numpy reference, on random scenes of the match field: the same hit, kind and body per ray."""

from __future__ import annotations

import math

import numpy as np

from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D
from csfd.sim._raycast import cast_kernel, cast_rays_numpy
from csfd.sim.world import HitKind, World
from tests.conftest import ETC

SCENES = 200


def _scene(rng: np.random.Generator) -> tuple[World, Point, str]:
    field = load_config(ETC, "alpha").field
    world = World(field)
    hx, hy = field.half_length_m - 0.3, field.half_width_m - 0.3
    for i in range(int(rng.integers(1, 9))):
        pose = Pose2D(rng.uniform(-hx, hx), rng.uniform(-hy, hy), rng.uniform(-math.pi, math.pi))
        world.add_robot(f"r{i}", pose)
    world.ball = Point(rng.uniform(-hx, hx), rng.uniform(-hy, hy))
    me = world.robot("r0")
    return world, me.pose.point, "r0"


def test_the_kernel_hits_what_the_numpy_reference_hits() -> None:
    rng = np.random.default_rng(4)
    kinds_seen: set[int] = set()
    for _ in range(SCENES):
        world, origin, me = _scene(rng)
        angles = rng.uniform(-math.pi, math.pi) + np.radians(np.arange(361) * 0.5 - 90.0)
        discs = [b for b in world.robots() if b.name != me]
        centres = np.array([(b.pose.x_m, b.pose.y_m) for b in discs] + [(world.ball.x_m,
                           world.ball.y_m)], dtype=np.float64)  # fmt: skip
        radii = np.array([b.radius_m for b in discs] + [world.geometry.ball_radius_m])
        kind = np.array([HitKind.ROBOT] * len(discs) + [HitKind.BALL], dtype=np.int8)
        index = np.array([i + 1 for i in range(len(discs))] + [-1], dtype=np.int16)
        max_range_m = float(rng.uniform(2.0, 10.0))
        args = (origin.x_m, origin.y_m, angles, world._seg_start, world._seg_dir,
                world._seg_kind, centres, radii, kind, index, max_range_m)  # fmt: skip
        got, want = cast_kernel(*args), cast_rays_numpy(*args)
        np.testing.assert_allclose(got[0], want[0], rtol=0.0, atol=1e-9)
        np.testing.assert_array_equal(got[1], want[1])
        np.testing.assert_array_equal(got[2], want[2])
        kinds_seen |= set(got[1].tolist())
    # The scenes exercised every kind of hit, and rays that hit nothing within range.
    assert kinds_seen == {int(k) for k in HitKind}


def test_the_world_casts_through_the_kernel() -> None:
    world, origin, me = _scene(np.random.default_rng(8))
    angles = np.radians(np.arange(181) * 1.0 - 90.0)
    hits = world.cast_rays(origin, angles, 8.0, ignore=me)
    assert np.all(hits.range_m[hits.kind != HitKind.NOTHING] <= 8.0)
    assert np.all(np.isinf(hits.range_m[hits.kind == HitKind.NOTHING]))
    assert np.all(hits.body_index[hits.kind == HitKind.ROBOT] >= 1)  # never the sensor's own body


def test_the_cast_sees_every_change_of_the_scene_since_the_last_cast() -> None:
    # The world keeps the cast's discs for one revision: a robot moved, the ball placed, a
    # robot added or removed, a physics step: the next cast sees it.
    field = load_config(ETC, "alpha").field
    world = World(field)
    world.add_robot("me", Pose2D(0.0, 0.0, 0.0))
    world.add_robot("other", Pose2D(2.0, 0.0, 0.0))
    world.ball = Point(-3.0, 3.0)
    ahead = np.array([0.0])
    r = field.robot_radius_m

    def first_hit(include_ball: bool = True) -> tuple[float, int, int]:
        hits = world.cast_rays(Point(0.0, 0.0), ahead, 8.0, ignore="me", include_ball=include_ball)
        return float(hits.range_m[0]), int(hits.kind[0]), int(hits.body_index[0])

    assert first_hit() == (2.0 - r, HitKind.ROBOT, 1)
    world.set_robot_pose("other", Pose2D(1.0, 0.0, 0.0))
    assert first_hit() == (1.0 - r, HitKind.ROBOT, 1)
    world.ball = Point(0.5, 0.0)
    assert first_hit() == (0.5 - field.ball_radius_m, HitKind.BALL, -1)
    assert first_hit(include_ball=False) == (1.0 - r, HitKind.ROBOT, 1)
    world.remove_robot("other")
    world.ball = Point(-3.0, 3.0)
    assert first_hit()[1] != HitKind.ROBOT
    world.add_robot("third", Pose2D(1.5, 0.0, 0.0))
    assert first_hit() == (1.5 - r, HitKind.ROBOT, 1)

"""The camera percept model against the real chain (rendering, segmentation, mapping) on the
same random scenes: it must see what the pipeline sees, with errors of the same size.

Bounds (docs/world.md states them too): the ball seen or not alike in >= 95 % of scenes;
per distance band, the model's RMS ball error within a factor 0.5-2 of the pipeline's; the
nearest robot reported alike (within 0.3 m) in >= 85 % of the scenes where the model sees one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from csfd.config import Config, load_config
from csfd.model.geometry import Point, Pose2D
from csfd.sim.camera_model import CameraModel
from csfd.sim.render import Renderer
from csfd.sim.world import World
from csfd.vision.calibration import TsaiMapper
from csfd.vision.mount import mount_camera
from csfd.vision.pipeline import Pipeline, VisionPercepts
from csfd.vision.segmentation import ColourTable
from tests.conftest import ETC

SCENES = 300
BANDS_M = ((0.0, 2.0), (2.0, 4.0), (4.0, 6.5))


@dataclass(frozen=True)
class Compared:
    ball_distance_m: float
    pipeline: VisionPercepts
    model: VisionPercepts
    ball_local: Point
    robots_local: tuple[Point, ...]


@pytest.fixture(scope="module")
def compared() -> list[Compared]:
    config: Config = load_config(ETC, "alpha")
    mount = config.vision.cameras["front"].mount
    camera = mount_camera(mount)
    renderer = Renderer(camera, mount.width_px, mount.height_px,
                        robot_height_m=mount.robot_height_m, supersample=1)  # fmt: skip
    pipeline = Pipeline(
        ColourTable(config.vision.colours), TsaiMapper(camera),
        ball_radius_m=config.field.ball_radius_m, robot_radius_m=config.field.robot_radius_m,
        opponent_goal="yellow",
    )  # fmt: skip
    model = CameraModel(
        mount, config.field, ball_min_area_px=config.vision.colours["orange"].min_area_px,
        seed=3,
    )  # fmt: skip
    rng = np.random.default_rng(11)
    g = config.field
    out = []
    while len(out) < SCENES:
        world = World(g)
        me = Pose2D(rng.uniform(-3.5, 3.5), rng.uniform(-1.8, 1.8), rng.uniform(-math.pi, math.pi))
        world.add_robot("me", me)
        # Mostly in front of the camera (where the interesting cases are), some anywhere.
        d, off = rng.uniform(0.3, 6.5), rng.uniform(-0.9, 0.9)
        ball = me.to_field(Point(d * math.cos(off), d * math.sin(off)))
        if abs(ball.x_m) > g.half_length_m - 0.2 or abs(ball.y_m) > g.half_width_m - 0.2:
            continue
        world.ball = ball
        for i in range(int(rng.integers(1, 4))):
            p = Point(rng.uniform(-4.0, 4.0), rng.uniform(-2.0, 2.0))
            if p.distance_to(me.point) > 0.7 and p.distance_to(ball) > 0.5:
                world.add_robot(f"other{i}", Pose2D(p.x_m, p.y_m, rng.uniform(-3, 3)))
        frame = renderer.render(world, me, ignore="me", rng=rng, noise_y=2.0, noise_uv=2.0)
        _, seen = pipeline.process(frame, camera="front", frame_index=0, stamp_s=0.0)
        snap = world.snapshot()
        modelled = model.percepts(snap, "me", camera="front", frame_index=0, stamp_s=0.0)
        others = tuple(me.to_local(b.pose.point) for b in snap.robots if b.name != "me")
        local = me.to_local(ball)
        out.append(Compared(math.hypot(local.x_m, local.y_m), seen, modelled, local, others))
    return out


def _ball_error(p: VisionPercepts, truth: Point) -> float | None:
    if p.ball is None or p.ball.position is None:
        return None
    return p.ball.position.distance_to(truth)


def test_the_model_sees_the_ball_where_the_pipeline_does(compared: list[Compared]) -> None:
    alike = [(c.pipeline.ball is not None) == (c.model.ball is not None) for c in compared]
    seen = sum(c.pipeline.ball is not None for c in compared)
    assert 0.3 * len(compared) < seen < 0.95 * len(compared)  # both cases well represented
    assert np.mean(alike) >= 0.95


@pytest.mark.parametrize("band", BANDS_M)
def test_the_models_ball_error_is_the_pipelines_size(
    compared: list[Compared], band: tuple[float, float]
) -> None:
    lo, hi = band
    pairs = [
        (_ball_error(c.pipeline, c.ball_local), _ball_error(c.model, c.ball_local))
        for c in compared
        if lo <= c.ball_distance_m < hi
    ]
    both = [(a, b) for a, b in pairs if a is not None and b is not None]
    assert len(both) >= 10
    rms_pipeline = math.sqrt(np.mean([a * a for a, _ in both]))
    rms_model = math.sqrt(np.mean([b * b for _, b in both]))
    assert 0.5 * rms_pipeline <= rms_model <= 2.0 * rms_pipeline, (rms_model, rms_pipeline)


def test_the_nearest_robot_is_reported_alike(compared: list[Compared]) -> None:
    cases = [c for c in compared if c.model.robots]
    assert len(cases) >= 40
    agree = 0
    for c in cases:
        nearest = c.model.robots[0].position
        assert nearest is not None
        close = [
            r.position for r in c.pipeline.robots
            if r.position is not None and r.position.distance_to(nearest) < 0.3
        ]  # fmt: skip
        agree += bool(close)
    assert agree >= 0.85 * len(cases)

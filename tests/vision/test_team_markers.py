"""Team markers: robots wear their team's colour (cyan: the world's team "us", magenta:
"them"), the synthetic camera draws it, segmentation finds it, and the camera reports each
robot with its team; the percept model (fast match) reports the same teams."""

from __future__ import annotations

import math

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

CONFIG: Config = load_config(ETC, "alpha")
MOUNT = CONFIG.vision.cameras["front"].mount
CAMERA = mount_camera(MOUNT)
ME = Pose2D(-1.0, 0.0, 0.0)


def renderer() -> Renderer:
    return Renderer(CAMERA, MOUNT.width_px, MOUNT.height_px,
                    robot_height_m=MOUNT.robot_height_m, supersample=1)  # fmt: skip


def pipeline(team_marker: str) -> Pipeline:
    return Pipeline(
        ColourTable(CONFIG.vision.colours), TsaiMapper(CAMERA),
        ball_radius_m=CONFIG.field.ball_radius_m, robot_radius_m=CONFIG.field.robot_radius_m,
        opponent_goal="yellow", team_marker=team_marker,
    )  # fmt: skip


def scene() -> World:
    """A teammate ahead on the left, an opponent ahead on the right, and an unmarked robot
    (an obstacle of no team) further on."""
    w = World(CONFIG.field)
    w.add_robot("me", ME, team="us")
    w.add_robot("mate", Pose2D(0.6, 0.7, 0.0), team="us")
    w.add_robot("rival", Pose2D(0.6, -0.7, math.pi), team="them")
    w.add_robot("box", Pose2D(2.6, 0.0, 0.0))
    w.ball = Point(3.5, 1.5)
    return w


def seen(team_marker: str, world: World) -> VisionPercepts:
    frame = renderer().render(world, ME, ignore="me")
    return pipeline(team_marker).process(frame, camera="front", frame_index=0, stamp_s=0.0)[1]


def by_side(p: VisionPercepts) -> dict[str, str | None]:
    """The robots' teams by where they stand: left, right, ahead (robot frame)."""
    out = {}
    for r in p.robots:
        assert r.position is not None
        side = "ahead" if abs(r.position.y_m) < 0.3 else "left" if r.position.y_m > 0 else "right"
        out[side] = r.team
    return out


@pytest.mark.parametrize(("marker", "left", "right"), [("cyan", "us", "them"),
                                                        ("magenta", "them", "us")])  # fmt: skip
def test_the_camera_reports_each_robot_with_its_team(marker: str, left: str, right: str) -> None:
    assert by_side(seen(marker, scene())) == {"left": left, "right": right, "ahead": None}


def test_the_markers_are_drawn_alike_by_both_renderers() -> None:
    world = scene()
    r = renderer()
    fast, reference = r.render(world, ME, ignore="me"), r.render_reference(world, ME, ignore="me")
    np.testing.assert_array_equal(fast, reference)
    # Both marker colours are in the picture, in their classes.
    classes = ColourTable(CONFIG.vision.colours).segment(fast).regions
    assert classes.get("cyan")
    assert classes.get("magenta")


def test_the_percept_model_reports_the_same_teams() -> None:
    """On random scenes, each robot the model reports near one the pipeline reports (within
    0.3 m) carries the same team, in at least 95 % of the pairs."""
    rng = np.random.default_rng(5)
    orange = CONFIG.vision.colours["orange"].min_area_px
    model = CameraModel(MOUNT, CONFIG.field, ball_min_area_px=orange, seed=2)
    pairs = agree = 0
    for _ in range(40):
        world = World(CONFIG.field)
        me = Pose2D(rng.uniform(-3.0, 3.0), rng.uniform(-1.5, 1.5), rng.uniform(-math.pi, math.pi))
        world.add_robot("me", me, team="us")
        for i in range(3):
            d, off = rng.uniform(1.0, 4.0), rng.uniform(-0.6, 0.6)
            p = me.to_field(Point(d * math.cos(off), d * math.sin(off)))
            if any(b.pose.point.distance_to(p) < 0.7 for b in world.robots()):
                continue
            world.add_robot(f"r{i}", Pose2D(p.x_m, p.y_m, 0.0), team=("us", "them")[i % 2])
        world.ball = Point(4.4, 2.4)
        frame = renderer().render(world, me, ignore="me")
        _, piped = pipeline("cyan").process(frame, camera="front", frame_index=0, stamp_s=0.0)
        modelled = model.percepts(world.snapshot(), "me", camera="front", frame_index=0,
                                  stamp_s=0.0)  # fmt: skip
        for m in modelled.robots:
            assert m.position is not None
            near = [
                r
                for r in piped.robots
                if r.position is not None and r.position.distance_to(m.position) < 0.3
            ]
            if near:
                pairs += 1
                agree += near[0].team == m.team
    assert pairs >= 30
    assert agree >= 0.95 * pairs

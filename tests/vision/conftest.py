"""A rendered scene shared by the vision tests: robot at the centre spot, ball ahead."""

from __future__ import annotations

import math

import numpy as np
import pytest

from csfd.config import Config, load_config
from csfd.model.geometry import Point, Pose2D
from csfd.sim.render import Renderer
from csfd.sim.world import World
from csfd.vision.config import CameraMount, ColourClass
from csfd.vision.mount import mount_camera
from tests.conftest import ETC

BALL = Point(1.6, -0.25)  # robot frame = field frame here (robot at the origin, facing +x)


@pytest.fixture(scope="session")
def config() -> Config:
    return load_config(ETC, "alpha")


@pytest.fixture(scope="session")
def colours(config: Config) -> dict[str, ColourClass]:
    return dict(config.vision.colours)


@pytest.fixture(scope="session")
def mount(config: Config) -> CameraMount:
    return config.vision.cameras["front"].mount


def scene(config: Config) -> World:
    w = World(config.field)
    w.add_robot("alpha", Pose2D(0.0, 0.0, 0.0))
    w.add_robot("opponent", Pose2D(2.8, 1.0, math.pi))
    w.ball = BALL
    return w


@pytest.fixture(scope="session")
def rendered_scene(config: Config, mount: CameraMount) -> np.ndarray:
    r = Renderer(mount_camera(mount), mount.width_px, mount.height_px, robot_height_m=0.6)
    return r.render(
        scene(config),
        Pose2D(0, 0, 0),
        ignore="alpha",
        rng=np.random.default_rng(1),
        noise_y=2.0,
        noise_uv=2.0,
    )


@pytest.fixture(scope="session")
def ball_mask(config: Config, mount: CameraMount) -> np.ndarray:
    """The ball's pixels, from a noiseless render of the ball alone against a render without."""
    r = Renderer(mount_camera(mount), mount.width_px, mount.height_px, robot_height_m=0.6)
    w = scene(config)
    with_ball = r.render(w, Pose2D(0, 0, 0), ignore="alpha").astype(int)
    w.ball = Point(-3.0, 2.0)  # out of view
    without = r.render(w, Pose2D(0, 0, 0), ignore="alpha").astype(int)
    diff = np.abs(with_ball - without).sum(axis=2)
    v = with_ball[..., 2]
    return np.asarray((diff > 30) & (v > 150))

"""The compiled renderer draws exactly what the numpy reference draws, noise apart."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from csfd.config import Config
from csfd.model.geometry import Point, Pose2D
from csfd.sim.render import Renderer
from csfd.sim.world import World
from csfd.vision.config import CameraMount
from csfd.vision.mount import mount_camera


def crowded(config: Config) -> World:
    """Robots near and far, one half hidden behind another, the ball at a robot's foot."""
    w = World(config.field)
    w.add_robot("alpha", Pose2D(-1.0, 0.3, 0.2))
    w.add_robot("near", Pose2D(0.0, 0.6, 0.0))
    w.add_robot("behind", Pose2D(1.2, 0.9, 0.0))
    w.add_robot("keeper", Pose2D(4.2, 0.1, math.pi))
    w.ball = Point(0.4, 0.1)
    return w


# Poses that look at a goal, along a wall, into a corner, at the centre circle, and away.
POSES = [
    Pose2D(-1.0, 0.3, 0.2),
    Pose2D(2.5, -1.5, 0.4),
    Pose2D(-3.8, 2.0, math.pi * 0.9),
    Pose2D(0.0, -2.2, math.pi / 2),
    Pose2D(3.9, 0.0, math.pi),
]


@pytest.mark.parametrize("supersample", [1, 2])
@pytest.mark.parametrize("pose", POSES)
def test_the_compiled_frame_equals_the_reference_frame(
    config: Config, mount: CameraMount, pose: Pose2D, supersample: int
) -> None:
    world = crowded(config)
    r = Renderer(
        mount_camera(mount), mount.width_px, mount.height_px, robot_height_m=0.6,
        supersample=supersample,
    )  # fmt: skip
    fast = r.render(world, pose, ignore="alpha")
    reference = r.render_reference(world, pose, ignore="alpha")
    assert fast.shape == reference.shape == (mount.height_px, mount.width_px, 3)
    # Every material is there to compare: not a frame of carpet alone.
    assert len(np.unique(fast.reshape(-1, 3), axis=0)) > 4
    np.testing.assert_array_equal(fast, reference)


@settings(max_examples=25, deadline=None)
@given(
    x=st.floats(-4.0, 4.0),
    y=st.floats(-2.0, 2.0),
    theta=st.floats(-math.pi, math.pi),
    bx=st.floats(-4.3, 4.3),
    by=st.floats(-2.3, 2.3),
)
def test_the_compiled_frame_equals_the_reference_anywhere_on_the_field(
    config: Config, mount: CameraMount, x: float, y: float, theta: float, bx: float, by: float
) -> None:
    world = crowded(config)
    world.ball = Point(bx, by)
    r = Renderer(mount_camera(mount), mount.width_px, mount.height_px, robot_height_m=0.6)
    pose = Pose2D(x, y, theta)
    np.testing.assert_array_equal(
        r.render(world, pose, ignore="alpha"), r.render_reference(world, pose, ignore="alpha")
    )


def test_sensor_noise_has_the_configured_spread_and_follows_the_seed(
    config: Config, mount: CameraMount
) -> None:
    world = crowded(config)
    pose = POSES[0]

    def frames(seed: int) -> list[np.ndarray]:
        r = Renderer(mount_camera(mount), mount.width_px, mount.height_px, robot_height_m=0.6)
        rng = np.random.default_rng(seed)
        return [
            r.render(world, pose, ignore="alpha", rng=rng, noise_y=3.0, noise_uv=1.5)
            for _ in range(3)
        ]

    r = Renderer(mount_camera(mount), mount.width_px, mount.height_px, robot_height_m=0.6)
    clean = r.render(world, pose, ignore="alpha").astype(float)
    # The reference draws fresh noise for every pixel of every frame: the bank must look alike
    # (same spread, same mean shift from rounding the noisy value to 8 bits).
    reference = r.render_reference(
        world, pose, ignore="alpha", rng=np.random.default_rng(3), noise_y=3.0, noise_uv=1.5
    )
    first = frames(7)
    noise, reference_noise = first[0] - clean, reference - clean
    for ch, sigma in ((0, 3.0), (1, 1.5), (2, 1.5)):
        assert np.std(noise[..., ch]) == pytest.approx(np.std(reference_noise[..., ch]), rel=0.03)
        assert np.std(noise[..., ch]) == pytest.approx(sigma, rel=0.1)
        assert np.mean(noise[..., ch]) == pytest.approx(np.mean(reference_noise[..., ch]), abs=0.03)
    # Fresh noise every frame, and the same frames again for the same seed.
    assert not np.array_equal(first[0], first[1])
    for a, b in zip(first, frames(7), strict=True):
        np.testing.assert_array_equal(a, b)

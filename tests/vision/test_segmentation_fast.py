"""The compiled CMVision path (runs + union-find) gives the reference's regions (OpenCV's
connected components per class): same regions, same order, same areas and boxes; centroids
to 1e-9 px (the reference adds the class's crop offset to OpenCV's centroid)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from csfd.config import Config
from csfd.model.geometry import Point, Pose2D
from csfd.sim.render import Renderer
from csfd.sim.world import World
from csfd.vision.config import CameraMount, ColourClass
from csfd.vision.mount import mount_camera
from csfd.vision.segmentation import MAX_REGIONS_PER_CLASS, ColourTable, Segmentation


def _assert_same(fast: Segmentation, ref: Segmentation) -> None:
    assert (fast.width_px, fast.height_px) == (ref.width_px, ref.height_px)
    assert list(fast.regions) == list(ref.regions)
    for name, regions in ref.regions.items():
        got = fast.regions[name]
        assert [(r.colour, r.area_px, r.x_min, r.y_min, r.x_max, r.y_max) for r in got] == [
            (r.colour, r.area_px, r.x_min, r.y_min, r.x_max, r.y_max) for r in regions
        ], name
        for a, b in zip(got, regions, strict=True):
            assert a.cx_px == pytest.approx(b.cx_px, abs=1e-9)
            assert a.cy_px == pytest.approx(b.cy_px, abs=1e-9)


@pytest.mark.parametrize("size", [(320, 240), (640, 480)])
def test_fast_path_gives_the_reference_regions_on_rendered_scenes(
    config: Config, mount: CameraMount, colours: dict[str, ColourClass], size: tuple[int, int]
) -> None:
    w, h = size
    cam = mount_camera(dataclasses.replace(mount, width_px=w, height_px=h))
    renderer = Renderer(cam, w, h, robot_height_m=mount.robot_height_m)
    table = ColourTable(colours)
    rng = np.random.default_rng(5)
    seen: set[str] = set()
    for k, pose in enumerate(
        (Pose2D(-1.0, 0.0, 0.0), Pose2D(0.5, -1.0, 0.6), Pose2D(2.0, 1.0, -0.3))
    ):
        world = World(config.field)
        world.add_robot("me", pose)
        world.add_robot("other", Pose2D(pose.x_m + 1.5, pose.y_m + 0.4, math.pi))
        world.add_robot("third", Pose2D(pose.x_m + 2.5, pose.y_m - 0.6, 0.0))
        world.ball = Point(pose.x_m + 0.8 + 0.4 * k, pose.y_m + 0.2 * math.sin(k))
        img = renderer.render(world, pose, ignore="me", rng=rng, noise_y=4.0, noise_uv=4.0)
        fast, ref = table.segment(img), table.segment_reference(img)
        _assert_same(fast, ref)
        seen |= {n for n, r in ref.regions.items() if r}
    assert {"orange", "green", "white", "black"} <= seen  # the comparison is not vacuous


@st.composite
def _scenes(draw: st.DrawFn) -> tuple[np.ndarray, dict[str, ColourClass]]:
    """Blocky random images from a small palette, and 1..12 random (possibly overlapping) boxes."""
    h = draw(st.integers(1, 40))
    w = draw(st.integers(1, 40))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    palette = rng.integers(0, 256, size=(draw(st.integers(2, 8)), 3), dtype=np.uint8)
    block = draw(st.integers(1, 4))
    idx = rng.integers(0, len(palette), size=(-(-h // block), -(-w // block)))
    idx = np.kron(idx, np.ones((block, block), dtype=idx.dtype))[:h, :w]
    flip = rng.random((h, w)) < draw(st.floats(0.0, 0.3))  # single-pixel noise
    idx[flip] = rng.integers(0, len(palette), size=int(flip.sum()))
    img = np.ascontiguousarray(palette[idx])
    classes = {}
    for i in range(draw(st.integers(1, 12))):
        lo = rng.integers(0, 256, size=3)
        hi = np.minimum(255, lo + rng.integers(0, 200, size=3))
        classes[f"c{i}"] = ColourClass(
            int(lo[0]),
            int(hi[0]),
            int(lo[1]),
            int(hi[1]),
            int(lo[2]),
            int(hi[2]),
            (0, 0, 0),
            int(rng.integers(1, 6)),
        )
    return img, classes


@settings(max_examples=150, deadline=None)
@given(_scenes())
def test_fast_path_gives_the_reference_regions_on_random_images(
    scene: tuple[np.ndarray, dict[str, ColourClass]],
) -> None:
    img, classes = scene
    table = ColourTable(classes)
    _assert_same(table.segment(img), table.segment_reference(img))


def test_many_small_regions_keep_the_same_largest_ones_in_the_same_order() -> None:
    # a checkerboard of 1-px and 2-px dots: far more regions than the per-class cap, many ties
    img = np.zeros((60, 80, 3), dtype=np.uint8)
    img[..., 1:] = 128
    img[::3, ::3] = (100, 10, 230)
    img[1::6, ::6] = (100, 10, 230)
    red = ColourClass(0, 255, 0, 50, 200, 255, (255, 0, 0), 1)
    table = ColourTable({"red": red})
    fast = table.segment(img)
    assert len(fast.regions["red"]) == MAX_REGIONS_PER_CLASS
    assert fast.regions["red"][0].area_px == 2
    _assert_same(fast, table.segment_reference(img))


def test_a_strided_view_gives_the_regions_of_its_copy(
    rendered_scene: np.ndarray, colours: dict[str, ColourClass]
) -> None:
    view = rendered_scene[::2, 1::2]
    assert not view.flags.c_contiguous
    table = ColourTable(colours)
    assert table.segment(view).largest("orange") is not None
    _assert_same(table.segment(view), table.segment(np.ascontiguousarray(view)))
    _assert_same(table.segment(view), table.segment_reference(view))

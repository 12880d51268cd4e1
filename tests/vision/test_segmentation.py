"""CMVision semantics pinned on hand-made images, and the default classes on a rendered scene."""

from __future__ import annotations

import numpy as np
import pytest

from csfd.vision.config import ColourClass
from csfd.vision.segmentation import ColourTable, baseline_segment, learn_class

RED = ColourClass(0, 255, 0, 50, 200, 255, (255, 0, 0), 1)
BLUE = ColourClass(0, 255, 200, 255, 0, 50, (0, 0, 255), 1)


def _img(h: int = 12, w: int = 16) -> np.ndarray:
    img = np.zeros((h, w, 3), dtype=np.uint8)
    img[..., 1:] = 128  # grey: no class
    return img


def _paint(img: np.ndarray, ys: slice, xs: slice, yuv: tuple[int, int, int]) -> None:
    img[ys, xs] = yuv


def test_diagonal_contact_gives_two_regions() -> None:
    img = _img()
    _paint(img, slice(0, 3), slice(0, 3), (100, 10, 230))
    _paint(img, slice(3, 6), slice(3, 6), (100, 10, 230))
    seg = ColourTable({"red": RED}).segment(img)
    assert [r.area_px for r in seg.regions["red"]] == [9, 9]


def test_l_shape_area_box_centroid_exact() -> None:
    img = _img()
    _paint(img, slice(2, 3), slice(4, 7), (100, 10, 230))  # a 3x1 run at row 2, cols 4..6
    _paint(img, slice(3, 5), slice(4, 5), (100, 10, 230))  # a 1x2 run below its left end
    (r,) = ColourTable({"red": RED}).segment(img).regions["red"]
    assert (r.area_px, r.x_min, r.y_min, r.x_max, r.y_max) == (5, 4, 2, 6, 4)
    assert r.cx_px == pytest.approx((4 + 5 + 6 + 4 + 4) / 5)
    assert r.cy_px == pytest.approx((2 + 2 + 2 + 3 + 4) / 5)


def test_overlapping_boxes_report_the_lowest_bit() -> None:
    wide = ColourClass(0, 255, 0, 255, 150, 255, (255, 0, 0), 1)  # also holds RED's pixels
    img = _img()
    _paint(img, slice(1, 4), slice(1, 4), (100, 10, 230))
    table = ColourTable({"narrow": RED, "wide": wide})
    seg = table.segment(img)
    assert [r.area_px for r in seg.regions["narrow"]] == [9]
    assert seg.regions["wide"] == ()
    assert int(table.classify(img)[2, 2]) == 0b11
    assert table.class_ids(img)[2, 2] == 0
    assert table.class_ids(img)[0, 0] == -1


def test_minimum_area_keeps_20_drops_19() -> None:
    c = ColourClass(0, 255, 0, 50, 200, 255, (255, 0, 0), 20)
    img = _img(12, 40)
    _paint(img, slice(0, 4), slice(0, 5), (100, 10, 230))  # 20 px
    img[6, 0:19] = (100, 10, 230)  # 19 px
    regions = ColourTable({"red": c}).segment(img).regions["red"]
    assert [r.area_px for r in regions] == [20]


def test_runs_at_the_right_edge_do_not_join_the_next_row() -> None:
    img = _img(4, 8)
    img[0, 6:8] = (100, 10, 230)  # ends at the right edge
    img[1, 0:2] = (100, 10, 230)  # starts at the left edge of the next row
    assert len(ColourTable({"red": RED}).segment(img).regions["red"]) == 2


def test_regions_sorted_by_area_and_per_class() -> None:
    img = _img(20, 20)
    _paint(img, slice(0, 2), slice(0, 2), (100, 10, 230))
    _paint(img, slice(5, 10), slice(5, 10), (100, 10, 230))
    _paint(img, slice(15, 18), slice(0, 3), (100, 230, 10))
    seg = ColourTable({"red": RED, "blue": BLUE}).segment(img)
    assert [r.area_px for r in seg.regions["red"]] == [25, 4]
    assert [r.area_px for r in seg.regions["blue"]] == [9]
    assert seg.largest("blue") is not None
    assert seg.largest("green") is None


def test_more_than_eight_classes_use_wide_tables_with_the_same_result() -> None:
    rng = np.random.default_rng(3)
    img = rng.integers(0, 256, size=(30, 40, 3), dtype=np.uint8)
    classes = {
        f"c{i}": ColourClass(0, 255, 20 * i, 20 * i + 30, 0, 255, (i, i, i), 1) for i in range(12)
    }
    wide = ColourTable(classes)
    assert wide.ylut.dtype == np.uint32
    small = ColourTable(dict(list(classes.items())[:8]))
    ws, ss = wide.segment(img), small.segment(img)
    for name in list(classes)[:8]:
        assert ws.regions[name] == ss.regions[name]


def test_agrees_with_the_plain_opencv_baseline_when_boxes_do_not_overlap(
    rendered_scene: np.ndarray, colours: dict[str, ColourClass]
) -> None:
    seg = ColourTable(colours).segment(rendered_scene)
    base = baseline_segment(rendered_scene, colours)
    for name in colours:
        ours = sorted((r.area_px, round(r.cx_px, 6), round(r.cy_px, 6)) for r in seg.regions[name])
        theirs = sorted((a, round(x, 6), round(y, 6)) for a, x, y in base[name])
        assert ours == theirs, name


def test_learned_thresholds_find_the_marked_ball(
    rendered_scene: np.ndarray, ball_mask: np.ndarray
) -> None:
    c = learn_class([rendered_scene], [ball_mask], display_rgb=(255, 128, 0), min_area_px=10)
    region = ColourTable({"ball": c}).segment(rendered_scene).largest("ball")
    assert region is not None
    ys, xs = np.nonzero(ball_mask)
    assert region.cx_px == pytest.approx(xs.mean(), abs=0.5)
    assert region.cy_px == pytest.approx(ys.mean(), abs=0.5)
    assert abs(region.area_px - len(xs)) <= 0.05 * len(xs)


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="must not exceed"):
        ColourClass(10, 5, 0, 1, 0, 1, (0, 0, 0), 1)
    with pytest.raises(ValueError, match="uint8"):
        ColourTable({"red": RED}).segment(np.zeros((4, 4), dtype=np.uint8))

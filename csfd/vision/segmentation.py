"""CMVision-style colour segmentation of YUV images (docs/reference/vision.md section 1).

Each colour class is an axis-aligned box in YUV with inclusive bounds. Classification is
CMVision's: three 256-entry lookup tables of class bitmasks, one per channel, and a pixel's
mask is Ylut[y] & Ulut[u] & Vlut[v] (two ANDs per pixel). With up to 8 classes the masks are
bytes and OpenCV does the three lookups in one `cv2.LUT` pass; up to 32 classes use numpy
uint32 tables. A pixel in several boxes belongs to the class of the lowest bit (CMVision's
rule). Regions are 4-connected components of each class, with area, bounding box and
centroid, filtered by the class's minimum area and sorted by area, largest first.

`ColourTable.segment` runs CMVision's own algorithm compiled (csfd/vision/_kernels.py: lookup
tables, run-length encoding, union-find on runs, region statistics, all classes in one pass
over the pixels). `ColourTable.segment_reference` is the readable specification it is tested
against: the same lookup tables, then `cv2.connectedComponentsWithStats` per class.

Images are (H, W, 3) uint8 arrays with channels Y, U (Cb), V (Cr), chroma already shared by
horizontal pixel pairs when the source was 4:2:2.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from csfd.vision import _kernels
from csfd.vision.config import ColourClass

U8Image = npt.NDArray[np.uint8]

MAX_CLASSES = 32
# More regions of one class than this in one frame is noise; keep the largest.
MAX_REGIONS_PER_CLASS = 64


@dataclass(frozen=True, slots=True)
class Region:
    """A connected region of one colour. Pixel indices: a pixel's centre is at an integer.
    The box is inclusive on both ends (CMVision's x2 is exclusive: x2 = x_max + 1)."""

    colour: str
    area_px: int
    x_min: int
    y_min: int
    x_max: int
    y_max: int
    cx_px: float
    cy_px: float


@dataclass(frozen=True, slots=True)
class Segmentation:
    """All regions of one frame, one list per class (largest first)."""

    width_px: int
    height_px: int
    regions: Mapping[str, tuple[Region, ...]]

    def largest(self, colour: str) -> Region | None:
        found = self.regions.get(colour, ())
        return found[0] if found else None


class ColourTable:
    """The lookup tables for a set of classes, in bit order (class k is bit k)."""

    def __init__(self, classes: Mapping[str, ColourClass]) -> None:
        if not classes:
            raise ValueError("at least one colour class is needed")
        if len(classes) > MAX_CLASSES:
            raise ValueError(f"at most {MAX_CLASSES} colour classes, got {len(classes)}")
        self.names: tuple[str, ...] = tuple(classes)
        self.classes = dict(classes)
        dtype: type[np.uint8] | type[np.uint32] = np.uint8 if len(classes) <= 8 else np.uint32
        self.ylut: npt.NDArray[Any] = np.zeros(256, dtype=dtype)
        self.ulut: npt.NDArray[Any] = np.zeros(256, dtype=dtype)
        self.vlut: npt.NDArray[Any] = np.zeros(256, dtype=dtype)
        for bit, c in enumerate(classes.values()):
            b = dtype(1 << bit)
            self.ylut[c.y_min : c.y_max + 1] |= b
            self.ulut[c.u_min : c.u_max + 1] |= b
            self.vlut[c.v_min : c.v_max + 1] |= b
        self._small = dtype == np.uint8
        # the compiled path's tables (uint32 whatever the class count) and per-class limits
        self._ylut32, self._ulut32, self._vlut32 = (
            np.ascontiguousarray(t, dtype=np.uint32) for t in (self.ylut, self.ulut, self.vlut)
        )
        self._min_area = np.array([c.min_area_px for c in classes.values()], dtype=np.int64)
        self._buffers = threading.local()  # run buffers per thread (two cameras may share a table)
        if self._small:
            # mask -> its lowest set bit (CMVision's region colour for overlapping boxes)
            m = np.arange(256, dtype=np.int32)
            self._lowbit = (m & -m).astype(np.uint8)

    def classify(self, yuv: U8Image) -> npt.NDArray[Any]:
        """The class bitmask of every pixel."""
        _check_image(yuv)
        if self._small:
            # planes first: three single-channel lookups and two ANDs beat one 3-channel pass
            y, u, v = cv2.split(yuv)
            my = cv2.LUT(y, self.ylut)
            return np.asarray(
                cv2.bitwise_and(cv2.bitwise_and(my, cv2.LUT(u, self.ulut)), cv2.LUT(v, self.vlut))
            )
        y, u, v = yuv[..., 0], yuv[..., 1], yuv[..., 2]
        return np.asarray(self.ylut[y] & self.ulut[u] & self.vlut[v])

    def class_ids(self, yuv: U8Image) -> npt.NDArray[np.int16]:
        """Per pixel the index of its class (lowest bit), or -1 for none."""
        mask = self.classify(yuv).astype(np.uint32)
        low = mask & (~mask + np.uint32(1))
        ids = np.full(mask.shape, -1, dtype=np.int16)
        nz = low != 0
        ids[nz] = np.log2(low[nz]).astype(np.int16)
        return ids

    def _run_buffers(self, n_pixels: int, height: int) -> list[npt.NDArray[np.int32]]:
        """x0, x1, class and parent of up to one run per pixel, and each row's first run."""
        bufs: list[npt.NDArray[np.int32]] | None = getattr(self._buffers, "runs", None)
        if bufs is None or bufs[0].shape[0] < n_pixels or bufs[4].shape[0] < height + 1:
            bufs = [np.empty(n_pixels, dtype=np.int32) for _ in range(4)]
            bufs.append(np.empty(height + 1, dtype=np.int32))
            self._buffers.runs = bufs
        return bufs

    def warm_up(self) -> None:
        """Load the compiled segmentation (on a fresh install: compile it, a few seconds)."""
        self.segment(np.zeros((1, 1, 3), dtype=np.uint8))

    def segment(self, yuv: U8Image) -> Segmentation:
        """Classify, find the connected regions of each class, filter and sort them
        (CMVision's runs and union-find, compiled; the same regions as `segment_reference`)."""
        _check_image(yuv)
        h, w = int(yuv.shape[0]), int(yuv.shape[1])
        x0s, x1s, classes, parents, row_first = self._run_buffers(h * w, h)
        table = _kernels.segment_image(
            np.ascontiguousarray(yuv),
            self._ylut32,
            self._ulut32,
            self._vlut32,
            self._min_area,
            MAX_REGIONS_PER_CLASS,
            x0s,
            x1s,
            classes,
            parents,
            row_first,
        )
        found: list[list[Region]] = [[] for _ in self.names]
        names = self.names
        for c, a, x0, y0, x1, y1, sx, sy in table.tolist():
            found[c].append(Region(names[c], a, x0, y0, x1, y1, sx / a, sy / a))
        return Segmentation(w, h, {n: tuple(r) for n, r in zip(names, found, strict=True)})

    def segment_reference(self, yuv: U8Image) -> Segmentation:
        """The readable specification of `segment`: classify, then OpenCV's connected
        components of each class (on the class's bounding box), filtered and sorted."""
        mask = self.classify(yuv)
        if self._small:
            low = np.asarray(cv2.LUT(mask, self._lowbit))
        else:
            m32 = mask.astype(np.uint32)
            low = m32 & (~m32 + np.uint32(1))
        out: dict[str, tuple[Region, ...]] = {}
        for bit, name in enumerate(self.names):
            binary = (low == (1 << bit)).view(np.uint8)  # 0/1, no copy
            # Label only the class's bounding box: small classes (ball, goals) cost little.
            x, y, w, h = cv2.boundingRect(binary)
            if w == 0:
                out[name] = ()
                continue
            crop = binary[y : y + h, x : x + w]
            out[name] = _regions(crop, name, self.classes[name].min_area_px, x, y)
        return Segmentation(int(yuv.shape[1]), int(yuv.shape[0]), out)


def _check_image(yuv: U8Image) -> None:
    if yuv.dtype != np.uint8 or yuv.ndim != 3 or yuv.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) uint8 YUV image, got {yuv.dtype} {yuv.shape}")


def _regions(
    binary: U8Image, name: str, min_area: int, x0: int = 0, y0: int = 0
) -> tuple[Region, ...]:
    # 16-bit labels are faster; 4-connected regions number at most half the pixels
    ltype = cv2.CV_16U if binary.size <= 2 * 65535 else cv2.CV_32S
    n, _, stats, centroids = cv2.connectedComponentsWithStats(binary, connectivity=4, ltype=ltype)
    if n <= 1:
        return ()
    areas = stats[1:, cv2.CC_STAT_AREA]
    keep = np.nonzero(areas >= min_area)[0] + 1
    if len(keep) == 0:
        return ()
    # stable sort by descending area, like CMVision's radix sort
    keep = keep[np.argsort(-stats[keep, cv2.CC_STAT_AREA], kind="stable")][:MAX_REGIONS_PER_CLASS]
    out = []
    for i in keep:
        x, y, w, h, a = (int(v) for v in stats[i])
        x, y = x + x0, y + y0
        cx, cy = float(centroids[i, 0]) + x0, float(centroids[i, 1]) + y0
        out.append(Region(name, a, x, y, x + w - 1, y + h - 1, cx, cy))
    return tuple(out)


def baseline_segment(
    yuv: U8Image, classes: Mapping[str, ColourClass]
) -> dict[str, list[tuple[int, float, float]]]:
    """The plain OpenCV way the benchmark compares against: `cv2.inRange` and
    `connectedComponentsWithStats` per class; (area, cx, cy) of regions above the minimum."""
    out: dict[str, list[tuple[int, float, float]]] = {}
    for name, c in classes.items():
        binary = cv2.inRange(yuv, (c.y_min, c.u_min, c.v_min), (c.y_max, c.u_max, c.v_max))
        n, _, stats, cents = cv2.connectedComponentsWithStats(binary, connectivity=4)
        out[name] = [
            (int(stats[i, 4]), float(cents[i, 0]), float(cents[i, 1]))
            for i in range(1, n)
            if stats[i, 4] >= c.min_area_px
        ]
    return out


def learn_class(
    images: Sequence[U8Image],
    masks: Sequence[npt.NDArray[np.bool_]],
    *,
    display_rgb: tuple[int, int, int],
    min_area_px: int,
    coverage: float = 0.99,
    margin: int = 4,
) -> ColourClass:
    """Thresholds from example images with marked regions: the box holding the central
    `coverage` share of the marked pixels on each channel, widened by `margin`."""
    if len(images) != len(masks) or not images:
        raise ValueError("give one mask per image, at least one")
    pixels = []
    for img, m in zip(images, masks, strict=True):
        _check_image(img)
        if m.shape != img.shape[:2]:
            raise ValueError("each mask must have its image's height and width")
        pixels.append(img[m])
    px = np.concatenate(pixels)
    if len(px) == 0:
        raise ValueError("the masks mark no pixels")
    tail = (1.0 - coverage) / 2.0 * 100.0
    lo = np.percentile(px, tail, axis=0)
    hi = np.percentile(px, 100.0 - tail, axis=0)
    b = [int(np.clip(np.floor(v), 0, 255)) for v in lo - margin] + [
        int(np.clip(np.ceil(v), 0, 255)) for v in hi + margin
    ]
    return ColourClass(b[0], b[3], b[1], b[4], b[2], b[5], display_rgb, min_area_px)


def bgr_palette(classes: Mapping[str, ColourClass]) -> dict[str, tuple[int, int, int]]:
    return {n: (c.display_rgb[2], c.display_rgb[1], c.display_rgb[0]) for n, c in classes.items()}

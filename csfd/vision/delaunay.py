"""Image -> field mapping by interpolation over a Delaunay triangulation (the paper's 3.2).

Collected samples pair a pixel (where the ball's centroid was seen) with the ball's field
position relative to the robot. The pixels are triangulated (scipy.spatial.Delaunay, Qhull);
a query pixel's enclosing triangle is found (`find_simplex`) and its barycentric weights
(from `transform`) interpolate the three field positions. Outside the samples' convex hull
there is no answer: NaN, and `inside` says so.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
from scipy.spatial import Delaunay, QhullError

from csfd.vision.number_rows import read_number_rows

FloatArray = npt.NDArray[np.float64]

MIN_SAMPLES = 3


class SampleError(ValueError):
    """The samples cannot be triangulated (too few, duplicates only, all on a line)."""


@dataclass(frozen=True, slots=True)
class Mapped:
    """Field positions (N, 2) of query pixels; NaN rows where `inside` is False."""

    xy: FloatArray
    inside: npt.NDArray[np.bool_]


class DelaunayMap:
    def __init__(self, image_px: FloatArray, field_m: FloatArray) -> None:
        img = np.asarray(image_px, dtype=np.float64)
        fld = np.asarray(field_m, dtype=np.float64)
        if img.ndim != 2 or img.shape[1] != 2 or fld.shape != img.shape:
            raise SampleError("samples must be (N, 2) pixels with (N, 2) field positions")
        if not (np.all(np.isfinite(img)) and np.all(np.isfinite(fld))):
            raise SampleError("samples must be finite numbers")
        # Qhull needs distinct points: keep the first of duplicate pixels.
        _, first = np.unique(img, axis=0, return_index=True)
        first.sort()
        img, fld = img[first], fld[first]
        if len(img) < MIN_SAMPLES:
            raise SampleError(f"need at least {MIN_SAMPLES} distinct sample pixels")
        try:
            self.tri = Delaunay(img)
        except QhullError as e:
            raise SampleError(
                f"the samples cannot be triangulated ({e.args[0].splitlines()[0]})"
            ) from None
        self.image_px = img
        self.field_m = fld

    @property
    def triangles(self) -> npt.NDArray[np.int32]:
        return np.asarray(self.tri.simplices, dtype=np.int32)

    def map(self, pixels: FloatArray) -> Mapped:
        q = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        s = self.tri.find_simplex(q)
        inside = s >= 0
        xy = np.full((len(q), 2), np.nan)
        if np.any(inside):
            si = s[inside]
            t = self.tri.transform[si]  # (M, 3, 2): inverse affine (2x2) and offset
            b = np.einsum("mij,mj->mi", t[:, :2, :], q[inside] - t[:, 2, :])
            w = np.concatenate([b, 1.0 - b.sum(axis=1, keepdims=True)], axis=1)  # (M, 3)
            nodes = self.tri.simplices[si]  # (M, 3)
            xy[inside] = np.einsum("mk,mkj->mj", w, self.field_m[nodes])
        return Mapped(xy, inside)


def read_samples(path: Path) -> DelaunayMap:
    """Samples as CSV (or whitespace) rows `u_px v_px x_m y_m`; a header line is skipped."""
    a = read_number_rows(path, 4, SampleError, "no samples")
    return DelaunayMap(a[:, 0:2], a[:, 2:4])


def write_samples(path: Path, image_px: FloatArray, field_m: FloatArray) -> None:
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["u_px", "v_px", "x_m", "y_m"])
        for (u, v), (x, y) in zip(image_px, field_m, strict=True):
            w.writerow([f"{u:.4f}", f"{v:.4f}", f"{x:.5f}", f"{y:.5f}"])

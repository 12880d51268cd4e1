"""CMVision's segmentation in compiled passes (numba): classification, runs, union-find, stats.

The algorithm of docs/reference/vision.md section 1: every pixel's class through the three
bitmask lookup tables (lowest set bit wins), run-length encoding of each row of class ids,
4-connected merging of equal-class runs in adjacent rows by union-find (the smaller run index
becomes the root, so a region's root is its first run in raster order), then one pass over
the runs for area, bounding box and coordinate sums, the minimum-area filter and a stable
sort by class and descending area. It gives the same regions as
`ColourTable.segment_reference` (OpenCV's connected components per class, kept as the
readable specification; tests compare both) in one pass over the pixels instead of one
labelling per class. Compiled once per machine (cache=True keeps the machine code in
__pycache__); nogil=True lets two camera threads run it side by side.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numba import njit

I32Array = npt.NDArray[np.int32]
I64Array = npt.NDArray[np.int64]

# Columns of the region table `segment_image` returns (one row per kept region).
CLASS, AREA, X_MIN, Y_MIN, X_MAX, Y_MAX, SUM_X, SUM_Y = range(8)
N_COLUMNS = 8


@njit(cache=True, nogil=True)
def _find(parent: I32Array, i: int) -> int:
    while parent[i] != i:
        parent[i] = parent[parent[i]]  # path halving
        i = parent[i]
    return i


@njit(cache=True, nogil=True)
def segment_image(
    yuv: npt.NDArray[np.uint8],
    ylut: npt.NDArray[np.uint32],
    ulut: npt.NDArray[np.uint32],
    vlut: npt.NDArray[np.uint32],
    min_area: I64Array,
    max_per_class: int,
    run_x0: I32Array,
    run_x1: I32Array,
    run_cls: I32Array,
    parent: I32Array,
    row_first: I32Array,
) -> I64Array:
    """Regions of every class of one (H, W, 3) C-contiguous YUV image.

    The run buffers (`run_*`, `parent`) hold at least H * W entries, `row_first` H + 1.
    Returns an (n, N_COLUMNS) table sorted by class, then area (largest first), then raster
    order of the region's first pixel; at most `max_per_class` regions per class, each of at
    least its class's `min_area`. x_max and y_max are inclusive.
    """
    h, w = yuv.shape[0], yuv.shape[1]
    n = _encode_runs(yuv, ylut, ulut, vlut, run_x0, run_x1, run_cls, row_first)
    _merge_runs(h, n, run_x0, run_x1, run_cls, parent, row_first)
    stats, n_regions = _region_stats(h, n, run_x0, run_x1, run_cls, parent, row_first)
    return _select(stats, n_regions, min_area, max_per_class, h * w + 1)


@njit(cache=True, nogil=True)
def _encode_runs(
    yuv: npt.NDArray[np.uint8],
    ylut: npt.NDArray[np.uint32],
    ulut: npt.NDArray[np.uint32],
    vlut: npt.NDArray[np.uint32],
    run_x0: I32Array,
    run_x1: I32Array,
    run_cls: I32Array,
    row_first: I32Array,
) -> int:
    """Every pixel's class and each row's runs of one class (runs of no class are not
    stored); the number of runs."""
    h, w = yuv.shape[0], yuv.shape[1]
    # lowest set bit -> class index, one table per mask byte (-1: no class)
    low = np.full(256, -1, dtype=np.int32)
    for m in range(1, 256):
        b = 0
        while not (m >> b) & 1:
            b += 1
        low[m] = b
    n = 0
    for y in range(h):
        row_first[y] = n
        prev = -2
        for x in range(w):
            m = ylut[yuv[y, x, 0]] & ulut[yuv[y, x, 1]] & vlut[yuv[y, x, 2]]
            if m == 0:
                c = -1
            elif m & 0xFF:
                c = low[m & 0xFF]
            elif m & 0xFF00:
                c = 8 + low[(m >> 8) & 0xFF]
            elif m & 0xFF0000:
                c = 16 + low[(m >> 16) & 0xFF]
            else:
                c = 24 + low[(m >> 24) & 0xFF]
            if c != prev:
                if prev >= 0:
                    run_x1[n] = x
                    n += 1
                if c >= 0:
                    run_x0[n] = x
                    run_cls[n] = c
                prev = c
        if prev >= 0:
            run_x1[n] = w
            n += 1
    row_first[h] = n
    return n


@njit(cache=True, nogil=True)
def _merge_runs(
    h: int,
    n: int,
    run_x0: I32Array,
    run_x1: I32Array,
    run_cls: I32Array,
    parent: I32Array,
    row_first: I32Array,
) -> None:
    """Union-find on runs of equal class sharing a column in adjacent rows (4-connectivity);
    the smaller run index becomes the root."""
    for k in range(n):
        parent[k] = k
    for y in range(1, h):
        i, i_end = row_first[y - 1], row_first[y]
        j, j_end = row_first[y], row_first[y + 1]
        while i < i_end and j < j_end:
            if run_cls[i] == run_cls[j] and run_x0[i] < run_x1[j] and run_x0[j] < run_x1[i]:
                a = _find(parent, i)
                b = _find(parent, j)
                if a < b:
                    parent[b] = a
                elif b < a:
                    parent[a] = b
            if run_x1[i] < run_x1[j]:
                i += 1
            elif run_x1[j] < run_x1[i]:
                j += 1
            else:
                i += 1
                j += 1


@njit(cache=True, nogil=True)
def _region_stats(
    h: int,
    n: int,
    run_x0: I32Array,
    run_x1: I32Array,
    run_cls: I32Array,
    parent: I32Array,
    row_first: I32Array,
) -> tuple[I64Array, int]:
    """Area, bounding box and coordinate sums of every region, numbered in the order of
    their roots (raster order of the first pixel); the table and the number of regions.

    parent[] is overwritten in index order with each run's region: a run's parent has a
    smaller index, so it already holds its region when the run is reached."""
    stats = np.empty((max(n, 1), N_COLUMNS), dtype=np.int64)
    n_regions = 0
    for y in range(h):
        for k in range(row_first[y], row_first[y + 1]):
            q = parent[k]
            x0 = run_x0[k]
            x1 = run_x1[k] - 1
            if q == k:
                r = n_regions
                n_regions += 1
                stats[r, CLASS] = run_cls[k]
                stats[r, AREA] = 0
                stats[r, X_MIN] = x0
                stats[r, Y_MIN] = y
                stats[r, X_MAX] = x1
                stats[r, SUM_X] = 0
                stats[r, SUM_Y] = 0
            else:
                r = parent[q]
                if x0 < stats[r, X_MIN]:
                    stats[r, X_MIN] = x0
                if x1 > stats[r, X_MAX]:
                    stats[r, X_MAX] = x1
            parent[k] = r
            length = x1 - x0 + 1
            stats[r, AREA] += length
            stats[r, Y_MAX] = y
            stats[r, SUM_X] += length * (2 * x0 + length - 1) // 2
            stats[r, SUM_Y] += length * y
    return stats, n_regions


@njit(cache=True, nogil=True)
def _select(
    stats: I64Array, n_regions: int, min_area: I64Array, max_per_class: int, big: int
) -> I64Array:
    """The regions of at least their class's minimum area, in a stable order by class and
    descending area (`big`: more than any area), at most `max_per_class` of each class."""
    keep = np.empty(n_regions, dtype=np.int64)
    n_keep = 0
    for r in range(n_regions):
        if stats[r, AREA] >= min_area[stats[r, CLASS]]:
            keep[n_keep] = r
            n_keep += 1
    keep = keep[:n_keep]
    key = np.empty(n_keep, dtype=np.int64)
    for i in range(n_keep):
        key[i] = stats[keep[i], CLASS] * big + (big - stats[keep[i], AREA])
    order = np.argsort(key, kind="mergesort")
    out = np.empty((n_keep, N_COLUMNS), dtype=np.int64)
    count = np.zeros(min_area.shape[0], dtype=np.int64)
    n_out = 0
    for i in range(n_keep):
        r = keep[order[i]]
        c = stats[r, CLASS]
        if count[c] < max_per_class:
            count[c] += 1
            out[n_out, :] = stats[r, :]
            n_out += 1
    return out[:n_out]


def warm_up() -> None:
    """Load (or on a cold cache, compile) the segmentation before the first frame is due: a
    one-pixel image in the types `ColourTable.segment` passes."""
    lut = np.zeros(256, dtype=np.uint32)
    run = np.empty(1, dtype=np.int32)
    segment_image(
        np.zeros((1, 1, 3), dtype=np.uint8), lut, lut, lut, np.ones(1, dtype=np.int64), 1,
        run, run.copy(), run.copy(), run.copy(), np.empty(2, dtype=np.int32),
    )  # fmt: skip

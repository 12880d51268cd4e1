"""Calibration from an image of a dot-matrix target: find the dots, match them, recalibrate.

The dots are dark blobs (below DOT_Y_THRESHOLD in Y); each is matched to the dot whose
projection through the current camera estimate is nearest (docs/reference/vision.md 6.3).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from csfd.vision.tsai import TsaiCamera

FloatArray = npt.NDArray[np.float64]

DOT_Y_THRESHOLD = 100  # darker than this (of ~16 black, ~215 white) is a dot pixel


def find_dots(
    yuv: npt.NDArray[np.uint8],
    dots: FloatArray,
    guess: TsaiCamera,
    *,
    max_offset_px: float = 8.0,
    min_area_px: int = 4,
) -> tuple[FloatArray, FloatArray]:
    """Dot centres in an image of a target: dark blobs' centroids, each matched to the dot
    whose projection through `guess` (e.g. the nominal mount) is nearest. Returns the matched
    world points (N, 3) and their measured pixels (N, 2); blobs touching the border are left
    out (their centroid is cut)."""
    import cv2
    from scipy.spatial import cKDTree

    dark = (yuv[..., 0] < DOT_Y_THRESHOLD).astype(np.uint8)
    n, _, stats, cents = cv2.connectedComponentsWithStats(dark, connectivity=8)
    h, w = dark.shape
    keep = [
        i
        for i in range(1, n)
        if stats[i, cv2.CC_STAT_AREA] >= min_area_px
        and stats[i, 0] > 0
        and stats[i, 1] > 0
        and stats[i, 0] + stats[i, 2] < w
        and stats[i, 1] + stats[i, 3] < h
    ]
    found = cents[keep]
    expected = guess.world_to_image(dots)
    ok = np.all(np.isfinite(expected), axis=1)
    if len(found) == 0 or not np.any(ok):
        return np.empty((0, 3)), np.empty((0, 2))
    exp = expected[ok]
    dist, j = cKDTree(found).query(exp)
    _, back = cKDTree(exp).query(found)
    # mutual nearest neighbours only: the blob nearest to a dot's projection must have that
    # dot's projection as its own nearest
    sel = (dist <= max_offset_px) & (back[j] == np.arange(len(exp)))
    return dots[ok][sel], np.asarray(found[j[sel]], dtype=np.float64)


def calibrate_from_target_image(
    yuv: npt.NDArray[np.uint8], dots: FloatArray, guess: TsaiCamera, *, rounds: int = 3
) -> tuple[TsaiCamera, int]:
    """Extrinsic recalibration from one image of a dot target on the field (the paper's large
    dot matrix): match dots through the current estimate, recalibrate, and repeat with a
    tighter match. Returns the camera and the number of dots used."""
    from csfd.vision import tsai, tsai_calibration

    cam = guess
    used = 0
    h = yuv.shape[0]
    for k in range(rounds):
        subset = dots
        if k == 0:  # first the near rows, where dots are far apart in the image
            v = guess.world_to_image(dots)[:, 1]
            subset = dots[np.nan_to_num(v, nan=-1.0) > 0.6 * h]
        world, px = find_dots(yuv, subset, cam, max_offset_px=8.0 if k == 0 else 2.0)
        used = len(world)
        cam = tsai_calibration.calibrate_extrinsic(tsai.CalibrationData(world, px), guess)
    return cam, used

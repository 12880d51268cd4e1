"""Rendered images of dot-matrix calibration targets (the paper's calibration boards).

A flat board of black discs on white, seen through a camera model, optionally laid off its
nominal pose; csfd.vision.dot_target finds the dots again and calibrates from them.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from csfd.sim.render import BACKGROUND_RGB, Renderer
from csfd.vision.tsai import TsaiCamera
from drivers.camera.colour import quantize, rgb_float_to_yuv

FloatArray = npt.NDArray[np.float64]

TARGET_WHITE_RGB = (0.9, 0.9, 0.9)
TARGET_DOT_RGB = (0.05, 0.05, 0.05)


def render_dot_target(
    camera: TsaiCamera,
    width_px: int,
    height_px: int,
    dots: FloatArray,
    *,
    dot_radius: float,
    supersample: int = 4,
    kappa2_per_mm4: float = 0.0,
    rng: np.random.Generator | None = None,
    noise_y: float = 0.0,
    placement: tuple[FloatArray, FloatArray] | None = None,
) -> npt.NDArray[np.uint8]:
    """A flat board of black discs on white, filling the whole view; `dots` are its nominal
    dot centres (one horizontal plane, the camera model's world frame = the robot frame).
    `placement` (R, t) is how the real board lies off its nominal pose: rotated by R about
    its centre and shifted by t (a board laid by hand on an uneven carpet)."""
    from scipy.spatial import cKDTree

    z0 = float(dots[0, 2])
    if not np.all(dots[:, 2] == z0):
        raise ValueError("a board's nominal dots lie in one horizontal plane")
    rot, shift = placement if placement is not None else (np.eye(3), np.zeros(3))
    centre = dots.mean(axis=0)
    r = Renderer(
        camera,
        width_px,
        height_px,
        robot_height_m=0.1,
        supersample=supersample,
        kappa2_per_mm4=kappa2_per_mm4,
    )
    d, o = r._dirs, r._origin
    normal = rot[:, 2]
    on_plane = centre + shift
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((on_plane - o) @ normal) / (d @ normal)
    hit = t > 0
    p = o[None, :] + t[hit, None] * d[hit]
    nominal = (p - on_plane) @ rot + centre  # R^T (p - c - t) + c, row-wise
    dist, _ = cKDTree(dots[:, 0:2]).query(nominal[:, 0:2])
    rgb = np.empty((len(d), 3))
    rgb[:] = BACKGROUND_RGB
    rgb[hit] = np.where((dist <= dot_radius)[:, None], TARGET_DOT_RGB, TARGET_WHITE_RGB)
    k = supersample
    img = rgb.reshape(height_px, k, width_px, k, 3).mean(axis=(1, 3))
    yuv = rgb_float_to_yuv(img)
    if rng is not None and noise_y > 0.0:
        yuv[..., 0] += rng.normal(scale=noise_y, size=yuv.shape[:2])
    return quantize(yuv)


def small_rotation(rx: float, ry: float, rz: float) -> FloatArray:
    """A rotation by small angles about x, y and z (radians)."""
    from csfd.vision.tsai import rpy_matrix

    return rpy_matrix(rx, ry, rz)

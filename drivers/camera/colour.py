"""BT.601 studio-range colour conversion, as the 2001 frame grabbers delivered YUV.

U is Cb and V is Cr; Y spans 16..235 and chroma 16..240. OpenCV's own YCrCb is full range
with the channels in another order, so the conversion is written out here.
"""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

U8Image = npt.NDArray[np.uint8]
FloatImage = npt.NDArray[np.float64]

# R'G'B' in 0..1 -> Y'CbCr studio range (ITU-R BT.601).
RGB_TO_YUV = np.array(
    [
        [65.481, 128.553, 24.966],
        [-37.797, -74.203, 112.0],
        [112.0, -93.786, -18.214],
    ]
)
YUV_OFFSET = np.array([16.0, 128.0, 128.0])
_YUV_TO_RGB = np.linalg.inv(RGB_TO_YUV)


def rgb_float_to_yuv(rgb: FloatImage) -> FloatImage:
    """(..., 3) RGB in 0..1 -> (..., 3) float Y, U, V in studio range."""
    return np.asarray(rgb @ RGB_TO_YUV.T + YUV_OFFSET, dtype=np.float64)


def subsample_422(yuv: FloatImage) -> FloatImage:
    """Share U and V between horizontal pixel pairs (4:2:2), as the frame grabber did."""
    out = yuv.copy()
    w = (yuv.shape[1] // 2) * 2
    for ch in (1, 2):
        pair = 0.5 * (yuv[:, 0:w:2, ch] + yuv[:, 1:w:2, ch])
        out[:, 0:w:2, ch] = pair
        out[:, 1:w:2, ch] = pair
    return out


def quantize(yuv: FloatImage) -> U8Image:
    return np.clip(np.rint(yuv), 0, 255).astype(np.uint8)


# 8-bit camera frames take the fast integer path: OpenCV's full-range YCrCb, rescaled to
# studio range by a lookup table (within 2 steps of the exact float conversion).
_FULL_TO_STUDIO = (
    np.stack(
        [
            np.clip(np.rint(16 + np.arange(256) * 219 / 255), 0, 255),
            np.clip(np.rint(128 + (np.arange(256) - 128) * 224 / 255), 0, 255),
            np.clip(np.rint(128 + (np.arange(256) - 128) * 224 / 255), 0, 255),
        ],
        axis=1,
    )
    .astype(np.uint8)
    .reshape(256, 1, 3)
)


def bgr_to_yuv(bgr: U8Image) -> U8Image:
    """An 8-bit BGR image (OpenCV's order) -> studio YUV with 4:2:2 chroma."""
    ycc = cv2.LUT(cv2.cvtColor(bgr, cv2.COLOR_BGR2YCrCb), _FULL_TO_STUDIO)
    h, w = ycc.shape[:2]
    y, cr, cb = cv2.split(ycc)
    if w >= 2:  # average horizontal pixel pairs, then give each pixel its pair's value
        half = (w // 2, h)
        cr = cv2.resize(
            cv2.resize(cr, half, interpolation=cv2.INTER_AREA),
            (w, h),
            interpolation=cv2.INTER_NEAREST,
        )
        cb = cv2.resize(
            cv2.resize(cb, half, interpolation=cv2.INTER_AREA),
            (w, h),
            interpolation=cv2.INTER_NEAREST,
        )
    out: U8Image = np.asarray(cv2.merge([y, cb, cr]), dtype=np.uint8)
    return out


def yuv_to_bgr(yuv: U8Image) -> U8Image:
    rgb = (yuv.astype(np.float64) - YUV_OFFSET) @ _YUV_TO_RGB.T
    out: U8Image = np.clip(np.rint(rgb[..., ::-1] * 255.0), 0, 255).astype(np.uint8)
    return out


def yuyv_to_yuv(packed: U8Image, width: int, height: int) -> U8Image:
    """Packed 4:2:2 `y1 u y2 v` bytes (V4L2 YUYV) -> (H, W, 3) YUV with shared chroma."""
    a = np.asarray(packed, dtype=np.uint8).reshape(height, width // 2, 4)
    out = np.empty((height, width, 3), dtype=np.uint8)
    out[:, 0::2, 0], out[:, 1::2, 0] = a[..., 0], a[..., 2]
    out[:, 0::2, 1] = out[:, 1::2, 1] = a[..., 1]
    out[:, 0::2, 2] = out[:, 1::2, 2] = a[..., 3]
    return out

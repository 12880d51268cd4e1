"""The simulated laser's ray cast (World.cast_rays) in one compiled pass (numba).

Every simulated LMS200 scan casts its 181-361 rays against the field's walls and goals (line
segments) and every robot and the ball (discs): in a fast match that is about four scans per
robot per control cycle, and the numpy version (`cast_rays_numpy`, kept as the reference the
tests hold the kernel to) cost about a millisecond a scan in small-array overhead.

Both give, per ray, the nearest hit at t >= 0: the first segment of least t, then each disc
in order where it is strictly nearer (so ties go to the segment, then to the earlier disc).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

FloatArray = npt.NDArray[np.float64]
Hits = tuple[FloatArray, npt.NDArray[np.int8], npt.NDArray[np.int16]]

_PARALLEL_EPS = 1e-12  # |denominator| below this: the ray runs along the segment


@njit(cache=True, nogil=True)
def cast_kernel(
    ox: float,
    oy: float,
    angles: FloatArray,
    seg_start: FloatArray,
    seg_dir: FloatArray,
    seg_kind: npt.NDArray[np.int8],
    centres: FloatArray,
    radii: FloatArray,
    disc_kind: npt.NDArray[np.int8],
    disc_index: npt.NDArray[np.int16],
    max_range_m: float,
) -> Hits:  # pragma: no cover (compiled; tests/sim/test_raycast.py holds it to the reference)
    n = angles.shape[0]
    best = np.full(n, np.inf)
    kind = np.zeros(n, dtype=np.int8)
    body = np.full(n, -1, dtype=np.int16)
    for i in range(n):
        dx = math.cos(angles[i])
        dy = math.sin(angles[i])
        t_best = np.inf
        k_best = 0
        b_best = -1
        for m in range(seg_start.shape[0]):
            ex, ey = seg_dir[m, 0], seg_dir[m, 1]
            wx, wy = seg_start[m, 0] - ox, seg_start[m, 1] - oy
            denom = dx * ey - dy * ex
            if abs(denom) <= _PARALLEL_EPS:
                continue
            t = (wx * ey - wy * ex) / denom
            u = (wx * dy - wy * dx) / denom
            if t >= 0.0 and 0.0 <= u <= 1.0 and t < t_best:
                t_best = t
                k_best = seg_kind[m]
        for k in range(centres.shape[0]):
            ocx, ocy = ox - centres[k, 0], oy - centres[k, 1]
            b = dx * ocx + dy * ocy
            c = ocx * ocx + ocy * ocy - radii[k] * radii[k]
            disc = b * b - c
            if disc < 0.0:
                continue
            root = math.sqrt(disc)
            t_near = -b - root
            # A ray starting inside the disc sees its far side (never so for a sensor outside).
            t = t_near if t_near >= 0.0 else (-b + root if c < 0.0 else np.inf)
            if t >= 0.0 and t < t_best:
                t_best = t
                k_best = disc_kind[k]
                b_best = disc_index[k]
        if t_best > max_range_m:
            continue
        best[i] = t_best
        kind[i] = k_best
        body[i] = b_best
    return best, kind, body


def cast_rays_numpy(
    ox: float,
    oy: float,
    angles: FloatArray,
    seg_start: FloatArray,
    seg_dir: FloatArray,
    seg_kind: npt.NDArray[np.int8],
    centres: FloatArray,
    radii: FloatArray,
    disc_kind: npt.NDArray[np.int8],
    disc_index: npt.NDArray[np.int16],
    max_range_m: float,
) -> Hits:
    """The same cast in numpy (the reference; the world's cast before the kernel)."""
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (N, 2)
    o = np.array([ox, oy])
    n = len(angles)
    best = np.full(n, np.inf)
    kind = np.zeros(n, dtype=np.int8)
    body = np.full(n, -1, dtype=np.int16)
    # Rays against segments: solve o + t d = s + u e for t >= 0, 0 <= u <= 1.
    e = seg_dir
    w = seg_start - o
    denom = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]  # (N, M)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = (w[None, :, 0] * e[None, :, 1] - w[None, :, 1] * e[None, :, 0]) / denom
        u = (w[None, :, 0] * d[:, None, 1] - w[None, :, 1] * d[:, None, 0]) / denom
    valid = (np.abs(denom) > _PARALLEL_EPS) & (t >= 0.0) & (u >= 0.0) & (u <= 1.0)
    t = np.where(valid, t, np.inf)
    seg_idx = np.argmin(t, axis=1)
    seg_t = t[np.arange(n), seg_idx]
    hit = seg_t < best
    best[hit] = seg_t[hit]
    kind[hit] = seg_kind[seg_idx[hit]]
    for k in range(len(radii)):
        oc = o - centres[k]
        b = d @ oc
        c = float(oc @ oc) - radii[k] * radii[k]
        disc = b * b - c
        with np.errstate(invalid="ignore"):
            root = np.sqrt(disc)
        t_near = -b - root
        t_far = -b + root
        t_disc = np.where(t_near >= 0.0, t_near, np.where(c < 0.0, t_far, np.inf))
        t_disc = np.where((disc >= 0.0) & (t_disc >= 0.0), t_disc, np.inf)
        hit = t_disc < best
        best[hit] = t_disc[hit]
        kind[hit] = disc_kind[k]
        body[hit] = disc_index[k]
    beyond = best > max_range_m
    best[beyond] = np.inf
    kind[beyond] = 0
    body[beyond] = -1
    return best, kind, body


def warm_up() -> None:
    """Load (or on a cold cache, compile) the kernel now, not in the first scan: a simulator
    in real time must not stall its first scan for seconds."""
    empty = np.zeros((0, 2))
    cast_kernel(
        0.0, 0.0, np.zeros(1), empty, empty, np.zeros(0, dtype=np.int8), empty, np.zeros(0),
        np.zeros(0, dtype=np.int8), np.zeros(0, dtype=np.int16), 1.0,
    )  # fmt: skip

"""The player tracker's Kalman steps (csfd.modeling.tracking) compiled (numba).

Every cycle predicts every track to the cycle's time (once per batch of detections, and
again for the labelled players) and updates the matched ones: dozens of 4 x 4 steps a cycle,
each a handful of small numpy products (about 10 us a step). Here each is one call. The numpy
versions in tracking.py (`cv_predict_reference`, `position_update_reference`) are what the
tests hold these to; the formulas are the same (the constant-velocity transition and the
position-only update in Joseph form), written out element by element.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

FloatArray = npt.NDArray[np.float64]


@njit(cache=True, nogil=True)
def cv_predict(
    mean: FloatArray, cov: FloatArray, dt_s: float, accel_sigma_m_s2: float
) -> tuple[FloatArray, FloatArray]:  # pragma: no cover (compiled; tests/modeling/test_tracking.py)
    """(x, y, vx, vy) and its covariance `dt_s` later: F m, F P F^T + Q (constant velocity,
    white acceleration; Q as csfd.modeling.ball.constant_velocity)."""
    m = mean.copy()
    m[0] += dt_s * mean[2]
    m[1] += dt_s * mean[3]
    fp = cov.copy()  # F P: rows 0 and 1 gain dt times rows 2 and 3
    for j in range(4):
        fp[0, j] += dt_s * cov[2, j]
        fp[1, j] += dt_s * cov[3, j]
    out = fp.copy()  # (F P) F^T: columns 0 and 1 gain dt times columns 2 and 3
    for i in range(4):
        out[i, 0] += dt_s * fp[i, 2]
        out[i, 1] += dt_s * fp[i, 3]
    q = accel_sigma_m_s2 * accel_sigma_m_s2
    a, b, c = dt_s**4 / 4 * q, dt_s**3 / 2 * q, dt_s * dt_s * q
    out[0, 0] += a
    out[1, 1] += a
    out[0, 2] += b
    out[2, 0] += b
    out[1, 3] += b
    out[3, 1] += b
    out[2, 2] += c
    out[3, 3] += c
    return m, out


@njit(cache=True, nogil=True)
def position_update(
    mean: FloatArray, cov: FloatArray, z_x: float, z_y: float, r2: float, max_speed_m_s: float
) -> tuple[FloatArray, FloatArray]:  # pragma: no cover (compiled; tests/modeling/test_tracking.py)
    """The state after a position measurement z with covariance r2 I (Joseph form), the
    speed clipped to `max_speed_m_s`."""
    a, b, c = cov[0, 0] + r2, cov[0, 1], cov[1, 1] + r2
    det = a * c - b * b
    # K = P H^T S^-1 (4 x 2), S^-1 = [[c, -b], [-b, a]] / det.
    k = np.empty((4, 2))
    for i in range(4):
        p0, p1 = cov[i, 0], cov[i, 1]
        k[i, 0] = (p0 * c - p1 * b) / det
        k[i, 1] = (-p0 * b + p1 * a) / det
    nu_x, nu_y = z_x - mean[0], z_y - mean[1]
    m = np.empty(4)
    for i in range(4):
        m[i] = mean[i] + k[i, 0] * nu_x + k[i, 1] * nu_y
    # A = I - K H: the identity with K subtracted from its first two columns.
    am = np.eye(4)
    for i in range(4):
        am[i, 0] -= k[i, 0]
        am[i, 1] -= k[i, 1]
    ap = np.zeros((4, 4))
    for i in range(4):
        for j in range(4):
            for n in range(4):
                ap[i, j] += am[i, n] * cov[n, j]
    out = np.empty((4, 4))
    for i in range(4):
        for j in range(4):
            v = r2 * (k[i, 0] * k[j, 0] + k[i, 1] * k[j, 1])
            for n in range(4):
                v += ap[i, n] * am[j, n]
            out[i, j] = v
    speed = math.hypot(m[2], m[3])
    if speed > max_speed_m_s:
        m[2] *= max_speed_m_s / speed
        m[3] *= max_speed_m_s / speed
    return m, out


def warm_up() -> None:
    """Load (or on a cold cache, compile) the kernels before a cycle needs them."""
    mean, cov = np.zeros(4), np.eye(4)
    cv_predict(mean, cov, 0.1, 1.0)
    position_update(mean, cov, 0.0, 0.0, 0.01, 5.0)

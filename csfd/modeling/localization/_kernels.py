"""The line extraction's split and merge in one compiled pass (numba): the same steps as the
pure Python it replaced (recursive split at the point farthest from the chord, then
neighbouring pieces joined where one total-least-squares line fits both), without the
per-piece numpy overhead that took half of a tracking scan's time.

Compiled on first use and cached on disk (`cache=True`); `warm_up()` does the first use.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@njit(cache=True, nogil=True)
def _centroid_and_normal(x: FloatArray, y: FloatArray, a: int, b: int) -> tuple[float, ...]:
    """The centroid of points [a, b) and the normal angle of their total-least-squares line."""
    n = b - a
    cx = 0.0
    cy = 0.0
    for i in range(a, b):
        cx += x[i]
        cy += y[i]
    cx /= n
    cy /= n
    sxx = 0.0
    syy = 0.0
    sxy = 0.0
    for i in range(a, b):
        dx = x[i] - cx
        dy = y[i] - cy
        sxx += dx * dx
        syy += dy * dy
        sxy += dx * dy
    return cx, cy, 0.5 * math.atan2(2.0 * sxy, sxx - syy) + math.pi / 2.0


@njit(cache=True, nogil=True)
def _fit_deviation(x: FloatArray, y: FloatArray, a: int, b: int) -> float:
    """The largest distance of points [a, b) from their total-least-squares line."""
    cx, cy, alpha = _centroid_and_normal(x, y, a, b)
    nx = math.cos(alpha)
    ny = math.sin(alpha)
    worst = 0.0
    for i in range(a, b):
        d = abs((x[i] - cx) * nx + (y[i] - cy) * ny)
        if d > worst:
            worst = d
    return worst


@njit(cache=True, nogil=True)
def split_and_merge(x: FloatArray, y: FloatArray, lo: int, hi: int, tol: float) -> IntArray:
    """The pieces [start, end) of points [lo, hi) (rows of a K x 2 array, scan order)."""
    pieces = np.empty((hi - lo + 1, 2), dtype=np.int64)
    count = 0
    stack = np.empty((hi - lo + 1, 2), dtype=np.int64)
    top = 0
    stack[0, 0] = lo
    stack[0, 1] = hi
    top = 1
    while top > 0:
        top -= 1
        a = stack[top, 0]
        b = stack[top, 1]
        if b - a <= 2:
            pieces[count, 0] = a
            pieces[count, 1] = b
            count += 1
            continue
        x0 = x[a]
        y0 = y[a]
        dx = x[b - 1] - x0
        dy = y[b - 1] - y0
        norm = math.hypot(dx, dy)
        k = 0
        worst = -1.0
        for i in range(a, b):
            if norm < 1e-9:
                dev = math.hypot(x[i] - x0, y[i] - y0)
            else:
                dev = abs((x[i] - x0) * dy - (y[i] - y0) * dx) / norm
            if dev > worst:
                worst = dev
                k = i - a
        if worst <= tol or k == 0 or k == b - a - 1:
            pieces[count, 0] = a
            pieces[count, 1] = b
            count += 1
        else:
            # The far point starts the second piece; pushed in reverse to keep scan order.
            stack[top, 0] = a + k
            stack[top, 1] = b
            stack[top + 1, 0] = a
            stack[top + 1, 1] = a + k
            top += 2
    merged = np.empty((count, 2), dtype=np.int64)
    m = 0
    for j in range(count):
        a = pieces[j, 0]
        b = pieces[j, 1]
        if m > 0 and merged[m - 1, 1] == a and b - a > 2:
            la = merged[m - 1, 0]
            if a - la > 2 and _fit_deviation(x, y, la, b) <= tol:
                merged[m - 1, 1] = b
                continue
        merged[m, 0] = a
        merged[m, 1] = b
        m += 1
    return merged[:m]


@njit(cache=True, nogil=True)
def line_fit(x: FloatArray, y: FloatArray, a: int, b: int) -> FloatArray:
    """Total least squares through points [a, b): (normal angle, offset >= 0, the squared
    residuals' sum, the first and last points' and the centroid's coordinate along the line,
    the along-line spread (sum of squares about the centroid))."""
    n = b - a
    cx, cy, alpha = _centroid_and_normal(x, y, a, b)
    nx = math.cos(alpha)
    ny = math.sin(alpha)
    r = nx * cx + ny * cy
    if r < 0.0:
        alpha += math.pi
        r = -r
        nx = -nx
        ny = -ny
    alpha = math.atan2(math.sin(alpha), math.cos(alpha))
    resid_ss = 0.0
    along_sum = 0.0
    for i in range(a, b):
        e = x[i] * nx + y[i] * ny - r
        resid_ss += e * e
        along_sum += -x[i] * ny + y[i] * nx
    along_mean = along_sum / n
    spread = 0.0
    for i in range(a, b):
        t = -x[i] * ny + y[i] * nx - along_mean
        spread += t * t
    out = np.empty(7)
    out[0] = alpha
    out[1] = r
    out[2] = resid_ss
    out[3] = -x[a] * ny + y[a] * nx
    out[4] = -x[b - 1] * ny + y[b - 1] * nx
    out[5] = along_mean
    out[6] = spread
    return out


def warm_up() -> None:
    """Compile (or load the cached compiled code) before a cycle needs it."""
    t = np.linspace(0.0, 1.0, 12)
    split_and_merge(t, np.abs(t - 0.5), 0, len(t), 0.01)
    line_fit(t, np.abs(t - 0.5), 0, len(t))

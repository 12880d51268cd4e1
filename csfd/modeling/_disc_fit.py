"""The obstacle disc fit's Gauss-Newton refinement (csfd.modeling.obstacles) compiled (numba).

Every scan fits a disc to each player-sized cluster, 8 steps each; in numpy every step is a
dozen small-array calls and a least-squares solve (about 0.1 ms a disc). Here a step is one
pass over the points and the 2 x 2 normal equations solved in closed form, as numpy's
`lstsq` solves them: the minimum-norm solution when the Jacobian has rank one (every point
on one ray from the centre), singular values below `lstsq`'s default cut-off counted as zero.
`obstacles.refine_disc_reference` is the numpy version the tests hold this to.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

FloatArray = npt.NDArray[np.float64]

# As obstacles.refine_disc_reference: a point at the centre has no direction.
_MIN_NORM_M = 1e-9
_EPS = float(np.finfo(np.float64).eps)


@njit(cache=True, nogil=True)
def refine_disc(
    points: FloatArray, cx: float, cy: float, radius_m: float, iterations: int
) -> tuple[float, float]:  # pragma: no cover (compiled; tests/modeling/test_obstacles.py)
    n = points.shape[0]
    # lstsq's cut-off (rcond=None): singular values below eps * max(n, 2) * the largest.
    cut2 = (_EPS * max(n, 2)) ** 2
    for _ in range(iterations):
        # J^T J (a, b; b, c) and g = -J^T r, J's rows -(p - c) / |p - c|.
        a = b = c = gx = gy = 0.0
        for k in range(n):
            dx, dy = points[k, 0] - cx, points[k, 1] - cy
            norm = max(math.sqrt(dx * dx + dy * dy), _MIN_NORM_M)
            jx, jy = -dx / norm, -dy / norm
            res = norm - radius_m
            a += jx * jx
            b += jx * jy
            c += jy * jy
            gx -= jx * res
            gy -= jy * res
        tr = a + c
        det = a * c - b * b
        if tr <= 0.0:
            continue  # no direction at all: lstsq's step is zero
        # The eigenvalues of J^T J are J's singular values squared.
        half = 0.5 * tr
        root = math.sqrt(max(half * half - det, 0.0))
        big, small = half + root, half - root
        if small > cut2 * big:
            sx = (c * gx - b * gy) / det
            sy = (a * gy - b * gx) / det
        else:
            # Rank one: the step along the big eigenvector only, (v . g / big) v.
            if b != 0.0:
                vx, vy = b, big - a
            else:
                vx, vy = (1.0, 0.0) if a >= c else (0.0, 1.0)
            vn = math.sqrt(vx * vx + vy * vy)
            vx, vy = vx / vn, vy / vn
            along = (vx * gx + vy * gy) / big
            sx, sy = along * vx, along * vy
        cx += sx
        cy += sy
    return cx, cy


def warm_up() -> None:
    """Load (or on a cold cache, compile) the kernel before a cycle needs it."""
    refine_disc(np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]]), 0.1, 0.1, 1.0, 1)

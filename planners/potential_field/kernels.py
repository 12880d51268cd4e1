"""The potential-field planner's inner loops, compiled with numba.

The search (the same algorithm as the readable Python version in
tests/planners/reference_search.py, kept as the specification; tests check that both give
identical plans), the pasting of the precomputed per-object tables into the grid, and the
line-of-sight smoothing. Compiled once per machine (cache=True keeps
the machine code in __pycache__), so the first plan after a fresh install takes a few seconds.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

FOUND = 0
EXHAUSTED = 1  # the target's region does not contain the robot
ITERATION_LIMIT = 2
UNVISITED = -2
ROOT = -1
_EPS = 1e-12


@njit(cache=True, nogil=True)
def _push(hk: FloatArray, hv: IntArray, size: int, key: float, val: int) -> int:
    i = size
    hk[i] = key
    hv[i] = val
    while i > 0:
        up = (i - 1) >> 1
        if hk[up] < key or (hk[up] == key and hv[up] < val):
            break
        hk[i] = hk[up]
        hv[i] = hv[up]
        i = up
    hk[i] = key
    hv[i] = val
    return size + 1


@njit(cache=True, nogil=True)
def _pop(hk: FloatArray, hv: IntArray, size: int) -> tuple[int, int]:
    top = hv[0]
    size -= 1
    key = hk[size]
    val = hv[size]
    i = 0
    while True:
        child = 2 * i + 1
        if child >= size:
            break
        other = child + 1
        if other < size and (
            hk[other] < hk[child] or (hk[other] == hk[child] and hv[other] < hv[child])
        ):
            child = other
        if key < hk[child] or (key == hk[child] and val < hv[child]):
            break
        hk[i] = hk[child]
        hv[i] = hv[child]
        i = child
    if size > 0:
        hk[i] = key
        hv[i] = val
    return top, size


@njit(cache=True, nogil=True)
def _field_at(
    px: float,
    py: float,
    k: int,
    su: FloatArray,
    sgx: FloatArray,
    sgy: FloatArray,
    rx: float,
    ry: float,
    hx: float,
    hy: float,
    katt: float,
    kh: float,
    lam: float,
    hcut: float,
) -> tuple[float, float, float]:
    dx = px - rx
    dy = py - ry
    d = math.sqrt(dx * dx + dy * dy)
    u = su[k]
    gx = sgx[k]
    gy = sgy[k]
    if d > _EPS:
        ux = dx / d
        uy = dy / d
        u += katt * d
        gx += katt * ux
        gy += katt * uy
        if d < hcut:
            e = math.exp(-d / lam)
            cphi = ux * hx + uy * hy
            u += kh * (1.0 - cphi) * e
            w = (1.0 - cphi) * e / lam
            gx -= kh * ((hx - cphi * ux) / d * e + w * ux)
            gy -= kh * ((hy - cphi * uy) / d * e + w * uy)
    return u, gx, gy


@njit(cache=True, nogil=True)
def search(
    su: FloatArray,
    sgx: FloatArray,
    sgy: FloatArray,
    lethal: npt.NDArray[np.uint8],
    nx: int,
    ny: int,
    c: float,
    x0: float,
    y0: float,
    rx: float,
    ry: float,
    hx: float,
    hy: float,
    katt: float,
    kh: float,
    lam: float,
    hcut: float,
    same_limit: int,
    max_it: int,
    neighbours: int,
    tx: float,
    ty: float,
    target_cell: int,
    goal_cell: int,
    parent: IntArray,
    posx: FloatArray,
    posy: FloatArray,
    order: IntArray,
    mode: npt.NDArray[np.uint8],
) -> tuple[int, int, int, int, int]:
    """Steepest descent from the target to the robot with best-first escapes.

    Fills parent/posx/posy per cell and `order`/`mode` (visit order, 0 = descent, 1 =
    best-first). Returns (status, minima, steps, expansions, visited cells).
    """
    n = nx * ny
    hk = np.empty(n + 1, dtype=np.float64)
    hv = np.empty(n + 1, dtype=np.int64)
    size = 0
    di = np.array([0, 0, 1, -1, 1, 1, -1, -1])
    dj = np.array([1, -1, 0, 0, 1, -1, 1, -1])
    parent[target_cell] = ROOT
    posx[target_cell] = tx
    posy[target_cell] = ty
    count = 0
    order[count] = target_cell
    mode[count] = 0
    count += 1
    cur = target_cell
    px = tx
    py = ty
    gradient_mode = True
    pending = True
    same = 0
    minima = 0
    steps = 0
    expansions = 0
    it = 0
    found = cur == goal_cell
    while not found:
        it += 1
        if it > max_it:
            return ITERATION_LIMIT, minima, steps, expansions, count
        if gradient_mode:
            u, gx, gy = _field_at(px, py, cur, su, sgx, sgy, rx, ry, hx, hy, katt, kh, lam, hcut)
            if pending:
                size = _push(hk, hv, size, u, cur)
                pending = False
            norm = math.sqrt(gx * gx + gy * gy)
            if norm < _EPS:
                gradient_mode = False
                minima += 1
                continue
            qx = px - c * gx / norm
            qy = py - c * gy / norm
            fj = (qx - x0) / c
            fi = (qy - y0) / c
            if fj < 0.0 or fi < 0.0 or fj >= nx or fi >= ny:
                gradient_mode = False
                minima += 1
                continue
            k = int(fi) * nx + int(fj)
            steps += 1
            if k == cur:
                same += 1
                if same > same_limit:
                    gradient_mode = False
                    minima += 1
                else:
                    px = qx
                    py = qy
                continue
            if parent[k] != UNVISITED or lethal[k] != 0:
                gradient_mode = False
                minima += 1
                continue
            parent[k] = cur
            posx[k] = qx
            posy[k] = qy
            order[count] = k
            mode[count] = 0
            count += 1
            cur = k
            px = qx
            py = qy
            same = 0
            pending = True
            found = k == goal_cell
        else:
            if size == 0:
                return EXHAUSTED, minima, steps, expansions, count
            m, size = _pop(hk, hv, size)
            expansions += 1
            mi = m // nx
            mj = m - mi * nx
            resume = -1
            for t in range(neighbours):
                ni = mi + di[t]
                nj = mj + dj[t]
                if ni < 0 or nj < 0 or ni >= ny or nj >= nx:
                    continue
                nn = ni * nx + nj
                if parent[nn] != UNVISITED or lethal[nn] != 0:
                    continue
                parent[nn] = m
                cx = x0 + (nj + 0.5) * c
                cy = y0 + (ni + 0.5) * c
                posx[nn] = cx
                posy[nn] = cy
                u, gx, gy = _field_at(cx, cy, nn, su, sgx, sgy, rx, ry, hx, hy, katt, kh, lam, hcut)
                size = _push(hk, hv, size, u, nn)
                order[count] = nn
                mode[count] = 1
                count += 1
                if nn == goal_cell:
                    found = True
                    break
                if resume < 0:
                    norm = math.sqrt(gx * gx + gy * gy)
                    if norm > _EPS:
                        fj = (cx - c * gx / norm - x0) / c
                        fi = (cy - c * gy / norm - y0) / c
                        if 0.0 <= fj < nx and 0.0 <= fi < ny:
                            k = int(fi) * nx + int(fj)
                            if k != nn and parent[k] == UNVISITED and lethal[k] == 0:
                                resume = nn
            if not found and resume >= 0:
                gradient_mode = True
                cur = resume
                px = posx[resume]
                py = posy[resume]
                same = 0
                pending = False
    return FOUND, minima, steps, expansions, count


@njit(cache=True, nogil=True)
def _locate(
    x: float, y: float, x0: float, y0: float, c: float, sub: int
) -> tuple[int, int, int, int]:
    fx = (x - x0) / c
    fy = (y - y0) / c
    j = math.floor(fx)
    i = math.floor(fy)
    qx = min(int((fx - j) * sub), sub - 1)
    qy = min(int((fy - i) * sub), sub - 1)
    return int(i), int(j), qx, qy


@njit(cache=True, nogil=True)
def paste_objects(
    static: FloatArray,
    clearance: FloatArray,
    tables: FloatArray,
    clear_tables: FloatArray,
    half: int,
    half_c: int,
    x0: float,
    y0: float,
    c: float,
    sub: int,
    xy: FloatArray,
) -> None:
    """For each object row (x, y, shifted x, shifted y): add its potential table around the
    shifted centre and take the minimum of its clearance table around the true centre."""
    ny = static.shape[1]
    nx = static.shape[2]
    for o in range(xy.shape[0]):
        pi, pj, pqx, pqy = _locate(xy[o, 2], xy[o, 3], x0, y0, c, sub)
        i0 = pi - half
        j0 = pj - half
        tab = tables[pqy, pqx]
        for a in range(max(0, -i0), min(2 * half + 1, ny - i0)):
            gi = i0 + a
            for b in range(max(0, -j0), min(2 * half + 1, nx - j0)):
                gj = j0 + b
                static[0, gi, gj] += tab[0, a, b]
                static[1, gi, gj] += tab[1, a, b]
                static[2, gi, gj] += tab[2, a, b]
        ci, cj, cqx, cqy = _locate(xy[o, 0], xy[o, 1], x0, y0, c, sub)
        i0 = ci - half_c
        j0 = cj - half_c
        ctab = clear_tables[cqy, cqx]
        for a in range(max(0, -i0), min(2 * half_c + 1, ny - i0)):
            gi = i0 + a
            for b in range(max(0, -j0), min(2 * half_c + 1, nx - j0)):
                gj = j0 + b
                v = ctab[a, b]
                if v < clearance[gi, gj]:
                    clearance[gi, gj] = v


@njit(cache=True, nogil=True)
def _segment_clearance(ax: float, ay: float, bx: float, by: float, discs: FloatArray) -> float:
    dx = bx - ax
    dy = by - ay
    len2 = dx * dx + dy * dy
    best = np.inf
    for k in range(discs.shape[0]):
        rx = discs[k, 0] - ax
        ry = discs[k, 1] - ay
        t = 0.0
        if len2 > 0.0:
            t = (rx * dx + ry * dy) / len2
            t = min(max(t, 0.0), 1.0)
        ex = rx - t * dx
        ey = ry - t * dy
        s = math.sqrt(ex * ex + ey * ey) - discs[k, 2]
        if s < best:
            best = s
    return best


@njit(cache=True, nogil=True)
def smooth(raw: FloatArray, discs: FloatArray, margin: float, keep: IntArray) -> int:
    """Greedy line-of-sight shortcutting; fills `keep` with vertex indices, returns count.

    From each kept vertex i, jump to the farthest later vertex j whose segment keeps at least
    min(margin, the smallest raw vertex clearance from i to j) from every contact disc.
    """
    n = raw.shape[0]
    vclear = np.empty(n)
    for v in range(n):
        vclear[v] = _segment_clearance(raw[v, 0], raw[v, 1], raw[v, 0], raw[v, 1], discs)
    need = np.empty(n)
    count = 0
    keep[count] = 0
    count += 1
    i = 0
    while i < n - 1:
        running = vclear[i]
        for j in range(i + 1, n):
            if vclear[j] < running:
                running = vclear[j]
            need[j] = min(running, margin)
        nxt = i + 1
        for j in range(n - 1, i, -1):
            seg = _segment_clearance(raw[i, 0], raw[i, 1], raw[j, 0], raw[j, 1], discs)
            if seg >= need[j] - 1e-9:
                nxt = j
                break
        keep[count] = nxt
        count += 1
        i = nxt
    return count


def warm_up() -> None:
    """Load (or on a cold cache, compile) the search, the object pasting and the smoothing
    before the first plan: a one-cell grid whose target is the goal, one object, a two-point
    path, in the types the planner passes (planners.potential_field.search and .fields)."""
    one, cell = np.zeros(1), np.zeros(1, dtype=np.int64)
    search(
        one, one, one, np.zeros(1, dtype=np.uint8), 1, 1, 0.1, 0.0, 0.0, 0.05, 0.05, 1.0, 0.0,
        1.0, 0.0, 1.0, 0.0, 3, 10, 8, 0.05, 0.05, 0, 0, cell.copy(), one.copy(), one.copy(),
        cell.copy(), np.zeros(1, dtype=np.uint8),
    )  # fmt: skip
    paste_objects(
        np.zeros((3, 1, 1)), np.ones((1, 1)), np.zeros((1, 1, 3, 1, 1)), np.zeros((1, 1, 1, 1)),
        0, 0, 0.0, 0.0, 0.1, 1, np.array([[0.05, 0.05, 0.05, 0.05]]),
    )  # fmt: skip
    smooth(np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([[0.5, 1.0, 0.2]]), 0.1, cell.repeat(2))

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


@njit(cache=True, nogil=True)
def run_bounds(
    x: FloatArray, y: FloatArray, r: FloatArray, beam: FloatArray, break_gap: float,
    break_incidence: float, range_sigma: float, max_missing_beams: int,
) -> IntArray:  # fmt: skip
    """Where a new run of points starts (0 first, len last): `lines._runs` compiled (the
    tests hold this one to that)."""
    n = len(x)
    if n == 0:
        out0 = np.zeros(1, dtype=np.int64)
        return out0
    nominal = math.inf
    for i in range(n - 1):
        d = abs(beam[i + 1] - beam[i])
        if 0.0 < d < nominal:
            nominal = d
    if not nominal < math.inf:
        nominal = 0.0
    cuts = np.empty(n + 1, dtype=np.int64)
    cuts[0] = 0
    m = 1
    for i in range(n - 1):
        step = math.hypot(x[i + 1] - x[i], y[i + 1] - y[i])
        dphi = abs(beam[i + 1] - beam[i])
        adaptive = (
            min(r[i], r[i + 1]) * math.sin(dphi) / math.sin(max(break_incidence - dphi, 1e-3))
        )
        limit = max(break_gap, adaptive + 3.0 * range_sigma)
        if step > limit or dphi > (max_missing_beams + 0.5) * nominal:
            cuts[m] = i + 1
            m += 1
    cuts[m] = n
    return cuts[: m + 1]


@njit(cache=True, nogil=True)
def extract_pieces(
    x: FloatArray, y: FloatArray, r: FloatArray, beam: FloatArray, break_gap: float,
    break_incidence: float, range_sigma: float, max_missing_beams: int, split_tolerance: float,
    min_points: int, min_chord: float,
) -> FloatArray:  # fmt: skip
    """The wall candidates of one scan's points (robot frame, scan order): runs, split and
    merge, and each piece with at least `min_points` points and a chord of `min_chord`
    fitted. One row per piece: start, end, then `line_fit`'s seven values. The steps of
    `lines.extract_lines_reference` in one compiled pass (the tests hold the two equal)."""
    bounds = run_bounds(x, y, r, beam, break_gap, break_incidence, range_sigma, max_missing_beams)
    out = np.empty((len(x) // max(min_points, 1) + 1, 9))
    k = 0
    for j in range(len(bounds) - 1):
        lo = bounds[j]
        hi = bounds[j + 1]
        if hi - lo < min_points:
            continue
        pieces = split_and_merge(x, y, lo, hi, split_tolerance)
        for q in range(len(pieces)):
            a = pieces[q, 0]
            b = pieces[q, 1]
            if b - a < min_points:
                continue
            if math.hypot(x[b - 1] - x[a], y[b - 1] - y[a]) < min_chord:
                continue
            fit = line_fit(x, y, a, b)
            out[k, 0] = a
            out[k, 1] = b
            out[k, 2:] = fit
            k += 1
    return out[:k]


@njit(cache=True, nogil=True)
def propagate_covariance(
    cov: FloatArray, theta_row: tuple[float, float], scale_col: tuple[float, float],
    heading: tuple[float, float], noise: tuple[float, float, float],
) -> FloatArray:  # fmt: skip
    """F P F' + G Q G' of the pose filter's prediction (4 x 4, flat, row-major), with
    F = I but for F[0:2, 2] = `theta_row` and F[0:2, 3] = `scale_col`, G the rotation by
    the heading (cos, sin) = `heading` in x, y and 1 in theta, Q = diag(qd, qd, qt), and
    `walk` added to the scale's variance; noise = (qd, qt, walk). The matrix products of
    `filter.predict_covariance_reference` without building the matrices (the tests hold
    the two equal)."""
    f = np.eye(4)
    f[0, 2] = theta_row[0]
    f[1, 2] = theta_row[1]
    f[0, 3] = scale_col[0]
    f[1, 3] = scale_col[1]
    p = cov.reshape(4, 4)
    fp = np.zeros((4, 4))
    for i in range(4):
        for j in range(4):
            acc = 0.0
            for m in range(4):
                acc += f[i, m] * p[m, j]
            fp[i, j] = acc
    out = np.zeros((4, 4))
    for i in range(4):
        for j in range(4):
            acc = 0.0
            for m in range(4):
                acc += fp[i, m] * f[j, m]
            out[i, j] = acc
    c, s = heading
    qd, qt, walk = noise
    # G Q G' = diag(qd, qd) rotated (still qd * I) in x, y and qt in theta.
    out[0, 0] += qd * (c * c + s * s)
    out[1, 1] += qd * (s * s + c * c)
    out[2, 2] += qt
    out[3, 3] += walk
    return out.ravel()


@njit(cache=True, nogil=True)
def association_table(
    seg: FloatArray, pose: FloatArray, cov: FloatArray, start: FloatArray,
    direction: FloatArray, length: FloatArray, normal: FloatArray, offset: FloatArray,
    limits: FloatArray,
) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """Every segment against every model line: (S, M, 4) of the Mahalanobis distance, the
    choice score (infinite where gated out or off the model segment), and the innovation
    (alpha, r); and the distance's Jacobian rows in x, y per model line (M, 2).

    `seg` rows: alpha, r, start x, y, end x, y, var_alpha, cov_alpha_r, var_r (robot frame);
    `pose` x, y, theta; `cov` its 3 x 3; the model's arrays as in `FieldModel`; `limits`:
    model sigma alpha and r, overlap margin, length excess, gate, outside scale. The steps
    of `matching.associate_counting_reference` per pair (the tests hold the two equal)."""
    sig_a, sig_r, overlap, excess, gate, outside_scale = (
        limits[0],
        limits[1],
        limits[2],
        limits[3],
        limits[4],
        limits[5],
    )
    x, y, th = pose[0], pose[1], pose[2]
    c, s = math.cos(th), math.sin(th)
    n_seg, n_mod = seg.shape[0], start.shape[0]
    sigma_xy = math.sqrt(max(cov[0, 0] + cov[1, 1], 0.0))
    sigma_th = math.sqrt(max(cov[2, 2], 0.0))
    hr = np.empty((n_mod, 2))
    r_pred = np.empty(n_mod)
    a_pred = np.empty(n_mod)
    hph_rr = np.empty(n_mod)
    hph_ar = np.empty(n_mod)
    for j in range(n_mod):
        signed = offset[j] - (normal[j, 0] * x + normal[j, 1] * y)
        side = 1.0 if signed >= 0.0 else -1.0
        r_pred[j] = abs(signed)
        a_pred[j] = math.atan2(side * normal[j, 1], side * normal[j, 0]) - th
        h0, h1 = -side * normal[j, 0], -side * normal[j, 1]
        hr[j, 0], hr[j, 1] = h0, h1
        hph_rr[j] = h0 * (cov[0, 0] * h0 + cov[0, 1] * h1) + h1 * (cov[1, 0] * h0 + cov[1, 1] * h1)
        hph_ar[j] = -(h0 * cov[2, 0] + h1 * cov[2, 1])
    out = np.empty((n_seg, n_mod, 4))
    for i in range(n_seg):
        va = seg[i, 6] + sig_a * sig_a
        car = seg[i, 7]
        vr = seg[i, 8] + sig_r * sig_r
        sx, sy, ex, ey = seg[i, 2], seg[i, 3], seg[i, 4], seg[i, 5]
        seg_len = math.hypot(ex - sx, ey - sy)
        reach = max(math.hypot(sx, sy), math.hypot(ex, ey))
        margin = overlap + 3.0 * (sigma_xy + sigma_th * reach)
        fsx, fsy = x + c * sx - s * sy, y + s * sx + c * sy
        fex, fey = x + c * ex - s * ey, y + s * ex + c * ey
        for j in range(n_mod):
            d = seg[i, 0] - a_pred[j]
            nu_a = math.atan2(math.sin(d), math.cos(d))
            nu_r = seg[i, 1] - r_pred[j]
            s_aa = cov[2, 2] + va
            s_ar = hph_ar[j] + car
            s_rr = hph_rr[j] + vr
            det = s_aa * s_rr - s_ar * s_ar
            d2 = (s_rr * nu_a * nu_a - 2.0 * s_ar * nu_a * nu_r + s_aa * nu_r * nu_r) / det
            t0 = (fsx - start[j, 0]) * direction[j, 0] + (fsy - start[j, 1]) * direction[j, 1]
            t1 = (fex - start[j, 0]) * direction[j, 0] + (fey - start[j, 1]) * direction[j, 1]
            lo, hi = min(t0, t1), max(t0, t1)
            on_model = seg_len <= length[j] + excess and lo >= -margin and hi <= length[j] + margin
            choice = math.inf
            if d2 <= gate and on_model:
                outside = max(0.0, -lo) + max(0.0, hi - length[j])
                choice = d2 + (outside / outside_scale) ** 2
            out[i, j, 0] = d2
            out[i, j, 1] = choice
            out[i, j, 2] = nu_a
            out[i, j, 3] = nu_r
    return out, hr


@njit(cache=True, nogil=True)
def ekf_update(
    mean: FloatArray, cov: FloatArray, lines: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The pose filter's EKF update (state x, y, theta, scale; `cov` 4 x 4 flat) with k
    stacked line measurements, `lines` (k, 11): the Jacobian rows of alpha and r in
    (x, y, theta), the innovation (alpha, r), the noise (var alpha, cov alpha r, var r).
    The Joseph form, symmetrised; `filter.update_reference`'s matrices in one compiled
    pass (the tests hold the two equal)."""
    k = lines.shape[0]
    h = np.zeros((2 * k, 4))
    nu = np.zeros(2 * k)
    r = np.zeros((2 * k, 2 * k))
    for n in range(k):
        for c in range(3):
            h[2 * n, c] = lines[n, c]
            h[2 * n + 1, c] = lines[n, 3 + c]
        nu[2 * n] = lines[n, 6]
        nu[2 * n + 1] = lines[n, 7]
        r[2 * n, 2 * n] = lines[n, 8]
        r[2 * n, 2 * n + 1] = lines[n, 9]
        r[2 * n + 1, 2 * n] = lines[n, 9]
        r[2 * n + 1, 2 * n + 1] = lines[n, 10]
    pm = cov.reshape(4, 4).copy()
    hp = h @ pm
    s = hp @ h.T + r
    gain = np.linalg.solve(s, hp).T
    x = mean + gain @ nu
    ikh = np.eye(4) - gain @ h
    pn = ikh @ pm @ ikh.T + gain @ r @ gain.T
    return x, (0.5 * (pn + pn.T)).ravel()


def warm_up() -> None:
    """Compile (or load the cached compiled code) before a cycle needs it."""
    t = np.linspace(0.0, 1.0, 12)
    split_and_merge(t, np.abs(t - 0.5), 0, len(t), 0.01)
    line_fit(t, np.abs(t - 0.5), 0, len(t))
    extract_pieces(t, np.abs(t - 0.5), t + 1.0, t, 0.15, 0.17, 0.005, 2, 0.01, 3, 0.1)
    propagate_covariance(np.eye(4).ravel(), (0.1, 0.2), (0.3, 0.4), (1.0, 0.0), (1e-4, 1e-4, 0.0))
    ekf_update(np.zeros(4), np.eye(4).ravel(), np.array([[0, 0, -1, 1, 0, 0, 0.1, 0.1, 1, 0, 1.0]]))
    # The model's start points are a column slice of its segment table (field_model.py): a
    # non-contiguous array, another specialisation than a contiguous one (compiled in the
    # loop's first matched scan, 7.5-8.8 s on a cold cache, when this passed `one`).
    two = np.ones((2, 2))  # two model lines: a slice of one row would count as contiguous
    association_table(
        np.ones((1, 9)), np.zeros(3), np.eye(3), np.ones((2, 4))[:, 0:2], two, np.ones(2), two,
        np.ones(2), np.ones(6),
    )  # fmt: skip

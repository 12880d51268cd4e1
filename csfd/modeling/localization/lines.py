"""Straight segments from one laser scan, in the robot frame (split and merge).

The scan's returns are put into the robot frame with the laser's mount pose, broken into
runs where consecutive returns jump apart (an adaptive gap that grows with range and
incidence), each run is split recursively where a point strays from the end-to-end chord,
neighbouring pieces that are one line are merged again, and every piece is fitted by total
least squares. Only pieces with enough points, length and a small residual are kept: the
walls. Robots (0.5 m discs) and the ball are short arcs that split into chords far below the
minimum length, so they give no segment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from csfd.model.geometry import Point, Pose2D

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class LineExtractionParams:
    """Starting values from docs/reference/soccer.md 1.2 step 2 unless marked "ours"."""

    # Returns beyond the LMS200's mm mode (8 m) or inside its housing are dropped.
    max_range_m: float = 8.0
    min_range_m: float = 0.05
    # A run breaks where consecutive returns are farther apart than this, or than the gap a
    # wall seen at `break_incidence_rad` to the beam would leave (ours: Borges and Aldon's
    # adaptive breakpoint, so that a far wall seen at a slant is not cut into pieces).
    break_gap_m: float = 0.15
    break_incidence_rad: float = math.radians(10.0)
    # More beams than this without a return between two points break the run (ours).
    max_missing_beams: int = 2
    # A piece splits where a point is farther than this from its chord: max(3 cm, 3 sigma).
    split_tolerance_m: float = 0.03
    # The LMS200's statistical range noise (datasheet, mm mode): the fit's noise floor.
    range_sigma_m: float = 0.005
    min_points: int = 8
    min_length_m: float = 0.5


@dataclass(frozen=True, slots=True)
class LineSegment:
    """A fitted wall piece in the robot frame: the line n . p = r with n = (cos a, sin a),
    r >= 0 (the normal points from the robot to the line), its end points and the fit's
    covariance of (alpha, r)."""

    alpha_rad: float
    r_m: float
    start: Point
    end: Point
    n_points: int
    residual_m: float
    var_alpha: float
    cov_alpha_r: float
    var_r: float

    @property
    def length_m(self) -> float:
        return self.start.distance_to(self.end)


@dataclass(frozen=True, slots=True, eq=False)
class Sweep:
    """The robot's motion while the scan was taken: each beam's time relative to the
    reference instant and the robot's velocity (robot frame: m/s, m/s, rad/s)."""

    beam_dt_s: FloatArray
    velocity: tuple[float, float, float]


def scan_points_in_robot_frame(
    range_m: FloatArray,
    angle_rad: FloatArray,
    mount: Pose2D,
    params: LineExtractionParams,
    sweep: Sweep | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The valid returns (N x 2, robot frame, scan order) with their ranges and beam angles;
    with a `sweep`, each in the robot frame of the reference instant."""
    r = np.asarray(range_m, dtype=np.float64)
    a = np.asarray(angle_rad, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(r) & (r >= params.min_range_m) & (r <= params.max_range_m)
    r, a = r[ok], a[ok]
    heading = a + mount.theta_rad
    c, s = math.cos(mount.theta_rad), math.sin(mount.theta_rad)
    lx, ly = r * np.cos(a), r * np.sin(a)
    pts = np.stack([mount.x_m + c * lx - s * ly, mount.y_m + s * lx + c * ly], axis=1)
    if sweep is not None:
        # The robot at a beam's time, seen from the reference instant: moved by v dt, turned
        # by w dt (constant velocity over the 20 ms of a scan).
        vx, vy, w = sweep.velocity
        dt = sweep.beam_dt_s[ok]
        th = w * dt
        ct, st = np.cos(th), np.sin(th)
        x, y = pts[:, 0], pts[:, 1]
        pts = np.stack([vx * dt + ct * x - st * y, vy * dt + st * x + ct * y], axis=1)
    return pts, r, heading


def _runs(pts: FloatArray, r: FloatArray, beam: FloatArray, p: LineExtractionParams) -> list[int]:
    """Indices where a new run starts (always 0 first, len(pts) last)."""
    if len(pts) == 0:
        return [0]
    step = np.hypot(*(pts[1:] - pts[:-1]).T)
    dphi = np.abs(beam[1:] - beam[:-1])
    lam = p.break_incidence_rad
    with np.errstate(divide="ignore", invalid="ignore"):
        adaptive = np.minimum(r[:-1], r[1:]) * np.sin(dphi) / np.sin(np.maximum(lam - dphi, 1e-3))
    limit = np.maximum(p.break_gap_m, adaptive + 3.0 * p.range_sigma_m)
    # Missing returns between two points (NaN, beyond range) always break the run: the
    # adaptive gap is only defined for neighbouring beams.
    nominal = float(np.min(dphi[dphi > 0.0])) if np.any(dphi > 0.0) else 0.0
    missing = dphi > (p.max_missing_beams + 0.5) * nominal
    cuts = (np.nonzero((step > limit) | missing)[0] + 1).tolist()
    return [0, *cuts, len(pts)]


def _split(pts: FloatArray, lo: int, hi: int, tol: float, out: list[tuple[int, int]]) -> None:
    """Pieces [lo, hi) whose points all lie within `tol` of their end-to-end chord."""
    stack = [(lo, hi)]
    while stack:
        a, b = stack.pop()
        if b - a <= 2:
            out.append((a, b))
            continue
        p0, p1 = pts[a], pts[b - 1]
        d = p1 - p0
        norm = math.hypot(d[0], d[1])
        seg = pts[a:b] - p0
        if norm < 1e-9:
            dev = np.hypot(seg[:, 0], seg[:, 1])
        else:
            dev = np.abs(seg[:, 0] * d[1] - seg[:, 1] * d[0]) / norm
        k = int(np.argmax(dev))
        if dev[k] <= tol or k == 0 or k == b - a - 1:
            out.append((a, b))
        else:
            # The far point starts the second piece; pushed in reverse to keep scan order.
            stack.append((a + k, b))
            stack.append((a, a + k))


def _fit(pts: FloatArray) -> tuple[float, float, float]:
    """Total least squares: the normal angle, the offset (>= 0) and the residuals' max."""
    c = pts.mean(axis=0)
    q = pts - c
    sxx, syy, sxy = float(q[:, 0] @ q[:, 0]), float(q[:, 1] @ q[:, 1]), float(q[:, 0] @ q[:, 1])
    alpha = 0.5 * math.atan2(2.0 * sxy, sxx - syy) + math.pi / 2.0
    n = (math.cos(alpha), math.sin(alpha))
    r = n[0] * c[0] + n[1] * c[1]
    if r < 0.0:
        alpha, r, n = alpha + math.pi, -r, (-n[0], -n[1])
    dev = float(np.max(np.abs(q[:, 0] * n[0] + q[:, 1] * n[1])))
    return math.atan2(math.sin(alpha), math.cos(alpha)), r, dev


def _segment(pts: FloatArray, params: LineExtractionParams) -> LineSegment:
    alpha, r, _ = _fit(pts)
    n = np.array([math.cos(alpha), math.sin(alpha)])
    d = np.array([-n[1], n[0]])
    resid = pts @ n - r
    along = pts @ d
    count = len(pts)
    var = max(float(resid @ resid) / max(count - 2, 1), params.range_sigma_m**2)
    spread = float(np.sum((along - along.mean()) ** 2))
    var_alpha = var / max(spread, 1e-12)
    # r = n . centroid; turning n moves r by the centroid's along-line coordinate.
    t_c = float(along.mean())
    foot = r * n
    return LineSegment(
        alpha_rad=alpha,
        r_m=r,
        start=Point(*(foot + along[0] * d)),
        end=Point(*(foot + along[-1] * d)),
        n_points=count,
        residual_m=float(np.sqrt(np.mean(resid**2))),
        var_alpha=var_alpha,
        cov_alpha_r=t_c * var_alpha,
        var_r=var / count + t_c * t_c * var_alpha,
    )


def extract_lines(
    range_m: FloatArray,
    angle_rad: FloatArray,
    mount: Pose2D,
    params: LineExtractionParams | None = None,
    sweep: Sweep | None = None,
) -> tuple[LineSegment, ...]:
    """The wall segments in one scan (ranges per beam, NaN for no return; beam angles in the
    laser frame), in the robot frame given the laser's `mount` pose on the robot (with a
    `sweep`: the robot frame at its reference instant)."""
    p = params or LineExtractionParams()
    pts, r, beam = scan_points_in_robot_frame(range_m, angle_rad, mount, p, sweep)
    bounds = _runs(pts, r, beam, p)
    segments: list[LineSegment] = []
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        if hi - lo < p.min_points:
            continue
        pieces: list[tuple[int, int]] = []
        _split(pts, lo, hi, p.split_tolerance_m, pieces)
        for a, b in _merge(pts, pieces, p.split_tolerance_m):
            chord = pts[b - 1] - pts[a]
            if b - a < p.min_points or math.hypot(chord[0], chord[1]) < p.min_length_m - 0.05:
                continue  # too short to be a wall, whatever the fit (robots, the ball)
            seg = _segment(pts[a:b], p)
            if seg.length_m >= p.min_length_m and seg.residual_m <= p.split_tolerance_m:
                segments.append(seg)
    return tuple(segments)


def _merge(pts: FloatArray, pieces: list[tuple[int, int]], tol: float) -> list[tuple[int, int]]:
    """Neighbouring pieces joined again where one line fits both (the split's other half)."""
    merged: list[tuple[int, int]] = []
    for a, b in pieces:
        if merged and merged[-1][1] == a and b - a > 2:
            la, _ = merged[-1]
            if merged[-1][1] - la > 2 and _fit(pts[la:b])[2] <= tol:
                merged[-1] = (la, b)
                continue
        merged.append((a, b))
    return merged

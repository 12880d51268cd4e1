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
from csfd.modeling.localization._kernels import extract_pieces, line_fit, split_and_merge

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


def _segment(
    x: FloatArray, y: FloatArray, a: int, b: int, params: LineExtractionParams
) -> LineSegment:
    """The segment fitted through points [a, b), with the fit's covariance of (alpha, r)."""
    return _segment_of_fit(line_fit(x, y, a, b), b - a, params)


def _segment_of_fit(fit: FloatArray, count: int, params: LineExtractionParams) -> LineSegment:
    """The segment of `line_fit`'s values for `count` points."""
    alpha, r, resid_ss, along_first, along_last, t_c, spread = fit
    var = max(float(resid_ss) / max(count - 2, 1), params.range_sigma_m**2)
    var_alpha = var / max(float(spread), 1e-12)
    # r = n . centroid; turning n moves r by the centroid's along-line coordinate.
    n = (math.cos(alpha), math.sin(alpha))
    d = (-n[1], n[0])
    return LineSegment(
        alpha_rad=float(alpha),
        r_m=float(r),
        start=Point(r * n[0] + along_first * d[0], r * n[1] + along_first * d[1]),
        end=Point(r * n[0] + along_last * d[0], r * n[1] + along_last * d[1]),
        n_points=count,
        residual_m=math.sqrt(float(resid_ss) / count),
        var_alpha=var_alpha,
        cov_alpha_r=float(t_c) * var_alpha,
        var_r=var / count + float(t_c) ** 2 * var_alpha,
    )


def extract_lines(
    range_m: FloatArray,
    angle_rad: FloatArray,
    mount: Pose2D,
    params: LineExtractionParams | None = None,
    sweep: Sweep | None = None,
    points: tuple[FloatArray, FloatArray, FloatArray] | None = None,
) -> tuple[LineSegment, ...]:
    """The wall segments in one scan (ranges per beam, NaN for no return; beam angles in the
    laser frame), in the robot frame given the laser's `mount` pose on the robot (with a
    `sweep`: the robot frame at its reference instant). `points` is what
    `scan_points_in_robot_frame` gave for the same arguments, when the caller has it.

    The runs, the split and merge and the fits in one compiled pass (`_kernels`); the steps
    are `extract_lines_reference`'s, which the tests hold this one to."""
    p = params or LineExtractionParams()
    pts, r, beam = points or scan_points_in_robot_frame(range_m, angle_rad, mount, p, sweep)
    x, y = np.ascontiguousarray(pts[:, 0]), np.ascontiguousarray(pts[:, 1])
    pieces = extract_pieces(
        x, y, np.ascontiguousarray(r), np.ascontiguousarray(beam), p.break_gap_m,
        p.break_incidence_rad, p.range_sigma_m, p.max_missing_beams, p.split_tolerance_m,
        p.min_points, p.min_length_m - 0.05,
    )  # fmt: skip
    segments: list[LineSegment] = []
    for row in pieces:
        seg = _segment_of_fit(row[2:], int(row[1] - row[0]), p)
        if seg.length_m >= p.min_length_m and seg.residual_m <= p.split_tolerance_m:
            segments.append(seg)
    return tuple(segments)


def extract_lines_reference(
    range_m: FloatArray,
    angle_rad: FloatArray,
    mount: Pose2D,
    params: LineExtractionParams | None = None,
    sweep: Sweep | None = None,
    points: tuple[FloatArray, FloatArray, FloatArray] | None = None,
) -> tuple[LineSegment, ...]:
    """`extract_lines` step by step: the runs in numpy, each run split and merged and each
    piece fitted by its own call (the readable version)."""
    p = params or LineExtractionParams()
    pts, r, beam = points or scan_points_in_robot_frame(range_m, angle_rad, mount, p, sweep)
    bounds = _runs(pts, r, beam, p)
    x, y = np.ascontiguousarray(pts[:, 0]), np.ascontiguousarray(pts[:, 1])
    segments: list[LineSegment] = []
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        if hi - lo < p.min_points:
            continue
        # Split where a point lies farther than the tolerance from the chord, and join
        # neighbouring pieces again where one line fits both (compiled: _kernels).
        for a, b in split_and_merge(x, y, lo, hi, p.split_tolerance_m):
            chord = pts[b - 1] - pts[a]
            if b - a < p.min_points or math.hypot(chord[0], chord[1]) < p.min_length_m - 0.05:
                continue  # too short to be a wall, whatever the fit (robots, the ball)
            seg = _segment(x, y, a, b, p)
            if seg.length_m >= p.min_length_m and seg.residual_m <= p.split_tolerance_m:
                segments.append(seg)
    return tuple(segments)

"""Scan segments against the field model: local association near a predicted pose, and the
global pairing search (CS Freiburg's LineMatch idea) when the pose is unknown.

Local: each segment is compared with every model line as the robot would see it from the
predicted pose (normal angle and distance in the robot frame), gated by the Mahalanobis
distance of the innovation and by the segment lying on the model segment; each model line
keeps its best segment (two pieces of one wall share the wall's model error).

Global: every pair of non-parallel segments with every pair of model lines at the same
relative angle fixes a pose (the rotation from the directions, the translation from the two
line equations); poses outside the field or with segments off their model segments are
dropped, the rest are scored by the share of the scan's points near the model, clustered,
and returned best first. The field's mirror symmetry means every pose comes with its mirror
scoring the same; choosing between them is the filter's business.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from csfd.model.geometry import Pose2D, wrap_angle
from csfd.modeling.localization._kernels import association_table
from csfd.modeling.localization.field_model import FieldModel
from csfd.modeling.localization.lines import LineSegment

FloatArray = npt.NDArray[np.float64]

# chi-square quantiles at 99 %: 2 degrees of freedom (one line), 3 (a pose).
CHI2_2DOF_99 = 9.21
CHI2_3DOF_99 = 11.34


@dataclass(frozen=True, slots=True)
class MatchParams:
    # Model error dominates the fit's own error (docs/reference/soccer.md 1.4: a 3 cm field error
    # gave 4 cm pose error while the residuals claimed 2 mm): added to every line's
    # covariance. Values from soccer.md 1.2 step 6 (there as a floor of the pose).
    model_sigma_r_m: float = 0.02
    model_sigma_alpha_rad: float = math.radians(0.5)
    gate_chi2: float = CHI2_2DOF_99
    # A segment must lie on its model segment up to this much past either end (ours).
    overlap_margin_m: float = 0.3
    # ... and may not be longer than it by more than this (soccer.md 1.2 step 4).
    length_excess_m: float = 0.15
    # Global search (soccer.md 1.2 step 4): segment pairs at least this far from parallel,
    # model pairs with the same relative angle within the tolerance, candidate poses scored
    # by the share of points within `score_distance_m` of the model, clustered within
    # 15 cm / 5 deg, every cluster scoring at least `keep_share` of the best returned.
    min_pair_angle_rad: float = math.radians(30.0)
    pair_angle_tolerance_rad: float = math.radians(5.0)
    score_distance_m: float = 0.05
    score_points: int = 90
    cluster_xy_m: float = 0.15
    cluster_theta_rad: float = math.radians(5.0)
    keep_share: float = 0.8
    # A pose this close to a wall is inside it (ours: a little under the robot radius).
    min_wall_clearance_m: float = 0.15
    # Two segments this close to antiparallel whose distances add up to the field's width
    # within this are the two side walls (side_wall_candidates; ours).
    side_walls_angle_rad: float = math.radians(3.0)
    side_walls_width_m: float = 0.15


@dataclass(frozen=True, slots=True)
class LineMatch:
    """One segment matched to one model line, as an EKF measurement of the pose."""

    segment: LineSegment
    model_index: int
    # Innovation (alpha, r), its Jacobian rows with respect to (x, y, theta), and R.
    innovation: tuple[float, float]
    jacobian: tuple[tuple[float, float, float], tuple[float, float, float]]
    noise: tuple[float, float, float]  # var_alpha, cov_alpha_r, var_r
    mahalanobis2: float


@dataclass(frozen=True, slots=True)
class PoseCandidate:
    pose: Pose2D
    # Share of the scan's points within `score_distance_m` of the model at this pose.
    score: float


def mirror(pose: Pose2D) -> Pose2D:
    """The pose rotated half a turn about the centre spot: it sees the same walls."""
    return Pose2D(-pose.x_m, -pose.y_m, wrap_angle(pose.theta_rad + math.pi))


def _measurement_noise(seg: LineSegment, p: MatchParams) -> tuple[float, float, float]:
    return (
        seg.var_alpha + p.model_sigma_alpha_rad**2,
        seg.cov_alpha_r,
        seg.var_r + p.model_sigma_r_m**2,
    )


def _on_model(
    seg_field: FloatArray,
    length_m: float,
    model: FieldModel,
    j: int,
    p: MatchParams,
    slack_m: float = 0.0,
) -> bool:
    """The segment's end points (2 x 2, field frame) lie along model segment j, to within
    the overlap margin plus `slack_m` (the pose's own uncertainty)."""
    if length_m > model.length_m[j] + p.length_excess_m:
        return False
    t = (seg_field - model.start[j]) @ model.direction[j]
    margin = p.overlap_margin_m + slack_m
    return bool(t.min() >= -margin and t.max() <= model.length_m[j] + margin)


# A segment's ends lying this far past its model segment's ends weigh like one sigma of
# innovation when choosing between model lines (ours).
OUTSIDE_SCALE_M = 0.1


def _outside_m(seg_field: FloatArray, model: FieldModel, j: int) -> float:
    """How far the segment's ends lie past model segment j's ends, along it."""
    t = (seg_field - model.start[j]) @ model.direction[j]
    return float(max(0.0, -t.min()) + max(0.0, t.max() - model.length_m[j]))


def _to_field(pose: Pose2D, pts: FloatArray) -> FloatArray:
    c, s = math.cos(pose.theta_rad), math.sin(pose.theta_rad)
    return np.stack(
        [pose.x_m + c * pts[:, 0] - s * pts[:, 1], pose.y_m + s * pts[:, 0] + c * pts[:, 1]],
        axis=1,
    )


def associate(
    segments: tuple[LineSegment, ...],
    pose: Pose2D,
    covariance: FloatArray,
    model: FieldModel,
    params: MatchParams | None = None,
) -> tuple[LineMatch, ...]:
    """The gated matches of the segments to model lines, seen from the predicted `pose` with
    its 3 x 3 `covariance`; at most one segment per model line (the closest)."""
    return associate_counting(segments, pose, covariance, model, params)[0]


def _predicted_lines(
    pose: Pose2D, covariance: FloatArray, model: FieldModel
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, float, float]:
    """Every model line as the robot would see it from `pose`: distance and normal angle
    (robot frame), the distance's Jacobian rows in x and y (alpha's row is (0, 0, -1)),
    the prediction's variance of the distance and its covariance with the angle, and the
    pose's 1-sigma in position and heading."""
    position = np.array([pose.x_m, pose.y_m])
    signed = model.offset_m - model.normal @ position  # (M,) robot-to-line along the normal
    side = np.where(signed >= 0.0, 1.0, -1.0)
    alpha_pred = np.arctan2(side * model.normal[:, 1], side * model.normal[:, 0]) - pose.theta_rad
    hr = -side[:, None] * model.normal  # (M, 2)
    pxy, pt = covariance[:2, :2], covariance[2, :2]
    hph_rr = np.einsum("mi,ij,mj->m", hr, pxy, hr)
    hph_ar = -(hr @ pt)
    sigma_xy = math.sqrt(max(covariance[0, 0] + covariance[1, 1], 0.0))
    sigma_theta = math.sqrt(max(covariance[2, 2], 0.0))
    return np.abs(signed), alpha_pred, hr, hph_rr, hph_ar, sigma_xy, sigma_theta


def associate_counting(
    segments: tuple[LineSegment, ...],
    pose: Pose2D,
    covariance: FloatArray,
    model: FieldModel,
    params: MatchParams | None = None,
) -> tuple[tuple[LineMatch, ...], int]:
    """`associate`, and how many segments fit some model line (the matched ones and the
    other pieces of a matched wall, which a robot in front of it cuts into several).

    All segments against all model lines in one compiled pass (`_kernels.association_table`):
    the same steps as `associate_counting_reference`, which the tests hold this one to; its
    loop over segments took a third of a tracking scan's time."""
    p = params or MatchParams()
    if not segments:
        return (), 0
    seg = np.array(
        [
            (g.alpha_rad, g.r_m, g.start.x_m, g.start.y_m, g.end.x_m, g.end.y_m,
             g.var_alpha, g.cov_alpha_r, g.var_r)
            for g in segments
        ]
    )  # fmt: skip
    limits = np.array(
        [p.model_sigma_alpha_rad, p.model_sigma_r_m, p.overlap_margin_m, p.length_excess_m,
         p.gate_chi2, OUTSIDE_SCALE_M]
    )  # fmt: skip
    table, hr = association_table(
        seg, np.array([pose.x_m, pose.y_m, pose.theta_rad]),
        np.ascontiguousarray(covariance, dtype=np.float64), model.start, model.direction,
        model.length_m, model.normal, model.offset_m, limits,
    )  # fmt: skip
    choice = table[:, :, 1]
    gated = np.isfinite(choice)
    va = seg[:, 6] + p.model_sigma_alpha_rad**2
    car = seg[:, 7]
    vr = seg[:, 8] + p.model_sigma_r_m**2
    best: dict[int, LineMatch] = {}
    fitting = 0
    for i in np.flatnonzero(gated.any(axis=1)):
        fitting += 1
        j = int(np.argmin(choice[i]))
        rows = ((0.0, 0.0, -1.0), (float(hr[j, 0]), float(hr[j, 1]), 0.0))
        noise = (float(va[i]), float(car[i]), float(vr[i]))
        innovation = (float(table[i, j, 2]), float(table[i, j, 3]))
        chosen = LineMatch(segments[i], j, innovation, rows, noise, float(table[i, j, 0]))
        held = best.get(j)
        if held is None or chosen.mahalanobis2 < held.mahalanobis2:
            best[j] = chosen
    return tuple(best[j] for j in sorted(best)), fitting


def associate_counting_reference(
    segments: tuple[LineSegment, ...],
    pose: Pose2D,
    covariance: FloatArray,
    model: FieldModel,
    params: MatchParams | None = None,
) -> tuple[tuple[LineMatch, ...], int]:
    """`associate_counting` one segment at a time: the readable version (the tests hold the
    array version to it)."""
    p = params or MatchParams()
    r_pred, alpha_pred, hr, hph_rr, hph_ar, sigma_xy, sigma_theta = _predicted_lines(
        pose, covariance, model
    )
    best: dict[int, LineMatch] = {}
    fitting = 0
    for seg in segments:
        ends = _to_field(
            pose, np.array([[seg.start.x_m, seg.start.y_m], [seg.end.x_m, seg.end.y_m]])
        )
        va, car, vr = noise = _measurement_noise(seg, p)
        # How far the prediction's 3-sigma uncertainty may move the segment's ends.
        reach = max(math.hypot(seg.start.x_m, seg.start.y_m), math.hypot(seg.end.x_m, seg.end.y_m))
        slack = 3.0 * (sigma_xy + sigma_theta * reach)
        nu_a = np.angle(np.exp(1j * (seg.alpha_rad - alpha_pred)))
        nu_r = seg.r_m - r_pred
        s_aa, s_ar, s_rr = covariance[2, 2] + va, hph_ar + car, hph_rr + vr
        det = s_aa * s_rr - s_ar * s_ar
        d2 = (s_rr * nu_a * nu_a - 2.0 * s_ar * nu_a * nu_r + s_aa * nu_r * nu_r) / det
        gated = [
            int(j)
            for j in np.nonzero(d2 <= p.gate_chi2)[0]
            if _on_model(ends, seg.length_m, model, int(j), p, slack)
        ]
        if not gated:
            continue
        fitting += 1
        # Collinear model segments (the end walls either side of a goal) tie in d2: the
        # one the segment lies on wins.
        j = min(
            gated, key=lambda k: float(d2[k]) + (_outside_m(ends, model, k) / OUTSIDE_SCALE_M) ** 2
        )
        rows = ((0.0, 0.0, -1.0), (float(hr[j, 0]), float(hr[j, 1]), 0.0))
        chosen = LineMatch(seg, j, (float(nu_a[j]), float(nu_r[j])), rows, noise, float(d2[j]))
        held = best.get(chosen.model_index)
        if held is None or chosen.mahalanobis2 < held.mahalanobis2:
            best[chosen.model_index] = chosen
    return tuple(best[j] for j in sorted(best)), fitting


def score_poses(
    poses: FloatArray, points: FloatArray, model: FieldModel, distance_m: float
) -> FloatArray:
    """For each pose (K x 3), the share of the points (N x 2, robot frame) within
    `distance_m` of a model segment."""
    if len(points) == 0 or len(poses) == 0:
        return np.zeros(len(poses))
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    fx = poses[:, 0, None] + c[:, None] * points[None, :, 0] - s[:, None] * points[None, :, 1]
    fy = poses[:, 1, None] + s[:, None] * points[None, :, 0] + c[:, None] * points[None, :, 1]
    flat = np.stack([fx.ravel(), fy.ravel()], axis=1)
    near = model.distance_to_nearest(flat) <= distance_m
    return np.asarray(near.reshape(len(poses), -1).mean(axis=1), dtype=np.float64)


def global_candidates(
    segments: tuple[LineSegment, ...],
    points: FloatArray,
    model: FieldModel,
    half_length_m: float,
    half_width_m: float,
    params: MatchParams | None = None,
) -> tuple[PoseCandidate, ...]:
    """Pose candidates from the whole scan without a prior: `points` are the scan's valid
    returns in the robot frame (for scoring). Best first; a pose and its mirror both appear."""
    p = params or MatchParams()
    model_angle = np.arctan2(model.normal[:, 1], model.normal[:, 0])
    poses: list[tuple[float, float, float]] = []
    margin = p.min_wall_clearance_m
    for ia, a in enumerate(segments):
        for b in segments[ia + 1 :]:
            if abs(math.sin(a.alpha_rad - b.alpha_rad)) < math.sin(p.min_pair_angle_rad):
                continue
            for i in np.nonzero(model.length_m + p.length_excess_m >= a.length_m)[0]:
                for sa in (1.0, -1.0):
                    pose = _pair_pose(a, b, int(i), sa, float(model_angle[i]), model, p)
                    for cand in pose:
                        inside = abs(cand.x_m) <= half_length_m - margin and (
                            abs(cand.y_m) <= half_width_m - margin
                        )
                        if inside:
                            poses.append((cand.x_m, cand.y_m, cand.theta_rad))
    if not poses:
        return ()
    arr = np.array(poses)
    pts = points[:: max(1, len(points) // p.score_points)]
    scores = score_poses(arr, pts, model, p.score_distance_m)
    order = np.argsort(-scores, kind="stable")
    kept: list[PoseCandidate] = []
    for k in order:
        if scores[k] < p.keep_share * scores[order[0]]:
            break
        x, y, theta = arr[k]
        if any(
            math.hypot(c.pose.x_m - x, c.pose.y_m - y) <= p.cluster_xy_m
            and abs(wrap_angle(c.pose.theta_rad - theta)) <= p.cluster_theta_rad
            for c in kept
        ):
            continue
        kept.append(PoseCandidate(Pose2D(float(x), float(y), float(theta)), float(scores[k])))
    return tuple(kept)


def side_wall_candidates(
    segments: tuple[LineSegment, ...],
    points: FloatArray,
    model: FieldModel,
    x_guess_m: float,
    half_width_m: float,
    params: MatchParams | None = None,
) -> tuple[PoseCandidate, ...]:
    """Poses from the two side walls alone, for a scan with no pair the global search can
    use (facing along the field, the far end out of range): two antiparallel segments whose
    distances add up to the field's width fix the heading and y (up to the mirror: both
    are returned), not x, which is `x_guess_m` (continuity's). Best first."""
    p = params or MatchParams()
    poses: list[tuple[float, float, float]] = []
    for ia, a in enumerate(segments):
        for b in segments[ia + 1 :]:
            if abs(wrap_angle(a.alpha_rad - b.alpha_rad - math.pi)) > p.side_walls_angle_rad:
                continue
            if abs(a.r_m + b.r_m - 2.0 * half_width_m) > p.side_walls_width_m:
                continue
            for left, right in ((a, b), (b, a)):
                # The left wall (y = +w) lies along +y from the robot: its normal's field
                # angle is pi/2; the right one's -pi/2.
                t_left, t_right = math.pi / 2 - left.alpha_rad, -math.pi / 2 - right.alpha_rad
                c = math.cos(t_left) + math.cos(t_right)
                s = math.sin(t_left) + math.sin(t_right)
                poses.append((x_guess_m, (right.r_m - left.r_m) / 2.0, math.atan2(s, c)))
    if not poses:
        return ()
    arr = np.array(poses)
    pts = points[:: max(1, len(points) // p.score_points)]
    scores = score_poses(arr, pts, model, p.score_distance_m)
    kept: list[PoseCandidate] = []
    for k in np.argsort(-scores, kind="stable"):
        x, y, theta = arr[k]
        if any(
            abs(c.pose.y_m - y) <= p.cluster_xy_m
            and abs(wrap_angle(c.pose.theta_rad - theta)) <= p.cluster_theta_rad
            for c in kept
        ):
            continue
        kept.append(PoseCandidate(Pose2D(float(x), float(y), float(theta)), float(scores[k])))
    return tuple(kept)


def _pair_pose(
    a: LineSegment,
    b: LineSegment,
    i: int,
    sa: float,
    model_angle_i: float,
    model: FieldModel,
    p: MatchParams,
) -> list[Pose2D]:
    """The poses that put segment a on model line i (its robot-to-line normal along
    sa * normal_i) and segment b on any model line at the right angle, both lying on their
    model segments."""
    theta = wrap_angle(model_angle_i + (0.0 if sa > 0 else math.pi) - a.alpha_rad)
    m_a = np.array([math.cos(a.alpha_rad + theta), math.sin(a.alpha_rad + theta)])
    m_b = np.array([math.cos(b.alpha_rad + theta), math.sin(b.alpha_rad + theta)])
    dots = model.normal @ m_b
    ok = (np.abs(dots) >= math.cos(p.pair_angle_tolerance_rad)) & (
        model.length_m + p.length_excess_m >= b.length_m
    )
    ok[i] = False
    out: list[Pose2D] = []
    ends_a = np.array([[a.start.x_m, a.start.y_m], [a.end.x_m, a.end.y_m]])
    ends_b = np.array([[b.start.x_m, b.start.y_m], [b.end.x_m, b.end.y_m]])
    lhs = np.array([m_a, m_b])
    for j in np.nonzero(ok)[0]:
        sb = 1.0 if dots[j] > 0 else -1.0
        # m . t = (model offset along m) - r for both lines: the robot's position t.
        rhs = np.array([sa * model.offset_m[i] - a.r_m, sb * model.offset_m[j] - b.r_m])
        t = np.linalg.solve(lhs, rhs)
        pose = Pose2D(float(t[0]), float(t[1]), theta)
        if _on_model(_to_field(pose, ends_a), a.length_m, model, i, p) and _on_model(
            _to_field(pose, ends_b), b.length_m, model, int(j), p
        ):
            out.append(pose)
    return out

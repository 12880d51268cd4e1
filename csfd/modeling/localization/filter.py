"""The pose filter: an EKF on (x, y, theta) predicted with P2OS odometry increments and
corrected with the scan's line matches at the scan's measuring time, with coasting, loss
detection, global re-localization and the field's mirror symmetry.

A scan arrives after the odometry of later instants (the LMS200 needs 27 ms per telegram
at 500 kbaud, and the cycle picks it up later still). The filter keeps the posterior after
every odometry reading for `history_s`; a scan is applied at its measuring time (the mean
of its beams' times, from its stamp and `timing.ScanTiming`; the odometry interpolated to
it, each beam moved to it) and the later odometry is replayed on top, so a late scan
corrects the past and the present exactly as an in-time one would have.

Status: TRACKING while lines match; COASTING on odometry while the scans show too few walls
(blocked view, facing one wall); LOST when, for `lost_after_scans` scans in a row, the walls
in view fit nowhere near the estimate (kidnapped, or a wrong jump). While lost, every scan
runs the global pairing search; a candidate confirmed by `confirm_scans` consecutive scans
(moved by the odometry in between) becomes the new estimate. Of a pose and its mirror (the
laser cannot tell the halves apart) the one nearer the last tracked pose is taken and the
half is marked uncertain until `apply_goal_cue` (the camera's goal colours) settles it.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Pose2D, wrap_angle
from csfd.model.localization import GoalCue, LocalizationEstimate, LocalizationStatus
from csfd.model.sensing import LaserScan, OdometryReading
from csfd.modeling.localization import _kernels as kernels
from csfd.modeling.localization.field_model import FieldModel, field_model
from csfd.modeling.localization.lines import (
    LineExtractionParams,
    LineSegment,
    Sweep,
    extract_lines,
    scan_points_in_robot_frame,
)
from csfd.modeling.localization.matching import (
    LineMatch,
    MatchParams,
    PoseCandidate,
    associate,
    associate_counting,
    global_candidates,
    mirror,
    side_wall_candidates,
)
from csfd.modeling.localization.timing import ScanTiming
from csfd.modeling.odometry import ODOMETRY_RESET_JUMP_M

FloatArray = npt.NDArray[np.float64]

log = logging.getLogger(__name__)

# The state: x, y (m), theta (rad) and the odometry's translation scale (its distances are
# this share of the true ones' inverse: true step = scale * odometry step).
Mean = tuple[float, float, float, float]
STATE_SIZE = 4
SCALE = 3


# The odometry's translation scale is 1 within this 1-sigma before the walls taught it (ours:
# a Pioneer's is a few per cent off).
START_SCALE_SIGMA = 0.05


@dataclass(frozen=True, slots=True)
class FilterParams:
    """Odometry noise after docs/reference/soccer.md 1.2 step 7; the rest ours unless marked."""

    # sigma_d = share * |d| + floor per step; sigma_theta = share * |dtheta| + per_m * |d|
    # + floor per step. The floors are given per 100 ms (one SIP) and scaled with time so
    # that the noise does not depend on the odometry rate. The shares are ours: 5 % where
    # the reference proposes 2 %, because the base's scale error (a few per cent) is
    # systematic and white noise at 2 % makes the filter trail it (measured on the
    # simulated route with 3 % scale error, scans as one instant: RMS 1.4 cm at 2 %, 0.8 cm at
    # 5 %).
    distance_share: float = 0.05
    distance_floor_m: float = 0.002
    turn_share: float = 0.05
    turn_per_m_rad: float = 0.005
    turn_floor_rad: float = math.radians(0.2)
    floor_period_s: float = 0.1
    # The odometry's translation scale, estimated (its start: `Localizer.starting_at`): its
    # random walk per square-root second (ours: it changes with the floor and the tyres,
    # slowly).
    scale_walk_per_sqrt_s: float = 0.001
    # The posterior after each odometry reading is kept this long: a scan older than that
    # is dropped (soccer.md 1.2 step 7: 0.5 s).
    history_s: float = 0.5
    # A scan newer than the newest odometry is placed by extrapolating the last interval's
    # motion, up to this far; a later one is dropped (ours: 2.5 SIP periods).
    max_extrapolation_s: float = 0.25
    # The odometry pose between two readings is uncertain by this share of the change in
    # speed from the interval before (ours; see `_odometry_at`).
    interpolation_share: float = 0.5
    # While the SIP says a wheel stalls, the odometry's increment is uncertain by this share
    # of itself, and it teaches the scale nothing: the wheels may have turned with no motion
    # at all (slipping against a wall or a robot) or the body moved while they were held
    # (ours; soccer.md 1.5 proposes 4 times the normal noise, which at a 5 % share leaves a
    # blocked 6 degree turn per SIP 5 sigma off, outside every line gate).
    stall_share: float = 1.0
    # Wheels slip without a stall flag too (on carpet; flippers dragging along a post), and
    # a robot pushed by another moves without any odometry. When a scan's walls do not all
    # fit near the prediction, they are matched again with the odometry since the last
    # matched scan (at most `slip_regate_s` old) uncertain by `stall_share` of itself and a
    # push of `push_sigma_xy_m`, `push_sigma_theta_rad` on top; taken when more lines match
    # and the corrected pose explains every wall in view at the normal gate (ours).
    slip_regate_s: float = 1.0
    push_sigma_xy_m: float = 0.15
    push_sigma_theta_rad: float = math.radians(8.0)
    # Scans in a row with walls in view and none fitting the estimate before it counts as
    # lost (soccer.md 1.2 step 5 says 10 at 10 Hz; ours: 4, for the 2 s kidnap target).
    lost_after_scans: int = 4
    # A scan counts against the estimate when at least this many of its segments fit no
    # model line near it and they are at least as many as the matched lines (robots make
    # no segments, so an unmatched segment is a wall seen from elsewhere). One is enough:
    # in a corner the two walls also fit a pose turned by a right angle, one matched, the
    # other explained by nothing (a fast match's robot tracked such a pose for a minute
    # when it took two, and more unexplained than matched).
    unexplained_segments: int = 1
    # Consecutive scans that must agree on a relocalization candidate (soccer.md 1.3/1.5: 3).
    confirm_scans: int = 3
    confirm_xy_m: float = 0.15
    confirm_theta_rad: float = math.radians(5.0)
    # The covariance a confirmed relocalization starts from.
    relocalized_sigma_xy_m: float = 0.05
    relocalized_sigma_theta_rad: float = math.radians(2.0)
    # ... and its x sigma when only the side walls were in view: x is continuity's guess
    # (ours: the field's length is 9 m; an end wall in view corrects it within 3 sigma).
    partial_sigma_x_m: float = 1.5
    # Goal cues: a cue votes for the mirror when its bearing fits the mirror pose better by
    # this margin; `cue_votes_needed` of the last `cue_window` votes flip (soccer.md 1.3: 3 of 5).
    cue_margin_rad: float = math.radians(20.0)
    cue_window: int = 5
    cue_votes_needed: int = 3
    # A relocalization prefers candidates that fit a goal cue at most this old, to within
    # `cue_fit_rad` (ours).
    cue_memory_s: float = 2.0
    cue_fit_rad: float = math.radians(30.0)
    # The own-half hint (the kick-off whistle) flips an estimate at least this far into the
    # opponent half, and picks relocalization candidates at most this far into it (ours:
    # until the ball moves no robot's centre is past -0.36 m, the ball's and its radius).
    own_half_margin_m: float = 0.3


@dataclass(frozen=True, slots=True)
class _Entry:
    """The posterior right after one odometry reading (or scan)."""

    stamp_s: float
    odo: Pose2D
    mean: Mean
    cov: tuple[float, ...]
    # The odometry's increment ending here was counted while a wheel stalled.
    stalled: bool = False


@dataclass(frozen=True, slots=True)
class _Pending:
    """A relocalization candidate waiting for confirmation, with the odometry pose of the
    scan that proposed it (to move it along until the next scan)."""

    pose: Pose2D
    odo: Pose2D
    count: int


@dataclass(frozen=True, slots=True)
class Localizer:
    """What the filter carries from one cycle to the next."""

    history: tuple[_Entry, ...]
    status: LocalizationStatus
    half_certain: bool
    matched_lines: int = 0
    misses: int = 0
    last_tracked: Pose2D | None = None
    pending: _Pending | None = None
    cue_votes: tuple[bool, ...] = ()
    # The newest goal cue with the odometry pose of its instant (for relocalization).
    last_cue: tuple[GoalCue, Pose2D] | None = None
    last_scan_s: float = -math.inf
    dropped_scans: int = 0
    # The odometry pose and measuring time of the last scan whose walls matched.
    matched_odo: Pose2D | None = None
    matched_s: float = -math.inf
    # When the team last knew this robot to be in its own half (x < 0: placed for a kick-off).
    own_half_s: float = -math.inf

    @staticmethod
    def starting_at(
        pose: Pose2D,
        sigma_xy_m: float,
        sigma_theta_rad: float,
        stamp_s: float,
        odo: Pose2D,
        *,
        scale: float = 1.0,
        scale_sigma: float = START_SCALE_SIGMA,
    ) -> Localizer:
        """A filter at a known pose (the kick-off position: the half is known), with the
        odometry's scale as known so far (1 +- `scale_sigma` by default)."""
        cov = np.diag([sigma_xy_m**2, sigma_xy_m**2, sigma_theta_rad**2, scale_sigma**2])
        entry = _Entry(stamp_s, odo, (pose.x_m, pose.y_m, pose.theta_rad, scale), _flat(cov))
        return Localizer((entry,), LocalizationStatus.TRACKING, True, last_tracked=pose)

    @property
    def latest(self) -> _Entry:
        return self.history[-1]

    def estimate(self) -> LocalizationEstimate:
        e = self.latest
        relocalizing = self.status is LocalizationStatus.LOST and self.pending is not None
        return LocalizationEstimate(
            _pose(e.mean),
            _flat(_mat(e.cov)[:3, :3]),
            LocalizationStatus.RELOCALIZING if relocalizing else self.status,
            self.half_certain,
            self.matched_lines,
            e.stamp_s,
        )


@dataclass(frozen=True, slots=True, eq=False)
class LocalizationSetup:
    """Everything fixed for a match: the field model and the parameters."""

    geometry: FieldGeometry
    model: FieldModel
    mount: Pose2D
    lines: LineExtractionParams
    matching: MatchParams
    filter: FilterParams
    timing: ScanTiming

    @staticmethod
    def for_field(
        geometry: FieldGeometry,
        mount: Pose2D,
        lines: LineExtractionParams | None = None,
        matching: MatchParams | None = None,
        filter_params: FilterParams | None = None,
        timing: ScanTiming | None = None,
    ) -> LocalizationSetup:
        return LocalizationSetup(
            geometry,
            field_model(geometry),
            mount,
            lines or LineExtractionParams(),
            matching or MatchParams(),
            filter_params or FilterParams(),
            timing or ScanTiming(),
        )


def _flat(m: FloatArray) -> tuple[float, ...]:
    return tuple(m.ravel().tolist())


def _mat(c: tuple[float, ...]) -> FloatArray:
    return np.array(c, dtype=np.float64).reshape(STATE_SIZE, STATE_SIZE)


def _pose(mean: Mean) -> Pose2D:
    return Pose2D(mean[0], mean[1], mean[2])


def relative(a: Pose2D, b: Pose2D) -> Pose2D:
    """Pose `b` in the frame of pose `a` (the odometry increment from a to b)."""
    local = a.to_local(b.point)
    return Pose2D(local.x_m, local.y_m, wrap_angle(b.theta_rad - a.theta_rad))


def _interpolate(a: Pose2D, b: Pose2D, share: float) -> Pose2D:
    return Pose2D(
        a.x_m + share * (b.x_m - a.x_m),
        a.y_m + share * (b.y_m - a.y_m),
        wrap_angle(a.theta_rad + share * wrap_angle(b.theta_rad - a.theta_rad)),
    )


def predict(
    mean: Mean,
    cov: tuple[float, ...],
    delta: Pose2D,
    dt_s: float,
    p: FilterParams,
    stalled: bool = False,
) -> tuple[Mean, tuple[float, ...]]:
    """The EKF prediction by one odometry increment `delta` (robot frame) taken over `dt_s`,
    its translation corrected by the estimated scale; counted while a wheel `stalled`, the
    increment is uncertain by `stall_share` of itself and does not touch the scale."""
    x, y, th, k = mean
    c, s = math.cos(th), math.sin(th)
    ox, oy = delta.x_m, delta.y_m
    dx, dy = k * ox, k * oy
    new = (x + c * dx - s * dy, y + s * dx + c * dy, wrap_angle(th + delta.theta_rad), k)
    # The scale's column: how the pose depends on it through this increment (none while
    # stalled: the wheels' counts are then not the body's motion times a scale).
    kx, ky = (0.0, 0.0) if stalled else (c * ox - s * oy, s * ox + c * oy)
    dist = math.hypot(dx, dy)
    time_share = math.sqrt(max(dt_s, 0.0) / p.floor_period_s)
    distance_share = p.stall_share if stalled else p.distance_share
    turn_share = p.stall_share if stalled else p.turn_share
    sd = distance_share * dist + p.distance_floor_m * time_share
    st = turn_share * abs(delta.theta_rad) + p.turn_per_m_rad * dist + p.turn_floor_rad * time_share
    walk = p.scale_walk_per_sqrt_s**2 * max(dt_s, 0.0)
    pm = kernels.propagate_covariance(
        np.array(cov), (-s * dx - c * dy, c * dx - s * dy), (kx, ky), (c, s),
        (sd * sd, st * st, walk),
    )  # fmt: skip
    return new, tuple(pm.tolist())


def predict_covariance_reference(
    cov: tuple[float, ...],
    theta_row: tuple[float, float],
    scale_col: tuple[float, float],
    heading: tuple[float, float],
    noise: tuple[float, float, float],
) -> tuple[float, ...]:
    """`_kernels.propagate_covariance` as matrices: F P F' + G Q G', the scale's walk on
    its variance (the readable version)."""
    (a, b), (kx, ky), (c, s), (qd, qt, walk) = theta_row, scale_col, heading, noise
    f = np.array([[1.0, 0.0, a, kx], [0.0, 1.0, b, ky], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    g = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    pm = f @ _mat(cov) @ f.T + g @ np.diag([qd, qd, qt]) @ g.T
    pm[SCALE, SCALE] += walk
    return _flat(pm)


def predict_odometry(
    reading: OdometryReading, state: Localizer, setup: LocalizationSetup
) -> Localizer:
    """Move the estimate by the odometry since the last reading. A reading not newer than
    the last one is ignored; a jump larger than a SIP period allows is a reset of the base's
    odometry frame, not motion."""
    last = state.latest
    if reading.stamp_s <= last.stamp_s:
        return state
    delta = relative(last.odo, reading.pose)
    jump_m = math.hypot(delta.x_m, delta.y_m)
    if jump_m > ODOMETRY_RESET_JUMP_M:
        # The base was reset or reconnected: its frame moved, the robot did not. The history
        # restarts in the new frame (a scan from before the reset is then dropped).
        log.warning("odometry jumped %.2f m between two readings: taken as a reset", jump_m)
        entry = _Entry(reading.stamp_s, reading.pose, last.mean, last.cov)
        # The last matched scan's odometry pose is of the old frame: no slip re-gate on it.
        return replace(state, history=(entry,), matched_odo=None)
    dt_s = reading.stamp_s - last.stamp_s
    mean, cov = predict(last.mean, last.cov, delta, dt_s, setup.filter, reading.stalled)
    entry = _Entry(reading.stamp_s, reading.pose, mean, cov, reading.stalled)
    horizon = reading.stamp_s - setup.filter.history_s
    kept = tuple(e for e in state.history if e.stamp_s >= horizon)
    return replace(state, history=(*kept, entry))


def _update(
    mean: Mean, cov: tuple[float, ...], matches: tuple[LineMatch, ...]
) -> tuple[Mean, tuple[float, ...]]:
    """The EKF update with the stacked line measurements (compiled:
    `_kernels.ekf_update`)."""
    lines = np.array([(*m.jacobian[0], *m.jacobian[1], *m.innovation, *m.noise) for m in matches])
    x, pn = kernels.ekf_update(np.array(mean), np.array(cov), lines)
    return (float(x[0]), float(x[1]), wrap_angle(float(x[2])), float(x[3])), tuple(pn.tolist())


def update_reference(
    mean: Mean, cov: tuple[float, ...], matches: tuple[LineMatch, ...]
) -> tuple[Mean, tuple[float, ...]]:
    """`_update` as matrices: the stacked line measurements, the gain, the Joseph form (the
    readable version)."""
    k = len(matches)
    h = np.zeros((2 * k, STATE_SIZE))
    nu = np.zeros(2 * k)
    r = np.zeros((2 * k, 2 * k))
    for n, m in enumerate(matches):
        h[2 * n : 2 * n + 2, :3] = m.jacobian
        nu[2 * n : 2 * n + 2] = m.innovation
        va, car, vr = m.noise
        r[2 * n : 2 * n + 2, 2 * n : 2 * n + 2] = [[va, car], [car, vr]]
    pm = _mat(cov)
    s = h @ pm @ h.T + r
    gain = np.linalg.solve(s, h @ pm).T
    x = np.array(mean) + gain @ nu
    ikh = np.eye(STATE_SIZE) - gain @ h
    # Joseph form: stays symmetric and positive under rounding.
    pn = ikh @ pm @ ikh.T + gain @ r @ gain.T
    new = (float(x[0]), float(x[1]), wrap_angle(float(x[2])), float(x[3]))
    return new, _flat(0.5 * (pn + pn.T))


@dataclass(frozen=True, slots=True)
class _ScanOutcome:
    mean: Mean
    cov: tuple[float, ...]
    state: Localizer


@dataclass(frozen=True, slots=True, eq=False)
class _AtScan:
    """The prediction at a scan's measuring time and what the scan shows."""

    mean: Mean
    cov: tuple[float, ...]
    odo: Pose2D
    segments: tuple[LineSegment, ...]
    points: FloatArray  # valid returns, robot frame
    stamp_s: float  # the measuring time


def _correct_at(scan: _AtScan, state: Localizer, setup: LocalizationSetup) -> _ScanOutcome:
    """One scan's correction at its measuring time: tracking, coasting, loss, relocalization."""
    p = setup.filter
    if state.status is LocalizationStatus.LOST:
        return _relocalize(scan, state, setup)
    mean, cov, segments = scan.mean, scan.cov, scan.segments
    matches, fitting = associate_counting(
        segments, _pose(mean), _mat(cov)[:3, :3], setup.model, setup.matching
    )
    corrected = None
    if fitting < len(segments):
        corrected = _regate_for_slip(scan, state, setup, len(matches))
    if corrected is not None:
        mean, cov, matches, fitting = corrected
    # Segments that fit no model line: walls seen from elsewhere (robots make no segments;
    # the other pieces of a matched wall, cut by robots in front of it, fit its line).
    unexplained = len(segments) - fitting
    matched = state.matched_odo, state.matched_s
    if matches:
        if corrected is None:
            mean, cov = _update(mean, cov, matches)
        status = LocalizationStatus.TRACKING
        matched = scan.odo, scan.stamp_s
    else:
        status = LocalizationStatus.COASTING
    contradicts = unexplained >= p.unexplained_segments and unexplained >= len(matches)
    misses = state.misses + 1 if contradicts else 0
    if misses >= p.lost_after_scans:
        status = LocalizationStatus.LOST
    tracked = (
        _pose(mean)
        if status is LocalizationStatus.TRACKING and not contradicts
        else state.last_tracked
    )
    new = replace(
        state, status=status, matched_lines=len(matches), misses=misses, last_tracked=tracked,
        pending=None, matched_odo=matched[0], matched_s=matched[1],
    )  # fmt: skip
    return _ScanOutcome(mean, cov, new)


def _regate_for_slip(
    scan: _AtScan, state: Localizer, setup: LocalizationSetup, matched_lines: int
) -> tuple[Mean, tuple[float, ...], tuple[LineMatch, ...], int] | None:
    """When some walls fit nothing near the prediction: the correction (mean, covariance,
    matches, fitting count) with the odometry since the last matched scan taken as possibly
    slipped and the robot as possibly pushed, if more than `matched_lines` lines match so
    and the corrected pose explains every wall at the normal gate; else None."""
    p = setup.filter
    recent = scan.stamp_s - state.matched_s <= p.slip_regate_s
    if state.matched_odo is None or not recent:
        return None
    moved = relative(state.matched_odo, scan.odo)
    sd = p.stall_share * math.hypot(moved.x_m, moved.y_m) + p.push_sigma_xy_m
    st = p.stall_share * abs(moved.theta_rad) + p.push_sigma_theta_rad
    wide = _flat(_mat(scan.cov) + np.diag([sd * sd, sd * sd, st * st, 0.0]))
    matches, _ = associate_counting(
        scan.segments, _pose(scan.mean), _mat(wide)[:3, :3], setup.model, setup.matching
    )
    if len(matches) <= matched_lines:
        return None
    mean, cov = _update(scan.mean, wide, matches)
    again, fitting = associate_counting(
        scan.segments, _pose(mean), _mat(cov)[:3, :3], setup.model, setup.matching
    )
    if fitting < len(scan.segments):
        return None
    return mean, cov, again, fitting


def _relocalize(scan: _AtScan, state: Localizer, setup: LocalizationSetup) -> _ScanOutcome:
    p, g = setup.filter, setup.geometry
    mean, cov, odo, segments, points = scan.mean, scan.cov, scan.odo, scan.segments, scan.points
    cands = global_candidates(
        segments, points, setup.model, g.half_length_m, g.half_width_m, setup.matching
    )
    # No pair to place the robot: the side walls alone give y and the heading, continuity
    # (the prediction, which the odometry carried on while lost) the x.
    partial = not cands
    if partial:
        cands = side_wall_candidates(
            segments, points, setup.model, mean[0], g.half_width_m, setup.matching
        )
    lost = replace(state, matched_lines=0)
    if not cands:
        return _ScanOutcome(mean, cov, replace(lost, pending=None))
    pending = state.pending
    chosen: PoseCandidate | None = None
    count = 1
    if pending is not None:
        moved = pending.pose.compose(relative(pending.odo, odo))
        near = [c for c in cands if _close(c.pose, moved, p)]
        if near:
            chosen, count = max(near, key=lambda c: c.score), pending.count + 1
    if chosen is None:
        chosen = _choose_candidate(cands, _pose(mean), odo, state, setup)
    if count < p.confirm_scans:
        return _ScanOutcome(mean, cov, replace(lost, pending=_Pending(chosen.pose, odo, count)))
    # Confirmed: restart the filter there and refine with this scan's lines.
    pose = chosen.pose
    # The scale the odometry showed so far is kept: the kidnap did not change the wheels.
    scale_var = _mat(cov)[SCALE, SCALE]
    sigma_x = p.partial_sigma_x_m if partial else p.relocalized_sigma_xy_m
    sigmas = [sigma_x**2, p.relocalized_sigma_xy_m**2, p.relocalized_sigma_theta_rad**2, scale_var]
    fresh = _flat(np.diag(sigmas))
    start = (pose.x_m, pose.y_m, pose.theta_rad, mean[SCALE])
    matches = associate(segments, pose, _mat(fresh)[:3, :3], setup.model, setup.matching)
    new_mean, new_cov = _update(start, fresh, matches) if matches else (start, fresh)
    half_certain = _fits_cue(pose, odo, state, setup) is True or (
        _own_half_known(state, setup) and pose.x_m < -p.own_half_margin_m
    )
    new = replace(
        state, status=LocalizationStatus.TRACKING, half_certain=half_certain,
        matched_lines=len(matches), misses=0, pending=None, last_tracked=_pose(new_mean),
        matched_odo=odo, matched_s=scan.stamp_s,
        cue_votes=(),
    )  # fmt: skip
    return _ScanOutcome(new_mean, new_cov, new)


def _fits_cue(pose: Pose2D, odo: Pose2D, state: Localizer, setup: LocalizationSetup) -> bool | None:
    """Whether the robot at `pose` (odometry pose `odo`) would have seen the newest goal cue
    where it did; None without a recent cue."""
    if state.last_cue is None:
        return None
    cue, cue_odo = state.last_cue
    if state.latest.stamp_s - cue.stamp_s > setup.filter.cue_memory_s:
        return None
    then = pose.compose(relative(odo, cue_odo))
    expected = expected_goal_bearing(then, cue.opponent_goal, setup.geometry)
    return abs(wrap_angle(cue.bearing_rad - expected)) <= setup.filter.cue_fit_rad


def _choose_candidate(
    cands: tuple[PoseCandidate, ...],
    mean: Pose2D,
    odo: Pose2D,
    state: Localizer,
    setup: LocalizationSetup,
) -> PoseCandidate:
    """Of the candidates (a pose and its mirror among them), those that fit a recent goal
    cue, and of those the one nearest the last tracked pose (continuity)."""
    fitting = [c for c in cands if _fits_cue(c.pose, odo, state, setup) is not False]
    if _own_half_known(state, setup):
        ours = [c for c in fitting or cands if c.pose.x_m <= setup.filter.own_half_margin_m]
        fitting = ours or fitting
    anchor = state.last_tracked or mean
    return min(fitting or cands, key=lambda c: _pose_distance(c.pose, anchor))


def _own_half_known(state: Localizer, setup: LocalizationSetup) -> bool:
    return state.latest.stamp_s - state.own_half_s <= setup.filter.cue_memory_s


def apply_own_half(stamp_s: float, state: Localizer, setup: LocalizationSetup) -> Localizer:
    """The team knows the robot is in its own half now (placed for a kick-off: the rules
    put every robot of the kicking and the defending team in its own half). A tracked
    estimate deep in the opponent half is its mirror: flipped; one in the own half is
    certain of its half; a relocalization in the next `cue_memory_s` takes an own-half
    candidate."""
    state = replace(state, own_half_s=stamp_s)
    margin = setup.filter.own_half_margin_m
    if state.status is LocalizationStatus.LOST:
        pending = state.pending
        if pending is not None and pending.pose.x_m > margin:
            # A candidate waiting for confirmation in the opponent half: its mirror fits the
            # same scans.
            return replace(state, pending=replace(pending, pose=mirror(pending.pose)))
        return state
    x = state.latest.mean[0]
    if x > margin:
        tracked = None if state.last_tracked is None else mirror(state.last_tracked)
        flipped = tuple(_mirrored(e) for e in state.history)
        return replace(state, history=flipped, half_certain=True, cue_votes=(),
                       last_tracked=tracked)  # fmt: skip
    if x < -margin:
        return replace(state, half_certain=True)
    return state


def _pose_distance(a: Pose2D, b: Pose2D) -> float:
    """Metres plus heading weighted at 1 m per radian: for picking the nearest candidate."""
    return a.point.distance_to(b.point) + abs(wrap_angle(a.theta_rad - b.theta_rad))


def _close(a: Pose2D, b: Pose2D, p: FilterParams) -> bool:
    return (
        a.point.distance_to(b.point) <= p.confirm_xy_m
        and abs(wrap_angle(a.theta_rad - b.theta_rad)) <= p.confirm_theta_rad
    )


def _rate(history: tuple[_Entry, ...], k: int) -> tuple[float, float, float]:
    """The odometry's motion per second (robot frame) over the interval ending at entry k."""
    if k == 0:
        return (0.0, 0.0, 0.0)
    a, b = history[k - 1], history[k]
    inc, dt = relative(a.odo, b.odo), b.stamp_s - a.stamp_s
    if dt <= 0.0:
        return (0.0, 0.0, 0.0)
    return (inc.x_m / dt, inc.y_m / dt, inc.theta_rad / dt)


def _odometry_at(
    history: tuple[_Entry, ...], k: int, ts: float, p: FilterParams
) -> tuple[Pose2D, float, float]:
    """The odometry pose at `ts` and the 1-sigma (xy, theta) of that guess: interpolated
    within the interval after entry k, or extrapolated at the last interval's rate past the
    newest entry. A SIP gives poses, not the motion in between: where the speed changed from
    the previous interval (a turn started or stopped), the guess is uncertain by a share of
    the change (`interpolation_share`); at constant speed it is exact."""
    base = history[k]
    vx, vy, w = _rate(history, k)
    if k + 1 < len(history):
        nxt = history[k + 1]
        dt = nxt.stamp_s - base.stamp_s
        share = (ts - base.stamp_s) / dt
        odo = _interpolate(base.odo, nxt.odo, share)
        inc = relative(base.odo, nxt.odo)
        change_xy = math.hypot(inc.x_m - vx * dt, inc.y_m - vy * dt)
        change_theta = abs(wrap_angle(inc.theta_rad - w * dt))
        weight = 2.0 * min(share, 1.0 - share)
    else:
        dt = ts - base.stamp_s
        odo = base.odo.compose(Pose2D(vx * dt, vy * dt, w * dt))
        change_xy, change_theta, weight = math.hypot(vx, vy) * dt, abs(w) * dt, 1.0
    scale = p.interpolation_share * weight
    return odo, scale * change_xy, scale * change_theta


def correct_scan(scan: LaserScan, state: Localizer, setup: LocalizationSetup) -> Localizer:
    """Apply one scan at its measuring time (the mean of its beams' times, before its stamp)
    and replay the later odometry. A scan older than the kept history, too far ahead of the
    odometry, or not newer than the last applied scan is dropped (counted)."""
    history = state.history
    malformed = (
        np.shape(scan.range_m) != np.shape(scan.angle_rad)
        or not math.isfinite(scan.stamp_s)
        or not np.all(np.isfinite(scan.angle_rad))
    )
    if malformed:
        log.warning(
            "laser scan dropped: %s ranges for %s angles (%d not finite), stamp %s",
            np.shape(scan.range_m), np.shape(scan.angle_rad),
            np.count_nonzero(~np.isfinite(scan.angle_rad)), scan.stamp_s,
        )  # fmt: skip
        return replace(state, dropped_scans=state.dropped_scans + 1)
    offsets, mean_offset = setup.timing.beam_timing(scan.angle_rad)
    ts = scan.stamp_s + mean_offset
    if scan.stamp_s <= state.last_scan_s:
        return replace(state, dropped_scans=state.dropped_scans + 1)
    if ts < history[0].stamp_s:  # older than the history: it never will fit
        return replace(state, dropped_scans=state.dropped_scans + 1, last_scan_s=scan.stamp_s)
    if ts > history[-1].stamp_s + setup.filter.max_extrapolation_s:
        # Ahead of the odometry: `step` offers the scan again once the odometry caught up.
        return replace(state, dropped_scans=state.dropped_scans + 1)
    # The last entry at or before the scan, and the odometry at the scan's instant.
    k = max(i for i, e in enumerate(history) if e.stamp_s <= ts)
    base = history[k]
    odo_ts, sigma_xy, sigma_theta = _odometry_at(history, k, ts, setup.filter)
    # The interval the scan lies in counts as stalled if its closing reading says so.
    stalled = k + 1 < len(history) and history[k + 1].stalled
    mean, cov = predict(
        base.mean, base.cov, relative(base.odo, odo_ts), ts - base.stamp_s, setup.filter,
        stalled,
    )  # fmt: skip
    if sigma_xy > 0.0 or sigma_theta > 0.0:
        cov = _flat(_mat(cov) + np.diag([sigma_xy**2, sigma_xy**2, sigma_theta**2, 0.0]))
    sweep = Sweep(offsets - mean_offset, _velocity_at(history, k))
    returns = scan_points_in_robot_frame(
        scan.range_m, scan.angle_rad, setup.mount, setup.lines, sweep
    )
    segments = extract_lines(
        scan.range_m, scan.angle_rad, setup.mount, setup.lines, sweep, points=returns
    )
    points = returns[0]
    outcome = _correct_at(_AtScan(mean, cov, odo_ts, segments, points, ts), state, setup)
    mean, cov = outcome.mean, outcome.cov
    replayed = [_Entry(ts, odo_ts, mean, cov, stalled)]
    prev_odo, prev_s = odo_ts, ts
    for e in history[k + 1 :]:
        mean, cov = predict(
            mean, cov, relative(prev_odo, e.odo), e.stamp_s - prev_s, setup.filter, e.stalled
        )
        replayed.append(_Entry(e.stamp_s, e.odo, mean, cov, e.stalled))
        prev_odo, prev_s = e.odo, e.stamp_s
    # A scan at an odometry reading's instant replaces that reading's entry.
    kept = history[:k] if base.stamp_s == ts else history[: k + 1]
    return replace(outcome.state, history=(*kept, *replayed), last_scan_s=scan.stamp_s)


def _velocity_at(history: tuple[_Entry, ...], k: int) -> tuple[float, float, float]:
    """The odometry's velocity over the interval after entry k (the last one's past the
    newest entry)."""
    return _rate(history, k + 1) if k + 1 < len(history) else _rate(history, k)


def step(
    odometry: OdometryReading | None,
    scan: LaserScan | None,
    state: Localizer,
    setup: LocalizationSetup,
) -> tuple[LocalizationEstimate, Localizer]:
    """One cycle: the newest odometry (if newer), then the newest scan (if newer) at its
    measuring time. The estimate is for the newest odometry instant (or the scan's, when the
    scan is newer)."""
    if odometry is not None:
        state = predict_odometry(odometry, state, setup)
    if scan is not None and scan.stamp_s > state.last_scan_s:
        state = correct_scan(scan, state, setup)
    return state.estimate(), state


def _mirrored(e: _Entry) -> _Entry:
    x, y, th, k = e.mean
    j = np.diag([-1.0, -1.0, 1.0, 1.0])
    flipped = (-x, -y, wrap_angle(th + math.pi), k)
    return _Entry(e.stamp_s, e.odo, flipped, _flat(j @ _mat(e.cov) @ j))


def expected_goal_bearing(pose: Pose2D, opponent_goal: bool, geometry: FieldGeometry) -> float:
    """Where the centre of a goal's mouth lies, seen from `pose` (robot frame)."""
    x = geometry.half_length_m if opponent_goal else -geometry.half_length_m
    return wrap_angle(math.atan2(-pose.y_m, x - pose.x_m) - pose.theta_rad)


def pose_at(state: Localizer, stamp_s: float) -> tuple[Pose2D, Pose2D]:
    """The estimate and the odometry pose at `stamp_s` (within the history; clamped to it),
    the odometry interpolated between the readings around it."""
    history = state.history
    before = [i for i, e in enumerate(history) if e.stamp_s <= stamp_s]
    k = before[-1] if before else 0
    base = history[k]
    odo = base.odo
    if before and k + 1 < len(history):
        nxt = history[k + 1]
        odo = _interpolate(
            base.odo, nxt.odo, (stamp_s - base.stamp_s) / (nxt.stamp_s - base.stamp_s)
        )
    return _pose(base.mean).compose(relative(base.odo, odo)), odo


def apply_goal_cue(cue: GoalCue, state: Localizer, setup: LocalizationSetup) -> Localizer:
    """Settle the field's half with the camera: a goal of known colour at a known bearing.

    Each cue votes for the current half or for its mirror (when its bearing fits one better
    by `cue_margin_rad`); `cue_votes_needed` of the last `cue_window` votes for the mirror
    flip the estimate (and its history), as many for the current half make it certain.
    """
    p = setup.filter
    pose, odo = pose_at(state, cue.stamp_s)
    state = replace(state, last_cue=(cue, odo))
    if state.status is LocalizationStatus.LOST:
        return state  # kept for the relocalization; no vote on a pose known to be wrong
    here = abs(
        wrap_angle(cue.bearing_rad - expected_goal_bearing(pose, cue.opponent_goal, setup.geometry))
    )
    there = abs(
        wrap_angle(
            cue.bearing_rad - expected_goal_bearing(mirror(pose), cue.opponent_goal, setup.geometry)
        )
    )
    if abs(here - there) < p.cue_margin_rad:
        return state  # this cue cannot tell the halves apart
    votes = (*state.cue_votes, there < here)[-p.cue_window :]
    if sum(votes) >= p.cue_votes_needed:
        flipped = tuple(_mirrored(e) for e in state.history)
        tracked = None if state.last_tracked is None else mirror(state.last_tracked)
        return replace(
            state, history=flipped, half_certain=True, cue_votes=(), last_tracked=tracked
        )
    if len(votes) - sum(votes) >= p.cue_votes_needed:
        return replace(state, half_certain=True, cue_votes=votes)
    return replace(state, cue_votes=votes)

"""The ball as this robot's own cameras see it: a Kalman filter on position and velocity.

State (x, y, vx, vy) in the field frame. Prediction: constant velocity, slowed along the
velocity by the carpet's rolling deceleration, with white-acceleration process noise (a
kick, a bounce). Measurement: a sighting (robot frame, at its frame's time) put into the
field with the robot's pose; its noise is radial (along the line of sight, growing with
the square of the distance, as an image-to-floor mapping's does) and lateral (bearing),
plus the pose's own covariance propagated through the camera-to-field transform.

Outliers (CS Freiburg paired the filter with a coarse probability grid to catch them; this
is the documented equivalent, docs/worldmodel.md): a sighting is fed to the filter only if
it passes a chi-square gate on the innovation. A sighting that fails it starts (or feeds) a
*candidate* filter; when `reacquire_hits` gated-out sightings in a row agree with the
candidate, the candidate replaces the track (the ball was kicked, or the track was wrong).
One stray sighting is rejected and costs nothing; a real jump costs a few frames. A track
with no accepted sighting for `stale_s` takes the next sighting as a fresh start (the ball
may be anywhere by then), its velocity starting from the one that rolls the ball from the
old track's last position to that sighting (a two-point start over the long baseline; as
broad as a new track's: it may have bounced), and after `lost_s` the ball is lost: no
estimate at all.

The step is pure: the track goes in and the new one comes out (docs/architecture.md).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from csfd.model.geometry import Point, Pose2D, wrap_angle
from csfd.model.sensing import BallSighting
from csfd.model.world import BallEstimate, PoseEstimate

FloatArray = npt.NDArray[np.float64]

# A sighting older than this (its frame's time against the cycle's) is not taken in: the
# cameras deliver at 30 Hz, and a frame this old belongs to a camera that has stalled.
BALL_MAX_AGE_S = 0.5
# Two cycles' poses further apart than a robot can move (m/s, rad/s) are a jump of the
# localizer, not motion: a frame's pose is then not interpolated between them.
MAX_POSE_SPEED_M_S = 3.0
MAX_POSE_TURN_RAD_S = 8.0


@dataclass(frozen=True, slots=True)
class BallTrackParams:
    """The ball filter's numbers (docs/reference/soccer.md 2.2 for where they come from)."""

    # White acceleration: what the rolling model leaves out (the carpet's unevenness, spin,
    # its deceleration known to 0.3-0.5 m/s^2). Kicks and bounces are jumps the gate and the
    # candidate catch, not noise: at 2 m/s^2 the filter forgot a rolling ball's velocity
    # within a few frames (csfd bench worldmodel, docs/worldmodel.md).
    accel_sigma_m_s2: float = 0.5
    rolling_decel_m_s2: float = 0.4  # the carpet slows a rolling ball
    # The camera's error (above the synthetic camera model's, for the real pipeline):
    # radial sigma = base + per_m2 * d^2, lateral sigma = base + per_m * d.
    radial_sigma_m: float = 0.02
    radial_sigma_per_m2: float = 0.005
    lateral_sigma_m: float = 0.01
    lateral_sigma_per_m: float = 0.01
    gate_d2: float = 9.21  # chi-square, 2 degrees of freedom, 99 %
    reacquire_hits: int = 2  # gated-out sightings in a row that move the track
    stale_s: float = 0.5  # no accepted sighting this long: the next one starts afresh
    lost_s: float = 2.0  # no accepted sighting this long: the ball is lost
    unseen_decay_s: float = 0.5  # unseen, the reported velocity fades to 0 over this
    initial_speed_sigma_m_s: float = 1.5  # a new track's velocity is unknown
    still_speed_m_s: float = 0.2  # slower than this is reported as lying still
    max_speed_m_s: float = 10.0  # faster is a glitch: the velocity is clipped


DEFAULT_PARAMS = BallTrackParams()


# Arrays have no useful equality; a track is compared by identity.
@dataclass(frozen=True, slots=True, eq=False)
class Filter:
    """One Kalman filter: mean (x, y, vx, vy) and covariance, at `stamp_s`."""

    mean: FloatArray
    cov: FloatArray
    stamp_s: float
    hits: int = 1


@dataclass(frozen=True, slots=True, eq=False)
class BallTrack:
    """The ball filter's memory between cycles."""

    filter: Filter | None = None  # None: no ball (never seen, or lost)
    candidate: Filter | None = None  # gated-out sightings that agree with each other
    last_accepted_s: float = -math.inf  # the last sighting the filter took (frame time)
    last_frame_s: float = -math.inf  # the newest sighting looked at (never twice)
    rejected: int = 0  # sightings gated out (for status)
    last_pose: PoseEstimate | None = None  # the previous cycle's pose (frames between)

    def estimate(
        self, now_s: float, params: BallTrackParams = DEFAULT_PARAMS
    ) -> BallEstimate | None:
        """The ball predicted to `now_s`, or None when there is none or it is lost. Its
        stamp is the frame time of the last sighting taken (how old the knowledge is, for
        behaviour); position and velocity are those at `now_s`.

        Unseen, the velocity fades to zero over `unseen_decay_s` (so the ball travels at
        most half a decay time's worth of its speed): in a match an unseen ball has mostly
        been touched, kicked or bounced, and a prediction along the old velocity for the
        seconds until it is lost ran metres off (the covariance still grows as if not)."""
        f = self.filter
        if f is None or now_s - self.last_accepted_s > params.lost_s:
            return None
        now_s = max(now_s, f.stamp_s)
        unseen = now_s - f.stamp_s
        tau = params.unseen_decay_s
        travel_s = unseen - unseen * unseen / (2 * tau) if unseen < tau else tau / 2
        moved = predict(f, f.stamp_s + travel_s, params)
        spread = predict(f, now_s, params)
        left = max(0.0, 1.0 - unseen / tau)
        mean = np.array([moved.mean[0], moved.mean[1], left * moved.mean[2], left * moved.mean[3]])
        b = to_estimate(Filter(mean, spread.cov, now_s, f.hits), params)
        return replace(b, stamp_s=self.last_accepted_s)

    def own_sighting(
        self, now_s: float, params: BallTrackParams = DEFAULT_PARAMS
    ) -> BallEstimate | None:
        """What this robot itself sensed, for its teammates: the filter at its last accepted
        sighting (stamped with that frame's time), or None when it has not seen the ball
        for `stale_s`. Never a prediction past the last sighting, never a teammate's ball."""
        f = self.filter
        if f is None or now_s - self.last_accepted_s > params.stale_s:
            return None
        return to_estimate(f, params)


def measurement(
    sighting: BallSighting, pose: PoseEstimate, params: BallTrackParams = DEFAULT_PARAMS
) -> tuple[FloatArray, FloatArray]:
    """The sighting in the field frame and its covariance (the camera's error along and
    across the line of sight, plus the pose's covariance through the transform's Jacobian)."""
    p = pose.pose
    c, s = math.cos(p.theta_rad), math.sin(p.theta_rad)
    mx, my = sighting.position.x_m, sighting.position.y_m
    z = np.array([p.x_m + c * mx - s * my, p.y_m + s * mx + c * my])
    d = math.hypot(mx, my)
    radial = params.radial_sigma_m + params.radial_sigma_per_m2 * d * d
    lateral = params.lateral_sigma_m + params.lateral_sigma_per_m * d
    bearing = math.atan2(my, mx) + p.theta_rad
    u = np.array([math.cos(bearing), math.sin(bearing)])
    n = np.array([-u[1], u[0]])
    r_cam = radial**2 * np.outer(u, u) + lateral**2 * np.outer(n, n)
    # d(field point) / d(x, y, theta): identity for the position, the rotated offset turned
    # by 90 degrees for the heading.
    jac = np.array([[1.0, 0.0, -s * mx - c * my], [0.0, 1.0, c * mx - s * my]])
    pose_cov = np.array(pose.covariance_3x3, dtype=float).reshape(3, 3)
    return z, r_cam + jac @ pose_cov @ jac.T


def roll(
    x: float, y: float, vx: float, vy: float, dt_s: float, decel_m_s2: float
) -> tuple[float, float, float, float]:
    """A ball at (x, y) rolling at (vx, vy), `dt_s` later: slowed along its velocity by the
    carpet until it stops."""
    speed = math.hypot(vx, vy)
    if speed <= 0.0 or dt_s <= 0.0:
        return x, y, vx, vy
    t_roll = min(dt_s, speed / decel_m_s2)
    travel = speed * t_roll - 0.5 * decel_m_s2 * t_roll * t_roll
    left = max(0.0, speed - decel_m_s2 * dt_s)
    ux, uy = vx / speed, vy / speed
    return x + ux * travel, y + uy * travel, ux * left, uy * left


def constant_velocity(dt_s: float, accel_sigma_m_s2: float) -> tuple[FloatArray, FloatArray]:
    """The transition and process noise of (x, y, vx, vy) over `dt_s` under white
    acceleration of `accel_sigma_m_s2` per axis (written out: this runs for every track
    in every cycle)."""
    q = accel_sigma_m_s2 * accel_sigma_m_s2
    a, b, c = dt_s**4 / 4 * q, dt_s**3 / 2 * q, dt_s * dt_s * q
    fm = np.array([[1.0, 0, dt_s, 0], [0, 1.0, 0, dt_s], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])
    qm = np.array([[a, 0, b, 0], [0, a, 0, b], [b, 0, c, 0], [0, b, 0, c]])
    return fm, qm


def predict(f: Filter, t_s: float, params: BallTrackParams = DEFAULT_PARAMS) -> Filter:
    """The filter at `t_s` (no later than now): constant velocity, slowed by rolling."""
    dt = t_s - f.stamp_s
    if dt <= 0.0:
        return f
    x, y, vx, vy = (float(v) for v in f.mean)
    mean = np.array(roll(x, y, vx, vy, dt, params.rolling_decel_m_s2))
    fm, qm = constant_velocity(dt, params.accel_sigma_m_s2)
    return Filter(mean, fm @ f.cov @ fm.T + qm, t_s, f.hits)


_H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])


def innovation_d2(f: Filter, z: FloatArray, r: FloatArray) -> float:
    """The squared Mahalanobis distance of a measurement from the filter's position."""
    nu = z - f.mean[:2]
    s = f.cov[:2, :2] + r
    return float(nu @ np.linalg.solve(s, nu))


def update(
    f: Filter, z: FloatArray, r: FloatArray, params: BallTrackParams = DEFAULT_PARAMS
) -> Filter:
    """The filter after one position measurement (Joseph form: stays symmetric, positive)."""
    s = f.cov[:2, :2] + r
    k = np.linalg.solve(s, _H @ f.cov).T  # P H^T S^-1, S symmetric
    mean = f.mean + k @ (z - f.mean[:2])
    a = np.eye(4) - k @ _H
    cov = a @ f.cov @ a.T + k @ r @ k.T
    speed = math.hypot(mean[2], mean[3])
    if speed > params.max_speed_m_s:
        mean[2:] *= params.max_speed_m_s / speed
    return Filter(mean, cov, f.stamp_s, f.hits + 1)


def start(
    z: FloatArray,
    r: FloatArray,
    t_s: float,
    params: BallTrackParams = DEFAULT_PARAMS,
    velocity: tuple[float, float] = (0.0, 0.0),
) -> Filter:
    """A new filter at a sighting: its position; its velocity unknown (`velocity`, zero
    unless an older track suggests one, within `initial_speed_sigma_m_s`)."""
    cov = np.zeros((4, 4))
    cov[:2, :2] = r
    cov[2, 2] = cov[3, 3] = params.initial_speed_sigma_m_s**2
    return Filter(np.array([z[0], z[1], velocity[0], velocity[1]]), cov, t_s)


def baseline_velocity(
    f: Filter, z: FloatArray, t_s: float, params: BallTrackParams = DEFAULT_PARAMS
) -> tuple[float, float]:
    """The velocity at `t_s` of a ball that rolled freely (slowed by the carpet) from the
    filter's position at its stamp to `z`: its mean speed over the interval less half the
    deceleration's loss, along the line between them (0 if it would have stopped)."""
    dt = t_s - f.stamp_s
    dx, dy = float(z[0] - f.mean[0]), float(z[1] - f.mean[1])
    travel = math.hypot(dx, dy)
    if dt <= 0.0 or travel <= 0.0:
        return 0.0, 0.0
    speed = travel / dt - 0.5 * params.rolling_decel_m_s2 * dt
    speed = min(max(speed, 0.0), params.max_speed_m_s)
    return speed * dx / travel, speed * dy / travel


def to_estimate(f: Filter, params: BallTrackParams = DEFAULT_PARAMS) -> BallEstimate:
    """The filter as the world model's value: position, velocity (zero below
    `still_speed_m_s`: a lying ball does not creep), the larger axis of its 1-sigma ellipse
    and its covariance."""
    x, y, vx, vy = (float(v) for v in f.mean)
    if math.hypot(vx, vy) < params.still_speed_m_s:
        vx = vy = 0.0
    p = f.cov[:2, :2]
    sigma = math.sqrt(max(float(np.linalg.eigvalsh(p)[-1]), 0.0))
    cov = (float(p[0, 0]), float(p[0, 1]), float(p[1, 0]), float(p[1, 1]))
    return BallEstimate(Point(x, y), vx, vy, sigma, f.stamp_s, cov)


def _take(
    track: BallTrack, z: FloatArray, r: FloatArray, t_s: float, params: BallTrackParams
) -> BallTrack:
    """The track after one sighting (field frame) at frame time `t_s`."""
    f = track.filter
    if f is None:
        return BallTrack(start(z, r, t_s, params), None, t_s, t_s, track.rejected)
    if t_s - track.last_accepted_s > params.stale_s:
        # Afresh at the sighting, with a two-point start over the long baseline: the
        # velocity that rolls the ball from the old track's last position to this sighting
        # as the prior. A ball seen again mostly rolled on; restarting at zero (or at the
        # old track's velocity, which fades unseen) a one-sighting track's velocity was
        # the own filter's largest error in csfd bench worldmodel.
        fresh = start(z, r, t_s, params, baseline_velocity(f, z, t_s, params))
        return BallTrack(fresh, None, t_s, t_s, track.rejected)
    predicted = predict(f, t_s, params)
    if innovation_d2(predicted, z, r) <= params.gate_d2:
        return BallTrack(update(predicted, z, r, params), None, t_s, t_s, track.rejected)
    # Gated out: an outlier, or the ball has jumped (a kick); the candidate decides.
    c = track.candidate
    if c is not None:
        c = predict(c, t_s, params)
    if c is not None and innovation_d2(c, z, r) <= params.gate_d2:
        c = update(c, z, r, params)
    else:
        c = start(z, r, t_s, params)
    if c.hits >= params.reacquire_hits:
        return BallTrack(c, None, t_s, t_s, track.rejected + 1)
    return BallTrack(f, c, track.last_accepted_s, t_s, track.rejected + 1)


def pose_at(pose: PoseEstimate, t_s: float, motion: tuple[float, float]) -> PoseEstimate:
    """The pose at `t_s` (a frame's time, before the pose's stamp), moved back along the
    robot's motion (v m/s, omega rad/s): a robot turning at 2 rad/s has turned 4 degrees
    since a frame 33 ms old, 14 cm at 2 m."""
    dt = pose.stamp_s - t_s
    v, omega = motion
    if dt <= 0.0 or (v == 0.0 and omega == 0.0):
        return pose
    p = pose.pose
    theta = p.theta_rad - omega * dt
    mid = 0.5 * (p.theta_rad + theta)
    back = Pose2D(p.x_m - v * dt * math.cos(mid), p.y_m - v * dt * math.sin(mid), theta)
    return replace(pose, pose=back, stamp_s=t_s)


def pose_between(
    before: PoseEstimate, after: PoseEstimate, t_s: float, motion: tuple[float, float]
) -> PoseEstimate:
    """The pose at `t_s` (a frame's time) from two cycles' poses: interpolated between them
    (extrapolated for a frame before the earlier one), as the robot really moved. The last
    command (`motion`, see pose_at) is what the robot was told, not what it did: turning up
    to 3 rad/s from standing it has turned far less than the command says, and a 67 ms old
    frame put into the field along the command was 19 cm off at 1 m (csfd bench
    worldmodel). Without an earlier pose, or across a jump of the localizer, along
    `motion`."""
    dt = after.stamp_s - before.stamp_s
    a, b = before.pose, after.pose
    turn = wrap_angle(b.theta_rad - a.theta_rad)
    if (
        dt <= 0.0
        or math.hypot(b.x_m - a.x_m, b.y_m - a.y_m) > MAX_POSE_SPEED_M_S * dt
        or abs(turn) > MAX_POSE_TURN_RAD_S * dt
    ):
        return pose_at(after, t_s, motion)
    if t_s >= after.stamp_s:
        return after
    k = (t_s - after.stamp_s) / dt  # <= 0: back from `after`
    at = Pose2D(b.x_m + k * (b.x_m - a.x_m), b.y_m + k * (b.y_m - a.y_m), b.theta_rad + k * turn)
    return replace(after, pose=at, stamp_s=t_s)


def step(
    track: BallTrack,
    sightings: Sequence[BallSighting],
    pose: PoseEstimate,
    now_s: float,
    params: BallTrackParams = DEFAULT_PARAMS,
    *,
    motion: tuple[float, float] = (0.0, 0.0),
) -> tuple[BallTrack, BallEstimate | None]:
    """Take this cycle's new sightings (in frame order; one already taken, or older than
    BALL_MAX_AGE_S, is left out) and return the new track and the ball predicted to now.

    A sighting is in the robot frame of its frame's moment; the pose at that moment is
    interpolated between the previous cycle's pose and `pose` (the cycle's), or `pose` is
    moved back along `motion`, the robot's last command (v, omega), when there is no
    previous one (see pose_between)."""
    fresh = sorted(
        (
            s
            for s in sightings
            if s.stamp_s > track.last_frame_s and now_s - s.stamp_s <= BALL_MAX_AGE_S
        ),
        key=lambda s: s.stamp_s,
    )
    before = track.last_pose
    for s in fresh:
        at = (
            pose_at(pose, s.stamp_s, motion)
            if before is None
            else pose_between(before, pose, s.stamp_s, motion)
        )
        z, r = measurement(s, at, params)
        track = _take(track, z, r, s.stamp_s, params)
    if track.filter is not None and now_s - track.last_accepted_s > params.lost_s:
        track = replace(track, filter=None, candidate=None)
    if before is None or pose.stamp_s > before.stamp_s:
        track = replace(track, last_pose=pose)
    return track, track.estimate(now_s, params)

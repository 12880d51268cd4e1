"""The own ball filter on scripted trajectories: rolling, out of view, lost, an outlier, a
kick, and the measurement model (distance and the pose's uncertainty)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from csfd.model.geometry import Point, Pose2D
from csfd.model.sensing import BallSighting
from csfd.model.world import BallEstimate, PoseEstimate
from csfd.modeling.ball import (
    BALL_MAX_AGE_S,
    DEFAULT_PARAMS,
    BallTrack,
    measurement,
    step,
)

FRAME_S = 1.0 / 30.0
CYCLE_S = 0.1
DECEL = DEFAULT_PARAMS.rolling_decel_m_s2


def _pose(t: float, sigma_theta: float = 0.01) -> PoseEstimate:
    return PoseEstimate(Pose2D(-3.0, -1.0, 0.3), 0.02, sigma_theta, t)


def _rolling(t: float, p0: tuple[float, float], v0: tuple[float, float]) -> tuple[Point, Point]:
    """A ball rolling from p0 at v0 at t=0, slowed by the carpet: position and velocity."""
    speed = math.hypot(*v0)
    ux, uy = v0[0] / speed, v0[1] / speed
    tr = min(t, speed / DECEL)
    s = speed * tr - 0.5 * DECEL * tr * tr
    left = max(0.0, speed - DECEL * t)
    return Point(p0[0] + ux * s, p0[1] + uy * s), Point(ux * left, uy * left)


def _sighting(pose: PoseEstimate, ball: Point, t: float, rng: np.random.Generator) -> BallSighting:
    local = pose.pose.to_local(ball)
    d = math.hypot(local.x_m, local.y_m)
    # The synthetic camera's noise (csfd.sim.camera_model): radial growing with d^2.
    radial = d + rng.normal(0.0, 0.003 + 0.0022 * d * d)
    bearing = math.atan2(local.y_m, local.x_m) + rng.normal(0.0, math.radians(0.25))
    return BallSighting(Point(radial * math.cos(bearing), radial * math.sin(bearing)), radial, t)


Truth = Callable[[float], tuple[Point, Point]]
Estimates = list[tuple[float, BallEstimate | None]]


def _run(
    track: BallTrack, t0: float, t1: float, truth: Truth, rng: np.random.Generator,
    seen: bool = True,
) -> tuple[BallTrack, Estimates]:  # fmt: skip
    """Cycles from t0 to t1: three frames per cycle while `seen`; the estimates per cycle."""
    out: Estimates = []
    t = t0
    while t < t1 - 1e-9:
        t += CYCLE_S
        pose = _pose(t)
        frames = [t - k * FRAME_S for k in (2, 1, 0)]
        sightings = [_sighting(pose, truth(f)[0], f, rng) for f in frames] if seen else []
        track, est = step(track, sightings, pose, t)
        out.append((t, est))
    return track, out


def test_a_rolling_ball_is_tracked_with_its_velocity() -> None:
    rng = np.random.default_rng(1)

    def truth(t: float) -> tuple[Point, Point]:
        return _rolling(t, (-1.5, -0.5), (1.5, 0.8))

    track, out = _run(BallTrack(), 0.0, 3.0, truth, rng)
    errors, verrors = [], []
    for t, est in out[5:]:  # after half a second to settle
        assert est is not None
        p, v = truth(t)
        errors.append(est.position.distance_to(p))
        verrors.append(math.hypot(est.vx_m_s - v.x_m, est.vy_m_s - v.y_m))
    assert math.sqrt(np.mean(np.square(errors))) < 0.03
    assert math.sqrt(np.mean(np.square(verrors))) < 0.15
    assert track.rejected == 0


def test_out_of_view_the_ball_is_predicted_then_lost() -> None:
    rng = np.random.default_rng(2)

    def truth(t: float) -> tuple[Point, Point]:
        return _rolling(t, (-2.0, -1.0), (1.0, 0.0))

    track, out = _run(BallTrack(), 0.0, 1.0, truth, rng)
    last_seen = out[-1][1]
    assert last_seen is not None
    # Out of view: the estimate goes on along the velocity, which fades to zero over
    # unseen_decay_s (an unseen ball in a match has mostly been touched), ...
    track, out = _run(track, 1.0, 1.5, truth, rng, seen=False)
    t, est = out[-1]
    assert est is not None
    speed = math.hypot(last_seen.vx_m_s, last_seen.vy_m_s)
    travel = est.position.x_m - last_seen.position.x_m
    assert travel == pytest.approx(speed * DEFAULT_PARAMS.unseen_decay_s / 2, abs=0.03)
    assert est.position.distance_to(truth(t)[0]) < 0.15
    # ... then stands. Not seen for more than stale_s: nothing to tell teammates, but still
    # an estimate ...
    track, out = _run(track, 1.5, 2.9, truth, rng, seen=False)
    later = out[-1][1]
    assert later is not None
    assert later.position.distance_to(est.position) < 0.01
    assert (later.vx_m_s, later.vy_m_s) == (0.0, 0.0)
    assert track.own_sighting(out[-1][0]) is None
    assert later.sigma_m > est.sigma_m  # ... that grows more uncertain
    # ... until lost_s after the last sighting: no ball at all.
    track, out = _run(track, 2.9, 3.2, truth, rng, seen=False)
    assert out[-1][1] is None
    assert track.filter is None
    assert track.estimate(3.2) is None


def test_a_single_outlier_is_rejected() -> None:
    rng = np.random.default_rng(3)

    def truth(t: float) -> tuple[Point, Point]:
        return Point(-1.0, -0.5), Point(0.0, 0.0)

    track, _ = _run(BallTrack(), 0.0, 1.0, truth, rng)
    pose = _pose(1.1)
    stray = BallSighting(pose.pose.to_local(Point(1.0, 1.0)), 4.0, 1.05)
    track, est = step(track, [stray], pose, 1.1)
    assert track.rejected == 1
    assert est is not None
    assert est.position.distance_to(Point(-1.0, -0.5)) < 0.03
    # The next real sightings are taken as before: the stray left nothing behind.
    track, out = _run(track, 1.1, 1.5, truth, rng)
    assert out[-1][1] is not None
    assert out[-1][1].position.distance_to(Point(-1.0, -0.5)) < 0.03
    assert track.rejected == 1


def test_a_kicked_ball_is_reacquired_within_a_few_frames() -> None:
    rng = np.random.default_rng(4)

    def truth(t: float) -> tuple[Point, Point]:
        if t < 1.0:
            return Point(-1.5, -0.5), Point(0.0, 0.0)
        return _rolling(t - 1.0, (-1.5, -0.5), (3.0, 1.0))

    track, out = _run(BallTrack(), 0.0, 1.5, truth, rng)
    t, est = out[-1]
    assert est is not None
    p, v = truth(t)
    assert est.position.distance_to(p) < 0.1
    assert math.hypot(est.vx_m_s - v.x_m, est.vy_m_s - v.y_m) < 0.5


def test_a_sighting_is_taken_once_and_an_old_one_not_at_all() -> None:
    pose = _pose(10.0)
    s = BallSighting(Point(1.0, 0.0), 1.0, 9.95)
    track, _ = step(BallTrack(), [s], pose, 10.0)
    again, _ = step(track, [s], pose, 10.1)
    assert again.filter is not None
    assert track.filter is not None
    assert again.filter.hits == track.filter.hits == 1
    old = BallSighting(Point(1.0, 0.0), 1.0, 10.0 - BALL_MAX_AGE_S - 0.01)
    none, est = step(BallTrack(), [old], pose, 10.0)
    assert none.filter is None
    assert est is None


def test_the_sighting_goes_into_the_field_with_the_pose() -> None:
    pose = PoseEstimate(Pose2D(1.0, 1.0, math.pi / 2), 0.05, 0.0, 10.0)
    z, _ = measurement(BallSighting(Point(1.0, 0.0), 1.0, 9.9), pose)
    assert z == pytest.approx([1.0, 2.0])


def test_measurement_noise_grows_with_distance_and_the_pose_uncertainty() -> None:
    sharp = PoseEstimate(Pose2D(0.0, 0.0, 0.0), 0.0, 0.0, 0.0)
    near = measurement(BallSighting(Point(1.0, 0.0), 1.0, 0.0), sharp)[1]
    far = measurement(BallSighting(Point(3.0, 0.0), 3.0, 0.0), sharp)[1]
    # Straight ahead: x is along the line of sight, y across it.
    p = DEFAULT_PARAMS
    assert far[0, 0] == pytest.approx((p.radial_sigma_m + p.radial_sigma_per_m2 * 9) ** 2)
    assert far[1, 1] == pytest.approx((p.lateral_sigma_m + p.lateral_sigma_per_m * 3) ** 2)
    assert far[0, 0] > near[0, 0]
    assert far[1, 1] > near[1, 1]
    # The heading's uncertainty moves a ball 3 m ahead sideways by 3 m per radian.
    turned = PoseEstimate(Pose2D(0.0, 0.0, 0.0), 0.05, 0.02, 0.0)
    blurred = measurement(BallSighting(Point(3.0, 0.0), 3.0, 0.0), turned)[1]
    assert blurred[1, 1] - far[1, 1] == pytest.approx(0.05**2 + (3 * 0.02) ** 2)
    assert blurred[0, 0] - far[0, 0] == pytest.approx(0.05**2)


def test_a_ball_seen_again_after_a_spell_unseen_keeps_its_velocity_as_a_prior() -> None:
    """Unseen for longer than stale_s the track starts afresh at the next sighting; its
    velocity starts from the old track's (broad), not from zero: in csfd bench worldmodel
    the tracks restarted at zero velocity while the ball rolled on carried most of the own
    filter's velocity error. A ball that turned while unseen is followed all the same."""
    rng = np.random.default_rng(7)

    def straight(t: float) -> tuple[Point, Point]:
        return _rolling(t, (-2.5, -1.2), (1.2, 0.4))

    track, _ = _run(BallTrack(), 0.0, 1.0, straight, rng)
    track, _ = _run(track, 1.0, 1.8, straight, rng, seen=False)  # past stale_s
    t = 1.9  # one sighting, the first again
    pose = _pose(t)
    track, est = step(track, [_sighting(pose, straight(t)[0], t, rng)], pose, t)
    assert est is not None
    v = straight(t)[1]
    assert math.hypot(v.x_m, v.y_m) > 0.4
    assert math.hypot(est.vx_m_s - v.x_m, est.vy_m_s - v.y_m) < 0.15

    def turned(t: float) -> tuple[Point, Point]:
        # Bounced while unseen: from 1.4 s on the same speed the other way along y.
        if t < 1.4:
            return straight(t)
        p, v = straight(1.4)
        q, w = _rolling(t - 1.4, (p.x_m, p.y_m), (v.x_m, -v.y_m))
        return q, w

    track, _ = _run(BallTrack(), 0.0, 1.0, turned, rng)
    track, _ = _run(track, 1.0, 1.8, turned, rng, seen=False)
    track, out = _run(track, 1.8, 2.4, turned, rng)
    t, est = out[-1]
    assert est is not None
    v = turned(t)[1]
    assert math.hypot(est.vx_m_s - v.x_m, est.vy_m_s - v.y_m) < 0.25

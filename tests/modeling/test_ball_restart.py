"""A ball glimpsed, out of view, then seen again: the restarted track's velocity comes from
the long baseline between the old track's last position and the new sighting (a two-point
start), not from the glimpse's poorly known velocity."""

from __future__ import annotations

import math

import numpy as np

from csfd.model.geometry import Point
from csfd.modeling.ball import BallTrack, baseline_velocity, start, step
from tests.modeling.test_ball import FRAME_S, _pose, _rolling, _sighting


def _truth(t: float) -> tuple[Point, Point]:
    return _rolling(t, (-2.0, -1.0), (1.6, 0.6))


def test_a_glimpsed_ball_seen_again_gets_its_velocity_from_the_long_baseline() -> None:
    errors = []
    for seed in range(10):
        rng = np.random.default_rng(seed)
        track = BallTrack()
        for k in range(3):  # a glimpse: three frames (a tenth of a second)
            t = k * FRAME_S
            pose = _pose(t)
            track, _ = step(track, [_sighting(pose, _truth(t)[0], t, rng)], pose, t)
        assert track.filter is not None
        assert track.filter.hits == 3
        t = 0.9  # out of view past stale_s; then one sighting
        pose = _pose(t)
        track, est = step(track, [_sighting(pose, _truth(t)[0], t, rng)], pose, t)
        assert est is not None
        assert track.filter is not None
        assert track.filter.hits == 1  # a fresh start
        v = _truth(t)[1]
        errors.append(math.hypot(est.vx_m_s - v.x_m, est.vy_m_s - v.y_m))
    # 1.5 m/s at 0.9 s: the glimpse's velocity (three frames) was off by about half a
    # metre per second; 0.9 s of baseline at a few cm of sighting error is a tenth of that.
    assert max(errors) <= 0.15


def test_the_baseline_velocity_rolls_the_ball_to_the_sighting() -> None:
    p0, t0 = (0.5, -0.5), 2.0
    f = start(np.array(p0), np.eye(2) * 1e-4, t0)
    for dt, v0 in ((0.6, (1.2, -0.9)), (1.0, (0.0, 2.0))):
        q, v = _rolling(dt, p0, v0)
        vx, vy = baseline_velocity(f, np.array([q.x_m, q.y_m]), t0 + dt)
        assert math.isclose(vx, v.x_m, abs_tol=1e-9)
        assert math.isclose(vy, v.y_m, abs_tol=1e-9)
    # A ball that would have stopped on the way lies still; no time, no velocity.
    assert baseline_velocity(f, np.array([0.6, -0.5]), t0 + 2.0) == (0.0, 0.0)
    assert baseline_velocity(f, np.array([0.6, -0.5]), t0) == (0.0, 0.0)

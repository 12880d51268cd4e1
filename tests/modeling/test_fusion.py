"""The team's ball: a wrong one outvoted, a robot blind to the ball told by its teammates,
the message's flight and age accounted for."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from csfd.model.geometry import Point
from csfd.model.world import BallEstimate
from csfd.modeling.fusion import DEFAULT_FUSION, Vote, agree, step

NOW = 50.0


def _ball(x: float, y: float, sigma: float = 0.05, age: float = 0.0, vx: float = 0.0,
          vy: float = 0.0) -> BallEstimate:  # fmt: skip
    return BallEstimate(Point(x, y), vx, vy, sigma, NOW - age)


def test_a_teammates_wrong_ball_is_outvoted() -> None:
    own = _ball(1.0, 0.0)
    mates = [("bravo", _ball(1.03, 0.02)), ("charlie", _ball(3.0, 2.0, sigma=0.03))]
    fused = step("alpha", own, mates, NOW)
    assert fused is not None
    assert fused.used == ("alpha", "bravo")
    assert fused.rejected == ("charlie",)
    assert fused.ball.position.distance_to(Point(1.015, 0.01)) < 0.02


def test_our_own_wrong_ball_is_outvoted_when_two_teammates_agree() -> None:
    own = _ball(-2.0, 1.0, sigma=0.02)
    mates = [("bravo", _ball(1.0, 0.0)), ("charlie", _ball(1.04, -0.02))]
    fused = step("alpha", own, mates, NOW)
    assert fused is not None
    assert fused.rejected == ("alpha",)
    assert fused.ball.position.distance_to(Point(1.0, 0.0)) < 0.05


def test_two_that_disagree_keep_our_own() -> None:
    fused = step("alpha", _ball(1.0, 0.0, sigma=0.1), [("bravo", _ball(-1.0, 0.0, 0.02))], NOW)
    assert fused is not None
    assert fused.used == ("alpha",)
    assert fused.ball.position.distance_to(Point(1.0, 0.0)) < 1e-9


def test_agreeing_estimates_are_weighted_by_their_certainty() -> None:
    own = _ball(1.0, 0.0, sigma=0.02)
    fused = step("alpha", own, [("bravo", _ball(1.2, 0.0, sigma=0.2))], NOW)
    assert fused is not None
    assert fused.used == ("alpha", "bravo")
    # Weights 1/0.02^2 : 1/(0.2^2 + the latency's growth): within 1 cm of our own.
    assert fused.ball.position.x_m == pytest.approx(1.0, abs=0.01)
    assert fused.ball.sigma_m < 0.02


def test_a_robot_that_does_not_see_the_ball_knows_it_from_a_teammate() -> None:
    fused = step("alpha", None, [("bravo", _ball(0.5, -1.0))], NOW)
    assert fused is not None
    assert fused.used == ("bravo",)
    assert fused.ball.position.distance_to(Point(0.5, -1.0)) < 1e-9
    assert step("alpha", None, [], NOW) is None


def test_a_teammates_ball_is_predicted_over_its_age_and_flight() -> None:
    # Rolling at 2 m/s along x, sighted 0.1 s before it was received.
    mate = _ball(0.0, 0.0, age=0.1, vx=2.0)
    fused = step("alpha", None, [("bravo", mate)], NOW)
    assert fused is not None
    t = 0.1 + DEFAULT_FUSION.latency_s
    decel = DEFAULT_FUSION.rolling_decel_m_s2
    assert fused.ball.position.x_m == pytest.approx(2.0 * t - 0.5 * decel * t * t)
    assert fused.ball.vx_m_s == pytest.approx(2.0 - decel * t)
    assert fused.ball.stamp_s == pytest.approx(NOW - t)  # when it was sighted
    # Its uncertainty grew with the age and with the flight's spread at that speed.
    assert fused.ball.sigma_m > mate.sigma_m


def test_a_stale_teammate_ball_is_left_out() -> None:
    old = _ball(0.0, 0.0, age=DEFAULT_FUSION.max_age_s)  # plus the flight: too old
    assert step("alpha", None, [("bravo", old)], NOW) is None
    assert math.isfinite(DEFAULT_FUSION.max_age_s)


def test_our_own_prediction_of_a_ball_long_unseen_gives_way_to_a_teammates_sighting() -> None:
    guess = _ball(1.0, 0.0, sigma=0.05, age=DEFAULT_FUSION.max_age_s + 0.1)
    fused = step("alpha", guess, [("bravo", _ball(1.1, 0.0, sigma=0.2))], NOW)
    assert fused is not None
    assert fused.used == ("bravo",)
    # With nobody seeing the ball, our guess is all there is.
    alone = step("alpha", guess, [], NOW)
    assert alone is not None
    assert alone.used == ("alpha",)


def test_of_two_that_disagree_our_fresh_sighting_wins_else_the_more_certain() -> None:
    mate = ("bravo", _ball(-1.0, 0.0, sigma=0.02))
    fresh = step("alpha", _ball(1.0, 0.0, sigma=0.1), [mate], NOW)
    assert fresh is not None
    assert fresh.used == ("alpha",)
    older = step("alpha", _ball(1.0, 0.0, sigma=0.1, age=DEFAULT_FUSION.own_fresh_s + 0.1),
                 [mate], NOW)  # fmt: skip
    assert older is not None
    assert older.used == ("bravo",)


def _agree_by_solve(a: Vote, b: Vote, gate_d2: float) -> bool:
    """The gate as it was computed before the 2 x 2 solve was written out."""
    d = np.array(a.mean) - np.array(b.mean)
    s = np.array(a.cov).reshape(2, 2) + np.array(b.cov).reshape(2, 2)
    return float(d @ np.linalg.solve(s, d)) <= gate_d2


_XY = st.tuples(st.floats(-5.0, 5.0), st.floats(-3.0, 3.0))


@st.composite
def _votes(draw: st.DrawFn) -> Vote:
    sx, sy = draw(st.floats(0.01, 1.0)), draw(st.floats(0.01, 1.0))
    rho = draw(st.floats(-0.9, 0.9))
    c = rho * sx * sy
    return Vote("x", draw(_XY), (0.0, 0.0), (sx * sx, c, c, sy * sy), 0.0)


@settings(max_examples=200, deadline=None)
@given(a=_votes(), b=_votes(), gate=st.floats(0.5, 20.0))
def test_the_written_out_gate_agrees_with_the_solve(a: Vote, b: Vote, gate: float) -> None:
    d = np.array(a.mean) - np.array(b.mean)
    s = np.array(a.cov).reshape(2, 2) + np.array(b.cov).reshape(2, 2)
    d2 = float(d @ np.linalg.solve(s, d))
    if abs(d2 - gate) > 1e-9 * max(1.0, gate):  # not on the gate's edge, up to rounding
        assert agree(a, b, gate) == _agree_by_solve(a, b, gate)

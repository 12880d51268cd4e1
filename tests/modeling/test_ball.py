"""The ball: own sightings first, then the most certain teammate's; stale ones are no ball."""

from __future__ import annotations

import math

import pytest

from csfd.model.geometry import Point, Pose2D
from csfd.model.sensing import BallSighting
from csfd.model.world import BallEstimate, PoseEstimate
from csfd.modeling.ball import BALL_MAX_AGE_S, BALL_SIGMA_M, BALL_SIGMA_PER_M, step

POSE = PoseEstimate(Pose2D(1.0, 1.0, math.pi / 2), 0.05, 0.05, 10.0)


def test_our_freshest_sighting_goes_into_the_field_with_our_pose() -> None:
    old = BallSighting(Point(2.0, 0.0), 2.0, 9.8)
    new = BallSighting(Point(1.0, 0.0), 1.0, 9.9)  # one metre ahead = +y in the field
    ball = step([new, old], [], POSE, 10.0)
    assert ball is not None
    assert ball.position.x_m == pytest.approx(1.0)
    assert ball.position.y_m == pytest.approx(2.0)
    assert ball.stamp_s == 9.9
    assert ball.sigma_m == pytest.approx(BALL_SIGMA_M + BALL_SIGMA_PER_M * 1.0 + 0.05)


def test_without_our_own_the_most_certain_fresh_teammate_sighting() -> None:
    sure = BallEstimate(Point(0.0, 0.0), 0.0, 0.0, 0.05, 9.9)
    unsure = BallEstimate(Point(0.5, 0.0), 0.0, 0.0, 0.30, 9.9)
    surest_but_stale = BallEstimate(Point(3.0, 0.0), 0.0, 0.0, 0.01, 10.0 - BALL_MAX_AGE_S - 0.01)
    assert step([], [unsure, sure, surest_but_stale], POSE, 10.0) == sure


def test_a_stale_ball_is_no_ball() -> None:
    ours = BallSighting(Point(1.0, 0.0), 1.0, 10.0 - BALL_MAX_AGE_S - 0.01)
    theirs = BallEstimate(Point(0.5, 0.0), 0.0, 0.0, 0.1, 10.0 - BALL_MAX_AGE_S - 0.01)
    assert step([ours], [theirs], POSE, 10.0) is None
    # Our stale sighting does not hide a teammate's fresh one.
    fresh = BallEstimate(Point(0.5, 0.0), 0.0, 0.0, 0.1, 10.0 - BALL_MAX_AGE_S)
    assert step([ours], [fresh], POSE, 10.0) == fresh

"""Dead reckoning: the field pose from odometry, its age limit, drift and resets."""

from __future__ import annotations

import math

import pytest

from csfd.model.geometry import Pose2D
from csfd.model.sensing import OdometryReading
from csfd.modeling.odometry import (
    ODOMETRY_DRIFT_PER_M,
    ODOMETRY_MAX_AGE_S,
    START_SIGMA_XY_M,
    DeadReckoning,
    step,
)

START = Pose2D(-0.8, 0.5, math.pi / 2)


def _read(x: float, y: float, theta: float, stamp_s: float) -> OdometryReading:
    return OdometryReading(Pose2D(x, y, theta), stamp_s)


def test_the_first_reading_is_the_start_pose_wherever_the_odometry_frame_is() -> None:
    pose, state = step(_read(12.0, -3.0, 1.0, 5.0), DeadReckoning.starting_at(START), 5.0)
    assert pose is not None
    assert pose.pose == pytest.approx(START)
    assert pose.stamp_s == 5.0
    assert pose.sigma_xy_m == START_SIGMA_XY_M
    assert state.resets == 0


def test_motion_in_the_odometry_frame_moves_the_field_pose_in_the_robots_frame() -> None:
    state = DeadReckoning.starting_at(START)  # facing +y in the field
    _, state = step(_read(0.0, 0.0, 0.0, 0.0), state, 0.0)
    # 0.4 m forwards in odometry (its +x) is 0.4 m along the field's +y here.
    pose, state = step(_read(0.4, 0.0, 0.1, 0.1), state, 0.1)
    assert pose is not None
    assert pose.pose.x_m == pytest.approx(-0.8)
    assert pose.pose.y_m == pytest.approx(0.9)
    assert pose.pose.theta_rad == pytest.approx(math.pi / 2 + 0.1)
    assert pose.sigma_xy_m == pytest.approx(START_SIGMA_XY_M + ODOMETRY_DRIFT_PER_M * 0.4)
    assert state.driven_m == pytest.approx(0.4)


def test_odometry_older_than_its_limit_means_waiting_for_odometry() -> None:
    state = DeadReckoning.starting_at(START)
    reading = _read(0.0, 0.0, 0.0, 10.0)
    at_limit, moved = step(reading, state, 10.0 + ODOMETRY_MAX_AGE_S)
    assert at_limit is not None
    stale, kept = step(reading, moved, 10.0 + ODOMETRY_MAX_AGE_S + 0.01)
    assert stale is None
    assert kept is moved  # a stale reading changes nothing
    missing, kept = step(None, moved, 10.0)
    assert missing is None
    assert kept is moved


def test_a_jump_is_a_reset_the_pose_stays_and_the_jump_is_not_driven() -> None:
    state = DeadReckoning.starting_at(START)
    for k, x in enumerate((0.0, 0.3, 0.6)):
        before, state = step(_read(x, 0.0, 0.0, 0.1 * k), state, 0.1 * k)
    assert state.resets == 0
    # The base was power-cycled: its odometry starts again at zero.
    after, state = step(_read(0.0, 0.0, 0.0, 0.3), state, 0.3)
    assert before is not None
    assert after is not None
    assert after.pose == pytest.approx(before.pose)
    assert state.resets == 1
    assert state.driven_m == pytest.approx(0.6)
    # And it goes on from there.
    on, state = step(_read(0.2, 0.0, 0.0, 0.4), state, 0.4)
    assert on is not None
    assert on.pose.y_m == pytest.approx(before.pose.y_m + 0.2)

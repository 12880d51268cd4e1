"""haveBall from the ball sensor's DIGIN bit: its polarity, its age, and where a held ball
lies."""

from __future__ import annotations

import math

import pytest

from csfd.config import load_config
from csfd.model.geometry import Pose2D
from csfd.model.world import PoseEstimate
from csfd.modeling.have_ball import HAVE_BALL_MAX_AGE_S, held_ball, sensed
from tests.conftest import ETC

FIELD = load_config(ETC, "alpha").field


@pytest.mark.parametrize(
    ("digin", "bit", "active_low", "held"),
    [
        (0xFF, 0, True, False),  # idle high: no ball
        (0xFE, 0, True, True),  # bit 0 pulled low by the ball
        (0xFB, 2, True, True),
        (0xFB, 0, True, False),  # another input low: not ours
        (0x01, 0, False, True),  # an active-high sensor
        (0x00, 0, False, False),
    ],
)
def test_the_sensor_bit_and_its_polarity(
    digin: int, bit: int, active_low: bool, held: bool
) -> None:
    assert sensed(digin, 10.0, 10.05, bit, active_low=active_low) is held


def test_an_old_or_missing_sip_says_no_ball() -> None:
    assert sensed(0xFE, 10.0, 10.0 + HAVE_BALL_MAX_AGE_S - 0.01, 0, active_low=True)
    assert not sensed(0xFE, 10.0, 10.0 + HAVE_BALL_MAX_AGE_S + 0.01, 0, active_low=True)
    assert not sensed(None, 10.0, 10.0, 0, active_low=True)
    assert not sensed(0xFE, math.nan, 10.0, 0, active_low=True)


def test_a_held_ball_lies_in_front_of_the_robot_between_the_flippers() -> None:
    pose = PoseEstimate(Pose2D(1.0, -1.0, math.pi / 2), 0.02, 0.01, 5.0)
    ball = held_ball(pose, FIELD, 5.1)
    d = FIELD.robot_radius_m + FIELD.ball_radius_m
    assert ball.position.x_m == pytest.approx(1.0)
    assert ball.position.y_m - -1.0 == pytest.approx(d, abs=0.02)
    assert ball.stamp_s == 5.1
    assert 0.0 < ball.sigma_m < 0.1

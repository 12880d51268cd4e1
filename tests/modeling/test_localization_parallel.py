"""A lost robot that sees only the two side walls (facing along the field, the far end
beyond the laser's 8 m): the walls give its heading and y, continuity the x, and it is
found again with x as uncertain as continuity makes it, instead of staying lost."""

from __future__ import annotations

import math

from csfd.model.geometry import Pose2D, wrap_angle
from csfd.model.localization import LocalizationStatus
from csfd.model.sensing import LaserScan, OdometryReading
from csfd.modeling.localization.filter import Localizer, correct_scan, predict_odometry
from csfd.modeling.localization.lines import extract_lines
from tests.modeling.test_localization_filter import ORIGIN, SETUP
from tests.modeling.test_localization_lines import ANGLES, MOUNT, scan, world_with

TRUTH = Pose2D(-3.8, 0.3, 0.0)  # the far end 8.3 m ahead, the near one behind the laser
BELIEVED = Pose2D(-3.0, -0.7, 0.5)  # where the robot thinks it is: 1 m and 29 deg off


def _scans(n: int, state: Localizer) -> Localizer:
    w = world_with(TRUTH, [])
    for k in range(1, n + 1):
        t = 0.1 * k
        state = predict_odometry(OdometryReading(ORIGIN, t), state, SETUP)
        state = correct_scan(LaserScan(scan(w, TRUTH, seed=k), ANGLES, t - 0.05), state, SETUP)
    return state


def test_the_scan_holds_only_the_two_side_walls() -> None:
    segments = extract_lines(scan(world_with(TRUTH, []), TRUTH), ANGLES, MOUNT)
    assert len(segments) >= 2
    # Every segment is parallel to the field's length (normal across it, in the robot frame).
    assert all(abs(math.cos(s.alpha_rad)) < math.sin(math.radians(3.0)) for s in segments)


def test_a_lost_robot_seeing_only_the_side_walls_finds_y_and_its_heading() -> None:
    state = Localizer.starting_at(BELIEVED, 0.05, math.radians(2.0), 0.0, ORIGIN)
    state = _scans(20, state)
    est = state.estimate()
    assert est.status is LocalizationStatus.TRACKING
    assert abs(est.pose.y_m - TRUTH.y_m) < 0.03
    assert abs(wrap_angle(est.pose.theta_rad - TRUTH.theta_rad)) < math.radians(1.0)
    # x is continuity's guess, and the covariance says so: the truth within 2 sigma.
    sigma_x = math.sqrt(est.covariance[0])
    assert abs(est.pose.x_m - TRUTH.x_m) <= 2.0 * sigma_x
    assert sigma_x >= 0.5
    assert not est.half_certain

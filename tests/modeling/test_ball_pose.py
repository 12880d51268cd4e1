"""A frame's pose: interpolated between two cycles' poses (as the robot really moved), not
moved back along the last command (what it was told: a turn it had not made yet)."""

from __future__ import annotations

import math

from csfd.model.geometry import Point, Pose2D
from csfd.model.sensing import BallSighting
from csfd.model.world import PoseEstimate
from csfd.modeling.ball import BallTrack, pose_at, pose_between, step

BALL = Point(-2.0, 1.5)
TURN_RAD_S = 1.0  # the robot turns this fast, while its new command says 3 rad/s
COMMAND = (0.0, 3.0)


def _pose(t: float) -> PoseEstimate:
    return PoseEstimate(Pose2D(-3.0, 0.5, 0.2 + TURN_RAD_S * (t - 1.0)), 0.01, 0.005, t)


def _seen_at(t: float) -> BallSighting:
    local = _pose(t).pose.to_local(BALL)
    return BallSighting(local, math.hypot(local.x_m, local.y_m), t)


def test_a_frame_between_two_cycles_is_placed_with_the_pose_the_robot_had() -> None:
    track, _ = step(BallTrack(), [], _pose(1.0), 1.0, motion=COMMAND)
    frame = _seen_at(1.1 - 2 / 30)  # two frames old at the cycle
    track, est = step(track, [frame], _pose(1.1), 1.1, motion=COMMAND)
    assert est is not None
    assert est.position.distance_to(BALL) < 0.005
    # Along the command the frame's heading is 0.13 rad off: the ball 19 cm away from it.
    along_command = pose_at(_pose(1.1), frame.stamp_s, COMMAND).pose.to_field(frame.position)
    assert along_command.distance_to(BALL) > 0.15


def test_without_an_earlier_pose_or_across_a_jump_the_command_is_used() -> None:
    t = 1.1 - 2 / 30
    jumped = PoseEstimate(Pose2D(0.0, -1.0, 2.0), 0.01, 0.005, 1.0)  # relocalized since
    for before in (jumped, _pose(1.1)):  # a jump; no time between the two
        assert pose_between(before, _pose(1.1), t, COMMAND) == pose_at(_pose(1.1), t, COMMAND)
    # Between two poses a frame gets the pose of its moment, before the first one too.
    for t in (1.05, 0.95):
        got = pose_between(_pose(1.0), _pose(1.1), t, COMMAND).pose
        assert math.isclose(got.theta_rad, _pose(t).pose.theta_rad, abs_tol=1e-9)

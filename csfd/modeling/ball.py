"""The ball: our own cameras' freshest sighting, else the most certain teammate's."""

from __future__ import annotations

from collections.abc import Sequence

from csfd.model.sensing import BallSighting
from csfd.model.world import BallEstimate, PoseEstimate

# Camera percepts come at up to 30 Hz, teammates' at 10 Hz; a ball older than this is no ball.
BALL_MAX_AGE_S = 0.5
# The ball's uncertainty: a few cm, growing with distance (about 2 % of the distance, the
# vision error budget), plus our own pose's.
BALL_SIGMA_M = 0.03
BALL_SIGMA_PER_M = 0.02


def seen_ball(sightings: Sequence[BallSighting], pose: PoseEstimate) -> BallEstimate | None:
    """The freshest of our cameras' sightings, put into the field with the current pose.

    A sighting is in the robot frame of the moment its frame was taken; the current pose is
    used for it (a frame is at most the camera's staleness limit old, and the robot moves
    little meanwhile near the ball, where it matters).
    """
    if not sightings:
        return None
    newest = max(sightings, key=lambda s: s.stamp_s)
    sigma = BALL_SIGMA_M + BALL_SIGMA_PER_M * newest.distance_m + pose.sigma_xy_m
    return BallEstimate(pose.pose.to_field(newest.position), 0.0, 0.0, sigma, newest.stamp_s)


def step(
    sightings: Sequence[BallSighting],
    teammates_balls: Sequence[BallEstimate],
    pose: PoseEstimate,
    now_s: float,
) -> BallEstimate | None:
    """The ball to act on: our own if fresh, else the most certain fresh teammate sighting,
    else none. Sightings older than BALL_MAX_AGE_S are left out."""
    own = seen_ball([s for s in sightings if now_s - s.stamp_s <= BALL_MAX_AGE_S], pose)
    if own is not None:
        return own
    theirs = [b for b in teammates_balls if now_s - b.stamp_s <= BALL_MAX_AGE_S]
    return min(theirs, key=lambda b: b.sigma_m) if theirs else None

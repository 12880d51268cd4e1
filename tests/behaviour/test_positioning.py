"""Holding the place at the target, facing the ball, until the target moves on."""

from __future__ import annotations

from csfd.behaviour.positioning import HOLD_RADIUS_M, Hold, step
from csfd.model.control import Goal, Manoeuvre
from csfd.model.geometry import Point, Pose2D


def test_drive_until_there_then_hold_while_the_target_stays_near() -> None:
    target = Pose2D(1.0, 0.0, 0.5)
    request, hold = step(Goal(target, False, None), Hold())
    assert request.manoeuvre is Manoeuvre.DRIVE
    assert request.target == target
    assert hold == Hold()
    request, hold = step(Goal(target, True, None), hold)
    assert request.manoeuvre is Manoeuvre.FACE
    assert hold == Hold(Point(1.0, 0.0))
    # Turning to face the ball makes the coordination say "not there" for a target that
    # moved a little: the robot stays.
    nudged = Pose2D(1.0 + HOLD_RADIUS_M * 0.9, 0.0, 0.8)
    request, hold = step(Goal(nudged, False, None), hold)
    assert request.manoeuvre is Manoeuvre.FACE
    assert request.target == nudged  # faces the ball as the new target says
    assert hold == Hold(Point(1.0, 0.0))
    # The target moved on: drive again.
    moved = Pose2D(1.0 + HOLD_RADIUS_M * 1.1, 0.0, 0.8)
    request, hold = step(Goal(moved, False, None), hold)
    assert request.manoeuvre is Manoeuvre.DRIVE
    assert hold == Hold()

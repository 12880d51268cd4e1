"""A ball lying at a wall, in the match world: nobody gets right behind it.

Measured in a fast match (reactive, seed 1): the ball lay within 0.3 m of a wall for 52 s of
the 300 s, and our active player ran GoToBall for 34 s and Unstick for 12.5 s of them and took
it not once (its pre-grasp point, beyond the wall, was clamped to a point beside the ball);
one goal against followed a ball at our end wall beside the goal that neither the keeper
(ClearBall, the same approach) nor the field players took for 6 s. Here: the active player's
selection and the goalkeeper in the physics, through the daemon's motion stage; virtual time.
"""

from __future__ import annotations

import math

import pytest

from csfd.behaviour import selection
from csfd.behaviour.goalkeeper import KeeperState
from csfd.behaviour.selection import SelectionState
from csfd.model.geometry import Point, Pose2D
from csfd.model.roles import Role
from csfd.sim.skill_driver import keeper_cycle, world_model_for
from csfd.sim.world import World
from tests.sim.common import BR, FIELD, MATCH, physics_world
from tests.sim.test_skills_world import BEHAVIOUR, CTX, driver, in_goal

HL, HW = FIELD.half_length_m, FIELD.half_width_m
SUBSTEPS = round(MATCH.control_period_s / MATCH.physics.substep_s)
AT_WALL_M = BR + 0.02  # the ball's centre this far from the wall


def take_it(w: World, seconds: float) -> bool:
    """The active player's selection until the ball is in its kicker's zone (True) or the
    time is up; fails the test if the ball enters our goal on the way."""
    drive, state = driver(), SelectionState()
    for _ in range(round(seconds / MATCH.control_period_s)):
        snap = w.snapshot()
        wm = world_model_for(snap, "us-2", FIELD)
        choice, state = selection.step(
            wm, Role.ACTIVE, wm.pose.pose, CTX, BEHAVIOUR, state, snap.time_s
        )
        cmd = drive.command(choice.output.command, wm)
        w.set_command("us-2", cmd.v_m_s, cmd.omega_rad_s)
        for _ in range(SUBSTEPS):
            w.step(MATCH.physics.substep_s)
            assert not in_goal(w.ball, -1.0), "pushed into our own goal"
        if w.ball_in_kick_zone("us-2"):
            return True
    return False


@pytest.mark.parametrize(
    ("start", "ball"),
    [
        (Pose2D(-1.0, 1.0, 0.0), Point(0.5, HW - AT_WALL_M)),  # at the side wall
        (Pose2D(1.0, -1.0, math.pi), Point(2.0, -HW + AT_WALL_M)),  # ahead of it, other side
        (Pose2D(-3.0, -0.5, math.pi), Point(-HL + AT_WALL_M, -1.2)),  # our end wall, by the goal
    ],
)
def test_the_active_player_takes_a_ball_lying_at_a_wall(start: Pose2D, ball: Point) -> None:
    w = physics_world()
    w.add_robot("us-2", start, team="us")
    w.ball = ball
    assert take_it(w, 15.0), (w.snapshot().robot("us-2").pose, w.ball)


def test_the_keeper_clears_a_ball_lying_at_the_end_wall_beside_its_goal() -> None:
    w = physics_world()
    w.add_robot("us-1", Pose2D(-HL + BEHAVIOUR.keeper.line_m, 0.0, math.pi / 2), team="us")
    start = Point(-HL + AT_WALL_M, -1.2)
    w.ball = start
    drive, state = driver(), KeeperState()
    for _ in range(round(10.0 / MATCH.control_period_s)):
        state = keeper_cycle(w, "us-1", drive, CTX, BEHAVIOUR.keeper, state)
        for _ in range(SUBSTEPS):
            w.step(MATCH.physics.substep_s)
            assert not in_goal(w.ball, -1.0), "pushed into our own goal"
    assert w.ball.distance_to(start) > 1.0, w.ball  # got away from the goal's corner

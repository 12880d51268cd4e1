"""Building the planner's snapshot from the daemon's world model, and the config section."""

from __future__ import annotations

import math

from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D
from csfd.model.world import BallEstimate, ObstacleEstimate, PoseEstimate, TeammateState, WorldModel
from planners.potential_field.planner import search_of
from planners.snapshot import Obstacle, snapshot_from_world
from tests.conftest import ETC
from tests.planners.helpers import FIELD_9X5, PLANNER, pf_plan


def _pose(x: float, y: float, th: float) -> PoseEstimate:
    return PoseEstimate(Pose2D(x, y, th), 0.02, 0.01, 1.0)


def test_snapshot_from_world_takes_teammates_opponents_and_the_ball_owner() -> None:
    world = WorldModel(
        me="alpha",
        pose=_pose(-3.0, 0.0, 0.0),
        ball=BallEstimate(Point(1.2, 0.0), 0.0, 0.0, 0.05, 1.0),
        teammates=(
            TeammateState("alpha", _pose(-3.0, 0.0, 0.0), "active", False, 1.0),
            TeammateState("bravo", _pose(1.0, 0.0, 0.3), "support", True, 1.0),
        ),
        opponents=(
            ObstacleEstimate(Point(2.0, 1.0), 0.3, 0.05, 1.0),
            ObstacleEstimate(Point(1.01, 0.0), 0.25, 0.05, 1.0, teammate="bravo"),  # seen twice
            ObstacleEstimate(Point(-3.0, 0.0), 0.25, 0.05, 1.0, teammate="alpha"),  # myself
        ),
        stamp_s=1.0,
    )
    snap = snapshot_from_world(world, FIELD_9X5, avoid_ball=True)
    assert snap.robot == Pose2D(-3.0, 0.0, 0.0)
    assert snap.obstacles == (
        Obstacle(1.0, 0.0, FIELD_9X5.robot_radius_m, "bravo", 0.3),
        Obstacle(2.0, 1.0, 0.3, None),
    )
    assert snap.ball_owner == Pose2D(1.0, 0.0, 0.3)
    assert snap.avoid_ball
    assert snap.ball == Point(1.2, 0.0)
    p = pf_plan(snap, Point(3.5, 0.0), PLANNER.potential)
    assert p.reached_target
    assert search_of(p).lane_applied


def test_no_ball_means_no_ball_avoidance() -> None:
    world = WorldModel("alpha", _pose(0.0, 0.0, math.pi), None, (), (), 1.0)
    snap = snapshot_from_world(world, FIELD_9X5, avoid_ball=True)
    assert snap.ball is None
    assert not snap.avoid_ball
    assert snap.ball_owner is None


def test_the_planner_section_loads_with_the_robot_config() -> None:
    config = load_config(ETC, "alpha")
    assert config.planner == PLANNER
    assert config.planner.potential.cell_m == 0.1

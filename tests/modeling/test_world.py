"""The world model's assembly: laser obstacles where a teammate stands carry its name."""

from __future__ import annotations

from csfd.model.geometry import Point, Pose2D
from csfd.model.world import ObstacleEstimate, PoseEstimate, TeammateState
from csfd.modeling.world import TEAMMATE_MATCH_M, step

ME = PoseEstimate(Pose2D(-2.0, 0.0, 0.0), 0.05, 0.05, 1.0)


def _mate(name: str, x: float, y: float) -> TeammateState:
    return TeammateState(name, PoseEstimate(Pose2D(x, y, 0.0), 0.05, 0.05, 0.8), None, False, 0.8)


def test_an_obstacle_near_a_teammate_is_tagged_with_the_nearest_ones_name() -> None:
    mates = [_mate("bravo", 1.0, 0.0), _mate("charlie", 1.0, 0.8)]
    near_bravo = ObstacleEstimate(Point(1.1, 0.2), 0.25, 0.1, 1.0)
    stranger = ObstacleEstimate(Point(1.0 + TEAMMATE_MATCH_M + 0.05, -0.3), 0.25, 0.1, 1.0)
    world = step("alpha", ME, None, mates, [near_bravo, stranger], 1.0)
    assert world.me == "alpha"
    assert world.pose == ME
    assert world.teammates == tuple(mates)
    assert [o.teammate for o in world.opponents] == ["bravo", None]
    assert world.opponents[0].position == near_bravo.position
    assert world.stamp_s == 1.0


def test_without_teammates_nothing_is_tagged() -> None:
    o = ObstacleEstimate(Point(1.0, 0.0), 0.25, 0.1, 1.0)
    assert step("alpha", ME, None, [], [o], 1.0).opponents == (o,)

"""A teammate that we see with the laser and that reports itself is planned around once,
where the fresher of the two says it is."""

from __future__ import annotations

from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D
from csfd.model.world import ObstacleEstimate, PoseEstimate, TeammateState, WorldModel
from planners.snapshot import Obstacle, snapshot_from_world
from tests.conftest import ETC

FIELD = load_config(ETC, "alpha").field
ME = PoseEstimate(Pose2D(-2.0, 0.0, 0.0), 0.05, 0.05, 1.0)


def _world(bravo_reported_s: float, seen_s: float) -> WorldModel:
    bravo = TeammateState(
        "bravo", PoseEstimate(Pose2D(1.0, 0.0, 0.4), 0.05, 0.05, bravo_reported_s), "support",
        True, bravo_reported_s,
    )  # fmt: skip
    # Where our laser sees bravo (tagged by the world model as bravo).
    seen = ObstacleEstimate(Point(1.3, 0.1), 0.25, 0.1, seen_s, teammate="bravo")
    return WorldModel("alpha", ME, None, (bravo,), (seen,), 1.0)


def test_the_laser_sighting_of_this_cycle_replaces_the_older_self_report() -> None:
    snap = snapshot_from_world(_world(bravo_reported_s=0.7, seen_s=1.0), FIELD)
    assert snap.obstacles == (Obstacle(1.3, 0.1, FIELD.robot_radius_m, "bravo", 0.4),)
    assert snap.ball_owner == Pose2D(1.3, 0.1, 0.4)  # its lane starts where it is


def test_an_older_remembered_sighting_gives_way_to_a_fresher_self_report() -> None:
    snap = snapshot_from_world(_world(bravo_reported_s=0.7, seen_s=0.5), FIELD)
    assert snap.obstacles == (Obstacle(1.0, 0.0, FIELD.robot_radius_m, "bravo", 0.4),)
    assert snap.ball_owner == Pose2D(1.0, 0.0, 0.4)

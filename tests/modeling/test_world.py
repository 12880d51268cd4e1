"""The world model's assembly: laser obstacles where a teammate stands carry its name; the
ball is the team's; the players the teammates see and we do not are added; what we publish
is only our own."""

from __future__ import annotations

from csfd.model.geometry import Point, Pose2D
from csfd.model.sensing import BallSighting
from csfd.model.world import (
    BallEstimate,
    Observation,
    ObstacleEstimate,
    PoseEstimate,
    TeammateState,
)
from csfd.modeling import ball
from csfd.modeling.tracking import Tracks
from csfd.modeling.world import REPORT_POSE_SIGMA_M, TEAMMATE_MATCH_M, own_observation, step

ME = PoseEstimate(Pose2D(-2.0, 0.0, 0.0), 0.05, 0.05, 1.0)


def _mate(name: str, x: float, y: float) -> TeammateState:
    return TeammateState(name, PoseEstimate(Pose2D(x, y, 0.0), 0.05, 0.05, 0.8), None, False, 0.8)


def test_an_obstacle_near_a_teammate_is_tagged_with_the_nearest_ones_name() -> None:
    mates = [_mate("bravo", 1.0, 0.0), _mate("charlie", 1.0, 0.8)]
    near_bravo = ObstacleEstimate(Point(1.1, 0.2), 0.25, 0.1, 1.0)
    stranger = ObstacleEstimate(Point(1.0 + TEAMMATE_MATCH_M + 0.05, -0.3), 0.25, 0.1, 1.0)
    world, _ = step("alpha", ME, None, mates, [near_bravo, stranger], 1.0)
    assert world.me == "alpha"
    assert world.pose == ME
    assert world.teammates == tuple(mates)
    assert [o.teammate for o in world.opponents] == ["bravo", None]
    assert world.opponents[0].position == near_bravo.position
    assert world.stamp_s == 1.0


def test_without_teammates_nothing_is_tagged() -> None:
    o = ObstacleEstimate(Point(1.0, 0.0), 0.25, 0.1, 1.0)
    assert step("alpha", ME, None, [], [o], 1.0)[0].opponents == (o,)


def _report(name: str, t: float, ball_at: Point | None, players: tuple[Point, ...]) -> Observation:
    pose = PoseEstimate(Pose2D(1.0, 1.0, 0.0), 0.03, 0.02, t)
    b = None if ball_at is None else BallEstimate(ball_at, 0.0, 0.0, 0.04, t)
    obst = tuple(ObstacleEstimate(p, 0.25, 0.05, t) for p in players)
    return Observation(name, pose, b, obst, t)


def test_the_teams_ball_and_a_player_only_teammates_see_are_in_our_model() -> None:
    mates = [_mate("bravo", 1.0, 1.0), _mate("charlie", 1.0, -1.0)]
    tracks = Tracks()
    for t in (0.9, 1.0):  # two reports each: the tracks are confirmed
        reports = [
            _report("bravo", t, Point(2.0, -1.0), (Point(3.0, 2.0), Point(-1.0, -2.0))),
            _report("charlie", t, None, (Point(3.02, 2.0),)),
        ]
        model, view = step("alpha", ME, None, mates, [], t, tracks=tracks, reports=reports)
        tracks = view.tracks
    assert model.ball is not None
    assert model.ball.position.distance_to(Point(2.0, -1.0)) < 0.01
    assert view.ball is not None
    assert view.ball.used == ("bravo",)
    # Seen by two teammates: in our model. Seen by bravo alone (it may be wrong about its
    # pose, and then everything it sees is shifted): tracked, but not in our model.
    assert [o.position.distance_to(Point(3.01, 2.0)) < 0.05 for o in model.opponents] == [True]
    assert model.opponents[0].teammate is None
    assert len(view.players) == 2
    assert view.status()["fused"]["x_m"] == 2.0


def test_a_robot_that_does_not_see_the_ball_publishes_none_and_never_a_teammates() -> None:
    # We saw the ball until t=1.0, then not: we still know it (from bravo), publish none.
    track, _ = ball.step(ball.BallTrack(), [BallSighting(Point(1.0, 0.0), 1.0, 1.0)], ME, 1.0)
    assert own_observation("alpha", ME, track, [], 1.05).ball is not None
    later = 1.0 + ball.DEFAULT_PARAMS.stale_s + 0.1
    mates = [_mate("bravo", 1.0, 1.0)]
    reports = [_report("bravo", later, Point(-1.0, 0.0), ())]
    track, own = ball.step(track, [], ME, later)
    model, _ = step("alpha", ME, own, mates, [], later, reports=reports)
    assert model.ball is not None  # we know the ball ...
    published = own_observation("alpha", ME, track, [], later)
    assert published.ball is None  # ... but tell nobody: it is not ours
    assert published.obstacles == ()


def test_players_seen_by_a_robot_unsure_of_its_pose_are_not_tracked() -> None:
    unsure = Observation(
        "bravo", PoseEstimate(Pose2D(1.0, 1.0, 0.0), REPORT_POSE_SIGMA_M + 0.1, 0.1, 1.0),
        None, (ObstacleEstimate(Point(3.0, 2.0), 0.25, 0.05, 1.0),), 1.0,
    )  # fmt: skip
    _, view = step("alpha", ME, None, [_mate("bravo", 1.0, 1.0)], [], 1.0, reports=[unsure])
    assert view.tracks.tracks == ()

"""saves_share and its baseline: their far shots on target, which of them our team stopped,
and the same shots replayed against a keeper standing still at the goal centre."""

from __future__ import annotations

from csfd.model.geometry import Point
from csfd.sim.match_config import Team
from csfd.sim.saves import keeper_saves, scored, still_keeper_stops
from csfd.sim.stats import Goal, MatchStats, Shot
from tests.sim.common import FIELD, PHYSICS

OUR_GOAL = Point(-FIELD.half_length_m, 0.0)


def shot_at(
    t_s: float, origin: Point, aim: Point, speed: float = 4.0, team: Team = Team.THEM
) -> Shot:
    d = origin.distance_to(aim)
    v = Point(speed * (aim.x_m - origin.x_m) / d, speed * (aim.y_m - origin.y_m) / d)
    return Shot(t_s, team, "them-1", speed, True, origin, v)


def test_a_shot_at_the_corner_beats_the_still_keeper_one_at_its_middle_does_not() -> None:
    corner = shot_at(1.0, Point(-1.5, 0.5), Point(-FIELD.half_length_m, 0.85))
    middle = shot_at(1.0, Point(-1.5, 0.5), Point(-FIELD.half_length_m, 0.0))
    assert not still_keeper_stops(corner, FIELD, PHYSICS, 0.35)
    assert still_keeper_stops(middle, FIELD, PHYSICS, 0.35)


def test_a_goal_within_the_result_time_before_the_next_shot_is_the_shot_s() -> None:
    first = shot_at(10.0, Point(-1.0, 0.0), OUR_GOAL)
    second = shot_at(12.0, Point(-1.0, 0.0), OUR_GOAL)
    goal = Goal(12.5, 12.5, Team.THEM, "them-1", False)
    stats = MatchStats(shots=(first, second), goals=(goal,))
    assert not scored(first, stats)  # the next shot came first
    assert scored(second, stats)


def test_only_their_far_shots_on_target_count_and_the_shares_follow() -> None:
    far_saved = shot_at(5.0, Point(-1.0, 1.0), Point(-FIELD.half_length_m, 0.0))
    far_in = shot_at(20.0, Point(-1.0, -1.0), Point(-FIELD.half_length_m, -0.9))
    near = shot_at(30.0, Point(-3.0, 0.0), OUR_GOAL)  # 1.5 m out: left out
    ours = shot_at(40.0, Point(1.0, 0.0), Point(FIELD.half_length_m, 0.0), team=Team.US)
    goals = (Goal(21.0, 21.0, Team.THEM, "them-1", False), Goal(30.5, 30.5, Team.THEM, "x", False))
    stats = MatchStats(shots=(far_saved, far_in, near, ours), goals=goals)
    result = keeper_saves(stats, FIELD, PHYSICS).as_dict()
    assert result["far_shots_on_target"] == 2
    assert result["saves_share"] == 0.5
    assert result["still_keeper_saves_share"] == 0.5  # the middle one stopped, the corner not
    assert keeper_saves(MatchStats(), FIELD, PHYSICS).as_dict()["saves_share"] is None

"""Role target positions from the potential fields (paper 5.1)."""

from __future__ import annotations

import dataclasses
import math

from hypothesis import given, settings
from hypothesis import strategies as st

from csfd.coordination.params import CoordinationConfig
from csfd.coordination.positions import (
    Situation,
    active_direction_rad,
    goalkeeper_target,
    offensiveness,
    reach_tolerance_m,
    role_fields,
    support_points,
)
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D, wrap_angle
from csfd.model.roles import Role

_ME = Pose2D(0.0, -2.0, 0.0)


def sit(
    ball: Point,
    teammates: tuple[Point, ...] = (),
    opponents: tuple[Point, ...] = (),
    holders: dict[Role, Point] | None = None,
    me: Pose2D = _ME,
) -> Situation:
    return Situation(me, ball, teammates, opponents, holders or {})


def angle_between(a: float, b: float) -> float:
    return abs(wrap_angle(a - b))


def test_active_defensive_is_between_ball_and_own_goal(
    cfg: CoordinationConfig, fg: FieldGeometry
) -> None:
    ball = Point(-3.0, 1.2)
    assert offensiveness(ball.x_m, cfg) == 0.0
    t = role_fields(sit(ball), cfg, fg)[Role.ACTIVE].target
    own_goal = Point(-fg.half_length_m, 0.0)
    assert abs(ball.distance_to(t) - cfg.active_ball_distance_m) <= cfg.grid_cell_m
    assert angle_between(ball.bearing_to(t), ball.bearing_to(own_goal)) < math.radians(15)


def test_active_offensive_has_ball_between_player_and_opponent_goal(
    cfg: CoordinationConfig, fg: FieldGeometry
) -> None:
    ball = Point(3.0, -1.2)
    assert offensiveness(ball.x_m, cfg) == 1.0
    t = role_fields(sit(ball), cfg, fg)[Role.ACTIVE].target
    opp_goal = Point(fg.half_length_m, 0.0)
    # Seen from the target, the ball lies in the direction of the opponent goal.
    assert angle_between(t.bearing_to(ball), ball.bearing_to(opp_goal)) < math.radians(15)


def test_active_angle_interpolates_between_the_variants(
    cfg: CoordinationConfig, fg: FieldGeometry
) -> None:
    ball = Point(0.0, 1.5)
    own, opp = Point(-fg.half_length_m, 0.0), Point(fg.half_length_m, 0.0)
    a_def = ball.bearing_to(own)
    a_off = opp.bearing_to(ball)
    a = active_direction_rad(ball, cfg, fg)
    w = offensiveness(ball.x_m, cfg)
    assert 0.0 < w < 1.0
    assert math.isclose(angle_between(a, a_def), w * angle_between(a_off, a_def), abs_tol=1e-9)


def test_active_keeps_its_clearance_from_other_players(
    cfg: CoordinationConfig, fg: FieldGeometry
) -> None:
    ball = Point(-2.0, 0.5)
    free = role_fields(sit(ball), cfg, fg)[Role.ACTIVE].target
    blocked = role_fields(sit(ball, opponents=(free,)), cfg, fg)[Role.ACTIVE].target
    assert blocked.distance_to(free) >= cfg.active_clearance_m - cfg.grid_cell_m


def test_strategic_is_behind_ball_and_active_near_the_centre_line(
    cfg: CoordinationConfig, fg: FieldGeometry
) -> None:
    for ball in (Point(1.0, 1.5), Point(-1.2, -1.0), Point(-4.0, 2.0)):
        fields = role_fields(sit(ball, (Point(0.5, 0.0),)), cfg, fg)
        active, t = fields[Role.ACTIVE].target, fields[Role.STRATEGIC].target
        wanted = min(ball.x_m, active.x_m) - cfg.strategic_behind_m
        expected_x = min(cfg.strategic_max_x_m, max(cfg.strategic_min_x_m, wanted))
        if t.distance_to(active) > cfg.strategic_clearance_m + 3 * cfg.repulsion_length_m:
            # Out of the active player's way: exactly where the field wants it.
            assert abs(t.x_m - expected_x) <= 2 * cfg.grid_cell_m
            assert abs(t.y_m) <= 2 * cfg.grid_cell_m
        assert t.x_m < 0.0  # in our half


def test_strategic_is_repelled_only_by_the_active_player(
    cfg: CoordinationConfig, fg: FieldGeometry
) -> None:
    ball = Point(1.0, 0.0)
    base = role_fields(sit(ball), cfg, fg)[Role.STRATEGIC].target
    # An opponent on the spot does not move it (the path planner avoids it).
    with_opponent = role_fields(sit(ball, opponents=(base,)), cfg, fg)[Role.STRATEGIC].target
    assert with_opponent == base
    # The active player does: with the ball deep in our half the active position is right
    # where the strategic one would be.
    deep = Point(-2.6, 0.0)
    fields = role_fields(sit(deep), cfg, fg)
    active = fields[Role.ACTIVE].target
    unrepelled = role_fields(sit(deep), dataclasses.replace(cfg, repulsion_gain=0.0), fg)
    assert unrepelled[Role.STRATEGIC].target.distance_to(active) < 0.4
    assert fields[Role.STRATEGIC].target.distance_to(active) >= 0.6


def test_support_defends_behind_and_aside_the_active_player(
    cfg: CoordinationConfig, fg: FieldGeometry
) -> None:
    ball = Point(-2.5, -1.0)
    active = Point(-2.2, -1.3)
    s = sit(ball, holders={Role.ACTIVE: active})
    defence, _ = support_points(s, active, cfg, fg)
    assert defence.x_m < active.x_m
    assert defence.y_m > active.y_m  # the open side, away from the near wall
    t = role_fields(s, cfg, fg)[Role.SUPPORT].target
    assert t.x_m < active.x_m + 0.3
    assert t.y_m > active.y_m


def test_support_presents_itself_near_the_opponent_goal_in_offence(
    cfg: CoordinationConfig, fg: FieldGeometry
) -> None:
    ball = Point(3.0, 1.5)
    t = role_fields(sit(ball), cfg, fg)[Role.SUPPORT].target
    assert t.x_m > 1.5
    assert t.y_m < ball.y_m  # on the far side of the ball for a pass
    assert abs(t.distance_to(ball) - cfg.support_ball_distance_m) < 1.0


def test_support_keeps_away_from_all_players(cfg: CoordinationConfig, fg: FieldGeometry) -> None:
    ball = Point(3.0, 1.5)
    free = role_fields(sit(ball), cfg, fg)[Role.SUPPORT].target
    crowded = role_fields(sit(ball, teammates=(free,)), cfg, fg)[Role.SUPPORT].target
    assert crowded.distance_to(free) >= cfg.support_clearance_m - 2 * cfg.grid_cell_m


def test_persistence_favours_the_holders_current_position(
    cfg: CoordinationConfig, fg: FieldGeometry
) -> None:
    ball = Point(3.0, 1.5)
    free = role_fields(sit(ball), cfg, fg)[Role.SUPPORT].target
    holder = Point(free.x_m - 0.4, free.y_m - 0.3)
    held = role_fields(sit(ball, holders={Role.SUPPORT: holder}), cfg, fg)[Role.SUPPORT].target
    assert held.distance_to(holder) < free.distance_to(holder)
    no_persistence = dataclasses.replace(cfg, persistence_gain=0.0)
    unchanged = role_fields(sit(ball, holders={Role.SUPPORT: holder}), no_persistence, fg)
    assert unchanged[Role.SUPPORT].target == free


def test_tolerance_grows_with_the_angle_to_the_target(cfg: CoordinationConfig) -> None:
    angles = [i * math.pi / 8 for i in range(9)]
    tol = [reach_tolerance_m(a, cfg) for a in angles]
    assert tol[0] == cfg.tolerance_min_m
    assert math.isclose(tol[-1], cfg.tolerance_max_m)
    assert all(a < b for a, b in zip(tol, tol[1:], strict=False))
    assert reach_tolerance_m(-1.0, cfg) == reach_tolerance_m(1.0, cfg)


def test_goalkeeper_stays_between_its_posts_facing_the_ball(
    cfg: CoordinationConfig, fg: FieldGeometry
) -> None:
    for y in (-2.0, 0.3, 2.0):
        t = goalkeeper_target(Point(0.0, y), cfg, fg)
        assert t.x_m < -fg.half_length_m + 0.5
        assert abs(t.y_m) <= fg.goal_width_m / 2
        assert (
            angle_between(t.theta_rad, Pose2D(t.x_m, t.y_m, 0).point.bearing_to(Point(0.0, y)))
            < 1e-9
        )


coords = st.tuples(st.floats(-4.4, 4.4), st.floats(-2.4, 2.4)).map(lambda c: Point(*c))


@settings(max_examples=40, deadline=None)
@given(ball=coords, mates=st.lists(coords, max_size=3), opps=st.lists(coords, max_size=4))
def test_targets_are_inside_the_field_margin(
    cfg: CoordinationConfig,
    fg: FieldGeometry,
    ball: Point,
    mates: list[Point],
    opps: list[Point],
) -> None:
    fields = role_fields(sit(ball, tuple(mates), tuple(opps)), cfg, fg)
    for f in fields.values():
        assert abs(f.target.x_m) <= fg.half_length_m - cfg.wall_margin_m + 1e-9
        assert abs(f.target.y_m) <= fg.half_width_m - cfg.wall_margin_m + 1e-9
        assert bool((f.cost == f.cost).all())  # no NaN anywhere
    # The strategic position stays in its x band, except where the active player's
    # repulsion pushes it out (by less than the clearance plus one decay length).
    s = fields[Role.STRATEGIC].target
    push = cfg.strategic_clearance_m + cfg.repulsion_length_m
    assert cfg.strategic_min_x_m - push <= s.x_m <= cfg.strategic_max_x_m + push

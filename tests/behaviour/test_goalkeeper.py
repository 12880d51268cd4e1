"""The goalkeeper's step on WorldModel values: where it stands, when it intercepts, when it
clears, and that its targets never leave the penalty area."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from csfd.behaviour import goalkeeper
from csfd.behaviour.goalkeeper import KeeperState
from csfd.model.geometry import Point, Pose2D
from csfd.model.skill import MotionKind, SkillName
from tests.behaviour.world_models import CONFIG, CTX, FIELD, NOW_S, world

K = CONFIG.keeper
HL = FIELD.half_length_m
LINE = -HL + K.line_m
LIMIT = FIELD.goal_width_m / 2.0 - K.post_margin_m
ON_LINE = Pose2D(LINE, 0.0, math.pi / 2)


def test_no_ball_the_keeper_stands_at_the_goal_centre() -> None:
    y, intercept = goalkeeper.target_y_m(world(ON_LINE), CTX, K)
    assert (y, intercept) == (0.0, False)


def test_a_still_ball_puts_the_keeper_between_it_and_the_goal_s_middle() -> None:
    ball = Point(-2.0, 1.0)
    y, intercept = goalkeeper.target_y_m(world(ON_LINE, ball), CTX, K)
    aim = Point(-HL - K.aim_behind_m, 0.0)
    expected = aim.y_m + (LINE - aim.x_m) / (ball.x_m - aim.x_m) * (ball.y_m - aim.y_m)
    assert not intercept
    assert y == pytest.approx(expected)


def test_a_ball_rolling_at_the_goal_is_met_where_its_path_crosses_the_line() -> None:
    ball = Point(-2.0, 1.0)
    v = (-2.0, -0.9)  # crosses the goal line at y = 1 - 2.5 * 0.45 = -0.125
    y, intercept = goalkeeper.target_y_m(world(ON_LINE, ball, ball_v=v), CTX, K)
    assert intercept
    assert y == pytest.approx(ball.y_m + (LINE - ball.x_m) * v[1] / v[0])
    # Rolling away from the goal, or past it wide: no interception.
    assert not goalkeeper.target_y_m(world(ON_LINE, ball, ball_v=(2.0, 0.0)), CTX, K)[1]
    assert not goalkeeper.target_y_m(world(ON_LINE, ball, ball_v=(-1.0, 1.5)), CTX, K)[1]


def test_the_lateral_target_stays_inside_the_posts() -> None:
    y, _ = goalkeeper.target_y_m(world(ON_LINE, Point(-4.0, 2.4)), CTX, K)
    assert y == pytest.approx(LIMIT)


def test_a_still_ball_in_the_area_with_no_opponent_near_is_cleared() -> None:
    ball = Point(-HL + 0.8, 0.6)
    out, _ = goalkeeper.step(world(ON_LINE, ball), CTX, K, KeeperState(), NOW_S)
    assert out.skill is SkillName.CLEAR_BALL
    # An opponent as near as the keeper: stay on the line.
    near = world(ON_LINE, ball, opponents=(Point(-HL + 1.2, 0.9),))
    out, _ = goalkeeper.step(near, CTX, K, KeeperState(), NOW_S)
    assert out.skill is SkillName.KEEP_GOAL
    # A rolling ball is not cleared.
    rolling = world(ON_LINE, ball, ball_v=(0.0, 1.0))
    assert goalkeeper.step(rolling, CTX, K, KeeperState(), NOW_S)[0].skill is SkillName.KEEP_GOAL


def test_the_keeper_kicks_a_held_ball_only_facing_the_field() -> None:
    for theta, kicks in ((0.3, True), (math.pi / 2 + 0.6, False)):
        pose = Pose2D(-HL + 0.6, 0.3, theta)
        d = FIELD.robot_radius_m + FIELD.ball_radius_m + 0.01
        ball = Point(pose.x_m + d * math.cos(theta), pose.y_m + d * math.sin(theta))
        out, _ = goalkeeper.step(world(pose, ball), CTX, K, KeeperState(), NOW_S)
        assert out.skill is SkillName.CLEAR_BALL
        assert (out.command.kick is not None) is kicks


def test_a_reversal_waits_reversal_s_unless_it_is_an_interception() -> None:
    state = KeeperState(direction=1.0, reversed_s=NOW_S)
    down = world(Pose2D(LINE, 0.4, math.pi / 2), Point(-2.0, -1.5))
    out, state2 = goalkeeper.step(down, CTX, K, state, NOW_S + K.reversal_s / 2)
    assert out.command.v_m_s == 0.0
    out, state2 = goalkeeper.step(down, CTX, K, state, NOW_S + K.reversal_s * 1.5)
    assert out.command.v_m_s < 0.0
    assert state2.direction == -1.0
    shot = world(Pose2D(LINE, 0.4, math.pi / 2), Point(-2.0, -1.5), ball_v=(-3.0, 0.5))
    out, _ = goalkeeper.step(shot, CTX, K, state, NOW_S + K.reversal_s / 2)
    assert out.command.v_m_s < 0.0


def _inside_area(p: Point) -> bool:
    return goalkeeper.in_penalty_area(p, CTX, margin_m=-1e-9)


@settings(max_examples=300, deadline=None)
@given(
    kx=st.floats(0.3, FIELD.penalty_area_depth_m),
    ky=st.floats(-1.4, 1.4),
    theta=st.floats(-math.pi, math.pi),
    bx=st.floats(-HL + 0.15, HL - 0.15),
    by=st.floats(-2.35, 2.35),
    vx=st.floats(-4.0, 4.0),
    vy=st.floats(-4.0, 4.0),
)
def test_every_target_of_the_keeper_lies_in_its_penalty_area(
    kx: float, ky: float, theta: float, bx: float, by: float, vx: float, vy: float
) -> None:
    pose = Pose2D(-HL + kx, ky, theta)
    out, _ = goalkeeper.step(world(pose, Point(bx, by), ball_v=(vx, vy)), CTX, K, KeeperState(), 0)
    if out.command.kind is MotionKind.PLAN:
        assert _inside_area(out.command.target.point), out

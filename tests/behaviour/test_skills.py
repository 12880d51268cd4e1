"""The skills' geometry and outputs on WorldModel values: the gap in the goal, the way
ahead, the pre-grasp point, when a skill kicks, what each asks of the motion stage."""

from __future__ import annotations

import math

import pytest

from csfd.behaviour import skills
from csfd.model.geometry import Point, Pose2D
from csfd.model.skill import MotionKind, SkillStatus
from tests.behaviour.world_models import BR, CONFIG, CTX, FIELD, R, held, world

HL, HW = FIELD.half_length_m, FIELD.half_width_m
GOAL = Point(HL, 0.0)
GOAL_3M = Point(HL - 3.0, 0.0)
P = CONFIG.skills


def test_has_ball_is_the_contact_zone() -> None:
    pose = Pose2D(0.0, 0.0, 0.0)
    reach = R + BR + P.have_ball_gap_m
    assert skills.has_ball(world(pose, Point(reach - 1e-6, 0.0)), CTX)
    assert not skills.has_ball(world(pose, Point(reach + 0.01, 0.0)), CTX)
    side = P.have_ball_half_angle_rad + 0.05
    assert not skills.has_ball(world(pose, Point(0.4 * math.cos(side), 0.4 * math.sin(side))), CTX)
    assert not skills.has_ball(world(pose), CTX)


def test_the_goal_gap_of_an_empty_goal_is_the_whole_mouth() -> None:
    aim, gap = skills.goal_gap(world(Pose2D(0.0, 0.0, 0.0)), CTX, Point(1.0, 0.0))
    assert gap == pytest.approx(FIELD.goal_width_m - 2 * BR)
    assert aim == Point(HL, 0.0)


def test_the_goal_gap_leaves_out_the_keeper_s_shadow() -> None:
    keeper = Point(HL - 0.35, 0.4)
    aim, gap = skills.goal_gap(world(Pose2D(0.0, 0.0, 0.0), opponents=(keeper,)), CTX, GOAL_3M)
    assert aim.y_m < 0.0  # the open side
    assert 0.4 < gap < FIELD.goal_width_m / 2.0 + 0.2
    # Standing right in front of the source covers everything.
    blocker = Point(GOAL_3M.x_m + 0.3, 0.0)
    _, none = skills.goal_gap(world(Pose2D(0.0, 0.0, 0.0), opponents=(blocker,)), CTX, GOAL_3M)
    assert none == 0.0


def test_the_way_ahead_is_free_through_the_goal_mouth_and_blocked_at_a_wall() -> None:
    assert skills.free_ahead_m(world(Pose2D(1.0, 0.0, 0.0)), CTX) == math.inf
    at_wall = world(Pose2D(0.0, HW - 0.6, math.pi / 2))
    assert skills.free_ahead_m(at_wall, CTX) == pytest.approx(0.6 - R - 2 * BR)
    beside_goal = world(Pose2D(HL - 1.0, 1.8, 0.0))  # the end wall beside the mouth
    assert skills.free_ahead_m(beside_goal, CTX) == pytest.approx(1.0 - R - 2 * BR)
    opponent = world(Pose2D(0.0, 0.0, 0.0), opponents=(Point(1.0, 0.0),))
    assert skills.free_ahead_m(opponent, CTX) == pytest.approx(1.0 - R - BR - R - 2 * BR)


def test_the_pre_grasp_point_is_behind_the_ball_and_inside_the_walls() -> None:
    p = skills.pre_grasp_point(Point(1.0, 0.0), GOAL, CTX)
    assert p == Point(1.0 - P.behind_m, 0.0)
    corner = skills.pre_grasp_point(Point(-HL + 0.2, HW - 0.2), GOAL, CTX)
    assert abs(corner.x_m) <= HL - R
    assert abs(corner.y_m) <= HW - R


def test_shoot_goal_kicks_only_aimed_in_range_with_the_ball() -> None:
    aimed = Pose2D(HL - 3.0, 0.0, 0.0)
    out = skills.shoot_goal(world(aimed, held(aimed)), CTX)
    assert out.command.kick
    assert out.status is SkillStatus.SUCCEEDED
    off = Pose2D(HL - 3.0, 0.0, 0.4)
    out = skills.shoot_goal(world(off, held(off)), CTX)
    assert not out.command.kick
    assert out.command.kind is MotionKind.DIRECT
    assert abs(out.command.omega_rad_s) <= P.with_ball_turn_rad_s  # the flippers' limit
    far = Pose2D(HL - 5.0, 0.0, 0.0)
    assert not skills.shoot_goal(world(far, held(far)), CTX).command.kick
    no_ball = skills.shoot_goal(world(aimed, Point(0.0, 0.0)), CTX)
    assert not no_ball.command.kick
    assert no_ball.status is SkillStatus.FAILED


def test_shoot_to_pos_waits_for_a_free_corridor() -> None:
    pose = Pose2D(0.0, 0.0, 0.0)
    target = Point(2.0, 0.0)
    assert skills.shoot_to_pos(world(pose, held(pose)), CTX, target).command.kick
    blocked = world(pose, held(pose), opponents=(Point(1.0, 0.1),))
    assert not skills.shoot_to_pos(blocked, CTX, target).command.kick


def test_go_to_ball_plans_round_the_ball_and_get_ball_drives_straight_at_it() -> None:
    out = skills.go_to_ball(world(Pose2D(2.0, 0.0, math.pi), Point(1.0, 0.0)), CTX, GOAL)
    assert out.command.kind is MotionKind.PLAN
    assert out.command.avoid_ball
    assert out.command.target.point == Point(1.0 - P.behind_m, 0.0)
    behind = Pose2D(1.0 - P.behind_m, 0.0, 0.0)
    out = skills.get_ball(world(behind, Point(1.0, 0.0)), CTX)
    assert out.command.kind is MotionKind.DIRECT
    assert 0.0 < out.command.v_m_s <= P.get_ball_speed_m_s
    # Turned away from it: turn first, no driving.
    turned = Pose2D(1.0 - P.behind_m, 0.0, 1.0)
    out = skills.get_ball(world(turned, Point(1.0, 0.0)), CTX)
    assert out.command.v_m_s == 0.0
    assert out.command.omega_rad_s < 0.0
    gone = skills.get_ball(world(behind, Point(2.5, 0.0)), CTX)
    assert gone.status is SkillStatus.FAILED


def test_dribble_is_limited_to_what_the_flippers_hold() -> None:
    pose = Pose2D(-2.0, 0.0, 0.0)
    out = skills.dribble(world(pose, held(pose)), CTX, Point(2.0, 0.0))
    assert out.command.kind is MotionKind.PLAN
    assert out.command.speed_limit_m_s == P.with_ball_speed_m_s
    assert out.command.omega_limit_rad_s == P.with_ball_turn_rad_s


def test_search_turns_and_observe_faces_the_ball() -> None:
    out = skills.search_ball(world(Pose2D(0.0, 0.0, 0.0)), CTX)
    assert out.command.omega_rad_s == P.search_turn_rad_s
    assert out.command.v_m_s == 0.0
    out = skills.observe_ball(world(Pose2D(0.0, 0.0, 0.0), Point(0.0, 2.0)), CTX)
    assert out.command.kind is MotionKind.FACE
    assert out.command.target.theta_rad == pytest.approx(math.pi / 2)


def test_a_place_on_or_near_a_player_is_moved_off_it_and_a_free_one_kept() -> None:
    need = 2 * R + P.place_gap_m
    me = Pose2D(-0.8, -0.6, 0.0)
    opponent = Point(-1.4, -0.3)
    moved = skills.free_place(world(me, opponents=(opponent,)), CTX, Pose2D(-1.35, -0.15, 0.7))
    assert moved.point.distance_to(opponent) >= need - 1e-9
    assert moved.theta_rad == 0.7
    # Right on the player: it steps back towards this robot.
    on = skills.free_place(world(me, opponents=(opponent,)), CTX, Pose2D(-1.4, -0.3, 0.0))
    assert on.point.distance_to(opponent) >= need - 1e-9
    assert on.point.distance_to(me.point) < opponent.distance_to(me.point)
    # Between two players and the wall: off both, inside the field.
    pair = (Point(0.0, HW - 0.3), Point(0.6, HW - 0.3))
    squeezed = skills.free_place(world(me, opponents=pair), CTX, Pose2D(0.3, HW - 0.3, 0.0))
    assert all(squeezed.point.distance_to(o) >= need - 1e-9 for o in pair)
    assert abs(squeezed.y_m) <= HW - R
    free = Pose2D(1.0, 1.0, 0.3)
    assert skills.free_place(world(me, opponents=(opponent,)), CTX, free) == free

"""The motion stage's skill requests: the speed and turn limits, DIRECT through the clearance
ramp and the blind guard, the ball as an obstacle of the plan, the kicker's guard and the
flippers."""

from __future__ import annotations

import math

import pytest

from csfd.config import load_config
from csfd.model.control import KickRequest, Manoeuvre, MotionCommand, MotionRequest
from csfd.model.geometry import Point, Pose2D
from csfd.model.world import BallEstimate, ObstacleEstimate, PoseEstimate, WorldModel
from csfd.modeling.obstacles import SCAN_MAX_AGE_S
from csfd.motion.drive import Motion, clearance_speed_m_s, step, within_limits
from csfd.motion.kicker import fires
from planners.registry import make_planner
from tests.conftest import ETC

CONFIG = load_config(ETC, "alpha")
FIELD, MOTION = CONFIG.field, CONFIG.planner.motion
PLANNER = make_planner(FIELD, CONFIG.planner)
FRESH_S = 0.01


def _world(pose: Pose2D, *obstacles: Point, ball: Point | None = None) -> WorldModel:
    discs = tuple(ObstacleEstimate(p, 0.25, 0.1, 1.0) for p in obstacles)
    b = None if ball is None else BallEstimate(ball, 0.0, 0.0, 0.02, 1.0)
    return WorldModel("alpha", PoseEstimate(pose, 0.05, 0.05, 1.0), b, (), discs, 1.0)


def _run(
    request: MotionRequest, world: WorldModel, scan_age_s: float = FRESH_S, **kw: bool
) -> MotionCommand:
    return step(request, world, scan_age_s, Motion(), PLANNER, FIELD, MOTION, **kw)[0]


def _direct(
    v: float, omega: float, speed_limit_m_s: float = math.inf, omega_limit_rad_s: float = math.inf
) -> MotionRequest:
    return MotionRequest(
        Manoeuvre.DIRECT, Pose2D(0.0, 0.0, 0.0), speed_limit_m_s, omega_limit_rad_s,
        v_m_s=v, omega_rad_s=omega,
    )  # fmt: skip


def test_direct_velocities_are_driven_as_asked_in_the_open() -> None:
    command = _run(_direct(0.4, 0.3), _world(Pose2D(-2.0, 0.0, 0.0)))
    assert command.v_m_s == pytest.approx(0.4)
    assert command.omega_rad_s == pytest.approx(0.3)
    assert command.note == "direct"


def test_direct_slows_down_for_a_player_ahead_as_the_follower_would() -> None:
    # A player 0.15 m beyond our outline, straight ahead: the follower's ramp speed.
    gap = 0.15
    ahead = Point(-2.0 + FIELD.robot_radius_m + 0.25 + gap, 0.0)
    command = _run(_direct(1.5, 0.0), _world(Pose2D(-2.0, 0.0, 0.0), ahead))
    assert command.v_m_s == pytest.approx(clearance_speed_m_s(gap, MOTION))
    assert command.v_m_s < MOTION.v_min_m_s + 0.2
    # Beside the way, the same player does not slow it down.
    beside = Point(ahead.x_m, 1.0)
    assert _run(_direct(1.5, 0.0), _world(Pose2D(-2.0, 0.0, 0.0), beside)).v_m_s == 1.5


def test_direct_never_drives_blind_but_may_turn_on_the_spot() -> None:
    world = _world(Pose2D(-2.0, 0.0, 0.0))
    assert _run(_direct(0.4, 0.0), world, SCAN_MAX_AGE_S).v_m_s == 0.0
    blind = _run(_direct(0.4, 0.0), world, math.inf)
    assert blind.v_m_s == 0.0
    assert blind.note.startswith("laser blind")
    assert _run(_direct(0.0, 1.0), world, math.inf).omega_rad_s == 1.0


def test_the_limits_keep_a_curve_s_radius_and_cap_a_turn_on_the_spot() -> None:
    assert within_limits(1.0, 1.0, 0.5, math.inf) == (0.5, 0.5)
    assert within_limits(1.0, 2.0, math.inf, 1.0) == (0.5, 1.0)
    assert within_limits(0.0, -3.0, 0.5, 1.3) == (0.0, -1.3)
    command = _run(
        _direct(1.0, 2.6, speed_limit_m_s=0.7, omega_limit_rad_s=1.3), _world(Pose2D(-2, 0, 0))
    )
    assert command.omega_rad_s == pytest.approx(1.3)
    assert command.v_m_s == pytest.approx(0.5)  # radius 1/2.6 kept


def test_a_plan_within_the_speed_limit() -> None:
    request = MotionRequest(Manoeuvre.DRIVE, Pose2D(2.0, 0.0, 0.0), speed_limit_m_s=0.7)
    command = _run(request, _world(Pose2D(-3.0, 0.0, 0.0)))
    assert 0.0 < command.v_m_s <= 0.7 + 1e-9


def test_with_avoid_ball_the_plan_goes_round_the_ball() -> None:
    world = _world(Pose2D(-3.0, 0.0, 0.0), ball=Point(-1.5, 0.0))
    target = Pose2D(0.0, 0.0, 0.0)
    _, straight = step(
        MotionRequest(Manoeuvre.DRIVE, target), world, FRESH_S, Motion(), PLANNER, FIELD, MOTION
    )
    _, around = step(
        MotionRequest(Manoeuvre.DRIVE, target, avoid_ball=True), world, FRESH_S, Motion(),
        PLANNER, FIELD, MOTION,
    )  # fmt: skip

    def nearest_m(path: tuple[Point, ...]) -> float:
        samples = [
            Point(a.x_m + (b.x_m - a.x_m) * t / 20, a.y_m + (b.y_m - a.y_m) * t / 20)
            for a, b in zip(path, path[1:], strict=False)
            for t in range(21)
        ]
        return min(p.distance_to(Point(-1.5, 0.0)) for p in samples)

    assert nearest_m(straight.previous_path) < 0.05
    assert nearest_m(around.previous_path) > FIELD.robot_radius_m


AIM = Point(4.5, 0.0)


@pytest.mark.parametrize(
    ("heading_rad", "have_ball", "kicks"),
    [(0.0, True, True), (0.09, True, True), (0.12, True, False), (0.0, False, False)],
)
def test_the_kicker_fires_only_with_the_ball_held_and_facing_the_aim(
    heading_rad: float, have_ball: bool, kicks: bool
) -> None:
    pose = Pose2D(1.5, 0.0, heading_rad)
    request = MotionRequest(Manoeuvre.FACE, pose, kick=KickRequest(AIM, 0.1), flippers_closed=True)
    command = _run(request, _world(pose), have_ball=have_ball)
    assert command.kick is kicks
    assert fires(request.kick, pose, have_ball) is kicks
    # The flippers open for the kick (the ball must go free), else stay closed as asked.
    assert command.flippers_closed is not kicks


def test_no_kick_request_never_fires_and_the_flippers_follow_the_request() -> None:
    pose = Pose2D(1.5, 0.0, 0.0)
    held = _run(
        MotionRequest(Manoeuvre.FACE, pose, flippers_closed=True), _world(pose), have_ball=True
    )
    assert (held.kick, held.flippers_closed) == (False, True)
    free = _run(MotionRequest(Manoeuvre.FACE, pose), _world(pose), have_ball=True)
    assert (free.kick, free.flippers_closed) == (False, False)


def test_a_robot_in_its_goal_mouth_plans_back_into_the_field() -> None:
    """Beyond the goal line (in the goal, off the field rectangle the planner covers) the
    plan starts from the field's edge in front of the robot, which then drives out to it:
    it does not stand in its goal for the rest of the match."""
    hl = FIELD.half_length_m
    in_goal = Pose2D(-hl - 0.05, 0.6, 0.0)
    target = Pose2D(-hl + 0.35, 0.3, math.pi / 2)
    command = _run(MotionRequest(Manoeuvre.DRIVE, target), _world(in_goal))
    assert not command.plan_failed, command.note
    assert command.v_m_s > 0.0  # out of the goal, forwards
    assert command.waypoints >= 2


def test_backing_off_slows_for_a_wall_or_a_player_behind() -> None:
    """DIRECT backwards (Unstick's back-off): the laser does not see behind, so the speed
    falls by the follower's clearance ramp with the known walls and players behind."""
    open_field = _run(_direct(-0.3, 0.0), _world(Pose2D(0.0, 0.0, 0.0)))
    assert open_field.v_m_s == pytest.approx(-0.3)
    gap = 0.05
    back_to_wall = Pose2D(-FIELD.half_length_m + FIELD.robot_radius_m + gap, 0.0, 0.0)
    near_wall = _run(_direct(-0.3, 0.0), _world(back_to_wall))
    assert near_wall.v_m_s == pytest.approx(-clearance_speed_m_s(gap, MOTION))
    behind = Point(-2.0 - 2 * FIELD.robot_radius_m - gap, 0.0)
    near_player = _run(_direct(-0.3, 0.0), _world(Pose2D(-2.0, 0.0, 0.0), behind))
    assert near_player.v_m_s == pytest.approx(-clearance_speed_m_s(gap, MOTION))

"""The motion step with the configured planner: drive, face, fail, and never drive blind."""

from __future__ import annotations

import math

import pytest

from csfd.config import load_config
from csfd.model.control import Manoeuvre, MotionCommand, MotionRequest
from csfd.model.geometry import Point, Pose2D
from csfd.model.world import ObstacleEstimate, PoseEstimate, WorldModel
from csfd.modeling.obstacles import SCAN_MAX_AGE_S
from csfd.motion.blind import FULL_SPEED_SCAN_AGE_S
from csfd.motion.drive import FACE_GAIN_PER_S, FACE_TOLERANCE_RAD, Motion, step
from planners.registry import make_planner
from tests.conftest import ETC

CONFIG = load_config(ETC, "alpha")
FIELD, MOTION = CONFIG.field, CONFIG.planner.motion
PLANNER = make_planner(FIELD, CONFIG.planner)
FRESH_S = 0.01
NO_PATH = Motion()


def _world(pose: Pose2D, *obstacles: Point) -> WorldModel:
    discs = tuple(ObstacleEstimate(p, 0.25, 0.1, 1.0) for p in obstacles)
    return WorldModel("alpha", PoseEstimate(pose, 0.05, 0.05, 1.0), None, (), discs, 1.0)


def _drive(
    world: WorldModel, to: Point, scan_age_s: float, state: Motion = NO_PATH
) -> tuple[MotionCommand, Motion]:
    request = MotionRequest(Manoeuvre.DRIVE, Pose2D(to.x_m, to.y_m, 0.0))
    return step(request, world, scan_age_s, state, PLANNER, FIELD, MOTION)


def test_a_clear_straight_path_is_driven_at_top_speed_and_remembered() -> None:
    world = _world(Pose2D(-3.0, 0.0, 0.0))
    command, state = _drive(world, Point(2.0, 0.0), FRESH_S)
    assert command.v_m_s == pytest.approx(MOTION.v_max_m_s)
    assert command.note == "driving"
    assert command.waypoints == len(state.previous_path) >= 2
    assert state.previous_path[-1].distance_to(Point(2.0, 0.0)) < 0.1
    assert not command.plan_failed


def test_an_obstacle_ahead_slows_the_robot_down() -> None:
    clear, _ = _drive(_world(Pose2D(-3.0, 0.0, 0.0)), Point(2.0, 0.0), FRESH_S)
    near, _ = _drive(_world(Pose2D(-3.0, 0.0, 0.0), Point(-2.2, 0.3)), Point(2.0, 0.0), FRESH_S)
    assert 0.0 < near.v_m_s < clear.v_m_s


def test_an_aging_scan_slows_the_robot_at_once_a_stale_one_stops_it() -> None:
    world = _world(Pose2D(-3.0, 0.0, 0.0))
    fresh, _ = _drive(world, Point(2.0, 0.0), FULL_SPEED_SCAN_AGE_S)
    aging, _ = _drive(world, Point(2.0, 0.0), 0.5 * (FULL_SPEED_SCAN_AGE_S + SCAN_MAX_AGE_S))
    stale, _ = _drive(world, Point(2.0, 0.0), SCAN_MAX_AGE_S)
    missing, _ = _drive(world, Point(2.0, 0.0), math.inf)
    assert fresh.v_m_s == pytest.approx(MOTION.v_max_m_s)
    assert aging.v_m_s == pytest.approx(0.5 * fresh.v_m_s)
    assert aging.omega_rad_s == pytest.approx(0.5 * fresh.omega_rad_s)
    assert "laser blind" in aging.note
    for blind in (stale, missing):
        assert (blind.v_m_s, blind.omega_rad_s) == (0.0, 0.0)
        assert "laser blind" in blind.note
    assert "no scan" in missing.note


def test_blind_the_robot_may_still_turn_on_the_spot() -> None:
    world = _world(Pose2D(-3.0, 0.0, math.pi))  # facing away from the target
    seeing, _ = _drive(world, Point(2.0, 0.0), FRESH_S)
    blind, _ = _drive(world, Point(2.0, 0.0), math.inf)
    assert seeing.v_m_s == 0.0
    assert abs(seeing.omega_rad_s) > 0.0
    assert (blind.v_m_s, blind.omega_rad_s) == (0.0, seeing.omega_rad_s)


def test_holding_at_the_target_turns_to_face_the_ball() -> None:
    world = _world(Pose2D(1.0, 0.0, 0.0))
    state = Motion((Point(0.0, 0.0), Point(1.0, 0.0)))
    turn = MotionRequest(Manoeuvre.FACE, Pose2D(1.0, 0.0, 0.5))
    command, kept = step(turn, world, math.inf, state, PLANNER, FIELD, MOTION)
    assert command.v_m_s == 0.0
    assert command.omega_rad_s == pytest.approx(FACE_GAIN_PER_S * 0.5)
    assert command.note == "at target"
    assert kept is state
    facing = MotionRequest(Manoeuvre.FACE, Pose2D(1.0, 0.0, FACE_TOLERANCE_RAD * 0.9))
    command, _ = step(facing, world, FRESH_S, state, PLANNER, FIELD, MOTION)
    assert command.omega_rad_s == 0.0


def test_no_plan_stops_the_robot_and_forgets_the_path() -> None:
    state = Motion((Point(-3.0, 0.0), Point(2.0, 0.0)))
    outside = Point(FIELD.half_length_m + 5.0, 0.0)
    command, state = _drive(_world(Pose2D(-3.0, 0.0, 0.0)), outside, FRESH_S, state)
    assert command.plan_failed
    assert (command.v_m_s, command.omega_rad_s) == (0.0, 0.0)
    assert command.note.startswith("no plan: TargetOutsideField")
    assert state.previous_path == ()

"""The goal step: the coordination's role target, or a commanded destination."""

from __future__ import annotations

from csfd.behaviour.coordination import GOTO_ARRIVED_M, goto, step
from csfd.config import load_config
from csfd.coordination.assignment import CoordinationState
from csfd.model.geometry import Point, Pose2D
from csfd.model.roles import Role
from csfd.model.world import BallEstimate, PoseEstimate, WorldModel
from tests.conftest import ETC

CONFIG = load_config(ETC, "alpha")


def _world(x: float, y: float, theta: float, ball: Point | None = None) -> WorldModel:
    pose = PoseEstimate(Pose2D(x, y, theta), 0.05, 0.05, 1.0)
    b = None if ball is None else BallEstimate(ball, 0.0, 0.0, 0.05, 1.0)
    return WorldModel("alpha", pose, b, (), (), 1.0)


def test_alone_a_field_player_goes_for_the_active_role_and_reports_it() -> None:
    state = CoordinationState.initial("alpha", goalkeeper=False)
    world = _world(-1.0, 0.0, 0.0, ball=Point(1.0, 0.5))
    goal, decision, new_state = step(world, {}, state, CONFIG.coordination, CONFIG.field, 1.0)
    assert goal.role is Role.ACTIVE
    assert goal.target == decision.target
    assert goal.at_target is decision.at_target
    assert decision.report.robot == "alpha"
    assert new_state.role is Role.ACTIVE
    assert state.role is None  # the state passed in is a value: untouched


def test_goto_keeps_the_heading_and_says_when_it_is_there() -> None:
    far = goto(_world(0.0, 0.0, 0.7), Point(2.0, 1.0))
    assert far.target == Pose2D(2.0, 1.0, 0.7)
    assert not far.at_target
    assert far.role is None
    near = goto(_world(2.0 + GOTO_ARRIVED_M * 0.9, 1.0, 0.7), Point(2.0, 1.0))
    assert near.at_target

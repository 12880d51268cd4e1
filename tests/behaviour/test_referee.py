"""The referee's word over the cycle's goal (csfd.behaviour.referee)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from csfd.behaviour import positioning
from csfd.behaviour import referee as rules
from csfd.model.control import Goal, Manoeuvre
from csfd.model.geometry import Point, Pose2D
from csfd.model.referee import GamePhase, HeardReferee, RefereeDecision, Side
from csfd.model.roles import Role
from csfd.model.world import WorldModel
from tests.behaviour.world_models import FIELD, world

ROSTER = ("goalie", "alpha", "bravo", "charlie")
POSES = (
    Pose2D(-4.0, 0.0, 0.0), Pose2D(-0.45, 0.0, 0.0), Pose2D(-1.5, 1.2, 0.0),
    Pose2D(-2.2, -1.0, 0.0),
)  # fmt: skip
PREPARE = RefereeDecision(GamePhase.KICKOFF_PREPARE, Side.US, 0, 0, 1, 0.0, 0.0, POSES)


def model(me: str, pose: Pose2D, mates: tuple[str, ...] = ()) -> WorldModel:
    m = world(pose, Point(0.0, 0.0), mates=tuple((n, Pose2D(0, 0, 0), Role.SUPPORT) for n in mates))
    return dataclasses.replace(m, me=me)


def heard(decision: RefereeDecision, age_s: float = 0.1) -> HeardReferee:
    return HeardReferee(decision, age_s, 1)


ATTACK = Goal(Pose2D(1.0, 0.5, 0.0), False, Role.ACTIVE)


def test_without_a_referee_the_robot_plays_as_before() -> None:
    order = rules.step(None, model("alpha", Pose2D(0, 0, 0)), ROSTER)
    assert order.order is rules.Order.PLAY
    assert rules.override(order, ATTACK, positioning.Hold(), model("alpha", Pose2D(0, 0, 0)),
                          FIELD) is None  # fmt: skip


@pytest.mark.parametrize("phase", [GamePhase.STOPPED, GamePhase.HALF_TIME, GamePhase.FINISHED])
def test_a_stoppage_halts(phase: GamePhase) -> None:
    d = dataclasses.replace(PREPARE, phase=phase)
    assert rules.step(heard(d), model("alpha", Pose2D(0, 0, 0)), ROSTER).halts


def test_a_silent_referee_halts_the_team() -> None:
    d = dataclasses.replace(PREPARE, phase=GamePhase.PLAYING)
    m = model("alpha", Pose2D(0, 0, 0))
    assert not rules.step(heard(d, rules.REFEREE_STALE_S), m, ROSTER).halts
    order = rules.step(heard(d, rules.REFEREE_STALE_S + 0.1), m, ROSTER)
    assert order.halts
    assert "silent" in order.note


def test_kickoff_slots_go_by_roster_among_those_present() -> None:
    assert rules.kickoff_slot("goalie", ROSTER, ["alpha"]) == 0
    assert rules.kickoff_slot("alpha", ROSTER, ["goalie", "bravo", "charlie"]) == 1
    assert rules.kickoff_slot("charlie", ROSTER, ["goalie", "alpha", "bravo"]) == 3
    # alpha taken off: bravo takes the kicker's pose, charlie the next.
    assert rules.kickoff_slot("bravo", ROSTER, ["goalie", "charlie"]) == 1
    assert rules.kickoff_slot("charlie", ROSTER, ["goalie", "bravo"]) == 2


def test_a_teammate_present_by_its_token_keeps_its_slot_while_its_data_are_stale() -> None:
    """charlie hears bravo's presence token but no fresh data of it: still slot 3, not 2."""
    m = model("charlie", Pose2D(-2.0, -1.0, 0.0), ("goalie", "alpha"))
    assert rules.step(heard(PREPARE), m, ROSTER).target == POSES[2]
    assert rules.step(heard(PREPARE), m, ROSTER, ["bravo"]).target == POSES[3]


def test_prepare_drives_to_the_kickoff_pose_avoiding_the_ball_then_waits_there() -> None:
    far = model("bravo", Pose2D(2.0, -1.0, 0.0), ("goalie", "alpha", "charlie"))
    order = rules.step(heard(PREPARE), far, ROSTER)
    assert (order.order, order.target) == (rules.Order.PLACE, POSES[2])
    ruled = rules.override(order, ATTACK, positioning.Hold(), far, FIELD)
    assert ruled is not None
    goal, request, hold = ruled
    assert (goal.target, goal.at_target) == (POSES[2], False)
    assert (request.manoeuvre, request.target, request.avoid_ball) == (
        Manoeuvre.DRIVE, POSES[2], True,
    )  # fmt: skip
    there = model("bravo", Pose2D(-1.45, 1.2, 1.0), ("goalie", "alpha", "charlie"))
    ruled = rules.override(rules.step(heard(PREPARE), there, ROSTER), ATTACK, hold, there, FIELD)
    assert ruled is not None
    goal, request, _ = ruled
    assert goal.at_target
    assert request.manoeuvre is Manoeuvre.FACE  # waits, turning to the pose's heading


def test_a_hold_left_from_the_kickoff_before_does_not_keep_the_robot_off_its_pose() -> None:
    """The goalkeeper's pose is the same at every kick-off: its hold on it from the first
    must not leave it standing 'at target' where play left it, 0.8 m away."""
    hold = positioning.Hold(POSES[0].point)  # arrived there at the kick-off before
    away = model("goalie", Pose2D(-4.3, 0.7, 1.0), ("alpha", "bravo", "charlie"))
    ruled = rules.override(rules.step(heard(PREPARE), away, ROSTER), ATTACK, hold, away, FIELD)
    assert ruled is not None
    goal, request, hold = ruled
    assert (goal.target, goal.at_target) == (POSES[0], False)
    assert (request.manoeuvre, request.target) == (Manoeuvre.DRIVE, POSES[0])
    assert hold.at is None
    # Pushed a little off it after arriving (within KICKOFF_REPLACE_M, 0.25 m): it keeps waiting.
    near = model("goalie", Pose2D(-3.9, 0.05, 0.0), ("alpha", "bravo", "charlie"))
    kept = positioning.Hold(POSES[0].point)
    ruled = rules.override(rules.step(heard(PREPARE), near, ROSTER), ATTACK, kept, near, FIELD)
    assert ruled is not None
    assert ruled[1].manoeuvre is Manoeuvre.FACE


def test_at_the_opponents_kickoff_targets_stay_out_of_the_centre_circle() -> None:
    ready = dataclasses.replace(PREPARE, phase=GamePhase.READY, kickoff=Side.THEM)
    m = model("alpha", Pose2D(-1.5, 0.0, 0.0))
    order = rules.step(heard(ready), m, ROSTER)
    assert (order.order, order.keep_out_of_circle) == (rules.Order.PLAY, True)
    into_circle = Goal(Pose2D(-0.2, 0.1, 0.0), False, Role.ACTIVE)
    ruled = rules.override(order, into_circle, positioning.Hold(), m, FIELD)
    assert ruled is not None
    t = ruled[0].target
    keep = FIELD.centre_circle_radius_m + FIELD.robot_radius_m
    assert math.hypot(t.x_m, t.y_m) > keep
    assert math.atan2(t.y_m, t.x_m) == pytest.approx(math.atan2(0.1, -0.2))
    # Our own kick-off, or once the ball moved (PLAYING): no restriction.
    for d in (dataclasses.replace(ready, kickoff=Side.US),
              dataclasses.replace(ready, phase=GamePhase.PLAYING, kickoff=None)):  # fmt: skip
        order = rules.step(heard(d), m, ROSTER)
        assert rules.override(order, into_circle, positioning.Hold(), m, FIELD) is None

"""The behaviour stage after the coordination: positioning as the baseline, the skills per
role otherwise, and the tally of skill starts and seconds."""

from __future__ import annotations

import dataclasses

import pytest

from csfd.behaviour import play
from csfd.model.control import Goal, Manoeuvre
from csfd.model.geometry import Point, Pose2D
from csfd.model.roles import Role
from csfd.model.skill import SkillName
from tests.behaviour.world_models import CONFIG, FIELD, NOW_S, held, world

POSITIONING = dataclasses.replace(CONFIG, mode="positioning")


def test_positioning_mode_drives_to_the_role_target_whatever_the_ball() -> None:
    pose = Pose2D(1.0, 0.0, 0.0)
    model = world(pose, held(pose))
    goal = Goal(Pose2D(-2.0, 1.0, 0.0), False, Role.ACTIVE)
    request, choice, _ = play.step(goal, model, True, POSITIONING, FIELD, play.Play(), NOW_S)
    assert choice is None
    assert request.manoeuvre is Manoeuvre.DRIVE
    assert request.target == goal.target
    assert request.kick is None
    assert not request.flippers_closed


def test_skills_mode_with_the_ball_held_in_range_aims_and_kicks_with_closed_flippers() -> None:
    pose = Pose2D(2.0, 0.0, 0.0)  # 2.5 m from the goal, facing its centre
    model = world(pose, held(pose))
    goal = Goal(pose, True, Role.ACTIVE)
    state = play.Play()
    kicked, choice = False, None
    for i in range(4):  # haveBall counts after two cycles
        request, choice, state = play.step(goal, model, True, CONFIG, FIELD, state, NOW_S + 0.1 * i)
        assert choice is not None
        kicked = kicked or request.kick is not None
    assert choice is not None
    assert choice.skill is SkillName.SHOOT_GOAL
    assert kicked


def test_the_sensor_not_the_ball_s_place_says_have_ball() -> None:
    pose = Pose2D(2.0, 0.0, 0.0)
    model = world(pose, held(pose))  # the world model's ball in the flippers ...
    goal = Goal(pose, True, Role.ACTIVE)
    state = play.Play()
    for i in range(4):  # ... but the sensor says no: no skill with the ball
        request, choice, state = play.step(
            goal, model, False, CONFIG, FIELD, state, NOW_S + 0.1 * i
        )
        assert choice is not None
        assert choice.skill in {SkillName.GO_TO_BALL, SkillName.GET_BALL}
        assert not request.flippers_closed


def test_the_goalkeeper_role_keeps_goal_and_goto_positions() -> None:
    pose = Pose2D(-4.1, 0.0, 1.57)
    model = world(pose, Point(0.0, 1.0))
    keeper = Goal(pose, True, Role.GOALKEEPER)
    _, choice, _ = play.step(keeper, model, False, CONFIG, FIELD, play.Play(), NOW_S)
    assert choice is not None
    assert choice.skill is SkillName.KEEP_GOAL
    goto = Goal(Pose2D(1.0, 1.0, 0.0), False, None)
    request, none, _ = play.step(goto, model, False, CONFIG, FIELD, play.Play(), NOW_S)
    assert none is None
    assert request.manoeuvre is Manoeuvre.DRIVE


def test_the_tally_counts_starts_and_seconds() -> None:
    tally = play.SkillTally()
    for skill in ["GoToBall", "GoToBall", "GetBall", None, "GoToBall"]:
        tally.count(skill, 0.1)
    d = tally.as_dict()
    assert d["GoToBall"] == {"starts": 2, "seconds": pytest.approx(0.3), "mean_s": 0.15}
    assert d["GetBall"]["starts"] == 1


def test_the_team_s_skills_sum_the_robots_tallies() -> None:
    a, b = play.SkillTally(), play.SkillTally()
    for skill in ["GoToBall", "GetBall", "GetBall"]:
        a.count(skill, 0.1)
    for skill in ["GoToBall", "GoToBall", "GoToBall"]:
        b.count(skill, 0.1)
    team = play.team_skills([a.as_dict(), b.as_dict(), {}])
    assert team["GoToBall"] == {"starts": 2, "mean_s": 0.2}
    assert team["GetBall"] == {"starts": 1, "mean_s": 0.2}

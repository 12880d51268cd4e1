"""The action selection playing in the world: one active player scores from scratch, and a
short match of our skill team (csfd.sim.skill_driver.SkillTeam) through run_match."""

from __future__ import annotations

import math

from csfd.behaviour.selection import SelectionState, step
from csfd.model.geometry import Point, Pose2D
from csfd.model.roles import Role
from csfd.model.skill import SkillName
from csfd.sim.match import run_match
from csfd.sim.match_config import Team
from csfd.sim.skill_driver import SkillTeam, world_model_for
from planners.registry import make_planner
from tests.sim.common import FIELD, MATCH, physics_world
from tests.sim.test_skills_world import BEHAVIOUR, CONFIG, CTX, driver, in_goal


def test_the_active_player_s_selection_takes_the_ball_and_scores_into_an_empty_goal() -> None:
    w = physics_world()
    w.add_robot("us-2", Pose2D(-1.0, 1.5, -math.pi / 2), team="us")
    w.ball = Point(-0.5, -0.8)
    drive = driver()
    state = SelectionState()
    used: list[SkillName] = []
    scored = False
    for _ in range(400):  # 40 s
        snap = w.snapshot()
        wm = world_model_for(snap, "us-2", FIELD)
        choice, state = step(wm, Role.ACTIVE, wm.pose.pose, CTX, BEHAVIOUR, state, snap.time_s)
        if not used or used[-1] is not choice.skill:
            used.append(choice.skill)
        cmd = drive.command(choice.output.command, wm)
        w.set_command("us-2", cmd.v_m_s, cmd.omega_rad_s)
        if cmd.kick:
            w.kick("us-2")
        for _ in range(10):
            w.step(MATCH.physics.substep_s)
            scored = scored or in_goal(w.ball, 1.0)
        if scored:
            break
    assert scored, (used, w.ball)
    assert used[0] is SkillName.GO_TO_BALL
    shot = used.index(SkillName.SHOOT_GOAL)  # then it follows the rolling ball
    assert SkillName.GET_BALL in used[:shot]


def team() -> SkillTeam:
    planner = make_planner(FIELD, CONFIG.planner)
    return SkillTeam(FIELD, BEHAVIOUR, planner, CONFIG.planner.motion, MATCH.control_period_s)


def test_our_skill_team_scores_against_an_empty_field_and_uses_its_skills() -> None:
    us = team()
    result = run_match(MATCH, FIELD, us, 60.0, seed=3, opponents="none", first_kickoff=Team.US)
    assert result.finished
    assert result.referee.score.us >= 2, result.summary()
    assert result.referee.score.them == 0
    for skill in (SkillName.GO_TO_BALL, SkillName.GET_BALL, SkillName.SHOOT_GOAL):
        assert us.use[skill].starts > 0, us.use
    assert us.use[SkillName.KEEP_GOAL].seconds > 50.0

"""Unstick in the match world: a robot whose play keeps driving it into a wall (as a robot
whose localization has gone wrong does) is freed by the action selection's Unstick.

Virtual time: the physics world steps 10 ms substeps, the selection decides every 100 ms
through the daemon's motion stage (csfd.sim.skill_driver.Driver: drive.step), and the stall
flags are the simulated Pioneer's own (csfd.sim.pioneer.PhysicsBody.drive: commanded, but the
body does not follow). The "play" is a field player's selection on a world model that puts
the robot 1.5 m from where it stands: it plans through the wall it cannot see.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from csfd.behaviour import selection
from csfd.behaviour.selection import SelectionState
from csfd.behaviour.skills import SkillContext
from csfd.behaviour.unstick import StallReading
from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D
from csfd.model.roles import Role
from csfd.model.skill import SkillName
from csfd.model.world import PoseEstimate, WorldModel
from csfd.sim.pioneer import PhysicsBody
from csfd.sim.skill_driver import Driver, load_behaviour_config, world_model_for
from planners.registry import make_planner
from tests.conftest import ETC
from tests.sim.common import FIELD, MATCH, R, physics_world

CONFIG = load_config(ETC, "alpha")
BEHAVIOUR = load_behaviour_config(ETC)
CTX = SkillContext(FIELD, BEHAVIOUR.skills, have_ball=False)
PERIOD_S = MATCH.control_period_s
HL, HW = FIELD.half_length_m, FIELD.half_width_m
# How far off the robot's belief is (towards the field's inside), and the bound of the run.
BELIEF_OFF_M = 1.5
CYCLES = 100


def wrong_belief(wm: WorldModel, towards_inside: tuple[float, float]) -> WorldModel:
    p = wm.pose.pose
    dx, dy = towards_inside
    pose = Pose2D(p.x_m + dx * BELIEF_OFF_M, p.y_m + dy * BELIEF_OFF_M, p.theta_rad)
    return dataclasses.replace(wm, pose=dataclasses.replace(wm.pose, pose=pose))


@pytest.mark.parametrize(
    ("start", "inside"),
    [
        # Facing the side wall, its front against it.
        (Pose2D(0.5, HW - R - 0.01, math.pi / 2), (0.0, -1.0)),
        # Facing our end wall beside the goal (where bravo stood pinned for a whole match).
        (Pose2D(-HL + R + 0.01, -1.4, math.pi), (1.0, 0.0)),
    ],
)
def test_unstick_frees_a_robot_that_drives_into_a_wall(
    start: Pose2D, inside: tuple[float, float]
) -> None:
    # Its role's target lies ahead of where it believes it is: beyond the wall in truth.
    believed = Pose2D(start.x_m + inside[0] * BELIEF_OFF_M, start.y_m + inside[1] * BELIEF_OFF_M, 0)
    ahead_m = BELIEF_OFF_M - 0.3
    target = Pose2D(
        believed.x_m + ahead_m * math.cos(start.theta_rad),
        believed.y_m + ahead_m * math.sin(start.theta_rad),
        start.theta_rad,
    )
    w = physics_world()
    w.add_robot("us-2", start, team="us")
    w.ball = Point(2.0, 0.0)
    body = PhysicsBody(w, "us-2", CONFIG.pioneer.kicker_bit)
    drive = Driver(make_planner(FIELD, CONFIG.planner), FIELD, CONFIG.planner.motion)
    state = SelectionState()
    last_v, stalled, skills = 0.0, False, []
    for cycle in range(CYCLES):
        now = cycle * PERIOD_S
        wm = wrong_belief(world_model_for(w.snapshot(), "us-2", FIELD), inside)
        choice, state = selection.step(
            wm, Role.SUPPORT, target, CTX, BEHAVIOUR, state, now, StallReading(stalled, last_v)
        )
        skills.append(choice.skill)
        cmd = drive.command(choice.output.command, wm)
        last_v = cmd.v_m_s
        # The simulated Pioneer's wheels: set each substep, the stall flag of the last one.
        for _ in range(round(PERIOD_S / MATCH.physics.substep_s)):
            stalled = body.drive(cmd.v_m_s, cmd.omega_rad_s)
            w.step(MATCH.physics.substep_s)
        if SkillName.UNSTICK in skills and choice.skill is not SkillName.UNSTICK:
            break
    assert SkillName.GO_TO_POS in skills[:5]  # the play pushed first
    assert SkillName.UNSTICK in skills, skills
    first = skills.index(SkillName.UNSTICK)
    # Noticed within the stall window (and a cycle or two for the wheels to stall).
    assert first * PERIOD_S <= BEHAVIOUR.unstick.window_s + 0.5
    pose = w.snapshot().robot("us-2").pose
    # Off the wall, and turned: its heading at least 45 degrees from straight into it.
    wall_normal = math.atan2(-inside[1], -inside[0])  # the way into the wall
    assert abs(math.remainder(pose.theta_rad - wall_normal, math.tau)) > math.pi / 4, pose
    off_wall_m = min(HL - abs(pose.x_m), HW - abs(pose.y_m)) - R
    assert off_wall_m > 0.1, pose


def test_without_stall_flags_no_robot_unsticks() -> None:
    """A base that reports no stall (None: no SIP, or the ground-truth SkillTeam) never
    starts Unstick, whatever the robot does."""
    w = physics_world()
    start = Pose2D(0.5, HW - R - 0.01, math.pi / 2)
    w.add_robot("us-2", start, team="us")
    state = SelectionState()
    wm = world_model_for(w.snapshot(), "us-2", FIELD)
    wm = dataclasses.replace(wm, pose=PoseEstimate(start, 0.02, 0.01, 0.0))
    for cycle in range(30):
        choice, state = selection.step(
            wm, Role.SUPPORT, start, CTX, BEHAVIOUR, state, cycle * PERIOD_S, None
        )
        assert choice.skill is not SkillName.UNSTICK

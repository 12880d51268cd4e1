"""The active player in a duel for the ball, in the match world: an opponent pushes at the
ball from the other side, the wheels stall, and that is a duel, not a robot stuck.

Measured in four fast matches (300 s; reactive and zonal seed 1, reactive and swarm after
83ca689): 41 of the active player's Unstick escapes started with the ball within 0.6 m; of the
26 after our own touch, the opponents had the ball within 4 s 13 times, we 2 times. The escape
backs off and turns away, leaving the ball to the opponent pushing against it. Here: the
active selection with the stall flags of the simulated Pioneer, an opponent driving at the
ball; virtual time.
"""

from __future__ import annotations

import math

from csfd.behaviour import selection
from csfd.behaviour.selection import SelectionState
from csfd.behaviour.unstick import StallReading
from csfd.model.geometry import Point, Pose2D
from csfd.model.roles import Role
from csfd.model.skill import SkillName
from csfd.sim.pioneer import PhysicsBody
from csfd.sim.skill_driver import world_model_for
from tests.sim.common import FIELD, MATCH, physics_world, seated_ball
from tests.sim.test_skills_world import BEHAVIOUR, CONFIG, CTX, driver

PERIOD_S = MATCH.control_period_s
SUBSTEPS = round(PERIOD_S / MATCH.physics.substep_s)
PUSH_M_S = 0.6  # the opponent drives at the ball, straight, all along


def test_the_active_player_pressed_in_a_duel_for_the_ball_does_not_back_off() -> None:
    w = physics_world()
    me = Pose2D(0.0, 0.0, 0.0)
    w.add_robot("us-2", me, team="us")
    w.ball = ball = seated_ball(me)
    # Facing us, its front against the ball's other side.
    w.add_robot("them-2", Pose2D(2 * ball.x_m - me.x_m, 0.0, math.pi), team="them")
    body = PhysicsBody(w, "us-2", CONFIG.pioneer.kicker_bit)
    drive, state = driver(), SelectionState()
    last_v = last_omega = 0.0
    stalled, stall_cycles = False, 0
    skills: list[SkillName] = []
    for cycle in range(round(4.0 / PERIOD_S)):
        wm = world_model_for(w.snapshot(), "us-2", FIELD)
        reading = StallReading(stalled, last_v, last_omega)
        choice, state = selection.step(
            wm, Role.ACTIVE, wm.pose.pose, CTX, BEHAVIOUR, state, cycle * PERIOD_S, reading
        )
        skills.append(choice.skill)
        cmd = drive.command(choice.output.command, wm)
        last_v, last_omega = cmd.v_m_s, cmd.omega_rad_s
        for _ in range(SUBSTEPS):
            stalled = body.drive(cmd.v_m_s, cmd.omega_rad_s)
            w.set_command("them-2", PUSH_M_S, 0.0)
            w.step(MATCH.physics.substep_s)
        stall_cycles += stalled
    assert stall_cycles >= 10  # the duel did stall our wheels
    assert SkillName.UNSTICK not in skills, skills
    mine = w.snapshot().robot("us-2").pose.point
    assert mine.distance_to(w.ball) < 0.6  # still at the ball


def test_away_from_the_ball_a_stalled_active_player_still_unsticks() -> None:
    """A robot pinned against a robot with the ball far away is stuck: Unstick frees it."""
    w = physics_world()
    me = Pose2D(0.0, 0.0, 0.0)
    w.add_robot("us-2", me, team="us")
    w.add_robot("them-2", Pose2D(0.5, 0.0, math.pi), team="them")  # body against body
    w.ball = Point(-3.0, 2.0)
    body = PhysicsBody(w, "us-2", CONFIG.pioneer.kicker_bit)
    state = SelectionState()
    skills: list[SkillName] = []
    for cycle in range(round(3.0 / PERIOD_S)):
        wm = world_model_for(w.snapshot(), "us-2", FIELD)
        # It pushes ahead at 0.5 m/s (a wrong pose's plan), the other one holds against it.
        stalled = False
        for _ in range(SUBSTEPS):
            stalled = body.drive(0.5, 0.0)
            w.set_command("them-2", PUSH_M_S, 0.0)
            w.step(MATCH.physics.substep_s)
        choice, state = selection.step(
            wm, Role.ACTIVE, wm.pose.pose, CTX, BEHAVIOUR, state, cycle * PERIOD_S,
            StallReading(stalled, 0.5),
        )  # fmt: skip
        skills.append(choice.skill)
    assert SkillName.UNSTICK in skills, skills

"""A field player's place in the match world when another player stands on it.

The coordination's strategic and support places ignore the opponents, so a place can lie on
one (a zonal defender holding its spot). Measured in a fast match (reactive, seed 1): our
strategic player drove at its place on an opponent, its flippers (0.15 m beyond the body)
pressed into it, the wheels stalled, Unstick backed it off, and it drove in again: five
escapes in 17 s. Here the same in the physics: the selection (GoToPos, ObserveBall) through
the daemon's motion stage, the stall flags the simulated Pioneer's own; virtual time.
"""

from __future__ import annotations

import math

from csfd.behaviour import selection
from csfd.behaviour.selection import SelectionState
from csfd.behaviour.skills import SkillContext
from csfd.behaviour.unstick import StallReading
from csfd.model.geometry import Point, Pose2D
from csfd.model.roles import Role
from csfd.model.skill import SkillName
from csfd.sim.pioneer import PhysicsBody
from csfd.sim.skill_driver import world_model_for
from tests.sim.common import FIELD, MATCH, R, physics_world
from tests.sim.test_skills_world import BEHAVIOUR, CONFIG, driver

CTX = SkillContext(FIELD, BEHAVIOUR.skills, have_ball=False)
PERIOD_S = MATCH.control_period_s
SECONDS = 8.0
FLIPPER_REACH_M = MATCH.physics.flippers.reach_m


def test_a_place_on_an_opponent_is_taken_beside_it_without_pushing_into_it() -> None:
    opponent = Point(-1.4, -0.3)
    w = physics_world()
    w.add_robot("us-2", Pose2D(-0.8, -0.6, 2.0), team="us")
    w.add_robot("them-2", Pose2D(opponent.x_m, opponent.y_m, 0.0), team="them")  # stands
    w.ball = Point(0.25, -1.5)
    place = Pose2D(-1.35, -0.15, 0.0)  # on the opponent, as the coordination gave it
    body = PhysicsBody(w, "us-2", CONFIG.pioneer.kicker_bit)
    drive = driver()
    state = SelectionState()
    last_v = last_omega = 0.0
    stalled = False
    skills: list[SkillName] = []
    closest_gap_m = math.inf  # between the two bodies
    for cycle in range(round(SECONDS / PERIOD_S)):
        wm = world_model_for(w.snapshot(), "us-2", FIELD)
        reading = StallReading(stalled, last_v, last_omega)
        choice, state = selection.step(
            wm, Role.STRATEGIC, place, CTX, BEHAVIOUR, state, cycle * PERIOD_S, reading
        )
        skills.append(choice.skill)
        cmd = drive.command(choice.output.command, wm)
        last_v, last_omega = cmd.v_m_s, cmd.omega_rad_s
        for _ in range(round(PERIOD_S / MATCH.physics.substep_s)):
            stalled = body.drive(cmd.v_m_s, cmd.omega_rad_s)
            w.step(MATCH.physics.substep_s)
        at = w.snapshot().robot("us-2").pose.point
        closest_gap_m = min(closest_gap_m, at.distance_to(opponent) - 2 * R)
    assert SkillName.UNSTICK not in skills, skills
    assert closest_gap_m > FLIPPER_REACH_M  # its flippers never touched the opponent
    me = w.snapshot().robot("us-2").pose
    assert me.point.distance_to(place.point) < 2 * R + BEHAVIOUR.skills.place_gap_m + 0.2, me
    assert skills[-1] is SkillName.OBSERVE_BALL, skills[-10:]  # arrived: it watches the ball
    bearing = me.point.bearing_to(w.ball)
    assert abs(math.remainder(bearing - me.theta_rad, math.tau)) < 0.5

"""The skills and the goalkeeper in the match world: each scripted situation is played in the
physics, a decision every 100 ms (10 ms substeps, virtual time), through the same adapter
the matches use (csfd.sim.skill_driver: the ground-truth world model, the planner and the
follower)."""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest

from csfd.behaviour import goalkeeper, skills
from csfd.behaviour.goalkeeper import KeeperState
from csfd.behaviour.skills import SkillContext
from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D
from csfd.model.skill import SkillName, SkillOutput, SkillStatus
from csfd.model.world import WorldModel
from csfd.sim.skill_driver import Driver, keeper_cycle, load_behaviour_config, world_model_for
from csfd.sim.world import World
from planners.registry import make_planner
from tests.conftest import ETC
from tests.sim.common import BR, FIELD, MATCH, R, physics_world, seated_ball

CONFIG = load_config(ETC, "alpha")
BEHAVIOUR = load_behaviour_config(ETC)
CTX = SkillContext(FIELD, BEHAVIOUR.skills)
PERIOD_S = MATCH.control_period_s
HL, HW = FIELD.half_length_m, FIELD.half_width_m

Skill = Callable[[WorldModel], SkillOutput]


def driver() -> Driver:
    return Driver(make_planner(FIELD, CONFIG.planner), FIELD, CONFIG.planner.motion)


def play(world: World, name: str, skill: Skill, cycles: int) -> list[SkillOutput]:
    """Run `skill` for robot `name` each control period until it succeeds or fails (or for
    `cycles` periods); the outputs in order. A kick is pulsed in the world."""
    drive = driver()
    outputs: list[SkillOutput] = []
    for _ in range(cycles):
        wm = world_model_for(world.snapshot(), name, FIELD)
        out = skill(wm)
        outputs.append(out)
        cmd = drive.command(out.command, wm)
        world.set_command(name, cmd.v_m_s, cmd.omega_rad_s)
        if cmd.kick:
            world.kick(name)
        world.step(PERIOD_S)
        if out.status is not SkillStatus.RUNNING:
            break
    return outputs


def roll(world: World, seconds: float) -> None:
    for _ in range(round(seconds / PERIOD_S)):
        world.step(PERIOD_S)


def scores(world: World, sign: float, seconds: float) -> bool:
    """Whether the ball crosses the line of the goal at x = sign * HL within `seconds` (checked
    every substep: it may bounce back out of the goal box)."""
    substep = MATCH.physics.substep_s
    for _ in range(round(seconds / substep)):
        world.step(substep)
        if in_goal(world.ball, sign):
            return True
    return False


def in_goal(p: Point, sign: float) -> bool:
    """Beyond the goal line of the goal at x = sign * HL, between the posts."""
    return sign * p.x_m > HL and abs(p.y_m) < FIELD.goal_width_m / 2.0


GOAL = Point(HL, 0.0)


@pytest.mark.parametrize(
    "start",
    [
        Pose2D(2.0, 0.3, math.pi),  # in front of the ball, facing it: must go round it
        Pose2D(1.2, -1.2, math.pi / 2),  # beside it
        Pose2D(-0.5, 0.8, 0.0),  # already behind it, off the line
    ],
)
def test_the_ball_is_reached_from_behind_without_pushing_it_and_taken(start: Pose2D) -> None:
    w = physics_world()
    w.add_robot("us-2", start, team="us")
    ball = Point(1.0, 0.0)
    w.ball = ball
    approach = play(w, "us-2", lambda wm: skills.go_to_ball(wm, CTX, GOAL), 200)
    assert approach[-1].skill is SkillName.GO_TO_BALL
    assert approach[-1].status is SkillStatus.SUCCEEDED, approach[-1]
    snap = w.snapshot()
    assert snap.ball.distance_to(ball) < 0.05  # not pushed away on the way
    pose = snap.robot("us-2").pose
    assert pose.x_m < ball.x_m - 0.4  # behind it, seen from the goal
    assert abs(pose.y_m) < 0.2
    take = play(w, "us-2", lambda wm: skills.get_ball(wm, CTX), 100)
    assert take[-1].status is SkillStatus.SUCCEEDED, take[-1]
    # Kept: 1 s later (at rest) the ball is still in the kicker's zone.
    w.set_command("us-2", 0.0, 0.0)
    roll(w, 1.0)
    assert w.ball_in_kick_zone("us-2")


def test_a_kick_from_3_m_sends_the_ball_into_the_empty_goal() -> None:
    w = physics_world()
    pose = Pose2D(HL - 3.0, 0.6, 0.5)  # 3 m out, turned 0.5 rad too far left of the goal
    w.add_robot("us-2", pose, team="us")
    w.ball = seated_ball(pose)
    roll(w, 0.2)  # the flippers close on it
    shot = play(w, "us-2", lambda wm: skills.shoot_goal(wm, CTX), 50)
    assert shot[-1].status is SkillStatus.SUCCEEDED, shot[-1]
    assert shot[-1].command.kick
    assert any(o.command.omega_rad_s != 0.0 for o in shot)  # it turned to aim first
    assert scores(w, 1.0, 3.0), w.ball


def test_shoot_goal_aims_beside_the_goalkeeper() -> None:
    w = physics_world()
    pose = Pose2D(HL - 3.0, 0.0, 0.0)
    w.add_robot("us-2", pose, team="us")
    w.add_robot("them-1", Pose2D(HL - 0.35, 0.35, math.pi / 2), team="them")
    w.ball = seated_ball(pose)
    roll(w, 0.2)
    shot = play(w, "us-2", lambda wm: skills.shoot_goal(wm, CTX), 50)
    assert shot[-1].command.kick
    assert scores(w, 1.0, 3.0), w.ball
    assert w.ball.y_m < 0.0  # on the open side


def shooter_with_ball(w: World, start: Point, target_y: float) -> None:
    """A shooter at `start`, the ball in its flippers, aiming at our goal line at `target_y`."""
    pose = Pose2D(start.x_m, start.y_m, start.bearing_to(Point(-HL, target_y)))
    w.add_robot("them-2", pose, team="them")
    w.ball = seated_ball(pose)


def keep(w: World, state: KeeperState, seconds: float, drive: Driver) -> KeeperState:
    """The goalkeeper us-1 plays for `seconds`; the ball never enters our goal and the keeper
    never leaves the penalty area."""
    for _ in range(round(seconds / PERIOD_S)):
        state = keeper_cycle(w, "us-1", drive, CTX, BEHAVIOUR.keeper, state)
        assert not scores(w, -1.0, PERIOD_S), w.ball
        assert goalkeeper.in_penalty_area(w.robot("us-1").pose.point, CTX)
    return state


SHOTS = [
    (Point(-2.0, 1.2), 0.8),
    (Point(-2.0, -1.2), -0.6),
    (Point(-2.5, 0.0), 0.8),
    (Point(-1.0, 1.8), 0.55),
]


@pytest.mark.parametrize(("start", "target_y"), SHOTS)
def test_the_goalkeeper_intercepts_a_rolling_ball_a_still_keeper_lets_in(
    start: Point, target_y: float
) -> None:
    line = goalkeeper.line_x_m(CTX, BEHAVIOUR.keeper)
    # The still keeper at the goal centre concedes this shot ...
    still = physics_world()
    still.add_robot("us-1", Pose2D(line, 0.0, math.pi / 2), team="us")
    shooter_with_ball(still, start, target_y)
    assert still.kick("them-2")
    assert scores(still, -1.0, 4.0), still.ball
    # ... ours, placed at the goal centre too, takes its place while the shooter holds the
    # ball, and stops the shot.
    w = physics_world()
    w.add_robot("us-1", Pose2D(line, 0.0, math.pi / 2), team="us")
    shooter_with_ball(w, start, target_y)
    drive = driver()
    state = keep(w, KeeperState(), 1.5, drive)
    assert w.kick("them-2")
    keep(w, state, 4.0, drive)


def test_the_goalkeeper_clears_a_ball_lying_in_the_penalty_area() -> None:
    w = physics_world()
    line = goalkeeper.line_x_m(CTX, BEHAVIOUR.keeper)
    w.add_robot("us-1", Pose2D(line, 0.0, math.pi / 2), team="us")
    w.add_robot("them-2", Pose2D(0.5, 0.0, math.pi), team="them")  # far away
    w.ball = Point(-HL + 0.8, -0.7)
    state = KeeperState()
    drive = driver()
    kicked = False
    for _ in range(150):
        snap = w.snapshot()
        wm = world_model_for(snap, "us-1", FIELD)
        out, state = goalkeeper.step(wm, CTX, BEHAVIOUR.keeper, state, snap.time_s)
        cmd = drive.command(out.command, wm)
        w.set_command("us-1", cmd.v_m_s, cmd.omega_rad_s)
        kicked = cmd.kick and w.kick("us-1")
        w.step(PERIOD_S)
        assert goalkeeper.in_penalty_area(w.robot("us-1").pose.point, CTX)
        if kicked:
            break
    assert kicked
    roll(w, 1.5)
    assert not goalkeeper.in_penalty_area(w.ball, CTX)  # cleared out of the area
    assert not in_goal(w.ball, -1.0)


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_turn_away_ball_frees_a_robot_with_the_ball_at_the_wall(side: float) -> None:
    w = physics_world()
    pose = Pose2D(0.5, side * (HW - R - 2 * BR - 0.03), side * math.pi / 2)  # facing the wall
    w.add_robot("us-2", pose, team="us")
    w.ball = seated_ball(pose)
    roll(w, 0.2)
    wm = world_model_for(w.snapshot(), "us-2", FIELD)
    assert skills.free_ahead_m(wm, CTX) < BEHAVIOUR.skills.blocked_ahead_m  # blocked
    out = play(w, "us-2", lambda wm: skills.turn_away_ball(wm, CTX, GOAL), 60)
    assert out[-1].status is SkillStatus.SUCCEEDED, out[-1]
    wm = world_model_for(w.snapshot(), "us-2", FIELD)
    assert skills.free_ahead_m(wm, CTX) > BEHAVIOUR.skills.blocked_ahead_m
    assert skills.has_ball(wm, CTX)  # the ball came along
    assert math.cos(wm.pose.pose.theta_rad) > 0.0  # turned towards the goal side


def test_dribble_keeps_the_ball_to_the_shooting_range() -> None:
    w = physics_world()
    pose = Pose2D(-2.0, -1.0, math.pi / 2)  # facing the side, the goal to its right
    w.add_robot("us-2", pose, team="us")
    w.ball = seated_ball(pose)
    roll(w, 0.2)
    aim = Point(HL - BEHAVIOUR.skills.dribble_goal_distance_m, -0.5)
    out = play(w, "us-2", lambda wm: skills.dribble(wm, CTX, aim), 200)
    assert out[-1].status is SkillStatus.SUCCEEDED, out[-1]
    wm = world_model_for(w.snapshot(), "us-2", FIELD)
    assert skills.has_ball(wm, CTX)
    assert wm.pose.pose.point.distance_to(aim) < 0.5


def test_a_team_attacking_towards_minus_x_sees_the_field_turned() -> None:
    w = physics_world()
    w.add_robot("them-2", Pose2D(2.0, 0.5, math.pi), team="them")
    w.add_robot("us-2", Pose2D(-1.0, -1.0, 0.0), team="us")
    w.ball = Point(1.0, 0.2)
    wm = world_model_for(w.snapshot(), "them-2", FIELD, attack_sign=-1.0)
    assert wm.pose.pose.x_m == pytest.approx(-2.0)
    assert wm.pose.pose.y_m == pytest.approx(-0.5)
    assert wm.pose.pose.theta_rad == pytest.approx(0.0, abs=1e-12)
    assert wm.ball is not None
    assert wm.ball.position == Point(-1.0, -0.2)
    assert [o.position for o in wm.opponents] == [Point(1.0, 1.0)]
    # So its skills aim at the goal at -x in the world: GoToBall goes to the ball's +x side.
    out = skills.go_to_ball(wm, CTX, GOAL)
    assert out.command.target.x_m < wm.ball.position.x_m  # in its own frame: behind the ball

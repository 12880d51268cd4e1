"""Contact physics of the match world: kicker, rolling friction, restitution, contacts."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from csfd.model.geometry import Point, Pose2D
from csfd.sim.physics import Kick, PhysicsError
from csfd.sim.world import HitKind, World
from tests.sim.common import BR, FIELD, PHYSICS, R, physics_world, seated_ball, speed

KICK = PHYSICS.kicker.ball_speed_m_s
H = PHYSICS.substep_s


def kicked_ball(pose: Pose2D) -> World:
    """A world whose only robot at `pose` has just kicked the resting ball in its flippers."""
    w = physics_world()
    w.add_robot("kicker", pose, team="us")
    w.ball = seated_ball(pose)
    assert w.kick("kicker")
    return w


def test_a_kick_gives_the_ball_the_kick_speed_along_the_heading() -> None:
    heading = 0.3
    w = kicked_ball(Pose2D(-1.0, 0.0, heading))
    v = w.snapshot().ball_velocity
    assert speed(v) == pytest.approx(KICK, rel=1e-9)
    assert math.atan2(v.y_m, v.x_m) == pytest.approx(heading, abs=1e-9)
    w.step(0.1)  # the ball leaves the flippers at that speed less 0.1 s of rolling friction
    decel = PHYSICS.ball.rolling_decel_m_s2
    assert speed(w.snapshot().ball_velocity) == pytest.approx(KICK - 0.1 * decel, rel=1e-3)
    kick = w.drain_ball_events()[0]
    assert isinstance(kick, Kick)
    assert kick.hit
    assert kick.robot == "kicker"


def test_the_kicker_needs_the_ball_in_its_zone_and_recharges() -> None:
    w = physics_world()
    w.add_robot("kicker", Pose2D(-1.0, 0.0, 0.0), team="us")
    w.ball = Point(-1.0 + R + BR + PHYSICS.kicker.zone_gap_m + 0.02, 0.0)  # 2 cm too far
    assert not w.kick("kicker")
    assert w.snapshot().ball_velocity == Point(0.0, 0.0)
    w.ball = seated_ball(Pose2D(-1.0, 0.0, 0.0))
    assert not w.kick("kicker")  # still recharging from the miss
    w.step(PHYSICS.kicker.recharge_s)
    assert w.kick("kicker")
    aside = physics_world()
    aside.add_robot("kicker", Pose2D(0.0, 0.0, 0.0))
    angle = PHYSICS.kicker.zone_half_angle_rad + 0.1  # beside the zone
    aside.ball = Point((R + BR + 0.01) * math.cos(angle), (R + BR + 0.01) * math.sin(angle))
    assert not aside.kick("kicker")


def test_the_rolling_ball_decelerates_at_the_rolling_friction_and_stops() -> None:
    w = kicked_ball(Pose2D(-3.0, 0.0, 0.0))
    w.step(0.2)  # clear of the robot
    v0, x0 = speed(w.snapshot().ball_velocity), w.ball.x_m
    w.step(1.0)
    v1 = speed(w.snapshot().ball_velocity)
    decel = PHYSICS.ball.rolling_decel_m_s2
    assert (v0 - v1) / 1.0 == pytest.approx(decel, rel=0.01)
    assert w.ball.x_m - x0 == pytest.approx((v0 + v1) / 2.0, rel=0.01)  # constant deceleration
    slow = dataclasses.replace(
        PHYSICS, kicker=dataclasses.replace(PHYSICS.kicker, ball_speed_m_s=1.0)
    )
    w = World(FIELD, slow)
    w.add_robot("kicker", Pose2D(-3.0, 0.0, 0.0))
    w.ball = seated_ball(Pose2D(-3.0, 0.0, 0.0))
    start = w.ball
    assert w.kick("kicker")
    w.step(1.0 / decel + 0.5)  # long enough to stop
    assert w.snapshot().ball_velocity == Point(0.0, 0.0)
    assert w.ball.distance_to(start) == pytest.approx(1.0**2 / (2 * decel), rel=0.03)


def rebound(w: World, axis: str) -> tuple[float, float]:
    """The ball's speed along `axis` just before it turns back, and just after."""
    before = 0.0
    for _ in range(int(3.0 / H)):
        v = w.snapshot().ball_velocity
        along = v.y_m if axis == "y" else v.x_m
        if along < 0.0:
            return before, -along
        before = along
        w.step(H)
    raise AssertionError("the ball never came back")


@pytest.mark.parametrize(
    ("pose", "axis"),
    [(Pose2D(0.0, 1.0, math.pi / 2), "y"), (Pose2D(2.5, 1.6, 0.0), "x")],  # side wall, end wall
)
def test_the_ball_bounces_off_the_walls_with_the_wall_restitution(pose: Pose2D, axis: str) -> None:
    w = kicked_ball(pose)
    w.remove_robot("kicker")  # nothing but the wall in the way of the rebound
    before, after = rebound(w, axis)
    assert before > 1.0
    assert after / before == pytest.approx(PHYSICS.ball.wall_restitution, abs=0.03)


def test_the_ball_bounces_off_a_robot_body_with_the_robot_restitution() -> None:
    w = kicked_ball(Pose2D(-2.0, 0.0, 0.0))
    w.remove_robot("kicker")
    w.add_robot("wall-like", Pose2D(0.0, 0.0, math.pi / 2), team="them")  # its side faces the ball
    before, after = rebound(w, "x")
    assert before > 1.0
    # The struck robot (20 kg) moves off a little, so the rebound is slightly below e * v.
    assert after / before == pytest.approx(PHYSICS.ball.robot_restitution, abs=0.05)


def min_gap(w: World) -> float:
    bodies = w.robots()
    return min(
        a.pose.point.distance_to(b.pose.point) - a.radius_m - b.radius_m
        for i, a in enumerate(bodies)
        for b in bodies[i + 1 :]
    )


def test_robots_driving_into_each_other_at_full_speed_never_overlap() -> None:
    w = physics_world()
    w.add_robot("a", Pose2D(-0.6, 0.0, 0.0), team="us")
    w.add_robot("b", Pose2D(0.6, 0.05, math.pi), team="them")
    w.add_robot("c", Pose2D(-3.0, 2.0, math.pi / 2), team="us")  # pushing into the side wall
    for name in ("a", "b", "c"):
        w.set_command(name, PHYSICS.robot.v_max_m_s, 0.0)
    worst = math.inf
    for _ in range(int(5.0 / H)):
        w.step(H)
        worst = min(worst, min_gap(w))
        assert w.inside_walls(w.robot("c").pose.point, margin_m=R - 0.002)
    assert worst > -0.002  # within pymunk's collision slop (0.5 mm) and a little solver give
    a, b = w.robot("a").pose, w.robot("b").pose
    assert abs(a.x_m) < 1.0
    assert abs(b.x_m) < 1.0


# Contacts are found once bodies overlap, so at impact a body may sink into a wall by up to
# the distance it covers in one substep; the 0.1 m thick walls and the discs' radii make that
# far from passing through (the ball's centre would have to pass the wall's middle within one
# substep: above 16 m/s at 10 ms substeps).


@pytest.mark.parametrize("v_m_s", [PHYSICS.robot.v_max_m_s, 2.2])  # ours, the p2dx hard cap
@pytest.mark.parametrize("heading", [0.0, math.pi / 2, math.pi / 4, -2.6])  # goal, side, corner
def test_no_robot_tunnels_through_a_wall_at_top_speed(v_m_s: float, heading: float) -> None:
    w = physics_world()
    w.add_robot("fast", Pose2D(1.0, -0.8, heading), v_max_m_s=v_m_s)
    w.set_command("fast", v_m_s, 0.0)
    for _ in range(int(6.0 / H)):
        w.step(H)
        assert w.disc_is_free(w.robot("fast").pose.point, R - v_m_s * H, ignore="fast")
    assert w.disc_is_free(w.robot("fast").pose.point, R - 0.003, ignore="fast")  # at rest


@pytest.mark.parametrize("kick_m_s", [PHYSICS.kicker.ball_speed_m_s, 5.0, 10.0])
def test_a_hard_kicked_ball_stays_inside_the_walls(kick_m_s: float) -> None:
    hard = dataclasses.replace(
        PHYSICS, kicker=dataclasses.replace(PHYSICS.kicker, ball_speed_m_s=kick_m_s)
    )
    for heading in (math.pi / 2, 2.0, -0.3, 0.2):
        w = World(FIELD, hard)
        pose = Pose2D(0.0, -1.0, heading)
        w.add_robot("kicker", pose)
        w.ball = seated_ball(pose)
        assert w.kick("kicker")
        w.step(0.2)
        w.remove_robot("kicker")
        for _ in range(int(4.0 / H)):
            w.step(H)
            assert w.disc_is_free(w.ball, BR - kick_m_s * H)


def dribble(v_m_s: float, omega_rad_s: float, seconds: float) -> int:
    """Cycles (of 0.1 s) out of `seconds` in which a robot that drove into the ball and then
    drives (v, omega) has the ball in its flippers' zone."""
    w = physics_world()
    w.add_robot("dribbler", Pose2D(-2.0, -1.0, 0.0), team="us")
    w.ball = Point(-1.45, -0.97)  # 3 cm off the robot's axis
    w.set_command("dribbler", 0.4, 0.0)
    w.step(2.0)
    assert w.ball_in_kick_zone("dribbler")
    w.set_command("dribbler", v_m_s, omega_rad_s)
    held = 0
    for _ in range(round(seconds / 0.1)):
        w.step(0.1)
        held += w.ball_in_kick_zone("dribbler")
    return held


def test_a_ball_driven_into_the_flippers_stays_held_while_dribbling_slowly() -> None:
    assert dribble(0.5, 0.0, 4.0) == 40  # straight
    assert dribble(0.5, 0.8, 6.0) == 60  # a circle of 0.6 m radius, 46 deg/s
    assert dribble(0.0, 1.5, 4.0) == 40  # turning on the spot at 86 deg/s


def test_turning_faster_than_the_holding_limit_loses_the_ball() -> None:
    limit = PHYSICS.flippers.hold_turn_max_rad_s
    assert dribble(0.5, 1.6 * limit, 4.0) < 10


def test_the_acceleration_limits_shape_the_speed_from_rest() -> None:
    w = physics_world()
    w.add_robot("a", Pose2D(-3.0, 0.0, 0.0))
    w.set_command("a", 1.5, 0.0)
    w.step(0.5)
    v, _ = w.physics.robot_velocity("a")  # type: ignore[union-attr]
    assert v == pytest.approx(0.5 * PHYSICS.robot.accel_m_s2, rel=0.02)
    w.set_command("a", 0.0, 0.0)
    w.step(0.2)
    v_after, _ = w.physics.robot_velocity("a")  # type: ignore[union-attr]
    assert v_after == pytest.approx(v - 0.2 * PHYSICS.robot.decel_m_s2, abs=0.02)
    w.set_command("a", 9.0, 99.0)  # clamped to the limits
    w.step(3.0)
    v, omega = w.physics.robot_velocity("a")  # type: ignore[union-attr]
    assert omega == pytest.approx(PHYSICS.robot.omega_max_rad_s, rel=0.01)


def test_the_existing_api_sees_both_teams_and_teleports() -> None:
    w = physics_world()
    w.add_robot("us-1", Pose2D(-1.0, 0.0, 0.0), team="us")
    w.add_robot("them-1", Pose2D(1.0, 0.0, math.pi), team="them")
    w.ball = Point(0.0, 1.0)
    hits = w.cast_rays(Point(-1.0, 0.0), np.array([0.0]), 20.0, ignore="us-1")
    assert HitKind(int(hits.kind[0])) is HitKind.ROBOT
    assert w.robots()[int(hits.body_index[0])].team == "them"
    assert not w.disc_is_free(Point(0.8, 0.0), R)
    assert w.objects_within(Point(0.0, 1.0), 0.01) == ["ball"]
    w.set_robot_pose("them-1", Pose2D(2.0, 1.0, 0.0))
    w.step(0.1)  # the teleported body rests where it was put
    assert w.robot("them-1").pose.point.distance_to(Point(2.0, 1.0)) < 1e-6
    assert w.ball == Point(0.0, 1.0)
    assert [b.name for b in w.snapshot().team("us")] == ["us-1"]
    with pytest.raises(PhysicsError):
        w.set_command("nobody", 1.0, 0.0)
    with pytest.raises(PhysicsError):
        World(FIELD).step(0.1)  # a world without physics has no dynamics


def run_script(w: World) -> list[tuple[float, ...]]:
    out = []
    for k in range(100):
        w.set_command("a", 1.5 * math.sin(k / 7.0), 2.0 * math.cos(k / 5.0))
        w.set_command("b", 1.0, 0.7)
        if k % 20 == 10:
            w.kick("a")
        w.step(0.1)
        s = w.snapshot()
        out.append(
            (s.ball.x_m, s.ball.y_m, *(v for b in s.robots for v in (b.pose.x_m, b.pose.y_m)))
        )
    return out


def test_the_same_inputs_give_the_same_trajectory_bit_for_bit() -> None:
    def fresh() -> World:
        w = physics_world()
        w.add_robot("a", Pose2D(-1.0, 0.0, 0.0), team="us")
        w.add_robot("b", Pose2D(0.5, 0.3, 2.0), team="them")
        w.ball = Point(-0.5, 0.05)
        return w

    assert run_script(fresh()) == run_script(fresh())


def test_the_world_reads_back_each_body_as_its_pose_and_forward_speed() -> None:
    # World.step reads every body once per step (Physics.robot_state): the same pose and
    # speed as the separate readers, the team and radius kept, for a body driving and turning.
    w = physics_world()
    w.add_robot("a", Pose2D(-1.0, 0.0, 0.4), team="us")
    w.add_robot("b", Pose2D(1.0, 0.5, -2.0), radius_m=0.2, team="them")
    w.set_command("a", 0.8, 1.5)
    w.set_command("b", -0.4, -0.7)
    physics = w.physics
    assert physics is not None
    for _ in range(30):
        w.step(H)
        for name in ("a", "b"):
            body = w.robot(name)
            assert body.pose == physics.robot_pose(name)
            assert body.v_m_s == physics.robot_velocity(name)[0]
            assert body.v_m_s != 0.0
    assert (w.robot("a").team, w.robot("b").team, w.robot("b").radius_m) == ("us", "them", 0.2)


def test_bad_commands_and_steps_are_refused_with_one_clear_error() -> None:
    w = physics_world()
    w.add_robot("a", Pose2D(0.0, 0.0, 0.0))
    with pytest.raises(PhysicsError, match="finite"):
        w.set_command("a", math.nan, 0.0)
    with pytest.raises(PhysicsError, match="dt_s"):
        w.step(-0.1)
    with pytest.raises(PhysicsError, match="no robot 'b'"):
        w.kick("b")
    w.step(0.1)  # the world is unharmed
    assert w.time_s == pytest.approx(0.1)
    w.step(0.004)  # less than a substep: carried over, not lost
    assert w.time_s == pytest.approx(0.1)
    w.step(0.006)
    assert w.time_s == pytest.approx(0.11)

"""The simulated Pioneer on the physics world: driven by its wheels, stalled by walls, and its
kicker pulse on DIGOUT kicking a ball in the kick zone (in-process, on a manual clock)."""

from __future__ import annotations

import asyncio
import math

import numpy as np
import pytest

from csfd.clock import VirtualClock
from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D
from csfd.sim.lms200 import WorldLaserView
from csfd.sim.match_config import load_match_config
from csfd.sim.pioneer import PhysicsBody
from csfd.sim.world import World
from drivers.p2os.codec import encode_command
from drivers.p2os.commands import Command
from drivers.p2os.sim import PioneerSim
from tests.conftest import ETC
from tests.drivers.clocks import ManualClock
from tests.sim.pioneer_sim import open_pioneer, served_pioneer

CONFIG = load_config(ETC, "alpha")
PHYSICS = load_match_config(ETC).physics
TICK_S = 0.02  # the world host steps about this often
# A bound against hangs in virtual seconds (they run as fast as they compute).
VIRTUAL_BOUND_S = 30.0


def _run(world: World, sim: PioneerSim, clock: ManualClock, seconds: float) -> None:
    """The host's loop: the simulator's tick, then one physics step, keeping the link alive."""
    for _ in range(round(seconds / TICK_S)):
        clock.t += TICK_S
        sim.tick(clock.t)
        world.step(TICK_S)
        sim.feed(encode_command(Command.PULSE))


def test_physics_pioneer_drives_and_its_wheels_stall_against_the_wall() -> None:
    world = World(CONFIG.field, PHYSICS)
    world.add_robot("alpha", Pose2D(3.5, 1.0, 0.0), team="us")  # 0.75 m from the end wall
    world.ball = Point(-3.0, -2.0)
    clock = ManualClock(0.0)
    sim = open_pioneer(world, "alpha", CONFIG.pioneer, clock)
    assert isinstance(sim.body, PhysicsBody)
    sim.feed(encode_command(Command.VEL, 400))
    _run(world, sim, clock, 1.0)
    assert world.robot("alpha").pose.x_m > 3.6  # the physics moved it
    assert not sim.sip().left_stalled
    _run(world, sim, clock, 5.0)
    pose = world.robot("alpha").pose
    # Held by the wall (inner surface at x = 4.5) at the flippers' tips: no tunnelling.
    front_m = CONFIG.field.robot_radius_m + PHYSICS.flippers.reach_m
    assert pose.x_m == pytest.approx(CONFIG.field.half_length_m - front_m, abs=0.03)
    assert sim.stalled
    assert sim.sip().left_stalled
    # The wheels kept turning: odometry counts more than the 0.75 m really driven.
    assert sim.odo.x_m > pose.x_m - 3.5 + 1.0, sim.odo
    sim.feed(encode_command(Command.VEL, -200))
    _run(world, sim, clock, 2.0)
    assert not sim.sip().left_stalled
    assert world.robot("alpha").pose.x_m < pose.x_m - 0.05  # backing off the wall


def test_kicker_pulse_on_digout_kicks_a_ball_in_the_zone() -> None:
    world = World(CONFIG.field, PHYSICS)
    world.add_robot("alpha", Pose2D(0.0, 0.0, 0.0), team="us")
    r = CONFIG.field.robot_radius_m + CONFIG.field.ball_radius_m
    clock = ManualClock(0.0)
    sim = open_pioneer(world, "alpha", CONFIG.pioneer, clock)
    body = sim.body
    assert isinstance(body, PhysicsBody)
    bit = CONFIG.pioneer.kicker_bit
    kick_on = encode_command(Command.DIGOUT, (1 << bit << 8) | (1 << bit))
    kick_off = encode_command(Command.DIGOUT, 1 << bit << 8)

    world.ball = Point(-1.5, 1.0)  # far from the kicker: a pulse does nothing to it
    sim.feed(kick_on)
    _run(world, sim, clock, 0.1)
    sim.feed(kick_off)
    _run(world, sim, clock, 1.5)  # past the recharge
    assert (body.kicks, body.kicks_hit) == (1, 0)
    assert world.ball == Point(-1.5, 1.0)

    world.ball = Point(r + 0.01, 0.0)  # in the flippers, in front of the kicker
    assert world.ball_in_kick_zone("alpha")
    sim.feed(kick_on)
    world.step(TICK_S)
    sim.feed(kick_off)
    assert (body.kicks, body.kicks_hit) == (2, 1)
    v = world.snapshot().ball_velocity
    assert v.x_m > 3.0  # about 4 m/s along the heading
    assert abs(v.y_m) < 0.3
    assert math.hypot(v.x_m, v.y_m) < 4.5


def test_laser_view_sees_both_teams_and_the_ball() -> None:
    world = World(CONFIG.field, PHYSICS)
    world.add_robot("alpha", Pose2D(0.0, 0.0, 0.0), team="us")
    world.add_robot("bravo", Pose2D(0.0, 1.5, 0.0), team="us")
    world.add_robot("them1", Pose2D(2.0, 0.0, 0.0), team="them")
    world.ball = Point(0.0, -1.0)
    view = WorldLaserView(world, "alpha", Pose2D(0.0, 0.0, 0.0), 8.0)
    ranges = view.ranges_m(np.array([0.0, math.pi / 2, -math.pi / 2]))
    r_robot, r_ball = CONFIG.field.robot_radius_m, CONFIG.field.ball_radius_m
    assert ranges == pytest.approx([2.0 - r_robot, 1.5 - r_robot, 1.0 - r_ball], abs=1e-6)


async def test_the_p2os_client_kicks_the_ball_through_the_simulated_pioneer() -> None:
    """PioneerClient.kick() -> DIGOUT pulse over a memory:// line -> World.kick, in
    virtual time, with the world stepped as the match host steps it."""
    world = World(CONFIG.field, PHYSICS)
    world.add_robot("alpha", Pose2D(0.0, 0.0, 0.0), team="us")
    world.ball = Point(CONFIG.field.robot_radius_m + CONFIG.field.ball_radius_m + 0.01, 0.0)
    clock = VirtualClock(autojump=True)
    served = served_pioneer(world, "alpha", CONFIG.pioneer, tick_s=TICK_S,
                            bound_s=VIRTUAL_BOUND_S, clock=clock, memory=True)  # fmt: skip
    async with served as (device, client):
        body = device.sim.body
        assert isinstance(body, PhysicsBody)
        assert world.ball_in_kick_zone("alpha")
        client.kick()
        async with asyncio.timeout(VIRTUAL_BOUND_S):
            while body.kicks_hit == 0:  # noqa: ASYNC110 (the simulator has no event for it)
                await clock.sleep_until(clock.now_s() + TICK_S)
        assert body.kicks == 1
        assert world.snapshot().ball_velocity.x_m > 3.0

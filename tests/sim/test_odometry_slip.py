"""The simulated Pioneer's odometry error (`[robot.sim_odometry]`): the body moves by the
wheels' motion over (1 + scale error), turning less the heading drift, while the SIP's
odometry counts the wheels; with no slip the odometry is the body's motion."""

from __future__ import annotations

import math

import pytest

from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D
from csfd.sim.match_config import load_match_config
from csfd.sim.odometry_slip import NO_SLIP, OdometrySlip
from csfd.sim.world import World
from drivers.p2os.codec import encode_command
from drivers.p2os.commands import Command
from drivers.p2os.sim import PioneerSim
from tests.conftest import ETC
from tests.drivers.clocks import ManualClock
from tests.sim.pioneer_sim import open_pioneer

CONFIG = load_config(ETC, "alpha")
PHYSICS = load_match_config(ETC).physics
SLIP = OdometrySlip(scale_error=0.04, turn_scale_error=0.02, heading_drift_rad_per_m=0.02)
TICK_S = 0.02
START = Pose2D(-3.0, 0.0, 0.0)


def _drive(world: World, slip: OdometrySlip, seconds: float) -> tuple[PioneerSim, Pose2D]:
    """Straight on at 0.4 m/s (the FLASH default's top speed) for `seconds`."""
    clock = ManualClock(0.0)
    sim = open_pioneer(world, "alpha", CONFIG.pioneer, clock, slip=slip)
    sim.feed(encode_command(Command.VEL, 400))
    for _ in range(round(seconds / TICK_S)):
        clock.t += TICK_S
        sim.tick(clock.t)
        if world.physics is not None:
            world.step(TICK_S)
        sim.feed(encode_command(Command.PULSE))
    return sim, world.robot("alpha").pose


def _world(physics: bool) -> World:
    world = World(CONFIG.field, PHYSICS if physics else None)
    if physics:
        world.add_robot("alpha", START, team="us")
    else:
        world.add_robot("alpha", START)
    world.ball = Point(3.0, -2.0)
    return world


@pytest.mark.parametrize("physics", [False, True], ids=["teleported", "physics"])
def test_the_odometry_reads_the_slip_the_body_does_not_make(physics: bool) -> None:
    sim, truth = _drive(_world(physics), SLIP, 8.0)
    true_m = START.point.distance_to(truth.point)
    odo_m = math.hypot(sim.odo.x_m, sim.odo.y_m)
    assert true_m > 2.0  # it drove
    assert odo_m == pytest.approx(true_m * 1.04, rel=0.01)
    # Straight wheels, yet the body turned clockwise by the drift (the odometry saw none).
    assert sim.odo.theta_rad == pytest.approx(0.0, abs=1e-6)
    assert truth.theta_rad == pytest.approx(-0.02 * true_m / 1.02, rel=0.05)


@pytest.mark.parametrize("physics", [False, True], ids=["teleported", "physics"])
def test_without_slip_the_odometry_is_the_motion(physics: bool) -> None:
    sim, truth = _drive(_world(physics), NO_SLIP, 5.0)
    true_m = START.point.distance_to(truth.point)
    assert math.hypot(sim.odo.x_m, sim.odo.y_m) == pytest.approx(true_m, abs=0.02)
    assert truth.theta_rad == pytest.approx(0.0, abs=1e-3)

"""A robot pinned against a wall with its wheels turning keeps its pose.

Found in a fast match (seed 1): bravo drove into the own end wall beside the goal and stayed
there, its flippers against the wall, while it was told to turn; the wheels turned, the
odometry counted a turn the body never made, the estimate's heading spun round and the
localizer was lost for two minutes (5.7 m off). The scene here is the same: the shared
physics world, the simulated Pioneer on it (its SIP's stall bits and its odometry, which
counts the wheels), the world's LMS200 view, and the daemon's pose step, on a manual clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D, wrap_angle
from csfd.model.localization import LocalizationStatus
from csfd.model.sensing import LaserScan, OdometryReading
from csfd.modeling import pose as pose_step
from csfd.sim.lms200 import WorldLaserView, mount_pose
from csfd.sim.match_config import load_match_config
from csfd.sim.world import World
from drivers.p2os.codec import encode_command
from drivers.p2os.commands import Command
from tests.conftest import ETC
from tests.drivers.clocks import ManualClock
from tests.sim.pioneer_sim import open_pioneer

CONFIG = load_config(ETC, "bravo")
PHYSICS = load_match_config(ETC).physics
TICK_S = 0.02  # the world host steps about this often
CYCLE_TICKS = 5  # one control cycle (100 ms) every five ticks
BEAMS_RAD = np.radians(np.arange(-90.0, 90.25, 0.5))
# Facing the own end wall beside the goal (the goal's mouth is |y| < 1 m), 0.55 m off it.
START = Pose2D(-3.7, -1.27, math.pi)
# The claim: within this of the truth at every cycle, pinned or not (the fast match's other
# robots stay within a few centimetres; bravo was metres off).
POSE_BOUND_M = 0.1
HEADING_BOUND_RAD = math.radians(5.0)


@dataclass(frozen=True, slots=True)
class Trace:
    errors_m: tuple[float, ...]
    heading_errors_rad: tuple[float, ...]
    statuses: tuple[LocalizationStatus, ...]
    stalled_cycles: int
    odometry_turn_rad: float
    true_turn_rad: float


def _pinned_and_turning(
    push_mm_s: int, seconds: float, start: Pose2D = START, believed: Pose2D = START,
    drive_in_s: float = 2.0,
) -> Trace:  # fmt: skip
    """From `start`, drive towards the wall at 0.3 m/s for `drive_in_s`, then command
    `push_mm_s` and a 60 deg/s turn for the rest of `seconds`; the pose step every cycle with
    the SIP's odometry (and its stall bits) and the newest scan, starting from the `believed`
    pose."""
    world = World(CONFIG.field, PHYSICS)
    world.add_robot("bravo", start, team="us")
    world.ball = Point(2.0, 2.0)
    clock = ManualClock(0.0)
    sim = open_pioneer(world, "bravo", CONFIG.pioneer, clock)
    view = WorldLaserView(world, "bravo", mount_pose(CONFIG.laser), 8.0)
    setup = pose_step.setup_from_config(CONFIG.localization, CONFIG.field, mount_pose(CONFIG.laser))
    memory = pose_step.PoseMemory.starting_at(believed, CONFIG.localization)
    sim.feed(encode_command(Command.VEL, 300))
    errors, heading_errors, statuses, stalled = [], [], [], 0
    odometry_turn_rad, last_theta = 0.0, 0.0
    for k in range(1, round(seconds / TICK_S) + 1):
        clock.t = k * TICK_S
        if k == round(drive_in_s / TICK_S):
            sim.feed(encode_command(Command.VEL, push_mm_s))
            sim.feed(encode_command(Command.RVEL, 60))
        sim.tick(clock.t)
        world.step(TICK_S)
        sim.feed(encode_command(Command.PULSE))
        if k % CYCLE_TICKS:
            continue
        sip = sim.sip()
        wheel_stalled = sip.left_stalled or sip.right_stalled
        odo = sim.odo
        reading = OdometryReading(
            Pose2D(odo.x_m, odo.y_m, odo.theta_rad), clock.t, stalled=wheel_stalled
        )
        stalled += wheel_stalled
        odometry_turn_rad += wrap_angle(odo.theta_rad - last_theta)
        last_theta = odo.theta_rad
        scan = LaserScan(view.ranges_m(BEAMS_RAD), BEAMS_RAD, clock.t)
        estimate, memory = pose_step.step(reading, scan, (), memory, setup, clock.t)
        assert estimate is not None
        truth = world.robot("bravo").pose
        errors.append(estimate.pose.point.distance_to(truth.point))
        heading_errors.append(abs(wrap_angle(estimate.pose.theta_rad - truth.theta_rad)))
        statuses.append(estimate.status)
    truth = world.robot("bravo").pose
    return Trace(
        tuple(errors), tuple(heading_errors), tuple(statuses), stalled, odometry_turn_rad,
        wrap_angle(truth.theta_rad - start.theta_rad),
    )  # fmt: skip


def test_a_robot_pinned_against_a_wall_with_its_wheels_turning_keeps_its_pose() -> None:
    trace = _pinned_and_turning(push_mm_s=0, seconds=8.0)
    # The scene is the match's: the wheels turned about a radian, the body did not, and the
    # SIP said so.
    assert abs(trace.odometry_turn_rad) > 1.0
    assert abs(trace.true_turn_rad) < 0.2
    assert trace.stalled_cycles > 40
    assert max(trace.errors_m) < POSE_BOUND_M, max(trace.errors_m)
    assert max(trace.heading_errors_rad) < HEADING_BOUND_RAD, max(trace.heading_errors_rad)
    assert LocalizationStatus.LOST not in trace.statuses


def test_a_robot_pushing_into_a_wall_while_turning_keeps_its_pose() -> None:
    trace = _pinned_and_turning(push_mm_s=300, seconds=6.0)
    assert trace.stalled_cycles > 30
    assert max(trace.errors_m) < POSE_BOUND_M, max(trace.errors_m)
    assert max(trace.heading_errors_rad) < HEADING_BOUND_RAD, max(trace.heading_errors_rad)
    assert LocalizationStatus.LOST not in trace.statuses

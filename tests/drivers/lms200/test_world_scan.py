"""The simulated LMS200 on the ground-truth World: what a scan shows of walls, goals and robots,
seen from the laser's mounting offset on its robot (csfd.sim.lms200)."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from csfd.config import build_section
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.sim.lms200 import WorldLaserView, simulated_lms200
from csfd.sim.world import World
from drivers.lms200 import codec
from drivers.lms200.config import LaserConfig
from drivers.lms200.framer import Framer
from drivers.lms200.scan import decode_scan
from tests.conftest import ETC
from tests.drivers.clocks import ManualClock

DEFAULTS = tomllib.loads((ETC / "defaults.toml").read_text())


def world() -> World:
    w = World(build_section(FieldGeometry, DEFAULTS["field"], "defaults.toml"))
    w.ball = Point(-3.0, 1.5)  # out of the way (it starts on the centre spot)
    return w


def laser() -> LaserConfig:
    config: LaserConfig = build_section(LaserConfig, DEFAULTS["laser"], "defaults.toml")
    return config


class Link:
    def __init__(self) -> None:
        self.out = bytearray()
        self.connected = True

    def write(self, data: bytes) -> None:
        self.out += data

    def line_baud(self) -> int | None:
        return None


def one_scan(w: World, robot: str) -> tuple[np.ndarray, np.ndarray]:
    sim = simulated_lms200(w, robot, laser(), clock=ManualClock(0.0))
    link = Link()
    sim.attach(link)
    sim.tick(0.0)
    sim.feed(codec.request_values().to_bytes())
    events = Framer(from_device=True).feed(bytes(link.out))
    (b0,) = [e for e in events if isinstance(e, codec.Telegram) and e.command == 0xB0]
    scan = decode_scan(b0, codec.MeasuringMode.MM8_FIELDS_DAZZLE, 0.0, 1)
    return scan.angle_rad, scan.range_m


def range_at(angles: np.ndarray, ranges: np.ndarray, deg: float) -> float:
    return float(ranges[int(np.argmin(np.abs(angles - math.radians(deg))))])


def test_scan_sees_walls_goal_and_a_robot_from_the_mount() -> None:
    w = world()
    g = w.geometry
    w.add_robot("alpha", Pose2D(0.0, 0.0, 0.0))
    mount_x = laser().mount.x_m
    angles, ranges = one_scan(w, "alpha")
    # Straight ahead through the goal mouth to the back of the opponent goal box.
    assert range_at(angles, ranges, 0) == pytest.approx(
        g.length_m / 2 + g.goal_depth_m - mount_x, abs=0.03
    )
    # Left and right: the side walls (the laser sits on the robot's axis).
    assert range_at(angles, ranges, 90) == pytest.approx(g.width_m / 2, abs=0.03)
    assert range_at(angles, ranges, -90) == pytest.approx(g.width_m / 2, abs=0.03)
    # Its own body is never seen.
    assert np.nanmin(ranges) > 1.0

    w.add_robot("opponent", Pose2D(2.0, 0.0, math.pi))
    _, with_robot = one_scan(w, "alpha")
    assert range_at(angles, with_robot, 0) == pytest.approx(
        2.0 - g.robot_radius_m - mount_x, abs=0.03
    )
    w.ball = Point(1.0, 0.0)
    _, with_ball = one_scan(w, "alpha")
    assert range_at(angles, with_ball, 0) == pytest.approx(
        1.0 - g.ball_radius_m - mount_x, abs=0.03
    )


def test_turned_robot_turns_the_scan() -> None:
    w = world()
    w.add_robot("alpha", Pose2D(0.0, 0.0, math.pi / 2))  # facing the left wall
    angles, ranges = one_scan(w, "alpha")
    mount_x = laser().mount.x_m
    assert range_at(angles, ranges, 0) == pytest.approx(w.geometry.width_m / 2 - mount_x, abs=0.03)


def test_far_surfaces_are_no_return_not_distances() -> None:
    w = world()
    w.add_robot("alpha", Pose2D(-4.0, -2.0, 0.2))  # corner: the far walls are beyond 8.18 m
    view = WorldLaserView(w, "alpha", Pose2D(0.1, 0.0, 0.0), max_range_m=30.0)
    angles, ranges = one_scan(w, "alpha")
    truth = view.ranges_m(angles)
    far = truth > 8.2
    assert far.any()
    assert np.isnan(ranges[far]).all()
    near = truth < 8.0
    assert np.nanmax(np.abs(ranges[near] - truth[near])) < 0.05

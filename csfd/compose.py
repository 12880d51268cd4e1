"""Composition: which components and control steps a robot's daemon runs.

The only module that knows every part; `csfd run` calls `build_daemon`.

    hardware: pioneer (P2OS client), lms200 (laser client), the control step
    --sim:    the same, plus sim-pioneer and sim-lms200 serving the devices on ptys, both
              moving in / ray-casting the daemon's ground-truth World
"""

from __future__ import annotations

import logging

from csfd.app import Daemon
from csfd.clock import Clock
from csfd.config import Config
from csfd.model.geometry import Pose2D
from csfd.robot import Robot
from csfd.sim.lms200 import SimulatedLms200Device
from csfd.sim.pioneer import SimulatedPioneerDevice
from drivers.lms200.client import Lms200Client
from drivers.p2os.client import PioneerClient

_LOGGER = logging.getLogger(__name__)


def build_daemon(
    config: Config, clock: Clock, *, sim: bool, devices: bool = True,
    duration_s: float | None = None,
) -> Daemon:  # fmt: skip
    """The daemon of one robot. `devices=False` runs the loop alone (no drivers)."""
    daemon = Daemon(config, clock, sim=sim, duration_s=duration_s)
    pioneer_port, laser_port = config.pioneer.port, config.laser.port
    if sim:
        assert daemon.world is not None
        start = config.robot.sim_start
        daemon.world.add_robot(config.robot.name, Pose2D(start.x_m, start.y_m, start.theta_rad))
    if devices:
        if sim:
            assert daemon.world is not None
            sim_pioneer = SimulatedPioneerDevice(daemon.world, config.robot.name, config.pioneer)
            sim_laser = SimulatedLms200Device(daemon.world, config.robot.name, config.laser)
            daemon.add_component(sim_pioneer)
            daemon.add_component(sim_laser)
            pioneer_port, laser_port = sim_pioneer.port_url, sim_laser.port_url
        pioneer = PioneerClient(config.pioneer, clock=clock.now_s, port=pioneer_port)
        laser = Lms200Client(config.laser, url=laser_port, clock=clock.now_s)
        # The drivers reconnect inside their tasks: those tasks must stay alive for the
        # watchdog pings to go on, a disconnected device is only reported.
        daemon.add_component(pioneer, critical=True)
        daemon.add_component(laser, critical=True)
        daemon.motion = pioneer
        robot = Robot(config, pioneer, laser)
        daemon.add_step(robot.step)
        daemon.board.add_part("control", robot.status)
    daemon.board.add_part(
        "composition",
        lambda: {
            "mode": "sim" if sim else "hardware",
            "components": [c.name for c in daemon.components],
        },
    )
    return daemon

"""Composition: which components and control steps a robot's daemon runs.

The only module that knows every part; `csfd run` calls `build_daemon`.

    hardware: pioneer (P2OS client), lms200 (laser client), camera-<name> (one per
              [vision.cameras.<name>]), the control step
    --sim:    the same, plus sim-pioneer and sim-lms200 serving the devices on ptys, both
              moving in / ray-casting the daemon's ground-truth World; the cameras render
              that World (synthetic source); teamnet joins the team over zenoh
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from csfd.app import Component, Daemon
from csfd.clock import Clock
from csfd.config import Config
from csfd.model.geometry import Point, Pose2D
from csfd.robot import CameraBall, PerceptSource, Robot
from csfd.sim.camera_model import CameraModel
from csfd.sim.lms200 import SimulatedLms200Device
from csfd.sim.percept_camera import PerceptCamera
from csfd.sim.pioneer import SimulatedPioneerDevice
from csfd.sim.world import World
from csfd.team import TeamComponent
from csfd.vision.task import build_camera_tasks
from csfd.warmup import KERNEL_MODULES, WARM_UP_START_BUDGET_S, KernelWarmUp, daemon_modules
from drivers.lms200.client import Lms200Client
from drivers.p2os.client import PioneerClient
from teamnet.bus import Bus
from teamnet.node import TeamNode

_LOGGER = logging.getLogger(__name__)


class _Camera(Component, PerceptSource, Protocol):
    """A camera component the control cycle reads (a CameraTask, a PerceptCamera)."""


def build_daemon(
    config: Config, clock: Clock, *, sim: bool, config_dir: Path, devices: bool = True,
    duration_s: float | None = None, goto: Point | None = None,
    sim_obstacles: Sequence[Point] = (), memory_links: bool = False,
) -> Daemon:  # fmt: skip
    """The daemon of one robot. `devices=False` runs the loop alone (no drivers, no cameras).
    `config_dir` is where camera calibrations are found (etc/calibration/). `goto` drives to
    a field position instead of the role's; `sim_obstacles` puts robot-sized discs (players
    of no team of ours) into the simulated world. `memory_links` serves the simulated devices
    on in-process lines instead of ptys, so that a VirtualClock runs them too (tests)."""
    daemon = Daemon(config, clock, sim=sim, duration_s=duration_s)
    if devices:
        # Every compiled kernel it calls loads (on a cold cache: compiles) now, before the
        # first deadline, rather than in a cycle or a camera thread (csfd.warmup).
        modules = daemon_modules(config, sim=sim)
        kernels = KernelWarmUp(modules, watched=KERNEL_MODULES)
        daemon.notifier.extend_timeout(WARM_UP_START_BUDGET_S, "loading compiled kernels")
        kernels.run()
        daemon.watch_kernels(kernels)
    pioneer_port, laser_port = config.pioneer.port, config.laser.port
    # The ground truth of `--sim` belongs to the composition, not to the supervisor: the
    # simulated devices and cameras stand in it.
    world = World(config.field) if sim else None
    if world is not None:
        start = config.robot.sim_start
        world.add_robot(config.robot.name, Pose2D(start.x_m, start.y_m, start.theta_rad))
        for i, p in enumerate(sim_obstacles):
            world.add_robot(f"obstacle-{i + 1}", Pose2D(p.x_m, p.y_m, 0.0))
    if devices:
        if world is not None:
            name = config.robot.name
            sim_pioneer = SimulatedPioneerDevice(
                world, name, config.pioneer, clock=clock, memory=memory_links,
                slip=config.robot.sim_odometry,
            )  # fmt: skip
            sim_laser = SimulatedLms200Device(
                world, name, config.laser, clock=clock, memory=memory_links
            )
            daemon.add_component(sim_pioneer)
            daemon.add_component(sim_laser)
            pioneer_port, laser_port = sim_pioneer.port_url, sim_laser.port_url
        cameras = build_camera_tasks(
            config.vision, clock, config_dir=config_dir,
            ball_radius_m=config.field.ball_radius_m, robot_radius_m=config.field.robot_radius_m,
            world=world, robot=config.robot.name,
        )  # fmt: skip
        team = TeamComponent(config, clock, config_dir, daemon.board.snapshot)
        _add_control(daemon, config, clock, pioneer_port, laser_port, cameras, team, goto=goto)
    _describe(daemon, "sim" if sim else "hardware")
    return daemon


def _add_control(
    daemon: Daemon, config: Config, clock: Clock, pioneer_port: str, laser_port: str,
    cameras: Sequence[_Camera], team: TeamComponent, *, goto: Point | None = None,
) -> Robot:  # fmt: skip
    """The drivers, the cameras, teamnet and the control step: what every daemon with
    devices runs, whatever serves the devices."""
    pioneer = PioneerClient(config.pioneer, clock=clock, port=pioneer_port)
    laser = Lms200Client(config.laser, url=laser_port, clock=clock)
    # The drivers reconnect inside their tasks: those tasks must stay alive for the
    # watchdog pings to go on, a disconnected device is only reported.
    daemon.add_component(pioneer, critical=True)
    daemon.add_component(laser, critical=True)
    daemon.motion = pioneer
    for camera in cameras:
        daemon.add_component(camera)
    daemon.add_component(team)
    robot = Robot(
        config, pioneer, laser, camera=CameraBall(cameras) if cameras else None, team=team,
        goto=goto,
    )  # fmt: skip
    daemon.add_step(robot.step)
    daemon.board.add_part("control", robot.status)
    if config.log.mcap_dir:
        # The game log (docs/logs.md): imported only when it records (mcap, foxglove-sdk).
        from csfd.gamelog.recorder import RobotRecorder

        recorder = RobotRecorder(config, clock, daemon.board.snapshot)
        daemon.add_component(recorder)
        robot.record = recorder.submit
    return robot


def _describe(daemon: Daemon, mode: str) -> None:
    daemon.board.add_part(
        "composition",
        lambda: {"mode": mode, "components": [c.name for c in daemon.components]},
    )


@dataclass(frozen=True, slots=True)
class MatchDaemon:
    """A daemon of a fast match and its control cycle (the match reads roles and stage
    timings from the Robot directly)."""

    daemon: Daemon
    robot: Robot
    pioneer: SimulatedPioneerDevice


def build_match_daemon(
    config: Config,
    clock: Clock,
    *,
    world: World,
    config_dir: Path,
    bus: Bus,
    seed: int,
    opponent_goal_at_positive_x: bool = True,
) -> MatchDaemon:
    """The daemon of one robot standing in a shared match World (`csfd match --fast`): the
    same components and control step as `build_daemon`'s, with its simulated Pioneer (a
    PhysicsBody in `world`) and LMS200 on in-process lines, each camera replaced by the
    percept model of the shared world (csfd.sim.percept_camera), and its team node on `bus`
    (a MemoryBus of the match's network). Only the transports differ: give it a
    VirtualClock. `seed` draws the camera model's noise. `world` must hold the robot.
    `opponent_goal_at_positive_x`: False for the other side of csfd vs csfd (its goal
    colours are ours swapped, csfd.sim.versus)."""
    name = config.robot.name
    daemon = Daemon(config, clock, sim=True, handle_signals=False)
    sim_pioneer = SimulatedPioneerDevice(world, name, config.pioneer, clock=clock, memory=True)
    sim_laser = SimulatedLms200Device(world, name, config.laser, clock=clock, memory=True)
    daemon.add_component(sim_pioneer)
    daemon.add_component(sim_laser)
    cameras: list[PerceptCamera] = []
    if config.vision.enabled:
        vision = config.vision
        ball_min_area_px = vision.colours["orange"].min_area_px
        for i, (camera, cfg) in enumerate(vision.cameras.items()):
            model = CameraModel(
                cfg.mount,
                config.field,
                ball_min_area_px=ball_min_area_px,
                seed=seed + i,
                opponent_goal_at_positive_x=opponent_goal_at_positive_x,
            )
            cameras.append(
                PerceptCamera(
                    camera,
                    model,
                    world,
                    name,
                    clock,
                    rate_hz=vision.rate_hz,
                    stale_after_s=vision.stale_after_s,
                )  # fmt: skip
            )
    node = TeamNode.on_bus(
        bus, config.teamnet, team=config.team.name, robot=name, roster=config.team.members,
        clock=clock,
    )  # fmt: skip
    team = TeamComponent(config, clock, config_dir, daemon.board.snapshot, node=node)
    robot = _add_control(
        daemon, config, clock, sim_pioneer.port_url, sim_laser.port_url, cameras, team
    )
    _describe(daemon, "fast match")
    return MatchDaemon(daemon, robot, sim_pioneer)

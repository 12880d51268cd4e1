"""The camera task inside the daemon's TaskGroup, on the synthetic camera (`csfd run --sim`)."""

from __future__ import annotations

import asyncio
import dataclasses
from pathlib import Path

from csfd.app import Daemon
from csfd.clock import MonotonicClock
from csfd.config import Config
from csfd.loop import Cycle
from csfd.model.geometry import Point, Pose2D
from csfd.sim.world import World
from csfd.vision.pipeline import VisionPercepts
from csfd.vision.task import build_camera_tasks
from tests.conftest import ETC

RUN_TIMEOUT_S = 60.0  # a bound against hangs on a loaded machine, not a time limit
CYCLES_SEEN = 15  # control cycles watched once the camera delivers


async def test_control_loop_reads_fresh_percepts_from_the_camera_task(
    config: Config, tmp_path: Path
) -> None:
    cfg = dataclasses.replace(
        config, status=dataclasses.replace(config.status, socket_dir=str(tmp_path))
    )
    clock = MonotonicClock()
    daemon = Daemon(cfg, clock, sim=True)
    world = World(cfg.field)
    world.add_robot(cfg.robot.name, Pose2D(-2.0, 0.0, 0.0))
    world.ball = Point(-0.5, 0.2)
    (camera,) = build_camera_tasks(
        cfg.vision,
        clock,
        config_dir=ETC,
        ball_radius_m=cfg.field.ball_radius_m,
        robot_radius_m=cfg.field.robot_radius_m,
        world=world,
        robot=cfg.robot.name,
    )
    daemon.add_component(camera)
    seen: list[VisionPercepts | None] = []

    async def step(cycle: Cycle) -> None:
        # Cycles from the camera's first frame on (loading its compiled code takes seconds
        # on a loaded machine); stop after CYCLES_SEEN of them.
        if camera.frames > 0:
            seen.append(camera.fresh(clock.now_s()))
        if len(seen) >= CYCLES_SEEN:
            daemon.request_stop()

    daemon.add_step(step)
    async with asyncio.timeout(RUN_TIMEOUT_S):
        assert await daemon.run() == 0
    fresh = [p for p in seen if p is not None]
    assert len(seen) == CYCLES_SEEN
    assert len(fresh) >= len(seen) // 2
    ball = fresh[-1].ball
    assert ball is not None
    assert ball.position is not None
    assert ball.position.distance_to(Point(1.5, 0.2)) < 0.05  # robot frame
    assert camera.frames >= 5
    assert camera.status()["state"] == "stopped"  # cancelled with the daemon, device closed

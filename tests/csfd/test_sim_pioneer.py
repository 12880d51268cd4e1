"""The simulated Pioneer moving its robot in the ground-truth World."""

from __future__ import annotations

import asyncio
import math

import pytest

from csfd.config import load_config
from csfd.model.geometry import Pose2D
from csfd.sim.device_hosts import PtyHost
from csfd.sim.pioneer import WorldBody, simulated_pioneer
from csfd.sim.world import World
from drivers.p2os.client import PioneerClient
from drivers.p2os.codec import encode_command
from drivers.p2os.commands import Command
from drivers.p2os.sim import SimPose, SimState
from tests.conftest import ETC
from tests.drivers.clocks import ManualClock
from tests.sim.pioneer_sim import open_pioneer

CONFIG = load_config(ETC, "alpha")
# Bound on each awaited step over the pty (a hang guard for a loaded machine, not a limit).
STEP_S = 30.0


def test_world_body_refuses_moves_into_walls_and_robots() -> None:
    w = World(CONFIG.field)
    w.add_robot("alpha", Pose2D(0.0, 0.0, 0.0))
    w.add_robot("bravo", Pose2D(1.0, 0.0, 0.0))
    body = WorldBody(w, "alpha")
    assert body.move_to(SimPose(0.4, 0.0, 0.1))
    assert w.robot("alpha").pose == Pose2D(0.4, 0.0, 0.1)
    assert not body.move_to(SimPose(0.6, 0.0, 0.1))  # would overlap bravo (0.25 + 0.25 m)
    assert not body.move_to(SimPose(0.4, 2.4, 0.1))  # through the side wall (y = 2.5 m)
    assert body.move_to(SimPose(0.4, 0.0, 1.0))  # turning on the spot is always possible
    with pytest.raises(KeyError):
        WorldBody(w, "nobody")


def test_simulated_pioneer_drives_its_robot_and_stalls_at_the_wall() -> None:
    w = World(CONFIG.field)
    w.add_robot("alpha", Pose2D(3.8, 0.0 + 1.5, 0.0))  # 0.7 m from the end wall at x = 4.5
    clock = ManualClock(0.0)
    sim = open_pioneer(w, "alpha", CONFIG.pioneer, clock)
    assert sim.settings.identity.subclass == CONFIG.pioneer.model
    sim.feed(encode_command(Command.VEL, 400))
    for _ in range(40):
        clock.t += 0.1
        sim.tick(clock.t)
        sim.feed(encode_command(Command.PULSE))
    pose = w.robot("alpha").pose
    # Stopped with the disc touching the wall: centre 0.25 m (+ one 10 ms step) from it.
    assert pose.x_m == pytest.approx(4.5 - 0.25, abs=0.01)
    assert sim.stalled
    assert sim.sip().left_stalled
    # Odometry counted only the distance really driven.
    assert sim.odo.x_m == pytest.approx(pose.x_m - 3.8, abs=0.01)


async def test_client_over_a_pty_sees_the_world_stall() -> None:
    w = World(CONFIG.field)
    start = CONFIG.robot.sim_start
    w.add_robot("alpha", Pose2D(start.x_m, start.y_m, math.pi))  # facing our own goal wall
    w.add_robot("bravo", Pose2D(start.x_m - 0.6, start.y_m, 0.0))  # 0.6 m ahead of it
    sim = simulated_pioneer(w, "alpha", CONFIG.pioneer)
    async with PtyHost(sim) as host, asyncio.TaskGroup() as tg:
        client = PioneerClient(CONFIG.pioneer, port=host.port_url)
        sim_task = tg.create_task(sim.run(), name="sim")
        run_task = tg.create_task(client.run(), name="client")
        await client.wait_connected(STEP_S)
        async with asyncio.timeout(STEP_S):
            async for odo in client.odometry():
                client.set_velocity(0.3, 0.0)
                if odo.stalled:
                    break
        pose = w.robot("alpha").pose
        assert pose.x_m == pytest.approx(start.x_m - 0.1, abs=0.02)  # discs 0.5 m apart
        run_task.cancel()
        async with asyncio.timeout(STEP_S):
            await asyncio.wait([run_task])
            # The CLOSE is on its way through the pty: let the simulator read it.
            while sim.state is not SimState.WAIT:  # noqa: ASYNC110 - no event to wait on
                await asyncio.sleep(0.01)
        sim_task.cancel()
    assert not sim.motors_enabled

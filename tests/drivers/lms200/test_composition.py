"""The laser as the daemon composes it: SimulatedLms200Device on the World and Lms200Client as
two components of one TaskGroup, stopped by cancelling both at once (as Daemon._watch_stop does)."""

from __future__ import annotations

import asyncio
import dataclasses
import math
import tomllib

import numpy as np
import pytest

from csfd.clock import MonotonicClock
from csfd.config import build_section
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.sim.lms200 import SimulatedLms200Device
from csfd.sim.world import World
from drivers.lms200.client import Lms200Client
from drivers.lms200.codec import Mode
from drivers.lms200.config import LaserConfig
from tests.conftest import ETC

DEFAULTS = tomllib.loads((ETC / "defaults.toml").read_text())
WAIT_S = 10.0


async def test_components_stream_the_world_and_stop_cleanly_together() -> None:
    laser: LaserConfig = build_section(LaserConfig, DEFAULTS["laser"], "defaults.toml")
    laser = dataclasses.replace(laser, baud_settle_s=0.01, probe_timeout_s=0.1)
    world = World(build_section(FieldGeometry, DEFAULTS["field"], "defaults.toml"))
    world.ball = Point(3.0, 2.0)
    world.add_robot("alpha", Pose2D(0.0, 0.0, math.pi / 2))  # facing the left wall
    clock = MonotonicClock()
    dev = SimulatedLms200Device(world, "alpha", laser, clock=clock)
    client = Lms200Client(laser, url=dev.port_url, clock=clock)
    assert (dev.name, client.name) == ("sim-lms200", "lms200")
    async with asyncio.TaskGroup() as tg:
        tasks = [tg.create_task(c.run(), name=c.name) for c in (dev, client)]
        async with asyncio.timeout(WAIT_S):
            await client.wait_streaming()
            scans = client.scans()
            scan = await anext(scans)
            await scans.aclose()
        ahead = scan.range_m[np.argmin(np.abs(scan.angle_rad))]
        assert ahead == pytest.approx(world.geometry.width_m / 2 - laser.mount.x_m, abs=0.03)
        assert abs(scan.stamp_s - clock.now_s()) < 1.0
        status = client.status()
        for key in ("state", "scan_rate_hz", "scans", "stalls", "power_cycles_detected"):
            assert key in status
        assert status["framer"]["crc_errors"] == 0
        assert dev.status()["mode"] == "24h"
        for t in tasks:
            t.cancel()
    # Cancelled together: the device waited for the driver's stop and 9600 telegrams.
    assert dev.sim.baud == 9600
    assert dev.sim.mode == Mode.ON_REQUEST
    assert not dev.host.connected

"""The LMS200 contract: what the client may expect of any LMS200, checked against the
simulated one over a pty, or against a real laser when CSFD_LMS200_HARDWARE names its port
(e.g. CSFD_LMS200_HARDWARE=/dev/csf-lms200): a verified fake.

Only device-independent facts: it comes up at the configured rate and variant, streams
361-value scans at about 37.5 scans/s with increasing stamps, and after a clean shutdown the
next start finds it at 9600 baud."""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import math
import os
import tomllib
from collections.abc import AsyncIterator

import numpy as np
import pytest

from csfd.config import build_section
from csfd.sim.device_hosts import PtyHost
from drivers.lms200.client import Lms200Client
from drivers.lms200.codec import Variant
from drivers.lms200.config import LaserConfig
from drivers.lms200.scan import Scan
from drivers.lms200.sim import FixedRanges, SimulatedLms200
from tests.conftest import ETC

HARDWARE = os.environ.get("CSFD_LMS200_HARDWARE", "")
# A real laser may need a probe round at each rate (mode changes take up to 3 s).
WAIT_S = 30.0 if HARDWARE else 10.0


@pytest.fixture
async def laser_url() -> AsyncIterator[str]:
    if HARDWARE:
        yield HARDWARE
        return
    sim = SimulatedLms200(FixedRanges(2.0))
    async with PtyHost(sim) as host:
        task = asyncio.create_task(sim.run(), name="sim-lms200")
        try:
            yield host.port_url
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task


def shipped() -> LaserConfig:
    path = ETC / "defaults.toml"
    config: LaserConfig = build_section(
        LaserConfig, tomllib.loads(path.read_text())["laser"], str(path)
    )
    if HARDWARE:
        return config
    return dataclasses.replace(config, baud_settle_s=0.01, probe_timeout_s=0.1)


async def session(url: str, n: int) -> tuple[Lms200Client, list[Scan]]:
    client = Lms200Client(shipped(), url=url)
    task = asyncio.create_task(client.run(), name="lms200")
    scans: list[Scan] = []
    try:
        async with asyncio.timeout(WAIT_S):
            async for scan in client.scans():
                scans.append(scan)
                if len(scans) == n:
                    break
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            async with asyncio.timeout(WAIT_S):
                await task
    return client, scans


async def test_contract(laser_url: str) -> None:
    client, scans = await session(laser_url, 40)
    info = client.info
    assert info is not None
    assert info.type_string.startswith("LMS2")
    assert info.baud == 500000
    assert info.variant == Variant(180, 50)
    for s in scans:
        assert len(s.range_m) == 361
        assert s.angle_rad[0] == pytest.approx(-math.pi / 2)
        assert s.angle_rad[-1] == pytest.approx(math.pi / 2)
        ok = ~np.isnan(s.range_m)
        assert ok.any()
        assert (s.range_m[ok] >= 0).all()
        assert (s.range_m[ok] < 8.183).all()  # mm mode: never an error code as a distance
    stamps = [s.stamp_s for s in scans]
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))
    # About 37.5 scans/s, judged by the typical gap between stamps: a host that reads late
    # now and then (a loaded machine) bunches a few scans, which would skew the mean rate.
    gaps = sorted(b - a for a, b in zip(stamps, stamps[1:], strict=False))
    assert gaps[len(gaps) // 2] == pytest.approx(1 / 37.5, rel=0.15)
    # The clean shutdown left it at 9600: the next start finds it there.
    again, _ = await session(laser_url, 2)
    assert again.info is not None
    assert again.info.found_baud == 9600
    assert again.info.eeprom_written is False

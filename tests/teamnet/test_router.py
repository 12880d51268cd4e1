"""`csfd router` as a process, robots in client mode through it."""

from __future__ import annotations

import asyncio
import contextlib
import json
import signal
import sys
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from csfd.clock import MonotonicClock
from teamnet.node import TeamNode
from tests.teamnet.helpers import (
    ETC_DIR,
    ROSTER,
    TEAM,
    WAIT_S,
    free_port,
    loopback,
    net_config,
    observation,
    wait_until,
)


@asynccontextmanager
async def router(*extra: str) -> AsyncIterator[tuple[asyncio.subprocess.Process, dict[str, Any]]]:
    proc = await asyncio.create_subprocess_exec(
        sys.executable,
        "-m",
        "csfd",
        "router",
        "--config-dir",
        str(ETC_DIR),
        "--no-multicast",
        "--json",
        *extra,
        stdout=asyncio.subprocess.PIPE,
    )
    try:
        assert proc.stdout is not None
        async with asyncio.timeout(WAIT_S):
            line = await proc.stdout.readline()
        yield proc, json.loads(line)["router"]
    finally:
        if proc.returncode is None:
            proc.send_signal(signal.SIGTERM)
            try:
                async with asyncio.timeout(WAIT_S):
                    await proc.wait()
            except TimeoutError:
                proc.kill()
                await proc.wait()


@asynccontextmanager
async def client(robot: str, endpoint: str) -> AsyncIterator[TeamNode]:
    cfg = net_config([], [endpoint], mode="client")
    node = TeamNode.from_config(
        cfg, team=TEAM, robot=robot, roster=ROSTER, base_dir=ETC_DIR, clock=MonotonicClock()
    )
    async with node:
        task = asyncio.create_task(node.run(), name=f"teamnet-{robot}")
        try:
            yield node
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task


async def test_clients_exchange_through_csfd_router() -> None:
    ep = loopback(free_port())
    async with router("--listen", ep) as (proc, info):
        assert info["team"] == TEAM
        assert info["listen"] == [ep]
        async with client("alpha", ep) as alpha, client("bravo", ep) as bravo:
            events = alpha.presence_events()
            async with asyncio.timeout(WAIT_S):
                join = await events.get()
            assert (join.robot, join.joined) == ("bravo", True)

            def both_ways() -> bool:
                alpha.publish_observation(observation("alpha", 1.0, x_m=1.0))
                bravo.publish_observation(observation("bravo", 1.0, x_m=2.0))
                return "bravo" in alpha.teammates() and "alpha" in bravo.teammates()

            await wait_until(both_ways)
            mate = alpha.teammates()["bravo"].observation
            assert mate is not None
            assert mate.pose.pose.x_m == 2.0
        proc.send_signal(signal.SIGTERM)
        async with asyncio.timeout(WAIT_S):
            assert await proc.wait() == 0

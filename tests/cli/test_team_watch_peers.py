"""`csfd team watch` given several robots' endpoints hears every one of them (a client of one
robot hears only that robot: a robot routes nothing of its teammates' to a client)."""

from __future__ import annotations

import asyncio
import contextlib
import json
from pathlib import Path

from csfd.clock import MonotonicClock
from teamnet.node import TeamNode
from tests.conftest import CLI_STEP_S, csfd_spawned
from tests.teamnet.helpers import (
    free_port,
    loopback,
    make_node,
    net_config,
    observation,
    plain_etc,
)

# How often the test robots publish (the watch's window is 1 s).
PUBLISH_PERIOD_S = 0.1


async def _publish(node: TeamNode, robot: str, clock: MonotonicClock, x_m: float) -> None:
    while True:
        node.publish_observation(observation(robot, clock.now_s(), x_m=x_m))
        await asyncio.sleep(PUBLISH_PERIOD_S)


async def test_watch_with_two_endpoints_hears_both_robots(tmp_path: Path) -> None:
    clock = MonotonicClock()
    ports = {"alpha": free_port(), "bravo": free_port()}
    # Two robots that are not linked to each other: only a watch linked to both hears both.
    nodes = {name: make_node(name, net_config([loopback(p)]), clock) for name, p in ports.items()}
    async with contextlib.AsyncExitStack() as stack:
        tasks = []
        for i, (name, node) in enumerate(nodes.items()):
            await stack.enter_async_context(node)
            tasks.append(asyncio.create_task(node.run(), name=f"teamnet-{name}"))
            tasks.append(asyncio.create_task(_publish(node, name, clock, float(i)), name=name))
        try:
            async with csfd_spawned(
                "team", "watch", "--config-dir", str(plain_etc(tmp_path)),
                "--connect", loopback(ports["alpha"]), "--connect", loopback(ports["bravo"]),
                "--no-multicast", "--once", "--seconds", "1.0", "--json",
            ) as proc:  # fmt: skip
                async with asyncio.timeout(CLI_STEP_S):
                    out, err = await proc.communicate()
        finally:
            for t in tasks:
                t.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await t
    assert proc.returncode == 0, err.decode()
    run, snap = map(json.loads, out.splitlines())  # --once: the run metadata, one snapshot
    assert set(run) == {"run"}
    assert run["run"]["seed"] is None
    robots = snap["robots"]
    assert robots["alpha"]["pose"] == [0.0, 1.0, 0.5]
    assert robots["bravo"]["pose"] == [1.0, 1.0, 0.5]

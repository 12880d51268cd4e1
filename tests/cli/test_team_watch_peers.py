"""`csfd team watch` given several robots' endpoints hears every one of them (a client of one
robot hears only that robot: a robot routes nothing of its teammates' to a client)."""

from __future__ import annotations

import asyncio
import contextlib
import json
from pathlib import Path

from csfd.clock import MonotonicClock
from tests.teamnet.helpers import (
    free_port,
    loopback,
    make_node,
    net_config,
    publish_forever,
    team_watch_once,
)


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
            tasks.append(asyncio.create_task(publish_forever(node, clock, float(i)), name=name))
        code, out, err = await team_watch_once(
            tmp_path, [loopback(ports["alpha"]), loopback(ports["bravo"])], tasks
        )
    assert code == 0, err.decode()
    run, snap = map(json.loads, out.splitlines())  # --once: the run metadata, one snapshot
    assert set(run) == {"run"}
    assert run["run"]["seed"] is None
    robots = snap["robots"]
    assert robots["alpha"]["pose"] == [0.0, 1.0, 0.5]
    assert robots["bravo"]["pose"] == [1.0, 1.0, 0.5]

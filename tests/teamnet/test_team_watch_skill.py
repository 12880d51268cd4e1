"""`csfd team watch` shows each robot's skill and its activation from its periodic status."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Any

from csfd.clock import MonotonicClock
from csfd.commands.team import format_table
from tests.teamnet.helpers import (
    free_port,
    loopback,
    make_node,
    net_config,
    publish_forever,
    team_watch_once,
)


def status() -> dict[str, Any]:
    skill = {"mode": "skills", "name": "GetBall", "activation": 0.62, "have_ball": True}
    return {"control": {"skill": skill}}


async def test_team_watch_shows_the_skill_and_its_activation(tmp_path: Path) -> None:
    port = free_port()
    clock = MonotonicClock()
    node = make_node("bravo", net_config([loopback(port)], status_period_s=0.1), clock)
    node.set_status_provider(status)

    async with node:
        tasks = [
            asyncio.create_task(node.run(), name="teamnet-bravo"),
            asyncio.create_task(publish_forever(node, clock, 1.5), name="publish"),
        ]
        code, out, err = await team_watch_once(tmp_path, [loopback(port)], tasks)
    assert code == 0, err.decode()
    snap = json.loads(out.splitlines()[-1])  # after the {"run": ...} line
    assert snap["robots"]["bravo"]["skill"] == "GetBall 0.62 (ball)"
    assert snap["robots"]["alpha"]["skill"] is None
    table = format_table(snap)
    assert "skill" in table.splitlines()[0]
    assert "GetBall 0.62 (ball)" in table

"""`csfd team watch` shows each robot's skill and its activation from its periodic status."""

from __future__ import annotations

import asyncio
import contextlib
import json
from pathlib import Path
from typing import Any

from csfd.clock import MonotonicClock
from csfd.commands.team import format_table
from tests.conftest import CLI_STEP_S, csfd_spawned
from tests.teamnet.helpers import free_port, loopback, make_node, net_config, observation, plain_etc


def status() -> dict[str, Any]:
    skill = {"mode": "skills", "name": "GetBall", "activation": 0.62, "have_ball": True}
    return {"control": {"skill": skill}}


async def test_team_watch_shows_the_skill_and_its_activation(tmp_path: Path) -> None:
    port = free_port()
    clock = MonotonicClock()
    node = make_node("bravo", net_config([loopback(port)], status_period_s=0.1), clock)
    node.set_status_provider(status)

    async def publish() -> None:
        while True:
            node.publish_observation(observation("bravo", clock.now_s(), x_m=1.5))
            await asyncio.sleep(0.1)

    async with node:
        tasks = [
            asyncio.create_task(node.run(), name="teamnet-bravo"),
            asyncio.create_task(publish(), name="publish"),
        ]
        try:
            async with csfd_spawned(
                "team", "watch", "--config-dir", str(plain_etc(tmp_path)),
                "--connect", loopback(port), "--no-multicast", "--once", "--seconds", "1.0",
                "--json",
            ) as proc:  # fmt: skip
                async with asyncio.timeout(CLI_STEP_S):
                    out, err = await proc.communicate()
        finally:
            for t in tasks:
                t.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await t
    assert proc.returncode == 0, err.decode()
    snap = json.loads(out.splitlines()[-1])  # after the {"run": ...} line
    assert snap["robots"]["bravo"]["skill"] == "GetBall 0.62 (ball)"
    assert snap["robots"]["alpha"]["skill"] is None
    table = format_table(snap)
    assert "skill" in table.splitlines()[0]
    assert "GetBall 0.62 (ball)" in table

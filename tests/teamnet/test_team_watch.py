"""`csfd team watch` as a process, reading a live node."""

from __future__ import annotations

import asyncio
import contextlib
import json
from pathlib import Path

from csfd.clock import MonotonicClock
from csfd.commands.team import format_table
from csfd.model.reports import UtilityReport
from tests.conftest import CLI_STEP_S, csfd_spawned
from tests.teamnet.helpers import (
    free_port,
    loopback,
    make_node,
    net_config,
    observation,
    plain_etc,
)


async def test_team_watch_shows_pose_role_utilities_and_link(tmp_path: Path) -> None:
    picture = tmp_path / "team.png"
    port = free_port()
    clock = MonotonicClock()
    node = make_node("bravo", net_config([loopback(port)]), clock)
    scores = {"active": -1.25, "strategic": -2.5, "support": -0.75}
    util = UtilityReport("bravo", scores, "support", "active", 0.0)

    async def publish() -> None:
        while True:
            node.publish_observation(observation("bravo", clock.now_s(), x_m=1.5))
            node.publish_utilities(util)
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
                "--json", "--plot", str(picture),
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
    bravo = snap["robots"]["bravo"]
    assert bravo["present"] is True
    assert bravo["pose"] == [1.5, 1.0, 0.5]
    # Its own ball with velocity and uncertainty, and the players it saw (issue 14.4).
    assert bravo["pose_sigma"] == [0.05, 0.02]
    assert bravo["ball"] == [2.0, -1.0]
    assert bravo["ball_v"] == [0.5, 0.0]
    assert bravo["ball_sigma_m"] == 0.1
    assert bravo["players"] == 1
    table = format_table(snap)
    assert "+-ball" in table.splitlines()[0]
    assert "(0.50, 0.00)" in table.splitlines()[2]  # bravo's row: alpha comes first
    assert bravo["role"] == "support"
    assert bravo["wants"] == "active"
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"  # the snapshot, drawn
    assert bravo["utilities"] == {"active": -1.25, "strategic": -2.5, "support": -0.75}
    assert 0 <= bravo["obs_age_s"] <= 0.5
    assert bravo["received"] > 0
    assert snap["robots"]["alpha"]["present"] is False
    assert snap["robots"]["alpha"]["pose"] is None

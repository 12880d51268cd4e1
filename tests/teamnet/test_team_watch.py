"""`csfd team watch` as a process, reading a live node."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

from csfd.clock import MonotonicClock
from csfd.commands.team import format_table
from csfd.model.reports import UtilityReport
from tests.teamnet.helpers import (
    free_port,
    loopback,
    make_node,
    net_config,
    publish_forever,
    team_watch_once,
)


async def test_team_watch_shows_pose_role_utilities_and_link(tmp_path: Path) -> None:
    picture = tmp_path / "team.png"
    port = free_port()
    clock = MonotonicClock()
    node = make_node("bravo", net_config([loopback(port)]), clock)
    scores = {"active": -1.25, "strategic": -2.5, "support": -0.75}
    util = UtilityReport("bravo", scores, "support", "active", 0.0)

    async with node:
        tasks = [
            asyncio.create_task(node.run(), name="teamnet-bravo"),
            asyncio.create_task(
                publish_forever(node, clock, 1.5, lambda: node.publish_utilities(util)),
                name="publish",
            ),
        ]
        code, out, err = await team_watch_once(
            tmp_path, [loopback(port)], tasks, "--plot", str(picture)
        )
    assert code == 0, err.decode()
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

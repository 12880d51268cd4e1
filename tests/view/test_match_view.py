"""`csfd match --view`: the view beside a real-time match (the world host and four daemons
as processes), read by a Foxglove WebSocket client; everything reaped at the end."""

from __future__ import annotations

import asyncio
from pathlib import Path

from csfd.sim.launcher import free_tcp_ports
from tests.conftest import copy_etc, csfd_spawned
from tests.view import protowire as pw
from tests.view.wsclient import connected

# The world and four daemons start on a loaded 2-core machine in minutes at worst; a bound
# against hangs, not a time limit.
MATCH_BOUND_S = 600.0
ROBOTS = ("goalie", "alpha", "bravo", "charlie")


async def test_match_view_serves_the_team_and_the_ground_truth(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    (port,) = free_tcp_ports(1)
    out = tmp_path / "match"
    async with csfd_spawned(
        "match", "--config-dir", str(etc), "--duration", "8", "--opponents", "none",
        "--no-cameras", "--view", str(port), "--out", str(out), "--json",
    ) as match:  # fmt: skip
        async with connected(port, bound_s=MATCH_BOUND_S) as client:
            await client.subscribe("/field/scene")
            want = {f"robot/{r}" for r in ROBOTS} | {f"truth/robot/{r}" for r in ROBOTS}
            seen: dict[str, pw.Fields] = {}
            async with asyncio.timeout(MATCH_BOUND_S):
                async for _topic, _, payload in client.messages():
                    seen.update(pw.entities(payload))
                    if want <= set(seen):
                        break
        async with asyncio.timeout(MATCH_BOUND_S):
            code = await match.wait()
    assert code == 0
    assert (out / "view.log").read_text().startswith(f"csfd view: ws://127.0.0.1:{port} ")
    assert "truth/ball" in seen

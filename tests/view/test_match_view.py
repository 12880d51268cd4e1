"""`csfd match --view`: the view beside a real-time match (the world host and four daemons
as processes), read by a Foxglove WebSocket client; everything reaped at the end. Then
`csfd view --replay` on the MCAP logs that match wrote (`--out DIR` records them)."""

from __future__ import annotations

import asyncio
import re
from pathlib import Path

from csfd.model.referee import GamePhase
from csfd.sim.launcher import free_tcp_ports
from tests.conftest import copy_etc, csfd_spawned
from tests.view import protowire as pw
from tests.view.helpers import view_process
from tests.view.wsclient import FoxgloveClient, connected, gather

# The world and four daemons start on a loaded 2-core machine in minutes at worst; a bound
# against hangs, not a time limit.
MATCH_BOUND_S = 600.0
ROBOTS = ("goalie", "alpha", "bravo", "charlie")
WANT = {f"robot/{r}" for r in ROBOTS} | {f"truth/robot/{r}" for r in ROBOTS} | {"truth/ball"}
# The scoreboard, as the view writes the referee's decision it heard over teamnet.
PHASES = "|".join(re.escape(p.value.replace("_", " ")) for p in GamePhase)
SCOREBOARD = re.compile(rf"({PHASES}), half [12], \d+ s: us \d+ - \d+ them")


async def scene_until(client: FoxgloveClient, want: set[str]) -> dict[str, pw.Fields]:
    """The scene's entities, gathered from /field/scene until `want` are all seen."""
    await client.subscribe("/field/scene")
    got = await gather(client, lambda g: g.has(want), MATCH_BOUND_S)
    return got.entities


async def test_match_view_serves_the_team_and_the_truth_and_its_logs_replay(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    (port,) = free_tcp_ports(1)
    out = tmp_path / "match"
    async with csfd_spawned(
        "match", "--config-dir", str(etc), "--duration", "8", "--opponents", "none",
        "--no-cameras", "--view", str(port), "--out", str(out), "--json",
    ) as match:  # fmt: skip
        async with connected(port, bound_s=MATCH_BOUND_S) as client:
            live = await scene_until(client, WANT | {"match/state"})
        async with asyncio.timeout(MATCH_BOUND_S):
            code = await match.wait()
    assert code == 0
    assert (out / "view.log").read_text().startswith(f"csfd view: ws://127.0.0.1:{port} ")
    assert all(pw.texts(live[f"robot/{r}"])[0].startswith(f"{r}\n") for r in ROBOTS)
    # The view linked to the referee's session (peers do not forward for each other).
    assert SCOREBOARD.fullmatch(pw.texts(live["match/state"])[0])
    logs = sorted(p.name for p in (out / "mcap").glob("*.mcap"))
    assert {f"{r}-000.mcap" for r in (*ROBOTS, "world")} <= set(logs)
    async with (
        view_process("--replay", str(out / "mcap"), "--rate", "4") as replay_port,
        connected(replay_port) as client,
    ):
        replayed = await scene_until(client, WANT | {"field/lines"})
        for topic in ("/world/truth", "/robot/alpha/world_model", "/robot/alpha/role"):
            await client.wait_for_topic(topic)  # the logs' own channels, as they come
    assert all(pw.texts(replayed[f"robot/{r}"])[0].startswith(f"{r}\n") for r in ROBOTS)

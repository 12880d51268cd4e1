"""`csfd view` as a process, fed by real teamnet sessions on loopback (the shipped mtls +
acl, the observer's own certificate), read by a real Foxglove WebSocket client."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

from tests.conftest import copy_etc
from tests.view import protowire as pw
from tests.view.helpers import talking_members, view_process
from tests.view.wsclient import WAIT_S, connected


async def test_the_view_serves_the_team_as_a_scene_update(tmp_path: Path) -> None:
    """Two robots talk; a Foxglove client subscribed to /field/scene gets the field and
    both robots with their roles, and /team has a row for each."""
    etc = copy_etc(tmp_path)
    roles = {"alpha": "active", "bravo": "strategic"}
    async with (
        talking_members(etc, roles),
        view_process("--config-dir", str(etc), "--no-multicast") as port,
        connected(port) as client,
    ):
        scene = await client.wait_for_topic("/field/scene")
        assert scene["schemaName"] == "foxglove.SceneUpdate"
        await client.subscribe("/field/scene")
        await client.subscribe("/team")
        seen: dict[str, pw.Fields] = {}
        team: dict[str, dict[str, object]] = {}
        async with asyncio.timeout(WAIT_S):
            async for topic, _, payload in client.messages():
                if topic == "/field/scene":
                    seen.update(pw.entities(payload))
                else:
                    team = {r["robot"]: r for r in json.loads(payload)["robots"]}
                if {"robot/alpha", "robot/bravo", "field/lines"} <= set(seen) and len(team) == 2:
                    break
    assert pw.texts(seen["robot/alpha"]) == ["alpha\nactive / -"]
    assert pw.texts(seen["robot/bravo"]) == ["bravo\nstrategic / -"]
    assert {"field/walls", "field/goal/own", "field/goal/opponent", "ball/fused"} <= set(seen)
    assert team["alpha"]["role"] == "active"
    assert team["bravo"]["x_m"] == 1.0  # the test's bravo publishes x = 1

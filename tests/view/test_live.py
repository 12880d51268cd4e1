"""`csfd view` as a process, fed by real teamnet sessions on loopback (the shipped mtls +
acl, the observer's own certificate), read by a real Foxglove WebSocket client."""

from __future__ import annotations

import asyncio
import dataclasses
from pathlib import Path

from csfd.config import load_config, load_team
from csfd.model.geometry import Point, Pose2D
from csfd.model.referee import GamePhase, RefereeDecision
from csfd.sim.truth import TruthServer
from csfd.sim.world import World
from csfd.view.server import status_topic
from teamnet import keys
from teamnet.keys import REFEREE_NAME
from teamnet.messages import Header, RefereeMessage, encode
from teamnet.referee import REFEREE_PERIOD_S
from teamnet.zconfig import zenoh_config
from tests.conftest import copy_etc
from tests.teamnet.helpers import ROSTER, TEAM, free_port, session
from tests.view import protowire as pw
from tests.view.helpers import talking_members, view_process
from tests.view.wsclient import WAIT_S, Gathered, connected, gather

TRUTH_PERIOD_S = 1.0 / 30.0  # the world host's cadence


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

        def both(got: Gathered) -> bool:
            rows = got.records.get("/team", {}).get("robots", [])
            return got.has({"robot/alpha", "robot/bravo", "field/lines"}) and len(rows) == 2

        got = await gather(client, both)
    seen = got.entities
    record = got.records["/team"]
    team = {r["robot"]: r for r in record["robots"]}
    assert pw.texts(seen["robot/alpha"]) == ["alpha\nactive / -"]
    assert pw.texts(seen["robot/bravo"]) == ["bravo\nstrategic / -"]
    assert {"field/walls", "field/goal/own", "field/goal/opponent", "ball/fused"} <= set(seen)
    assert team["alpha"]["role"] == "active"
    assert team["bravo"]["x_m"] == 1.0  # the test's bravo publishes x = 1
    assert record["dropped"] == {}  # the observer dropped nothing


async def test_a_client_that_connects_first_is_told_of_every_channel(tmp_path: Path) -> None:
    """Before anyone talks, a client is told of the scene, /team and every member's status
    channel at once: the view makes them before it serves (one made later is advertised
    before the sdk has recorded it for the client, and a subscription sent at once is
    refused as an unknown channel)."""
    etc = copy_etc(tmp_path)
    async with (
        view_process("--config-dir", str(etc), "--no-multicast") as port,
        connected(port) as client,
    ):
        advertised = await client.first_advertised()
    statuses = {status_topic(name) for name in load_team(etc)}
    assert {"/field/scene", "/team", *statuses} <= advertised


async def test_the_view_shows_the_ground_truth_of_a_simulated_world(tmp_path: Path) -> None:
    """The world host's truth socket (csfd.sim.truth, a real World and Unix socket): the
    scene shows our robot as a ring and the other team's as discs, the ball, and /truth
    carries the lines."""
    etc = copy_etc(tmp_path)
    world = World(load_config(etc, "alpha").field)
    world.add_robot("alpha", Pose2D(-1.0, 0.0, 0.0), team="us")
    world.add_robot("them-1", Pose2D(2.5, 1.0, 3.0), team="them")
    world.ball = Point(0.5, -0.5)
    server = TruthServer(world, tmp_path / "truth.sock")
    await server.start()

    async def publish() -> None:
        while True:
            server.publish()
            await asyncio.sleep(TRUTH_PERIOD_S)

    feeder = asyncio.create_task(publish())
    try:
        async with (
            view_process("--config-dir", str(etc), "--no-multicast",
                         "--truth", str(server.path)) as port,
            connected(port) as client,
        ):  # fmt: skip
            await client.subscribe("/field/scene")
            await client.subscribe("/truth")
            want = {"truth/robot/alpha", "truth/robot/them-1", "truth/ball"}
            got = await gather(client, lambda g: g.has(want, frozenset({"/truth"})))
    finally:
        feeder.cancel()
        await asyncio.gather(feeder, return_exceptions=True)
        await server.close()
    seen, truth = got.entities, got.records["/truth"]
    assert pw.texts(seen["truth/robot/them-1"]) == ["them-1"]
    assert pw.ENTITY_CYLINDERS in seen["truth/robot/them-1"]  # the other team: a disc
    assert pw.ENTITY_CYLINDERS not in seen["truth/robot/alpha"]  # ours: a ring
    assert truth["ball"] == [0.5, -0.5]
    assert "robot/alpha" not in seen  # nobody of the team talks: truth only


async def test_a_robot_that_falls_silent_leaves_the_scene(tmp_path: Path) -> None:
    """Its entities are deleted by id once its data are stale; the other stays."""
    etc = copy_etc(tmp_path)
    async with (
        talking_members(etc, {"alpha": "active", "bravo": "support"}) as members,
        view_process("--config-dir", str(etc), "--no-multicast") as port,
        connected(port) as client,
    ):
        await client.subscribe("/field/scene")
        shown: set[str] = set()
        deleted: list[str] = []
        async with asyncio.timeout(WAIT_S):
            async for _topic, _, payload in client.messages():
                shown |= set(pw.entities(payload))
                if {"robot/alpha", "robot/bravo"} <= shown and not members.silent:
                    members.silent.add("bravo")
                deleted += pw.deletions(payload)
                if "robot/bravo" in deleted:
                    last = set(pw.entities(payload))
                    break
    assert "robot/alpha" in last
    assert "robot/alpha" not in deleted
    assert "ball/bravo" in deleted  # its own ball estimate goes with it


async def test_the_scoreboard_shows_the_referees_decision(tmp_path: Path) -> None:
    """The referee (its own certificate, the shipped access control) puts its decision on
    the team's referee key; the view's scene carries it as the scoreboard."""
    etc = copy_etc(tmp_path)
    endpoint = f"tls/127.0.0.1:{free_port()}"
    shipped = load_team(etc)["alpha"].teamnet
    referee_cfg = dataclasses.replace(shipped, listen=(endpoint,), connect=(), acl=False)
    zc = zenoh_config(referee_cfg, team=TEAM, user=REFEREE_NAME, roster=ROSTER, base_dir=etc)
    decision = RefereeDecision(GamePhase.PLAYING, None, 1, 2, 2, 100.0, 400.0, ())
    async with session(zc) as referee:
        seq = 0

        async def put_decisions() -> None:
            nonlocal seq
            while True:
                seq += 1
                message = RefereeMessage(Header(REFEREE_NAME, seq, 1.0, 5), decision)
                referee.put(keys.referee_key(TEAM), encode(message))
                await asyncio.sleep(REFEREE_PERIOD_S)

        feeder = asyncio.create_task(put_decisions())
        try:
            async with (
                view_process("--config-dir", str(etc), "--no-multicast",
                             "--connect", endpoint) as port,
                connected(port) as client,
            ):  # fmt: skip
                await client.subscribe("/field/scene")
                got = await gather(client, lambda g: g.has({"match/state"}))
        finally:
            feeder.cancel()
            await asyncio.gather(feeder, return_exceptions=True)
    assert pw.texts(got.entities["match/state"]) == ["playing, half 2, 400 s: us 1 - 2 them"]

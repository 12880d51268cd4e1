"""`csfd router` as a process, robots in client mode through it."""

from __future__ import annotations

import asyncio
import dataclasses
import json
import shutil
import signal
import sys
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

from csfd.clock import MonotonicClock
from teamnet import keys
from teamnet.config import TeamnetConfig
from teamnet.node import TeamNode
from teamnet.pki import TeamCA
from teamnet.zconfig import zenoh_config
from tests import processes
from tests.teamnet.helpers import (
    ETC_DIR,
    ROSTER,
    TEAM,
    WAIT_S,
    free_port,
    loopback,
    make_node,
    net_config,
    obs_bytes,
    observation,
    plain_etc,
    pose_x_arrived,
    put_until_linked,
    running,
    session,
    wait_until,
)


@asynccontextmanager
async def router(*extra: str) -> AsyncIterator[tuple[asyncio.subprocess.Process, dict[str, Any]]]:
    async with processes.spawned(
        sys.executable,
        "-m",
        "csfd",
        "router",
        *(() if "--config-dir" in extra else ("--config-dir", str(ETC_DIR))),
        "--no-multicast",
        "--json",
        *extra,
        stdout=asyncio.subprocess.PIPE,
        grace_s=WAIT_S,
    ) as proc:
        assert proc.stdout is not None
        async with asyncio.timeout(WAIT_S):
            line = await proc.stdout.readline()
        yield proc, json.loads(line)["router"]


@asynccontextmanager
async def client(robot: str, endpoint: str) -> AsyncIterator[TeamNode]:
    async with running(make_node(robot, net_config([], [endpoint], mode="client"))) as node:
        yield node


async def test_clients_exchange_through_csfd_router(tmp_path: Path) -> None:
    ep = loopback(free_port())
    async with router("--config-dir", str(plain_etc(tmp_path)), "--listen", ep) as (proc, info):
        assert info["team"] == TEAM
        assert info["listen"] == [ep]
        async with client("alpha", ep) as alpha, client("bravo", ep) as bravo:
            events = alpha.presence_events()
            async with asyncio.timeout(WAIT_S):
                join = await events.get()
            assert (join.robot, join.joined) == ("bravo", True)

            def both_ways() -> bool:
                alpha.publish_observation(observation("alpha", 1.0, x_m=1.0))
                bravo.publish_observation(observation("bravo", 1.0, x_m=2.0))
                return "bravo" in alpha.teammates() and "alpha" in bravo.teammates()

            await wait_until(both_ways)
            mate = alpha.teammates()["bravo"].observation
            assert mate is not None
            assert mate.pose.pose.x_m == 2.0
        proc.send_signal(signal.SIGTERM)
        async with asyncio.timeout(WAIT_S):
            assert await proc.wait() == 0


async def test_router_with_mtls_acl_stops_a_client_speaking_for_another(tmp_path: Path) -> None:
    ca = TeamCA.create(tmp_path)
    router_files = ca.issue("router")
    port = free_port()
    etc = tmp_path / "etc"
    shutil.copytree(ETC_DIR, etc)
    with (etc / "team.toml").open("a") as f:
        f.write(
            "\n[teamnet]\n"
            f'listen = ["tls/127.0.0.1:{port}"]\n'
            'tls = "mtls"\n'
            f'tls_root_ca = "{ca.root}"\n'
            "acl = true\n"
        )
    ep = f"tls/localhost:{port}"

    def tls_client(name: str) -> TeamnetConfig:
        files = ca.issue(name)
        return net_config(
            [],
            [ep],
            mode="client",
            tls="mtls",
            tls_root_ca=str(ca.root),
            tls_certificate=str(files.certificate),
            tls_private_key=str(files.private_key),
            acl=True,
        )

    cert_args = ("--certificate", str(router_files.certificate))
    key_args = ("--private-key", str(router_files.private_key))
    async with router("--config-dir", str(etc), *cert_args, *key_args) as (_proc, info):
        assert info["tls"] == "mtls"
        alpha_node = TeamNode.from_config(
            tls_client("alpha"),
            team=TEAM,
            robot="alpha",
            roster=ROSTER,
            base_dir=etc,
            clock=MonotonicClock(),
        )
        bravo_cfg = dataclasses.replace(tls_client("bravo"), acl=False)
        bravo_zc = zenoh_config(bravo_cfg, team=TEAM, user="bravo", roster=ROSTER, base_dir=etc)
        async with running(alpha_node) as alpha, session(bravo_zc) as bravo:
            seq = await put_until_linked(bravo, "bravo", [alpha])
            # bravo speaks for goalie on goalie's key: the router's access control drops it.
            bravo.put(keys.topic_key(TEAM, "goalie", "obs"), obs_bytes("goalie", 1, 99.0))
            bravo.put(keys.topic_key(TEAM, "bravo", "obs"), obs_bytes("bravo", seq + 1, 7.0))

            await wait_until(pose_x_arrived([alpha], "bravo", 7.0))
            assert alpha.status()["teammates"]["goalie"]["received"] == 0

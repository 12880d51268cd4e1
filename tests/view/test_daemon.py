"""`csfd view` on a real daemon: `csfd run --sim --robot alpha` as a process on the shipped
team configuration (mtls + acl, loopback), read by a Foxglove WebSocket client."""

from __future__ import annotations

import asyncio
import subprocess
from pathlib import Path

from csfd.view.server import status_topic
from tests.conftest import copy_etc, csfd_spawned
from tests.view import protowire as pw
from tests.view.helpers import view_process
from tests.view.wsclient import WAIT_S, connected, gather

# A daemon's start (numpy, the simulated devices, the link) on a loaded 2-core machine has
# taken over a minute; a bound against hangs, not a time limit. It is shorter than the
# suite's pytest timeout (300 s) with the last wait's WAIT_S, so that a hang ends in this
# test's own message.
DAEMON_BOUND_S = 200.0


async def test_the_view_shows_a_running_daemon_with_its_target_and_status(tmp_path: Path) -> None:
    """The daemon's pose, role and target on /field/scene, and the status it sends its team
    on /robots/alpha/status with its loop figures and its devices' states."""
    etc = copy_etc(tmp_path)
    with (tmp_path / "alpha.log").open("wb") as log:
        async with (
            csfd_spawned("run", "--sim", "--robot", "alpha", "--config-dir", str(etc),
                         stdout=log, stderr=subprocess.STDOUT),
            view_process("--config-dir", str(etc), "--no-multicast") as port,
            connected(port) as client,
        ):  # fmt: skip
            await client.subscribe("/field/scene")
            start_s = asyncio.get_running_loop().time()
            await client.subscribe(status_topic("alpha"), DAEMON_BOUND_S)
            left_s = DAEMON_BOUND_S - (asyncio.get_running_loop().time() - start_s)
            topics = frozenset({status_topic("alpha")})
            got = await gather(client, lambda g: g.has({"robot/alpha", "target/alpha"}, topics),
                               max(left_s, WAIT_S))  # fmt: skip
    seen, status = got.entities, got.records[status_topic("alpha")]
    (label,) = pw.texts(seen["robot/alpha"])
    assert label.startswith("alpha\n")
    assert status["robot"] == "alpha"
    assert status["loop"]["cycles"] > 0
    assert "target" in status["control"]
    assert status["devices"]["pioneer"]["state"]  # each device's state (csfd.team)

"""The whole simulated team on one machine: four daemon processes over zenoh on loopback."""

from __future__ import annotations

import asyncio
import os
import signal
import sys
from pathlib import Path
from typing import Any

from csfd.errors import CsfdError
from csfd.status import request_status, socket_path
from tests.conftest import copy_etc

ROBOTS = ("goalie", "alpha", "bravo", "charlie")
FIELD_ROLES = {"active", "strategic", "support"}
# Bounds against hangs on a loaded machine, not performance limits.
TEAM_UP_TIMEOUT_S = 60.0
TAKEOVER_TIMEOUT_S = 30.0
STATUS_TIMEOUT_S = 5.0


async def statuses(etc: Path, robots: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    out = {}
    for robot in robots:
        try:
            out[robot] = await request_status(
                socket_path(str(etc.parent / "run"), robot), STATUS_TIMEOUT_S
            )
        except CsfdError:
            continue  # not up (yet), or gone
    return out


def roles(snaps: dict[str, dict[str, Any]]) -> dict[str, str | None]:
    return {robot: snap.get("control", {}).get("role") for robot, snap in snaps.items()}


async def test_the_team_shares_out_the_roles_and_covers_for_a_lost_player(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    team = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "csfd", "team", "run", "--sim", "--config-dir", str(etc),
        "--log-format", "json", stderr=asyncio.subprocess.PIPE,
    )  # fmt: skip
    try:
        # Every robot up, seeing its three teammates, and holding its own role.
        async with asyncio.timeout(TEAM_UP_TIMEOUT_S):
            while True:
                snaps = await statuses(etc, ROBOTS)
                held = roles(snaps)
                mates_seen = [
                    len(s["devices"]["teamnet"].get("teammates", {})) for s in snaps.values()
                ]
                if (
                    len(snaps) == 4
                    and held["goalie"] == "goalkeeper"
                    and {held[r] for r in ("alpha", "bravo", "charlie")} == FIELD_ROLES
                    and mates_seen == [3, 3, 3, 3]
                ):
                    break
                await asyncio.sleep(0.5)
        active = next(r for r, role in held.items() if role == "active")
        os.kill(snaps[active]["pid"], signal.SIGKILL)  # a robot dies on the field
        survivors = tuple(r for r in ROBOTS if r != active)
        async with asyncio.timeout(TAKEOVER_TIMEOUT_S):
            while True:
                held = roles(await statuses(etc, survivors))
                field_roles = [held.get(r) for r in survivors if r != "goalie"]
                # The active role is taken over, and the two survivors hold distinct roles.
                if "active" in field_roles and len(set(field_roles)) == 2:
                    break
                await asyncio.sleep(0.3)
        assert held["goalie"] == "goalkeeper"
    finally:
        if team.returncode is None:
            team.send_signal(signal.SIGTERM)
        async with asyncio.timeout(TEAM_UP_TIMEOUT_S):
            _, err = await team.communicate()
    report = err.decode()
    assert team.returncode == 1  # one robot was killed
    assert f"{active}: exit -9" in report
    for robot in survivors:
        assert f"{robot}: exit 0" in report

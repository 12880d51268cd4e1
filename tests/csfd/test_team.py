"""The whole simulated team on one machine: four daemon processes over zenoh on loopback."""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import sys
from pathlib import Path
from typing import Any

from csfd.errors import CsfdError
from csfd.status import request_status, socket_path
from tests import processes
from tests.conftest import copy_etc

ROBOTS = ("goalie", "alpha", "bravo", "charlie")
FIELD_ROLES = {"active", "strategic", "support"}
# Bounds against hangs on a loaded machine, not performance limits.
TEAM_UP_TIMEOUT_S = 60.0
TAKEOVER_TIMEOUT_S = 30.0
STATUS_TIMEOUT_S = 5.0
# After SIGTERM the team stops its daemons (each within 1 s) and kills any left after its
# own TEAM_STOP_TIMEOUT_S (5 s); past this bound the test kills the whole group.
TEAM_STOP_GRACE_S = 30.0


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


def team_process(
    etc: Path, *args: str, **kwargs: Any
) -> contextlib.AbstractAsyncContextManager[asyncio.subprocess.Process]:
    """`csfd team run --sim` on `etc` for the body of an `async with`. The team's daemons are
    its children, in its process group: the stop at the end (SIGTERM to the group, SIGKILL
    after the grace time) reaches every one of them, even if the team process died first."""
    return processes.spawned(
        sys.executable, "-m", "csfd", "team", "run", "--sim", "--config-dir", str(etc),
        "--log-format", "json", *args, grace_s=TEAM_STOP_GRACE_S, **kwargs,
    )  # fmt: skip


def roles(snaps: dict[str, dict[str, Any]]) -> dict[str, str | None]:
    return {robot: snap.get("control", {}).get("role") for robot, snap in snaps.items()}


async def team_up(etc: Path) -> dict[str, dict[str, Any]]:
    """Every robot's status once all four are up, each seeing its three teammates and the
    team holding every role once."""
    async with asyncio.timeout(TEAM_UP_TIMEOUT_S):
        while True:
            snaps = await statuses(etc, ROBOTS)
            held = roles(snaps)
            mates_seen = [len(s["devices"]["teamnet"].get("teammates", {})) for s in snaps.values()]
            if (
                len(snaps) == 4
                and held["goalie"] == "goalkeeper"
                and {held[r] for r in ("alpha", "bravo", "charlie")} == FIELD_ROLES
                and mates_seen == [3, 3, 3, 3]
            ):
                return snaps
            await asyncio.sleep(0.5)


async def roles_after_takeover(etc: Path, survivors: tuple[str, ...]) -> dict[str, str | None]:
    """The roles once a survivor has taken the active role and the field players' roles are
    distinct."""
    async with asyncio.timeout(TAKEOVER_TIMEOUT_S):
        while True:
            held = roles(await statuses(etc, survivors))
            field_roles = [held.get(r) for r in survivors if r != "goalie"]
            if "active" in field_roles and len(set(field_roles)) == 2:
                return held
            await asyncio.sleep(0.3)


async def test_the_team_shares_out_the_roles_and_covers_for_a_lost_player(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    log = tmp_path / "team.log"
    # The log goes to a file, not a pipe: four daemons write to it, and a pipe that nobody
    # reads while the test waits would block them.
    with log.open("wb") as log_file:
        async with team_process(etc, stderr=log_file) as team:
            snaps = await team_up(etc)
            active = next(r for r, role in roles(snaps).items() if role == "active")
            os.kill(snaps[active]["pid"], signal.SIGKILL)  # a robot dies on the field
            survivors = tuple(r for r in ROBOTS if r != active)
            held = await roles_after_takeover(etc, survivors)
            assert held["goalie"] == "goalkeeper"
    report = log.read_text()
    assert team.returncode == 1  # one robot was killed
    assert f"{active}: exit -9" in report
    for robot in survivors:
        assert f"{robot}: exit 0" in report

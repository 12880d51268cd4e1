"""Pieces of the view's tests: `csfd view` as a process, and team members that talk."""

from __future__ import annotations

import asyncio
import re
from collections import deque
from collections.abc import AsyncIterator
from contextlib import AsyncExitStack, asynccontextmanager
from dataclasses import dataclass, field
from pathlib import Path

from csfd.clock import MonotonicClock
from csfd.config import load_team
from csfd.model.reports import UtilityReport
from teamnet.node import TeamNode
from tests.conftest import csfd_spawned
from tests.teamnet.helpers import ROSTER, TEAM, observation, running
from tests.view.wsclient import WAIT_S

# How many of the view's last output lines a failing test shows.
TAIL_LINES = 40
SERVING = re.compile(rb"csfd view: ws://127\.0\.0\.1:(\d+) ")
# How often the test's members publish (the daemons' 10 Hz).
PUBLISH_PERIOD_S = 0.1


async def _drain(stream: asyncio.StreamReader, tail: deque[bytes]) -> None:
    """Read `stream` to its end, keeping its last lines in `tail`."""
    while line := await stream.readline():
        tail.append(line)


@asynccontextmanager
async def view_process(*args: str) -> AsyncIterator[int]:
    """`csfd view ARGS --port 0`, stopped on exit; yields the port it serves on.

    Its stdout and stderr are read all along: a pipe nobody reads fills up, and the view
    would block in a write (a log line) and stop updating. A failure of the body gets the
    view's last output lines as a note."""
    async with csfd_spawned("view", *args, "--port", "0") as proc:
        assert proc.stdout is not None
        assert proc.stderr is not None
        async with asyncio.timeout(WAIT_S):
            line = await proc.stdout.readline()
        match = SERVING.match(line)
        if match is None:
            err = await proc.stderr.read()
            raise AssertionError(f"csfd view said {line!r}; stderr: {err.decode()[-2000:]}")
        tail: deque[bytes] = deque(maxlen=TAIL_LINES)
        drains = [asyncio.create_task(_drain(s, tail)) for s in (proc.stdout, proc.stderr)]
        try:
            yield int(match[1])
        except BaseException as e:
            e.add_note("csfd view's last output: " + b"".join(tail).decode(errors="replace"))
            raise
        finally:
            for task in drains:
                task.cancel()
            await asyncio.gather(*drains, return_exceptions=True)


@dataclass(slots=True)
class Members:
    nodes: dict[str, TeamNode]
    silent: set[str] = field(default_factory=set)  # names that stop publishing


@asynccontextmanager
async def talking_members(etc: Path, roles: dict[str, str]) -> AsyncIterator[Members]:
    """Members of the shipped team (etc/ `etc`) as teamnet nodes, each publishing an
    observation (at x = its index) and its role `roles[name]` every PUBLISH_PERIOD_S
    (but those put in `silent`)."""
    team = load_team(etc)
    async with AsyncExitStack() as stack:
        nodes = {}
        for name in roles:
            node = TeamNode.from_config(team[name].teamnet, team=TEAM, robot=name, roster=ROSTER,
                                        base_dir=etc, clock=MonotonicClock())  # fmt: skip
            nodes[name] = await stack.enter_async_context(running(node))

        members = Members(nodes)

        async def publish() -> None:
            while True:
                for i, (name, node) in enumerate(nodes.items()):
                    if name in members.silent:
                        continue
                    now = MonotonicClock().now_s()
                    node.publish_observation(observation(name, now, x_m=float(i)))
                    node.publish_utilities(UtilityReport(name, {}, roles[name], None, now))
                await asyncio.sleep(PUBLISH_PERIOD_S)

        task = asyncio.create_task(publish(), name="members-publish")
        try:
            yield members
        finally:
            task.cancel()
            await asyncio.gather(task, return_exceptions=True)

"""Suite-wide hygiene: no test may leave asyncio tasks behind."""

from __future__ import annotations

import asyncio
import json
import shutil
import socket
import sys
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parent.parent
ETC = REPO / "etc"
# The loopback mesh of the shipped simulated team (etc/robots/*.toml [teamnet]).
SHIPPED_TEAM_PORTS = (7451, 7452, 7453, 7454)


@pytest.fixture(autouse=True)
async def no_lingering_tasks() -> AsyncIterator[None]:
    """Fail any async test that leaves tasks running (they would leak into later tests)."""
    before = asyncio.all_tasks()
    yield
    current = asyncio.current_task()
    # Give cancelled tasks one chance to finish their cleanup.
    await asyncio.sleep(0)
    left = [t for t in asyncio.all_tasks() - before if t is not current and not t.done()]
    for t in left:
        t.cancel()
    assert not left, f"test left tasks behind: {[t.get_name() for t in left]}"


def free_tcp_ports(n: int) -> list[int]:
    """n loopback TCP ports that were free a moment ago."""
    socks = [socket.socket() for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def copy_etc(target_dir: Path, team_overrides: str = "") -> Path:
    """A private copy of etc/ whose status sockets live under `target_dir` and whose team
    mesh uses its own loopback ports (tests in parallel must not join each other's team).

    `team_overrides` is TOML appended to the copy's team.toml (the team layer).
    """
    etc = target_dir / "etc"
    shutil.copytree(ETC, etc)
    shipped = [f"127.0.0.1:{p}" for p in SHIPPED_TEAM_PORTS]
    ports = [f"127.0.0.1:{p}" for p in free_tcp_ports(len(shipped))]
    for robot_file in (etc / "robots").glob("*.toml"):
        text = robot_file.read_text()
        for old, new in zip(shipped, ports, strict=True):
            text = text.replace(old, new)
        robot_file.write_text(text)
    with (etc / "team.toml").open("a") as f:
        f.write(f'\n[status]\nsocket_dir = "{target_dir / "run"}"\n{team_overrides}')
    return etc


@pytest.fixture
def etc_copy(tmp_path: Path) -> Path:
    return copy_etc(tmp_path)


# Bound on each step of a `csfd` process in a test (start-up imports numpy and friends).
CLI_STEP_S = 20.0


async def csfd_process(*args: str) -> asyncio.subprocess.Process:
    """`python -m csfd ARGS` with piped stdout and stderr, from the repository root."""
    return await asyncio.create_subprocess_exec(
        sys.executable, "-m", "csfd", *args,
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE, cwd=REPO,
    )  # fmt: skip


async def json_line(proc: asyncio.subprocess.Process) -> dict[str, Any]:
    """The next line the process prints, parsed as a JSON object."""
    assert proc.stdout is not None
    async with asyncio.timeout(CLI_STEP_S):
        raw = await proc.stdout.readline()
    assert raw, "process ended early"
    record: dict[str, Any] = json.loads(raw)
    return record

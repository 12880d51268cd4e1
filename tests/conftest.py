"""Suite-wide hygiene: no test may leave asyncio tasks or processes behind; the hypothesis
profile for a busy machine; helpers shared by the tests that run `csfd` as a process."""

from __future__ import annotations

import asyncio
import atexit
import contextlib
import functools
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from collections.abc import AsyncIterator, Iterator
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, settings

from csfd.errors import CsfdError
from csfd.sim.launcher import free_tcp_ports  # also what the tests import from here
from csfd.status import request_status
from tests import processes

REPO = Path(__file__).resolve().parent.parent
ETC = REPO / "etc"
# The loopback mesh of the shipped simulated team (etc/robots/*.toml [teamnet]).
SHIPPED_TEAM_PORTS = (7451, 7452, 7453, 7454)

# Hypothesis on a machine that other jobs load: no per-example deadline (a wall-clock limit)
# and no complaint that generating data is slow. "ci" (the default) draws the same examples
# on every run (derandomize), so a green suite stays green and a red one is red for a reason
# in the change, not in the draw. "explore" draws new examples every run, to hunt for bugs
# (what it finds is pinned with @example once fixed, or as a strict xfail while it is not);
# "dev" keeps hypothesis' defaults: HYPOTHESIS_PROFILE=explore or dev.
_BUSY_MACHINE = {"deadline": None, "suppress_health_check": [HealthCheck.too_slow]}
settings.register_profile("ci", derandomize=True, database=None, print_blob=True, **_BUSY_MACHINE)
settings.register_profile("explore", print_blob=True, **_BUSY_MACHINE)
settings.register_profile("dev")
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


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


@pytest.fixture(autouse=True)
def no_lingering_processes() -> Iterator[None]:
    """Fail any test that leaves a process it started alive (and kill its group)."""
    first = len(processes.STARTED)
    yield
    leaked = processes.reap(processes.STARTED[first:])
    assert not leaked, "test left processes behind (now killed): " + "; ".join(leaked)


@pytest.fixture(autouse=True, scope="session")
def nothing_alive_at_the_end() -> Iterator[None]:
    """At the end of the session (of each xdist worker), nothing the suite started lives on:
    neither a group started through tests.processes nor any direct child of this process
    (a test that started one some other way)."""
    yield
    leaked = processes.reap(processes.STARTED)
    for pid in processes.live_children(os.getpid()):
        group = processes.Started(os.getpgid(pid), (f"pid {pid}, a child of pytest",))
        if group.pgid == os.getpgrp():  # in pytest's own group: kill the child only
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
            leaked.append(group.describe())
        else:
            leaked += processes.reap([group])
    assert not leaked, "the suite left processes behind (now killed): " + "; ".join(leaked)


@functools.cache
def _team_pki() -> Path:
    """The team certificates the shipped configuration needs (mutual TLS), made once per
    test process as `csfd team certs` makes them: a team CA, one certificate per member,
    the router, the referee and every reader. Removed when the process ends."""
    from csfd.config import load_layers
    from teamnet.keys import REFEREE_NAME
    from teamnet.pki import TeamCA
    from teamnet.zconfig import ROUTER_NAME

    merged, _ = load_layers(ETC, None)
    names = [*merged["team"]["members"], ROUTER_NAME, REFEREE_NAME, *merged["teamnet"]["readers"]]
    pki = Path(tempfile.mkdtemp(prefix="csfd-test-pki-"))
    atexit.register(shutil.rmtree, pki, ignore_errors=True)
    ca = TeamCA.create(pki, "csf-test-team-ca")
    for name in dict.fromkeys(names):
        ca.issue(name)
    return pki


def copy_etc(target_dir: Path, team_overrides: str = "") -> Path:
    """A private copy of etc/ whose status sockets live under `target_dir`, whose team
    mesh uses its own loopback ports (tests in parallel must not join each other's team),
    and whose zenoh/pki/ holds the test process's team certificates (never a developer's).

    `team_overrides` is TOML appended to the copy's team.toml (the team layer).
    """
    etc = target_dir / "etc"
    shutil.copytree(ETC, etc, ignore=shutil.ignore_patterns("pki"))
    shutil.copytree(_team_pki(), etc / "zenoh" / "pki")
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


# Bound on each step of a `csfd` process in a test (start-up imports numpy and friends;
# a loaded machine has taken over 20 s for it). A bound against hangs, not a time limit.
CLI_STEP_S = 60.0


def _csfd_options(kwargs: dict[str, Any]) -> dict[str, Any]:
    pipes = {"stdout": asyncio.subprocess.PIPE, "stderr": asyncio.subprocess.PIPE, "cwd": REPO}
    return pipes | kwargs


async def csfd_process(*args: str, **kwargs: Any) -> asyncio.subprocess.Process:
    """`python -m csfd ARGS` with piped stdout and stderr, from the repository root, in its
    own process group (see tests.processes; the conftest reaps it if the test does not)."""
    return await processes.start(sys.executable, "-m", "csfd", *args, **_csfd_options(kwargs))


def csfd_spawned(
    *args: str, **kwargs: Any
) -> contextlib.AbstractAsyncContextManager[asyncio.subprocess.Process]:
    """`csfd_process(*args)` for the body of an `async with`, then stopped (SIGTERM to its
    group, SIGKILL after tests.processes.STOP_GRACE_S) however the body ended."""
    return processes.spawned(sys.executable, "-m", "csfd", *args, **_csfd_options(kwargs))


# How often a test asks a starting daemon's status socket again (it answers once it listens).
STATUS_POLL_S = 0.2


async def first_status(path: Path, bound_s: float, request_timeout_s: float) -> dict[str, Any]:
    """The first status the daemon behind the socket `path` answers with: asked again every
    STATUS_POLL_S while it is not listening yet, for at most `bound_s` (a hang guard)."""
    async with asyncio.timeout(bound_s):
        while True:
            try:
                return await request_status(path, request_timeout_s)
            except CsfdError:
                await asyncio.sleep(STATUS_POLL_S)


def log_events(stderr: str) -> list[dict[str, Any]]:
    """The records of a `--log-format json` log (its JSON lines; anything else is skipped)."""
    return [json.loads(line) for line in stderr.splitlines() if line.startswith("{")]


def run_csfd(*args: str, **kwargs: Any) -> subprocess.CompletedProcess[str]:
    """`python -m csfd ARGS` to its end (bounded by CLI_STEP_S), output captured as text."""
    return processes.run(
        [sys.executable, "-m", "csfd", *args], timeout_s=CLI_STEP_S, cwd=REPO, **kwargs
    )


async def json_line(proc: asyncio.subprocess.Process) -> dict[str, Any]:
    """The next line the process prints, parsed as a JSON object."""
    assert proc.stdout is not None
    async with asyncio.timeout(CLI_STEP_S):
        raw = await proc.stdout.readline()
    assert raw, "process ended early"
    record: dict[str, Any] = json.loads(raw)
    return record

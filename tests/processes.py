"""Processes that tests start: each in its own process group, and reaped on every path.

Every test that starts a process does it through `start()` / `spawned()` (asyncio) or `run()`
(blocking). The process is the leader of a new session, so a signal to its group reaches
everything it started (the four daemons of `csfd team run`, zenoh's helpers, a simulator).
`stop()` sends SIGTERM to the group, waits `STOP_GRACE_S` for the leader, then SIGKILLs the
group, so children that outlive their parent go too.

Every group is recorded in `STARTED`. The suite's conftest checks after each test that the
groups the test started are gone (it kills what is left and fails the test), and at the end
of the session that nothing the suite started is alive; this catches a process that a
cleanup never reached (an exception in a fixture before `yield`, a coroutine closed by the
pytest timeout instead of finishing its `finally`).
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import subprocess
import time
from collections.abc import AsyncIterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

# After SIGTERM, how long the leader may take to stop cleanly before its group is killed
# (a daemon stops within 1 s; the margin is for a loaded machine).
STOP_GRACE_S = 10.0
# After SIGKILL, how long the kernel may take to end every member of a group.
KILL_REAP_TIMEOUT_S = 10.0
# How often a blocking wait for a group to end looks again.
_POLL_S = 0.02


@dataclass(frozen=True, slots=True)
class Started:
    """A process group a test started: its leader's pid (= the group id) and command."""

    pgid: int
    argv: tuple[str, ...]

    def describe(self) -> str:
        return f"group {self.pgid} ({' '.join(self.argv)[:200]})"


# Every group started by this pytest process, in start order.
STARTED: list[Started] = []


@dataclass(frozen=True, slots=True)
class ProcInfo:
    pid: int
    ppid: int
    pgid: int
    state: str  # "R", "S", ..., "Z" (zombie: ended, not yet reaped)


def _proc_info(stat_file: Path) -> ProcInfo | None:
    try:
        raw = stat_file.read_text()
    except OSError:
        return None  # ended while we looked
    # "pid (comm) state ppid pgrp ...": comm may hold spaces and parentheses.
    pid_text, _, rest = raw.partition(" (")
    fields = rest.rpartition(") ")[2].split()
    if len(fields) < 3 or not pid_text.isdigit():
        return None
    return ProcInfo(int(pid_text), int(fields[1]), int(fields[2]), fields[0])


def live_processes() -> list[ProcInfo]:
    """Every process on the machine that has not ended (zombies left out)."""
    infos = (_proc_info(p / "stat") for p in Path("/proc").iterdir() if p.name.isdigit())
    return [i for i in infos if i is not None and i.state != "Z"]


def live_members(pgid: int) -> list[int]:
    """The pids of the live processes in group `pgid`."""
    return [i.pid for i in live_processes() if i.pgid == pgid]


def live_children(pid: int) -> list[int]:
    """The pids of the live processes whose parent is `pid`."""
    return [i.pid for i in live_processes() if i.ppid == pid]


def signal_group(pgid: int, sig: signal.Signals) -> None:
    """Send `sig` to group `pgid`; a group that has ended already is no error."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(pgid, sig)


def kill_group_and_wait(pgid: int) -> list[int]:
    """SIGKILL group `pgid` and wait until its members have ended; the pids still alive
    after `KILL_REAP_TIMEOUT_S` (empty when the group is gone)."""
    signal_group(pgid, signal.SIGKILL)
    deadline = time.monotonic() + KILL_REAP_TIMEOUT_S
    while (alive := live_members(pgid)) and time.monotonic() < deadline:
        time.sleep(_POLL_S)  # not synchronisation: polling the kernel's process table
    return alive


def reap(groups: Sequence[Started]) -> list[str]:
    """Kill every group in `groups` that still has a live member; one line per such group
    (empty when none was left)."""
    leaked = []
    for g in groups:
        members = live_members(g.pgid)
        if not members:
            continue
        still = kill_group_and_wait(g.pgid)
        note = f"; still alive after SIGKILL: {still}" if still else ""
        leaked.append(f"{g.describe()}: pids {members} were alive{note}")
    return leaked


# --- asyncio ---------------------------------------------------------------------------------


async def start(*argv: str, **kwargs: Any) -> asyncio.subprocess.Process:
    """`asyncio.create_subprocess_exec(*argv, **kwargs)` as the leader of a new session."""
    proc = await asyncio.create_subprocess_exec(*argv, start_new_session=True, **kwargs)
    STARTED.append(Started(proc.pid, tuple(argv)))
    return proc


async def stop(proc: asyncio.subprocess.Process, grace_s: float = STOP_GRACE_S) -> int:
    """Stop `proc` and its group: SIGTERM, `grace_s` for the leader to end, then SIGKILL of
    the whole group (children of a leader that ended go too); returns once every member has
    ended, with the leader's exit code."""
    if proc.returncode is None:
        signal_group(proc.pid, signal.SIGTERM)
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(grace_s):
                await proc.wait()
    signal_group(proc.pid, signal.SIGKILL)
    async with asyncio.timeout(KILL_REAP_TIMEOUT_S):
        code = await proc.wait()
        # A killed member may still be exiting (its pipes closed, not yet a zombie).
        while live_members(proc.pid):  # noqa: ASYNC110 (the kernel's table has no event)
            await asyncio.sleep(_POLL_S)
    return code


@contextlib.asynccontextmanager
async def spawned(
    *argv: str, grace_s: float = STOP_GRACE_S, **kwargs: Any
) -> AsyncIterator[asyncio.subprocess.Process]:
    """A process for the body of the `async with`, stopped with `stop()` however the body
    ends (returns, raises, times out, is cancelled)."""
    proc = await start(*argv, **kwargs)
    try:
        yield proc
    finally:
        await stop(proc, grace_s)


# --- blocking --------------------------------------------------------------------------------


def run(
    argv: Sequence[str], *, timeout_s: float, input: str | None = None, **kwargs: Any
) -> subprocess.CompletedProcess[str]:
    """`subprocess.run(argv, capture_output=True, text=True, input=input)` in a new session.
    Past `timeout_s` (a bound against hangs) the whole group is killed and TimeoutExpired
    raised."""
    with subprocess.Popen(
        argv,
        start_new_session=True,
        stdin=None if input is None else subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kwargs,
    ) as proc:
        STARTED.append(Started(proc.pid, tuple(argv)))
        try:
            out, err = proc.communicate(input, timeout=timeout_s)
        finally:
            # Whatever happened (a timeout, an interrupt), nothing of the group stays behind.
            kill_group_and_wait(proc.pid)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)

"""tests.processes: a process a test starts, and everything it starts, ends on every path."""

from __future__ import annotations

import asyncio
import subprocess
import sys
from pathlib import Path

import pytest

from tests import processes
from tests.conftest import REPO

# A parent that starts a child, prints the child's pid, and waits; with "stubborn" both
# ignore SIGTERM (as a hung daemon would).
FAMILY = """
import signal, subprocess, sys, time
stubborn = sys.argv[1] == "stubborn"
if stubborn:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
child_code = "import signal, time\\n" + (
    "signal.signal(signal.SIGTERM, signal.SIG_IGN)\\n" if stubborn else "") + "time.sleep(3600)"
child = subprocess.Popen([sys.executable, "-c", child_code])
print(child.pid, flush=True)
time.sleep(3600)
"""
# The bound on waiting for a line from FAMILY (a Python start-up on a loaded machine).
LINE_TIMEOUT_S = 60.0


async def child_pid(proc: asyncio.subprocess.Process) -> int:
    assert proc.stdout is not None
    async with asyncio.timeout(LINE_TIMEOUT_S):
        return int(await proc.stdout.readline())


def gone(*pids: int) -> bool:
    alive = {i.pid for i in processes.live_processes()}
    return not alive.intersection(pids)


async def test_a_failed_readiness_wait_still_ends_the_process_and_its_children() -> None:
    started: list[asyncio.subprocess.Process] = []
    pids: list[int] = []

    async def start_then_time_out_waiting() -> None:  # as a fixture does before `yield`
        async with processes.spawned(
            sys.executable, "-c", FAMILY, "polite", stdout=asyncio.subprocess.PIPE
        ) as proc:
            started.append(proc)
            pids.extend([proc.pid, await child_pid(proc)])
            async with asyncio.timeout(0):  # a readiness wait that runs out
                await proc.wait()

    with pytest.raises(TimeoutError):
        await start_then_time_out_waiting()
    assert gone(*pids)
    assert processes.live_members(pids[0]) == []
    assert started[0].returncode == -15  # SIGTERM was enough


async def test_a_process_that_ignores_sigterm_is_killed_with_its_children() -> None:
    async with processes.spawned(
        sys.executable, "-c", FAMILY, "stubborn", stdout=asyncio.subprocess.PIPE, grace_s=0.5
    ) as proc:
        pids = [proc.pid, await child_pid(proc)]
    assert gone(*pids)
    assert proc.returncode == -9


async def test_children_of_a_leader_that_ended_are_killed_too() -> None:
    # The leader is SIGKILLed from outside (as a test kills a robot): its child, orphaned,
    # still belongs to the group, and stop() ends it.
    proc = await processes.start(
        sys.executable, "-c", FAMILY, "stubborn", stdout=asyncio.subprocess.PIPE
    )
    orphan = await child_pid(proc)
    proc.kill()
    # (Not proc.wait(): asyncio's returns only once the orphan, which holds the stdout pipe,
    # has gone too.)
    async with asyncio.timeout(LINE_TIMEOUT_S):
        while proc.returncode is None:  # noqa: ASYNC110 (the child watcher sets it)
            await asyncio.sleep(0.01)
    assert proc.returncode == -9
    assert not gone(orphan)
    assert await processes.stop(proc) == -9
    assert gone(orphan)


async def test_a_clean_exit_keeps_its_code() -> None:
    async with processes.spawned(sys.executable, "-c", "raise SystemExit(3)") as proc:
        async with asyncio.timeout(LINE_TIMEOUT_S):
            assert await proc.wait() == 3
    assert await processes.stop(proc) == 3


async def test_reap_names_and_kills_a_forgotten_group() -> None:
    proc = await processes.start(
        sys.executable, "-c", FAMILY, "stubborn", stdout=asyncio.subprocess.PIPE
    )
    orphan = await child_pid(proc)
    started = [g for g in processes.STARTED if g.pgid == proc.pid]
    leaked = processes.reap(started)
    assert len(leaked) == 1
    assert f"group {proc.pid}" in leaked[0]
    assert str(orphan) in leaked[0]
    assert gone(proc.pid, orphan)
    assert await proc.wait() == -9
    assert processes.reap(started) == []  # nothing left to report


def test_a_blocking_run_past_its_bound_raises_and_leaves_no_process() -> None:
    with pytest.raises(subprocess.TimeoutExpired):
        processes.run([sys.executable, "-c", FAMILY, "stubborn"], timeout_s=0.0)
    leader = processes.STARTED[-1].pgid
    assert processes.live_members(leader) == []


def test_a_blocking_run_returns_what_the_process_printed() -> None:
    done = processes.run(
        [sys.executable, "-c", "import sys; print('out'); print('err', file=sys.stderr)"],
        timeout_s=LINE_TIMEOUT_S,
    )
    assert (done.returncode, done.stdout, done.stderr) == (0, "out\n", "err\n")


# A test file that leaks, for a pytest run of its own with the suite's two checks.
LEAKY_TESTS = """
import subprocess, sys
from tests import processes
from tests.conftest import no_lingering_processes, nothing_alive_at_the_end  # noqa: F401

SLEEPER = [sys.executable, "-c", "import time; time.sleep(3600)"]

async def test_forgets_its_group():
    proc = await processes.start(*SLEEPER)
    print("GROUP", proc.pid, flush=True)

def test_forgets_a_child_started_another_way():
    print("CHILD", subprocess.Popen(SLEEPER).pid, flush=True)
"""
# Bound on the inner pytest run (a Python start-up and two short tests, on a loaded machine).
INNER_RUN_TIMEOUT_S = 120.0


def test_a_leak_fails_the_test_and_the_session_and_is_killed(tmp_path: Path) -> None:
    leaky = tmp_path / "test_leaky.py"
    leaky.write_text(LEAKY_TESTS)
    done = processes.run(
        [sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider",
         "-c", str(REPO / "pyproject.toml"), "--rootdir", str(REPO), str(leaky)],
        timeout_s=INNER_RUN_TIMEOUT_S, cwd=REPO,
    )  # fmt: skip
    out = done.stdout
    assert done.returncode == 1, out
    group = int(out.split("GROUP ")[1].split()[0])
    child = int(out.split("CHILD ")[1].split()[0])
    # Each check reports as an error of the test it ran after, naming what it killed.
    assert "ERROR ::test_forgets_its_group - AssertionError: test left processes" in out
    assert f"test left processes behind (now killed): group {group}" in out
    assert "the suite left processes behind (now killed): group " in out
    assert f"(pid {child}, a child of pytest)" in out
    assert gone(group, child)

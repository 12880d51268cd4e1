"""Ctrl-C: a tool or a benchmark ends quietly with 130; the daemon stops cleanly with 0.

SIGINT goes to the process group, as a terminal sends it, children included.
"""

from __future__ import annotations

import asyncio
import os
import signal
from collections.abc import Callable
from pathlib import Path

from tests.cli.helpers import STEP_S, csfd_group

# How often a wait for a process's state looks again (a poll bounded by STEP_S, not a sleep
# standing in for the condition).
_POLL_S = 0.05


def _children(pid: int) -> list[int]:
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rpartition(") ")[2].split()
        except OSError:
            continue  # ended while we looked
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def _signal_mask(pid: int, field: str) -> int:
    """A process's SigIgn or SigCgt mask from /proc (0 if it has ended)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return 0
    return int(next(ln.split()[1] for ln in status.splitlines() if ln.startswith(field)), 16)


def _ignores_sigint(pid: int) -> bool:
    return bool(_signal_mask(pid, "SigIgn:") & (1 << (signal.SIGINT - 1)))


def _catches_sigterm(pid: int) -> bool:
    return bool(_signal_mask(pid, "SigCgt:") & (1 << (signal.SIGTERM - 1)))


async def _until(condition: Callable[[], bool]) -> None:
    """Wait until `condition()` holds: another process's state, which nothing can announce."""
    async with asyncio.timeout(STEP_S):
        while not condition():  # noqa: ASYNC110 (no event: the state is in /proc)
            await asyncio.sleep(_POLL_S)


async def test_ctrl_c_on_a_tool_is_exit_130_without_traceback() -> None:
    async with csfd_group("sim-device", "pioneer", "--pty", "--json") as proc:
        assert proc.stdout is not None
        async with asyncio.timeout(STEP_S):
            assert await proc.stdout.readline()  # serving: the banner is out
        os.killpg(proc.pid, signal.SIGINT)
        async with asyncio.timeout(STEP_S):
            _, err = await proc.communicate()
    assert proc.returncode == 130, err
    assert b"Traceback" not in err


async def test_ctrl_c_on_bench_teamnet_is_quiet_children_too() -> None:
    async with csfd_group("bench", "teamnet", "--pings", "100000", "--port-base", "28400") as proc:

        def child_ready() -> bool:
            # A child that ignores SIGINT has passed its start-up (and Ctrl-C reaches it too).
            return any(_ignores_sigint(c) for c in _children(proc.pid))

        await _until(child_ready)
        os.killpg(proc.pid, signal.SIGINT)
        async with asyncio.timeout(STEP_S):
            out, err = await proc.communicate()
    assert proc.returncode == 130, err
    assert b"Traceback" not in err, err.decode()
    assert b"KeyboardInterrupt" not in err, err.decode()


# A bench of fast matches may first compile the daemons' kernels (a cold cache: a minute
# or more on a loaded machine) before the match it was stopped in ends; a bound against
# hangs, not a time limit.
BENCH_STOP_BOUND_S = 600.0


async def test_sigterm_on_bench_match_ends_the_whole_bench_not_only_its_match() -> None:
    async with csfd_group("bench", "match", "--opponents", "none", "--matches", "3",
                          "--duration", "600", "--json") as proc:  # fmt: skip
        await _until(lambda: _catches_sigterm(proc.pid))  # the first match is being set up
        os.killpg(proc.pid, signal.SIGTERM)
        async with asyncio.timeout(BENCH_STOP_BOUND_S):
            out, err = await proc.communicate()
    assert proc.returncode == 130, err.decode()[-2000:]
    assert out == b""  # no figures of matches not played
    assert b"Traceback" not in err, err.decode()[-2000:]


async def test_ctrl_c_stops_the_daemon_cleanly_with_0(etc_copy: Path) -> None:
    async with csfd_group(
        "run", "--robot", "alpha", "--config-dir", str(etc_copy), "--sim", "--no-devices"
    ) as proc:
        sock = etc_copy.parent / "run" / "alpha.sock"
        await _until(sock.exists)  # the daemon's handlers are in place
        os.killpg(proc.pid, signal.SIGINT)
        async with asyncio.timeout(STEP_S):
            _, err = await proc.communicate()
    assert proc.returncode == 0, err
    assert b"Traceback" not in err


async def test_a_stop_while_the_daemon_starts_is_clean_too(etc_copy: Path) -> None:
    # `csfd team run` stops its robots with SIGTERM, possibly while they still import.
    async with csfd_group(
        "run", "--robot", "alpha", "--config-dir", str(etc_copy), "--sim", "--no-devices"
    ) as proc:
        # csfd run catches SIGTERM from its first step; the daemon's own handlers come
        # after the configuration and the daemon's imports (a second or more).
        await _until(lambda: _catches_sigterm(proc.pid))
        os.kill(proc.pid, signal.SIGTERM)
        async with asyncio.timeout(STEP_S):
            _, err = await proc.communicate()
    assert proc.returncode == 0, err
    assert b"Traceback" not in err
    assert b"stopped while starting" in err

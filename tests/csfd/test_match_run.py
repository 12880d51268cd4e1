"""`csfd match` in real time: the world host and the four daemons as processes.

Each test gives the match its own output directory; every process of the match names it on
its command line (the private config dir), which is how the tests see that none is left,
and how they reap one if the launcher ever failed to.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import signal
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

from tests.conftest import copy_etc, csfd_spawned

# Bounds against hangs, not time limits: a 20 s match with four daemons starting on a
# loaded 2-core machine has taken 40 s; the stop takes up to the launcher's own bounds.
MATCH_BOUND_S = 900.0
LAUNCHER_GRACE_S = 60.0
POLL_S = 0.5


def _processes_naming(text: str) -> list[int]:
    """Live processes (zombies left out) whose command line contains `text`."""
    found = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            cmdline = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            state = (proc / "stat").read_text().rpartition(") ")[2].split()[0]
        except (OSError, IndexError):
            continue
        if text in cmdline and state != "Z":
            found.append(int(proc.name))
    return found


@contextlib.asynccontextmanager
async def _match(tmp_path: Path, *args: str) -> AsyncIterator[asyncio.subprocess.Process]:
    etc = copy_etc(tmp_path)
    out = tmp_path / "out"
    try:
        async with csfd_spawned(
            "match", "--config-dir", str(etc), "--out", str(out), "--json", *args,
            grace_s=LAUNCHER_GRACE_S,
        ) as proc:  # fmt: skip
            yield proc
    finally:
        for pid in _processes_naming(str(out)):  # only if the launcher failed to reap it
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)


async def _kicked_off(tmp_path: Path, proc: asyncio.subprocess.Process) -> None:
    """Returns once the match is on: the referee has placed the robots for the kick-off (the
    world host's log says so; no event to wait on, so the log is read again every POLL_S)."""
    world_log = tmp_path / "out" / "world.log"
    async with asyncio.timeout(MATCH_BOUND_S):
        while not (world_log.exists() and "referee at" in world_log.read_text()):  # noqa: ASYNC110
            assert proc.returncode is None
            await asyncio.sleep(POLL_S)


async def _summary(proc: asyncio.subprocess.Process) -> tuple[int, dict[str, Any], str]:
    async with asyncio.timeout(MATCH_BOUND_S):
        out, err = await proc.communicate()
    assert proc.returncode is not None
    last = out.decode().strip().splitlines()[-1]
    summary: dict[str, Any] = json.loads(last)
    return proc.returncode, summary, err.decode()


async def test_ctrl_c_ends_the_match_with_a_summary_and_reaps_everything(
    tmp_path: Path,
) -> None:
    async with _match(tmp_path, "--duration", "600", "--opponents", "swarm") as proc:
        await _kicked_off(tmp_path, proc)
        proc.send_signal(signal.SIGINT)
        code, summary, err = await _summary(proc)
    assert code == 0, err
    assert not summary["finished"]
    assert summary["duration_s"] < 600.0
    assert set(summary["robots"]) == {"goalie", "alpha", "bravo", "charlie"}
    assert _processes_naming(str(tmp_path / "out")) == []


async def test_the_world_dying_ends_the_match_with_one_error_line_and_reaps_everything(
    tmp_path: Path,
) -> None:
    out = str(tmp_path / "out")
    async with _match(tmp_path, "--duration", "600", "--opponents", "zonal") as proc:
        await _kicked_off(tmp_path, proc)
        (world,) = [p for p in _processes_naming(out) if _is_world_host(p)]
        os.kill(world, signal.SIGKILL)
        async with asyncio.timeout(MATCH_BOUND_S):
            stdout, stderr = await proc.communicate()
    assert proc.returncode == 1
    assert stdout.decode() == ""
    errors = [line for line in stderr.decode().splitlines() if "world host died" in line]
    assert len(errors) == 1, stderr.decode()
    assert _processes_naming(out) == []


def _is_world_host(pid: int) -> bool:
    try:
        return b"csfd.sim.host" in (Path("/proc") / str(pid) / "cmdline").read_bytes()
    except OSError:
        return False


def _check_played_to_the_whistle(summary: dict[str, Any], duration_s: float) -> None:
    assert summary["finished"]
    assert summary["duration_s"] >= duration_s
    robots = summary["robots"]
    assert set(robots) == {"goalie", "alpha", "bravo", "charlie"}
    assert all(r["exit_code"] == 0 for r in robots.values())
    assert all(r["roles_s"] for r in robots.values())  # every daemon took a role
    assert sum(r["distance_m"] for r in robots.values()) > 0.0  # the daemons drove them
    assert all(r["cpu_share"] > 0.0 for r in robots.values())
    # No kernel compiled in a daemon's loop after its warm-up (csfd.warmup, as served: ptys,
    # the world's ground truth for the cameras).
    assert all(r["compiled_after_warm_up"] == 0 for r in robots.values()), robots
    assert summary["world_cpu_share"] > 0.0
    assert summary["commit"] != ""
    assert len(summary["load_avg"]) == 3


async def test_two_short_matches_at_once_move_the_ball_and_reap_every_process(
    tmp_path: Path,
) -> None:
    # Each match makes its own ports, status sockets and ptys: two on one machine (as
    # parallel tests and benchmarks run them) both play to the final whistle. The first has
    # the cameras on and zonal opponents, so its ball moves; the second plays without cameras.
    async def play(where: Path, *args: str) -> tuple[int, dict[str, Any], str]:
        async with _match(where, *args) as proc:
            return await _summary(proc)

    for name in ("a", "b"):
        (tmp_path / name).mkdir()
    (code_a, with_cameras, err_a), (code_b, without, err_b) = await asyncio.gather(
        play(tmp_path / "a", "--duration", "20", "--opponents", "zonal", "--seed", "1"),
        play(tmp_path / "b", "--duration", "8", "--no-cameras", "--seed", "2"),
    )
    assert code_a == 0, err_a
    assert code_b == 0, err_b
    _check_played_to_the_whistle(with_cameras, 20.0)
    _check_played_to_the_whistle(without, 8.0)
    assert with_cameras["ball_distance_m"] > 0.0
    assert not _processes_naming(str(tmp_path))

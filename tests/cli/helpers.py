"""`csfd` as a process for the CLI tests: its own process group, killed on every path."""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import signal
import sys
from collections.abc import AsyncIterator
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
# Bound on each wait for a `csfd` process (start-up on a loaded 2-core machine, a benchmark's
# clean-up after Ctrl-C); generous, it only keeps a broken run from hanging.
STEP_S = 60.0


@dataclass(frozen=True, slots=True)
class Finished:
    code: int
    out: str
    err: str


@contextlib.asynccontextmanager
async def csfd_group(*args: str) -> AsyncIterator[asyncio.subprocess.Process]:
    """`python -m csfd ARGS` as the leader of a new process group (a terminal's Ctrl-C goes
    to the whole group; so does our kill when the test ends, children included).

    It starts with SIGINT at its default, as a terminal's foreground job does. A suite run
    as a background job of a shell without job control (`make test &`, `nohup ... &`)
    inherits SIGINT ignored, and so would the tool; a tool that starts with SIGINT ignored
    rightly keeps ignoring it, and the Ctrl-C tests hung on that."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        proc = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "csfd", *args,
            stdin=asyncio.subprocess.DEVNULL, stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.PIPE, cwd=REPO, start_new_session=True,
        )  # fmt: skip
    finally:
        signal.signal(signal.SIGINT, previous)
    try:
        yield proc
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        async with asyncio.timeout(STEP_S):
            await proc.wait()


@contextlib.asynccontextmanager
async def simulated_pioneer() -> AsyncIterator[str]:
    """`csfd sim-device pioneer --pty` for the body of the `async with`: its device path."""
    async with csfd_group("sim-device", "pioneer", "--pty", "--json") as sim:
        assert sim.stdout is not None
        async with asyncio.timeout(STEP_S):
            banner = json.loads(await sim.stdout.readline())
        yield str(banner["device"])


async def csfd(*args: str) -> Finished:
    """Run `csfd ARGS` to its end."""
    async with csfd_group(*args) as proc:
        async with asyncio.timeout(STEP_S):
            out, err = await proc.communicate()
    assert proc.returncode is not None
    return Finished(proc.returncode, out.decode(), err.decode())


def assert_one_error_line(result: Finished, *words: str) -> None:
    """Exit 2 and a single `csfd: error: ...` line that names `words`, no traceback."""
    assert result.code == 2, result
    lines = result.err.splitlines()
    assert len(lines) == 1, result.err
    assert lines[0].startswith("csfd: error: "), result.err
    for word in words:
        assert word in lines[0], result.err

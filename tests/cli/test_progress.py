"""Progress of long work: drawn on a terminal (a real pseudo-terminal), absent when piped."""

from __future__ import annotations

import asyncio
import contextlib
import os
import pty
import signal
import sys

import pytest

from tests.cli.helpers import REPO, STEP_S, Finished, csfd

# What a command is waited on for, with the progress it draws.
LONG_COMMANDS = [
    (("bench", "planner", "--cases", "40"), "planning the random cases"),
    (
        ("device", "pioneer", "--port", "/dev/ttyCSFD-NONE", "--connect-timeout", "2"),
        "waiting for /dev/ttyCSFD-NONE (the Pioneer, up to 2 s) ...",
    ),
    (
        ("device", "lms200", "--port", "/dev/ttyCSFD-NONE", "--connect-timeout", "2"),
        "waiting for /dev/ttyCSFD-NONE (the LMS200 to stream, up to 2 s) ...",
    ),
]
IDS = ["bench-planner", "pioneer-wait", "lms200-wait"]
# What rich draws a bar or a status line with: cursor movement/erase sequences, the bar and
# the spinner's glyphs.
CONTROL = ("\x1b[", "\r", "━", "⠋")


async def csfd_on_terminal(*args: str) -> Finished:
    """`csfd ARGS` with stdout and stderr on a new pseudo-terminal; everything it wrote."""
    master, slave = pty.openpty()
    env = {**os.environ, "TERM": "xterm-256color", "COLUMNS": "120"}
    try:
        proc = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "csfd", *args,
            stdin=asyncio.subprocess.DEVNULL, stdout=slave, stderr=slave, cwd=REPO, env=env,
            start_new_session=True,
        )  # fmt: skip
    finally:
        os.close(slave)
    loop = asyncio.get_running_loop()
    ended = loop.create_future()
    chunks: list[bytes] = []

    def readable() -> None:
        try:
            data = os.read(master, 65536)
        except OSError:  # EIO: every writer closed the terminal
            data = b""
        if data:
            chunks.append(data)
        elif not ended.done():
            ended.set_result(None)

    loop.add_reader(master, readable)
    try:
        async with asyncio.timeout(STEP_S):
            await ended
            code = await proc.wait()
    finally:
        loop.remove_reader(master)
        os.close(master)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        async with asyncio.timeout(STEP_S):
            await proc.wait()
    return Finished(code, b"".join(chunks).decode(errors="replace"), "")


@pytest.mark.parametrize(("command", "drawn"), LONG_COMMANDS, ids=IDS)
async def test_progress_is_drawn_on_a_terminal(command: tuple[str, ...], drawn: str) -> None:
    result = await csfd_on_terminal(*command)
    assert drawn in result.out, result.out
    assert "\x1b[" in result.out, result.out


@pytest.mark.parametrize(("command", "drawn"), LONG_COMMANDS, ids=IDS)
async def test_no_progress_when_piped(command: tuple[str, ...], drawn: str) -> None:
    result = await csfd(*command)
    both = result.out + result.err
    assert drawn not in both
    for sequence in CONTROL:
        assert sequence not in both, (sequence, both)

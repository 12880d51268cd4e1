"""`csfd team run`: the whole team on one machine, one `csfd run` process per robot.

Each robot is its own daemon process, exactly as systemd runs them on the robots; they talk
over zenoh on loopback (etc/robots/*.toml give the simulated team a full mesh). SIGINT or
SIGTERM stops all of them; a robot that dies does not take the others down (on a robot,
systemd would restart it), it is reported when the team stops.
"""

from __future__ import annotations

import asyncio
import logging
import signal
import socket
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from csfd.config import Config, load_config
from csfd.errors import UsageError
from csfd.status import socket_path

_LOGGER = logging.getLogger(__name__)

# A daemon stops within 1 s of SIGTERM, unless a worker thread is busy (a camera's first
# frame loads the compiled segmentation: seconds on a loaded machine); past this, killed.
TEAM_STOP_TIMEOUT_S = 15.0
# A running daemon accepts on its status socket at once; a stale socket refuses at once.
STATUS_PROBE_TIMEOUT_S = 1.0


def check_team(config_dir: Path, robots: Sequence[str]) -> dict[str, Config]:
    """Every robot's configuration, loaded before any robot starts: one broken file stops
    the whole team with its one error line (ConfigError), instead of a partial team."""
    return {robot: load_config(config_dir, robot, check_files=True) for robot in robots}


def _answers(path: Path) -> bool:
    """Whether a live daemon accepts on the status socket at `path`."""
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.settimeout(STATUS_PROBE_TIMEOUT_S)
        try:
            s.connect(str(path))
        except OSError:  # absent, stale (refused), or not a socket
            return False
    return True


def refuse_if_running(configs: dict[str, Config]) -> None:
    """UsageError naming the robots whose daemon already runs here (a second `make run`)."""
    running = [
        robot
        for robot, config in configs.items()
        if _answers(socket_path(config.status.socket_dir, robot))
    ]
    if running:
        raise UsageError(
            f"already running here: {', '.join(running)} (stop that team first; "
            f"`csfd status --robot {running[0]}` shows it)"
        )


async def run_team(
    config_dir: Path, robots: Sequence[str], daemon_args: Sequence[str]
) -> dict[str, int]:
    """Run one daemon per robot until all exit or a signal arrives; their exit codes."""
    procs: dict[str, asyncio.subprocess.Process] = {}
    for robot in robots:
        procs[robot] = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "csfd", "run", "--robot", robot,
            "--config-dir", str(config_dir), *daemon_args,
        )  # fmt: skip
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    waits = {robot: asyncio.ensure_future(p.wait()) for robot, p in procs.items()}
    stopper = asyncio.ensure_future(stop.wait())
    try:
        # Until every daemon has ended by itself, or a signal asks the team to stop.
        pending: set[asyncio.Future[Any]] = set(waits.values())
        while pending and not stop.is_set():
            _, pending = await asyncio.wait(
                {*pending, stopper}, return_when=asyncio.FIRST_COMPLETED
            )
            pending.discard(stopper)
        if stop.is_set():
            for p in procs.values():
                if p.returncode is None:
                    p.send_signal(signal.SIGTERM)
            # asyncio.wait, not a timeout around a gather: nothing of ours gets cancelled.
            await asyncio.wait(waits.values(), timeout=TEAM_STOP_TIMEOUT_S)
        for robot, p in procs.items():
            if p.returncode is None:
                _LOGGER.error("%s did not stop within %.0f s: killed", robot, TEAM_STOP_TIMEOUT_S)
                p.kill()
        await asyncio.wait(waits.values())
    finally:
        stopper.cancel()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(sig)
    return {robot: p.returncode if p.returncode is not None else 1 for robot, p in procs.items()}

"""The daemon's status snapshot and the local socket that serves it to `csfd status`.

The snapshot is plain JSON-able data: uptime, loop figures, and one entry per task and per
device (each component registers a provider). Teamnet serves the same snapshot over zenoh.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from csfd.clock import Clock
from csfd.errors import CsfdError
from csfd.loop import LoopStats

_LOGGER = logging.getLogger(__name__)

# A status client that connects and then stalls is dropped after this long.
STATUS_WRITE_TIMEOUT_S = 1.0

StatusProvider = Callable[[], Mapping[str, Any]]


class StatusBoard:
    """Collects the figures of every part of the daemon into one snapshot."""

    def __init__(self, robot: str, clock: Clock, loop_stats: LoopStats) -> None:
        self.robot = robot
        self._clock = clock
        self._started_s = clock.now_s()
        self._loop_stats = loop_stats
        self.state = "starting"
        self.tasks: dict[str, str] = {}
        # Injected faults in simulation (e.g. a stalled control cycle), for tests and drills.
        self.faults: dict[str, bool] = {}
        self._devices: dict[str, StatusProvider] = {}
        self._parts: dict[str, StatusProvider] = {}

    def add_device(self, name: str, provider: StatusProvider) -> None:
        self._devices[name] = provider

    def add_part(self, name: str, provider: StatusProvider) -> None:
        if name in _RESERVED:
            raise ValueError(f"status part name {name!r} is taken by the snapshot itself")
        self._parts[name] = provider

    def snapshot(self) -> dict[str, Any]:
        snap: dict[str, Any] = {
            "robot": self.robot,
            "state": self.state,
            "pid": os.getpid(),
            "uptime_s": self._clock.now_s() - self._started_s,
            "loop": _finite(self._loop_stats.figures().as_dict()),
            "tasks": dict(self.tasks),
            "faults": dict(self.faults),
            "devices": {name: dict(p()) for name, p in self._devices.items()},
        }
        for name, provider in self._parts.items():
            snap[name] = dict(provider())
        return snap


_RESERVED = frozenset({"robot", "state", "pid", "uptime_s", "loop", "tasks", "faults", "devices"})


def _finite(d: Mapping[str, float | int]) -> dict[str, float | int | None]:
    # JSON has no NaN: a figure without samples is null.
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in d.items()}


def socket_path(socket_dir: str, robot: str) -> Path:
    return Path(socket_dir) / f"{robot}.sock"


class StatusServer:
    """Serves the snapshot as one JSON line to every client of a Unix socket."""

    def __init__(self, board: StatusBoard, path: Path) -> None:
        self._board = board
        self._path = path

    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            writer.write(json.dumps(self._board.snapshot()).encode() + b"\n")
            async with asyncio.timeout(STATUS_WRITE_TIMEOUT_S):
                await writer.drain()
        except (TimeoutError, ConnectionError) as e:
            _LOGGER.info("status client dropped: %s", e)
        finally:
            writer.close()
            with contextlib.suppress(ConnectionError):
                await writer.wait_closed()

    async def _claim_path(self) -> None:
        """Remove a stale socket left by a dead daemon; refuse if a live one answers."""
        if not self._path.exists():
            return
        try:
            async with asyncio.timeout(STATUS_WRITE_TIMEOUT_S):
                _r, w = await asyncio.open_unix_connection(str(self._path))
        except (OSError, TimeoutError):
            self._path.unlink(missing_ok=True)
            return
        w.close()
        raise CsfdError(f"a daemon for robot {self._board.robot!r} already runs ({self._path})")

    async def serve(self) -> None:
        try:
            self._path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise CsfdError(f"cannot create the status directory {self._path.parent}: {e}") from e
        await self._claim_path()
        server = await asyncio.start_unix_server(self._handle, str(self._path))
        try:
            async with server:
                await server.serve_forever()
        finally:
            self._path.unlink(missing_ok=True)


async def request_status(path: Path, timeout_s: float) -> dict[str, Any]:
    """The snapshot of the daemon listening at `path`."""
    try:
        async with asyncio.timeout(timeout_s):
            reader, writer = await asyncio.open_unix_connection(str(path))
            try:
                line = await reader.readline()
            finally:
                writer.close()
    except TimeoutError:
        raise CsfdError(f"no status from {path} within {timeout_s} s") from None
    except (FileNotFoundError, ConnectionRefusedError):
        raise CsfdError(f"no daemon is listening at {path} (is it running?)") from None
    try:
        snap: dict[str, Any] = json.loads(line)
    except json.JSONDecodeError:
        raise CsfdError(f"garbled status from {path}") from None
    return snap

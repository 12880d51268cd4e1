"""The game log written by real processes: a short `csfd match --out DIR` (world host and four
daemons) leaves MCAP files that the `mcap` reader reads back with every channel and its
schema, and `csfd report` reads them; a daemon whose disk fills up goes on, and counts it.

The full disk is the kernel's own: the daemon runs under RLIMIT_FSIZE, so a write past the
limit fails with EFBIG as it would with ENOSPC (Python ignores SIGXFSZ).
"""

from __future__ import annotations

import asyncio
import json
import resource
import sys
from pathlib import Path
from typing import Any

from mcap.reader import make_reader

from csfd.gamelog.channels import ROBOT_JSON, robot_channels, world_channels
from csfd.gamelog.writer import log_files
from csfd.status import request_status, socket_path
from tests import processes
from tests.conftest import REPO, copy_etc, csfd_spawned, run_csfd
from tests.gamelog.common import channels_of, message_counts

# Bounds against hangs, not time limits (a short match on a loaded 2-core machine has taken
# over two minutes; a daemon's start over a minute).
MATCH_BOUND_S = 900.0
LAUNCHER_GRACE_S = 60.0
DAEMON_BOUND_S = 300.0
STATUS_TIMEOUT_S = 30.0
POLL_S = 0.5
ROBOTS = ("goalie", "alpha", "bravo", "charlie")
# Small enough that the first chunks of the log pass it within seconds.
FILE_SIZE_LIMIT_BYTES = 60_000


def _spec(channels: Any) -> dict[str, tuple[str, str, str]]:
    return {c.topic: (c.schema_name, c.schema_encoding, c.message_encoding) for c in channels}


def _metadata(path: Path) -> dict[str, dict[str, str]]:
    with path.open("rb") as f:
        return {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}


async def test_a_short_match_logs_every_channel_with_its_schema(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    out = tmp_path / "out"
    async with csfd_spawned(
        "match", "--config-dir", str(etc), "--out", str(out), "--json", "--duration", "2",
        "--no-cameras", "--seed", "7", grace_s=LAUNCHER_GRACE_S,
    ) as proc:  # fmt: skip
        async with asyncio.timeout(MATCH_BOUND_S):
            stdout, stderr = await proc.communicate()
    assert proc.returncode == 0, stderr.decode()
    summary = json.loads(stdout.decode().splitlines()[-1])
    assert summary["finished"]
    logs = out / "mcap"
    for robot in ROBOTS:
        (path,) = log_files(logs, robot)
        assert channels_of(path) == _spec(robot_channels(robot))
        counts = message_counts(path)
        for channel in (*ROBOT_JSON, "pose", "scan"):
            assert counts.get(f"/robot/{robot}/{channel}", 0) > 0, (robot, channel, counts)
        meta = _metadata(path)
        assert meta["log"]["robot"] == robot
        assert meta["run"]["seed"] == "7"
        assert {"commit", "config_digest", "load_avg"} <= set(meta["run"])
    (world,) = log_files(logs, "world")
    assert channels_of(world) == _spec(world_channels())
    counts = message_counts(world)
    for channel in ("truth", "referee", "status", "summary"):
        assert counts.get(f"/world/{channel}", 0) > 0, (channel, counts)
    assert _metadata(world)["run"]["seed"] == "7"
    # csfd report reads the match back: every robot held a role, the goalkeeper its own.
    done = run_csfd("report", str(out), "--json")
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.splitlines()[-1])
    assert report["matches"] == 1
    assert report["score"] == summary["score"]
    assert report["table1"]["goalkeeper"]["runs"] >= 1
    assert report["localization_rms_m"] is not None


def _limit_file_size() -> None:
    resource.setrlimit(resource.RLIMIT_FSIZE, (FILE_SIZE_LIMIT_BYTES, FILE_SIZE_LIMIT_BYTES))


async def test_a_full_disk_does_not_stop_the_daemon_and_csfd_status_counts_it(
    tmp_path: Path,
) -> None:
    logs = tmp_path / "mcap"
    etc = copy_etc(tmp_path, f'[log]\nmcap_dir = "{logs}"\n')
    async with processes.spawned(
        sys.executable, "-m", "csfd", "run", "--sim", "--robot", "alpha", "--config-dir",
        str(etc), "--log-format", "json", cwd=REPO, stdout=asyncio.subprocess.DEVNULL,
        stderr=asyncio.subprocess.PIPE, preexec_fn=_limit_file_size,
    ) as proc:  # fmt: skip
        path = socket_path(str(tmp_path / "run"), "alpha")
        async with asyncio.timeout(DAEMON_BOUND_S):
            while True:
                try:
                    status = await request_status(path, STATUS_TIMEOUT_S)
                except Exception:  # noqa: BLE001 (not listening yet)
                    status = {}
                gamelog = status.get("devices", {}).get("gamelog", {})
                if gamelog.get("write_errors", 0) >= 1:
                    break
                assert proc.returncode is None, "the daemon ended"
                await asyncio.sleep(POLL_S)
            cycles = status["loop"]["cycles"]
            # It goes on: cycles keep coming and the messages are counted as lost.
            while True:
                later = await request_status(path, STATUS_TIMEOUT_S)
                if later["loop"]["cycles"] >= cycles + 20:
                    break
                await asyncio.sleep(POLL_S)
        assert later["state"] == "running"
        assert later["tasks"]["gamelog"] == "running"
        assert later["devices"]["gamelog"]["lost"] > 0
        assert "File too large" in later["devices"]["gamelog"]["last_error"]
        assert await processes.stop(proc) == 0
        assert proc.stderr is not None
        async with asyncio.timeout(STATUS_TIMEOUT_S):
            events = [json.loads(line) for line in (await proc.stderr.read()).splitlines()]
    failures = [e for e in events if e["msg"].startswith("game log:") and "failed" in e["msg"]]
    assert len(failures) >= 1
    assert all(e["level"] == "warning" for e in failures)
    # One line per failure episode, not one per message.
    assert len(failures) <= later["devices"]["gamelog"]["write_errors"]
    last = [e for e in events if "write errors" in e["msg"]]
    assert last
    assert last[-1]["gamelog"]["write_errors"] >= 1
    assert all(p.stat().st_size <= FILE_SIZE_LIMIT_BYTES for p in log_files(logs, "alpha"))

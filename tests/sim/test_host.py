"""The match world host in-process, in real time, without daemons: its devices appear, the
referee plays a short match to the final whistle, the opponents move, a summary comes."""

from __future__ import annotations

import asyncio
import contextlib
import os
from pathlib import Path
from typing import Any

from csfd.sim.host import HostOptions, MatchHost
from tests.conftest import copy_etc

ROBOTS = ("goalie", "alpha", "bravo", "charlie")
# A bound against hangs: 2 s of play, the kick-off waits and the half-time break take ~10 s.
HOST_BOUND_S = 300.0


async def test_host_serves_the_devices_and_plays_to_the_final_whistle(tmp_path: Path) -> None:
    options = HostOptions(
        copy_etc(tmp_path), ROBOTS, tmp_path / "dev", opponents="zonal", duration_s=2.0, seed=3
    )
    host = MatchHost(options)
    records: list[dict[str, Any]] = []
    got_summary = asyncio.Event()

    def emit(record: dict[str, Any]) -> None:
        records.append(record)
        if "summary" in record:
            got_summary.set()

    started = asyncio.Event()
    started.set()
    task = asyncio.ensure_future(host.run(started, emit))
    try:
        async with asyncio.timeout(HOST_BOUND_S):
            await got_summary.wait()
        endpoints = records[0]["endpoints"]
        assert set(endpoints) == set(ROBOTS)
        served = [p for ports in endpoints.values() for p in ports.values()]
        assert _all_exist([*served, records[0]["truth"]])  # still served after the whistle
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
    phases = [r["status"]["phase"] for r in records if "status" in r]
    assert "playing" in phases
    summary = records[-1]["summary"]
    assert summary["finished"]
    assert summary["duration_s"] >= 2.0
    assert sum(d for n, d in summary["distance_m"].items() if n.startswith("them")) > 0.0
    assert summary["kicks"] == {r: {"kicks": 0, "kicks_hit": 0} for r in ROBOTS}  # no daemons
    assert not _all_exist([records[0]["truth"]])  # the truth socket is gone


def _all_exist(paths: list[str]) -> bool:
    return all(os.path.exists(p) for p in paths)

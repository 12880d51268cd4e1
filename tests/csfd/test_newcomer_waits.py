"""A robot that has just started stands still and takes no role until it has heard its team
for a report period (issue 17 item 5: a restarted player must not briefly make two active
players). The daemon with its simulated devices, in this process, in virtual time."""

from __future__ import annotations

import asyncio
from pathlib import Path

from csfd.clock import VirtualClock
from csfd.compose import build_daemon
from csfd.config import load_config
from csfd.robot import LISTENING
from csfd.sim.pioneer import SimulatedPioneerDevice
from tests.conftest import copy_etc

# Bounds against hangs, not performance limits (virtual seconds run as fast as they compute).
PLAY_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 30.0
POLL_S = 0.02


async def test_a_newcomer_listens_standing_still_then_takes_a_role(tmp_path: Path) -> None:
    config = load_config(copy_etc(tmp_path), "alpha")
    clock = VirtualClock(autojump=True)
    daemon = build_daemon(config, clock, sim=True, config_dir=tmp_path / "etc", memory_links=True)
    base = next(c for c in daemon.components if isinstance(c, SimulatedPioneerDevice))
    start = base.sim.pose()
    running = asyncio.create_task(daemon.run(), name="daemon")
    seen: list[tuple[float, str, str | None]] = []
    try:
        async with asyncio.timeout(PLAY_TIMEOUT_S):
            while True:
                assert not running.done()
                control = daemon.board.snapshot().get("control")
                if isinstance(control, dict) and control["pose"] is not None:
                    seen.append((clock.now_s(), control["note"], control["role"]))
                    if control["note"] == LISTENING:
                        assert base.sim.pose() == start  # not one wheel turn meanwhile
                    if control["role"] is not None and base.sim.pose() != start:
                        break
                await clock.sleep_until(clock.now_s() + POLL_S)
    finally:
        daemon.request_stop()
        await asyncio.wait({running}, timeout=STOP_TIMEOUT_S)
        if not running.done():
            running.cancel()
    listening = [t for t, note, role in seen if note == LISTENING]
    assert listening, f"no cycle listened first: {seen[:5]}"
    assert all(role is None for _, note, role in seen if note == LISTENING)
    # Alone on the field it listens for the report timeout from its start (t = 0 on the
    # virtual clock), then plays.
    first_play_s = next(t for t, note, _ in seen if note != LISTENING)
    assert first_play_s >= config.coordination.report_timeout_s
    assert seen[-1][2] == "active"

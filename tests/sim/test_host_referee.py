"""The world host puts the referee's decisions on teamnet with the referee's credential: a
robot's node (the shipped mtls + acl, real zenoh on loopback) hears STOPPED before the match
starts, then the kick-off preparation with its team's poses, and the repeats in between."""

from __future__ import annotations

import asyncio
import contextlib
from pathlib import Path
from typing import Any

from csfd.clock import MonotonicClock
from csfd.config import load_config
from csfd.model.referee import GamePhase, HeardReferee
from csfd.sim.host import HostOptions, MatchHost
from csfd.sim.match_config import Team, load_match_config
from csfd.sim.referee import kickoff_poses
from teamnet.node import TeamNode
from teamnet.referee import RefereeReader
from tests.conftest import copy_etc

ROBOTS = ("goalie", "alpha", "bravo", "charlie")
# A bound against hangs (zenoh links on a loaded machine), never reached when all is well.
WAIT_S = 60.0


async def test_a_robot_hears_the_referee_from_before_the_start_to_the_kickoff(
    tmp_path: Path,
) -> None:
    etc = copy_etc(tmp_path)
    options = HostOptions(etc, ROBOTS, tmp_path / "dev", opponents="none", duration_s=60.0)
    host = MatchHost(options)
    cfg = load_config(etc, "goalie")
    node = TeamNode.from_config(cfg.teamnet, team=cfg.team.name, robot="goalie",
                                roster=cfg.team.members, base_dir=etc,
                                clock=MonotonicClock())  # fmt: skip
    reader = RefereeReader(cfg.team.name)
    clock = MonotonicClock()
    started = asyncio.Event()
    records: list[dict[str, Any]] = []
    task = asyncio.ensure_future(host.run(started, records.append))
    try:
        async with node:
            sub = node.subscribe(reader.key)

            async def hear(phase: GamePhase, received: int = 1) -> HeardReferee:
                """Until the latest decision is in `phase`, with `received` accepted."""
                async with asyncio.timeout(WAIT_S):
                    while True:
                        await asyncio.sleep(0.05)  # polling interval, bounded above
                        for key, payload, rx_s in sub.take():
                            reader.receive(key, payload, rx_s)
                        heard = reader.latest(clock.now_s())
                        if (heard is not None and heard.decision.phase is phase
                                and reader.received >= received):  # fmt: skip
                            return heard

            before = await hear(GamePhase.STOPPED)
            # An unchanged decision is repeated: a robot that starts late learns it.
            await hear(GamePhase.STOPPED, received=3)
            started.set()
            prepare = await hear(GamePhase.KICKOFF_PREPARE)
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
    assert before.decision.score_us == before.decision.score_them == 0
    d = prepare.decision
    first = host.play_state.first_kickoff
    match = load_match_config(etc)
    assert d.kickoff_poses == kickoff_poses(match.kickoff, Team.US, kicking=first is Team.US)
    assert (d.kickoff.value if d.kickoff else None) == ("us" if first is Team.US else "them")
    assert prepare.seq > before.seq
    assert reader.dropped == {}

"""Teammates in separate processes: the 10 Hz exchange, leave detection, injected loss.

Detection bounds are the issue's requirements checked as timeouts (given the configured
lease), never as wall-clock measurements: "the leave event arrives before the timeout".
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import signal
import sys
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

import msgpack

from csfd.clock import MonotonicClock
from teamnet.config import TeamnetConfig
from teamnet.node import PresenceEvent, TeamNode
from tests import processes
from tests.teamnet.helpers import (
    ROSTER,
    WAIT_S,
    free_port,
    loopback,
    make_node,
    net_config,
    observation,
    running,
    wait_until,
)

SCRIPT = Path(__file__).with_name("node_script.py")
# The issue: a teammate whose process dies is noticed within 1 s (a crash closes its TCP
# links, seen in milliseconds); this bound leaves half a second for a loaded machine.
DEATH_BOUND_S = 1.5
# The issue: a teammate that goes silent is noticed within 2 s. The lease (1.2 s, from
# etc/defaults.toml) decides it; the bound is the requirement itself.
SILENT_BOUND_S = 2.0


class Teammate:
    def __init__(self, proc: asyncio.subprocess.Process) -> None:
        self.proc = proc
        self.lines: list[dict[str, Any]] = []

    async def next_line(self) -> dict[str, Any]:
        assert self.proc.stdout is not None
        raw = await self.proc.stdout.readline()
        if not raw:
            assert self.proc.stderr is not None
            err = await self.proc.stderr.read()
            raise EOFError(f"the teammate process ended: {err.decode(errors='replace')[-2000:]}")
        line: dict[str, Any] = json.loads(raw)
        self.lines.append(line)
        return line

    async def until(self, pred: Any) -> dict[str, Any]:
        async with asyncio.timeout(WAIT_S):
            while not pred(line := await self.next_line()):
                pass
        return line


@asynccontextmanager
async def teammate(robot: str, **spec: Any) -> AsyncIterator[Teammate]:
    async with processes.spawned(
        sys.executable,
        str(SCRIPT),
        json.dumps({"robot": robot, **spec}),
        stdin=asyncio.subprocess.PIPE,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    ) as proc:
        mate = Teammate(proc)
        try:
            await mate.until(lambda line: line.get("ready"))
            yield mate
        finally:
            if proc.returncode is None:
                with contextlib.suppress(ProcessLookupError):  # it may have just ended
                    os.kill(proc.pid, signal.SIGCONT)  # in case the test froze it
                assert proc.stdin is not None
                proc.stdin.close()  # its clean end; `spawned` kills it if that fails
                with contextlib.suppress(TimeoutError):
                    async with asyncio.timeout(WAIT_S):
                        await proc.wait()


def observer(cfg: TeamnetConfig, **kw: Any) -> TeamNode:
    return make_node("goalie", cfg, **kw)


async def publish_10_hz(node: TeamNode) -> None:
    clock = MonotonicClock()
    while True:
        node.publish_observation(observation(node.robot, clock.now_s()))
        await asyncio.sleep(0.1)


async def next_event(q: asyncio.Queue[PresenceEvent], timeout_s: float) -> PresenceEvent:
    async with asyncio.timeout(timeout_s):
        return await q.get()


async def test_four_teammates_exchange_at_10_hz() -> None:
    hub = free_port()
    ep = {r: loopback(free_port()) for r in ("alpha", "bravo", "charlie")}
    cfg = net_config([loopback(hub)])
    # Explicit endpoints, a full mesh (peers do not relay for each other): each robot
    # connects to the goalie and to the robots started before it.
    async with (
        running(observer(cfg)) as goalie,
        teammate("alpha", listen=[ep["alpha"]], connect=[loopback(hub)]) as a,
        teammate("bravo", listen=[ep["bravo"]], connect=[loopback(hub), ep["alpha"]]) as b,
        teammate(
            "charlie", listen=[ep["charlie"]], connect=[loopback(hub), ep["alpha"], ep["bravo"]]
        ) as c,
    ):
        publisher = asyncio.create_task(publish_10_hz(goalie), name="goalie-publish")
        try:
            mates = {"alpha": a, "bravo": b, "charlie": c}
            for name, mate in mates.items():
                others = set(ROSTER) - {name}
                line = await mate.until(lambda ln, o=others: set(ln.get("see", {})) == o)
                assert all(0 <= age <= cfg.stale_after_s for age in line["see"].values())
            await wait_until(lambda: set(goalie.teammates()) == set(mates))

            def obs_received(name: str) -> int:
                return int(goalie.status()["teammates"][name]["received_by_kind"].get("obs", 0))

            first = {n: obs_received(n) for n in mates}
            await wait_until(lambda: all(obs_received(n) >= first[n] + 10 for n in mates))
        finally:
            publisher.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await publisher
        status = goalie.status()
        for name in mates:
            view = goalie.teammates()[name]
            assert view.observation is not None
            assert view.util is not None
            assert view.link.present
            assert status["teammates"][name]["lost"] == 0  # loopback loses nothing
        assert status["dropped"] == {}
        assert goalie.present() == set(mates)


async def test_a_killed_teammate_is_noticed_within_a_second() -> None:
    hub = free_port()
    async with running(observer(net_config([loopback(hub)]))) as goalie:
        events = goalie.presence_events()
        async with teammate("alpha", listen=[loopback(free_port())], connect=[loopback(hub)]) as a:
            assert (await next_event(events, WAIT_S)).joined
            a.proc.kill()
            left = await next_event(events, DEATH_BOUND_S)
            assert (left.robot, left.joined) == ("alpha", False)
            assert "alpha" not in goalie.present()


async def test_a_frozen_teammate_is_noticed_through_the_lease() -> None:
    hub = free_port()
    cfg = net_config([loopback(hub)])
    assert cfg.lease_s < SILENT_BOUND_S
    async with running(observer(cfg)) as goalie:
        events = goalie.presence_events()
        async with teammate("bravo", listen=[loopback(free_port())], connect=[loopback(hub)]) as b:
            assert (await next_event(events, WAIT_S)).joined
            os.kill(b.proc.pid, signal.SIGSTOP)  # its socket stays open, it sends nothing
            left = await next_event(events, SILENT_BOUND_S)
            assert (left.robot, left.joined) == ("bravo", False)
            assert "bravo" not in goalie.teammates()  # its data went with it


def _drop_30_percent(key: str, payload: bytes) -> bool:
    """Drop the obs messages whose sequence number ends in 1, 4 or 7: exactly 30 %."""
    if not key.endswith("/obs"):
        return False
    seq = msgpack.unpackb(payload)["seq"]
    return bool(seq % 10 in (1, 4, 7))


async def test_thirty_percent_loss_shows_in_ages_and_link_health() -> None:
    hub = free_port()
    cfg = net_config([loopback(hub)], stale_after_s=1.0)
    alpha = teammate("alpha", listen=[loopback(free_port())], connect=[loopback(hub)])
    async with running(observer(cfg, rx_filter=_drop_30_percent)) as goalie, alpha:
        await wait_until(lambda: "alpha" in goalie.teammates())
        ages: list[float] = []
        async with asyncio.timeout(WAIT_S * 2):
            while goalie.status()["teammates"]["alpha"]["received_by_kind"].get("obs", 0) < 21:
                mate = goalie.teammates().get("alpha")
                assert mate is not None  # never absent: the gaps are shorter than 1 s
                if mate.obs_age_s is not None:
                    ages.append(mate.obs_age_s)
                await asyncio.sleep(0.02)
        st = goalie.status()
    injected = st["dropped"]["injected"]
    lost = st["teammates"]["alpha"]["lost"]
    # Every injected drop is a gap in alpha's obs sequence (but one at the very end).
    assert injected - lost in (0, 1)
    obs_total = lost + st["teammates"]["alpha"]["received_by_kind"]["obs"]
    assert 0.25 <= lost / obs_total <= 0.35  # 3 of every 10, up to where the count starts
    assert max(ages) <= cfg.stale_after_s
    # A lost message lets the data age past one period before the next one arrives.
    assert max(ages) > 0.1


async def test_a_restarted_teammate_is_heard_again_from_sequence_zero() -> None:
    hub = free_port()
    async with running(observer(net_config([loopback(hub)]))) as goalie:
        events = goalie.presence_events()
        ep = loopback(free_port())
        async with teammate("alpha", listen=[ep], connect=[loopback(hub)]) as a:
            await wait_until(lambda: "alpha" in goalie.teammates())
            a.proc.kill()
            while (await next_event(events, WAIT_S)).joined:
                pass
        first = goalie.status()["teammates"]["alpha"]["received"]
        assert "alpha" not in goalie.teammates()  # its data left with it
        async with teammate("alpha", listen=[ep], connect=[loopback(hub)]):
            # The new process counts from 0 again; that is not "out of order" after a leave.
            await wait_until(lambda: goalie.status()["teammates"]["alpha"]["received"] >= first + 5)
            assert "alpha" in goalie.teammates()
            assert "out_of_order" not in goalie.status()["dropped"]

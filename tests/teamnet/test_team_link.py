"""The daemon's team link (csfd.team.TeamComponent) with the real coordination on the
in-memory bus, in virtual time: a rejoining robot claims no role before it has heard the
team (issue 17.5)."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator

from csfd.clock import VirtualClock
from csfd.config import Config, load_config
from csfd.coordination.assignment import CoordinationState, decide
from csfd.model.geometry import Point, Pose2D
from csfd.model.world import Observation
from csfd.team import TeamComponent
from teamnet.membus import LinkModel, MemoryNetwork
from teamnet.node import TeamNode
from tests.conftest import ETC
from tests.coordination.team import world

PLAYERS = ("alpha", "bravo", "charlie")
# The ball near alpha and bravo; charlie, far away, would be the active player only if it
# were alone.
POSES = {
    "alpha": Pose2D(1.0, 0.0, 0.0),
    "bravo": Pose2D(-1.0, 1.0, 0.0),
    "charlie": Pose2D(-2.0, -1.5, 0.0),
}
BALL = Point(1.3, 0.0)


class Player:
    """One field player: its team link on the memory bus and its coordination."""

    def __init__(self, name: str, net: MemoryNetwork, clock: VirtualClock) -> None:
        self.name = name
        self.config: Config = load_config(ETC, name)
        cfg = self.config.teamnet
        bus = net.bus(cfg.max_message_bytes)
        node = TeamNode.on_bus(bus, cfg, team=self.config.team.name, robot=name,
                               roster=self.config.team.members, clock=clock)  # fmt: skip
        self.link = TeamComponent(self.config, clock, ETC, lambda: {}, node=node)
        self.state = CoordinationState.initial(name, False, clock.now_s())

    def cycle(self, now_s: float) -> None:
        w = world(self.name, POSES, BALL, now_s)
        reports = self.link.utility_reports(now_s)
        decision, self.state = decide(
            w, reports, self.state, self.config.coordination, self.config.field, now_s
        )
        self.link.publish(Observation(self.name, w.pose, w.ball, (), now_s), decision)


@contextlib.asynccontextmanager
async def playing(player: Player) -> AsyncIterator[Player]:
    task = asyncio.create_task(player.link.run(), name=f"teamnet-{player.name}")
    try:
        yield player
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task


def active_on_the_wire(observer: Player, now_s: float) -> list[str]:
    """Who holds the active role as `observer` sees it: its own role and its teammates'
    fresh reports."""
    held = {n: r.role_held for n, r in observer.link.utility_reports(now_s).items()}
    held[observer.name] = None if observer.state.role is None else observer.state.role.value
    return sorted(n for n, role in held.items() if role == "active")


async def test_a_rejoining_robot_does_not_make_two_active_players() -> None:
    clock = VirtualClock(0.0, autojump=True)
    net = MemoryNetwork(clock, seed=7, link=LinkModel(latency_s=0.004, jitter_s=0.002))
    period = 0.1
    alpha, bravo = Player("alpha", net, clock), Player("bravo", net, clock)
    async with playing(alpha), playing(bravo):
        charlie = Player("charlie", net, clock)
        async with playing(charlie):
            for _ in range(30):  # three seconds: the team settles
                await clock.sleep_until(clock.now_s() + period)
                for p in (alpha, bravo, charlie):
                    p.cycle(clock.now_s())
            settled = active_on_the_wire(alpha, clock.now_s())
            assert len(settled) == 1
            assert settled != ["charlie"]
        # charlie restarts: a new process, a new session epoch, no role, nothing heard.
        charlie = Player("charlie", net, clock)
        doubles = []
        async with playing(charlie):
            for k in range(30):
                await clock.sleep_until(clock.now_s() + period)
                now = clock.now_s()
                for p in (charlie, alpha, bravo):  # the newcomer's cycle comes first
                    p.cycle(now)
                for observer in (alpha, bravo):
                    active = active_on_the_wire(observer, now)
                    if len(active) > 1:
                        doubles.append((k, observer.name, active))
    assert doubles == []
    assert charlie.link.withheld_claims >= 1  # it did claim nothing at first
    assert charlie.state.role is not None
    assert charlie.state.role.value != "active"


async def test_the_roles_stay_a_permutation_while_a_teammates_key_is_flooded() -> None:
    """Issue 17.4: a flood on one key pushed genuine data out at every robot, and the roles
    were not a permutation in half the samples. Now only the flooded key's data are lost
    (that teammate counts as absent where its reports do not arrive)."""
    clock = VirtualClock(0.0, autojump=True)
    net = MemoryNetwork(clock, seed=9, link=LinkModel(latency_s=0.004, jitter_s=0.002))
    period = 0.1
    players = [Player(n, net, clock) for n in PLAYERS]
    attacker = net.bus(4096)
    await attacker.open()
    flooded = "csf/csf/alpha/util"
    samples: list[list[str]] = []
    async with playing(players[0]), playing(players[1]), playing(players[2]):
        for k in range(80):
            if k >= 20:  # two seconds of play, then 5 k junk messages a second for six
                for i in range(500):
                    attacker.publish(flooded, b"\x93junk" + i.to_bytes(4, "big"))
            await clock.sleep_until(clock.now_s() + period)
            for p in players:
                p.cycle(clock.now_s())
            if k >= 30:  # one second after the flood began
                samples.append(sorted(p.state.role.value for p in players if p.state.role))
        seen = players[1].link.node.status()
    await attacker.close()
    assert samples == [["active", "strategic", "support"]] * 50
    assert seen["dropped"]["not_msgpack"] > 0  # the junk reached bravo, and was counted
    alpha = seen["teammates"]["alpha"]["received_by_kind"]
    assert alpha["util"] <= 21  # none of alpha's reports got through the flood...
    assert alpha["obs"] >= 79  # ...but its observations did: another key, another queue

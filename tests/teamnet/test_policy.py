"""The node's policy on the in-memory bus, in virtual time: deterministic, no sleeps.

The same TeamNode as on zenoh (teamnet.node over teamnet.membus.MemoryBus): encoded
messages, sequence numbers and epochs, staleness and drop counters, with the medium's
latency and loss drawn from a seed."""

from __future__ import annotations

import dataclasses
from collections.abc import AsyncIterator, Sequence
from contextlib import AsyncExitStack, asynccontextmanager

import msgpack
import pytest

from csfd.clock import VirtualClock
from csfd.model.reports import UtilityReport
from teamnet import keys
from teamnet.membus import LinkModel, MemoryNetwork
from teamnet.messages import Header, ObsMessage, StatusMessage, UtilMessage, decode, encode
from teamnet.node import TeamNode
from teamnet.policy import TeamTable
from tests.teamnet.helpers import ROSTER, TEAM, base_config, observation

PERIOD_S = 0.1
SCORES = {"active": -1.5, "strategic": -3.0, "support": -2.0}


def report(robot: str, t: float, active: float = -1.5) -> UtilityReport:
    return UtilityReport(robot, {**SCORES, "active": active}, "support", None, t)


@asynccontextmanager
async def team(
    net: MemoryNetwork, robots: Sequence[str], **changes: object
) -> AsyncIterator[dict[str, TeamNode]]:
    cfg = dataclasses.replace(base_config(), **changes)  # type: ignore[arg-type]
    async with AsyncExitStack() as stack:
        nodes = {}
        for r in robots:
            bus = net.bus(cfg.max_message_bytes)
            node = TeamNode.on_bus(bus, cfg, team=TEAM, robot=r, roster=ROSTER, clock=net.clock)
            nodes[r] = await stack.enter_async_context(node)
        yield nodes


def cycle(clock: VirtualClock, nodes: dict[str, TeamNode], t_s: float = PERIOD_S) -> None:
    """One control cycle of every node: publish, then let time pass and take what came."""
    now = clock.now_s()
    for name, node in nodes.items():
        node.publish_observation(observation(name, now))
        node.publish_utilities(report(name, now))
    clock.advance(t_s)
    for node in nodes.values():
        node.service()


async def test_data_arrive_after_the_modelled_latency_stamped_on_arrival() -> None:
    clock = VirtualClock(100.0)
    net = MemoryNetwork(clock, seed=1, link=LinkModel(latency_s=0.01, jitter_s=0.0))
    async with team(net, ["alpha", "bravo"]) as nodes:
        a, b = nodes["alpha"], nodes["bravo"]
        a.publish_observation(observation("alpha", 100.0, x_m=-1.25))
        clock.advance(0.009)
        assert b.teammates() == {}  # still on the way
        clock.advance(0.002)
        mate = b.teammates()["alpha"]
        assert mate.observation is not None
        assert mate.observation.pose.pose.x_m == -1.25
        assert mate.obs_age_s == pytest.approx(0.001, abs=1e-9)  # exact: stamped on arrival
        assert mate.util is None
        b.service()
        assert b.present() == {"alpha"}  # the token came with the same latency
        assert a.status()["sent"]["obs"] == 1
        assert b.status()["dropped"] == {}


async def test_stale_data_are_absent() -> None:
    clock = VirtualClock(0.0)
    net = MemoryNetwork(clock, seed=1)
    async with team(net, ["alpha", "bravo"], stale_after_s=0.5) as nodes:
        cycle(clock, nodes)  # sent at 0.0, arrived about 2 ms later
        assert set(nodes["bravo"].teammates()) == {"alpha"}
        clock.advance(0.35)  # 0.45
        assert set(nodes["bravo"].teammates()) == {"alpha"}
        clock.advance(0.1)  # 0.55: older than 0.5
        assert nodes["bravo"].teammates() == {}


async def test_loss_is_modelled_and_seen_as_sequence_gaps() -> None:
    clock = VirtualClock(0.0)
    net = MemoryNetwork(clock, 5, LinkModel(latency_s=0.003, jitter_s=0.002, loss=0.25))
    n = 2000
    async with team(net, ["alpha", "bravo"]) as nodes:
        for i in range(n):
            nodes["alpha"].publish_observation(observation("alpha", clock.now_s(), x_m=i / 100))
            clock.advance(PERIOD_S)
            nodes["bravo"].teammates()
        health = nodes["bravo"].status()["teammates"]["alpha"]
    received = health["received_by_kind"]["obs"]
    # Every one sent is received or shows as a gap (only the last ones may go unseen).
    assert n - 10 <= received + health["lost_by_kind"]["obs"] <= n
    assert 0.70 * n <= received <= 0.80 * n  # 25 % loss; the binomial sd is about 1 %
    assert health["lost"] > health["lost_by_kind"]["obs"]  # the status messages' too


async def test_the_same_seed_gives_the_same_deliveries_and_epochs() -> None:
    async def trace(seed: int) -> tuple[list[object], list[int | None]]:
        clock = VirtualClock(0.0)
        net = MemoryNetwork(clock, seed, LinkModel(latency_s=0.004, jitter_s=0.003, loss=0.1))
        out: list[object] = []
        async with team(net, ["alpha", "bravo", "charlie"]) as nodes:
            for _ in range(200):
                cycle(clock, nodes, 0.03)
                for name, node in nodes.items():
                    for mate in node.teammates().values():
                        out.append((name, mate.name, mate.obs_age_s, mate.link.received))
            epochs = [n.status()["epoch"] for n in nodes.values()]
        return out, epochs

    first, again, other = await trace(5), await trace(5), await trace(6)
    assert first == again
    assert first[0] != other[0]
    assert first[1] != other[1]


async def test_a_link_never_reorders_even_with_jitter() -> None:
    clock = VirtualClock(0.0)
    # Jitter much longer than the interval between messages: FIFO per link still holds.
    net = MemoryNetwork(clock, seed=3, link=LinkModel(latency_s=0.05, jitter_s=0.05))
    async with team(net, ["alpha", "bravo"]) as nodes:
        for i in range(300):
            nodes["alpha"].publish_observation(observation("alpha", clock.now_s(), x_m=i / 100))
            clock.advance(0.005)
            nodes["bravo"].teammates()
        clock.advance(1.0)
        health = nodes["bravo"].status()
    assert health["dropped"] == {}
    assert health["teammates"]["alpha"]["received_by_kind"]["obs"] == 300
    assert health["teammates"]["alpha"]["lost"] == 0


async def test_presence_joins_and_leaves_through_the_medium() -> None:
    clock = VirtualClock(0.0)
    net = MemoryNetwork(clock, seed=1)
    async with team(net, ["alpha"]) as nodes:
        a = nodes["alpha"]
        events = a.presence_events()
        async with team(net, ["bravo"]):
            clock.advance(0.01)
            a.service()
            assert a.present() == {"bravo"}
            joined = events.get_nowait()
            assert (joined.robot, joined.joined) == ("bravo", True)
        clock.advance(0.01)
        a.service()
        assert a.present() == frozenset()
        left = events.get_nowait()
        assert (left.robot, left.joined) == ("bravo", False)


async def test_the_status_queryable_answers_on_the_medium() -> None:
    clock = VirtualClock(0.0)
    net = MemoryNetwork(clock, seed=1)
    async with team(net, ["alpha"]) as nodes:
        nodes["alpha"].set_status_provider(lambda: {"state": "playing"})
        answer = net.query(keys.topic_key(TEAM, "alpha", "status"))
        assert answer is not None
        msg = decode(answer)
        assert isinstance(msg, StatusMessage)
        assert msg.status == {"state": "playing"}
        assert nodes["alpha"].status()["queries_served"] == 1
    assert net.query(keys.topic_key(TEAM, "alpha", "status")) is None  # closed


def _table() -> TeamTable:
    return TeamTable(team=TEAM, robot="bravo", roster=ROSTER, max_bytes=4096, stale_after_s=1.0)


def _util_bytes(seq: int, epoch: int, t: float = 10.0) -> bytes:
    return encode(UtilMessage(Header("alpha", seq, t, epoch), report("alpha", t, float(seq))))


UTIL_KEY = keys.topic_key(TEAM, "alpha", "util")


def test_a_new_epoch_is_a_restart_taken_at_once() -> None:
    table = _table()
    assert table.receive(UTIL_KEY, _util_bytes(500, epoch=7), 1.0) is not None
    # The sender restarted: a new epoch, its sequence from 0 again.
    assert table.receive(UTIL_KEY, _util_bytes(0, epoch=8), 1.1) is not None
    assert table.receive(UTIL_KEY, _util_bytes(1, epoch=8), 1.2) is not None
    st = table.status(1.2)
    assert st["dropped"] == {}
    assert st["teammates"]["alpha"]["restarts"] == 1
    assert st["teammates"]["alpha"]["lost"] == 0


def test_within_an_epoch_old_and_repeated_numbers_are_not_news() -> None:
    table = _table()
    for seq in (10, 11):
        assert table.receive(UTIL_KEY, _util_bytes(seq, 7), 1.0) is not None
    assert table.receive(UTIL_KEY, _util_bytes(11, 7), 1.0) is None  # a repeat
    assert table.receive(UTIL_KEY, _util_bytes(11, 7), 1.0) is None  # and again
    assert table.receive(UTIL_KEY, _util_bytes(5, 7), 1.0) is None  # a late one
    assert table.receive(UTIL_KEY, _util_bytes(12, 7), 1.0) is not None
    assert table.status(1.0)["dropped"] == {"out_of_order": 3}


async def test_a_forged_jump_ahead_blinds_a_receiver_for_one_message_at_most() -> None:
    """Issue 17.2 on the memory bus: one packet with seq = last + 999 under alpha's name and
    epoch (copied from alpha's own traffic) must not silence alpha."""
    clock = VirtualClock(0.0)
    net = MemoryNetwork(clock, seed=2)
    async with team(net, ["alpha", "bravo"]) as nodes:
        attacker = net.bus(4096)
        await attacker.open()
        sniff = attacker.subscribe(UTIL_KEY, 16, stamp_on_arrival=False)
        for _ in range(5):
            cycle(clock, nodes)
        captured = [p for _, p, _ in sniff.take() if isinstance(p, bytes)]
        raw = msgpack.unpackb(captured[-1])
        raw["seq"] += 999
        raw["u"]["active"] = 123.0
        attacker.publish(UTIL_KEY, msgpack.packb(raw, use_single_float=True))
        clock.advance(0.01)
        assert nodes["bravo"].teammates()["alpha"].util.utilities["active"] == 123.0  # type: ignore[union-attr]
        accepted = []
        for i in range(4):
            now = clock.now_s()
            nodes["alpha"].publish_utilities(report("alpha", now, active=float(-i)))
            clock.advance(PERIOD_S)
            util = nodes["bravo"].teammates()["alpha"].util
            accepted.append(util is not None and util.utilities["active"] == float(-i))
        await attacker.close()
        st = nodes["bravo"].status()
    assert accepted == [False, True, True, True]  # one message (one cycle), never more
    assert st["dropped"] == {"out_of_order": 1}
    assert st["teammates"]["alpha"]["resyncs"] == 1


async def test_a_flooded_key_cannot_starve_another() -> None:
    clock = VirtualClock(0.0)
    net = MemoryNetwork(clock, seed=4, link=LinkModel(latency_s=0.001, jitter_s=0.0))
    async with team(net, ["alpha", "bravo", "charlie"], inbox_size=64) as nodes:
        attacker = net.bus(4096)
        await attacker.open()
        flood_keys = [keys.topic_key(TEAM, "zulu", "obs"), keys.topic_key(TEAM, "alpha", "util")]
        fresh = 0
        cycles = 50
        for _ in range(cycles):
            for i in range(2000):  # 20 k junk messages per second on each of two keys
                attacker.publish(flood_keys[i % 2], b"\x93junk" + i.to_bytes(4, "big"))
            cycle(clock, nodes)
            mates = nodes["bravo"].teammates()
            fresh += set(mates) == {"alpha", "charlie"} and all(
                m.observation is not None for m in mates.values()
            )
        st = nodes["bravo"].status()
        await attacker.close()
    assert fresh == cycles
    charlie = st["teammates"]["charlie"]
    assert charlie["received_by_kind"]["obs"] == cycles
    assert charlie["received_by_kind"]["util"] == cycles
    assert charlie["lost"] == 0
    assert st["teammates"]["alpha"]["received_by_kind"]["obs"] == cycles
    # Junk on alpha's key is dropped with its reason; on the intruder's key, counted too
    # (as much as the catch-all queue held).
    assert st["dropped"]["not_msgpack"] > 0
    assert st["dropped"]["intruder"] > 0


def test_obs_round_trip_is_the_same_as_on_zenoh() -> None:
    # The memory bus carries the same bytes: what a node encodes decodes alike anywhere.
    data = encode(ObsMessage(Header("alpha", 1, 5.0, 9), observation("alpha", 5.0)))
    assert decode(data).header == Header("alpha", 1, 5.0, 9)

"""TeamNode with real zenoh sessions on loopback (one process; see test_processes for more)."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

import msgpack
import pytest
import zenoh

from csfd.clock import MonotonicClock, VirtualClock
from teamnet import keys
from teamnet.config import TeamnetConfig
from teamnet.messages import (
    Header,
    ObsMessage,
    StatusMessage,
    Utilities,
    UtilMessage,
    decode,
    encode,
)
from teamnet.node import Clock, TeamNode, _Inbox
from teamnet.zconfig import zenoh_config
from tests.teamnet.helpers import (
    ETC_DIR,
    ROSTER,
    TEAM,
    WAIT_S,
    free_port,
    loopback,
    net_config,
    observation,
    wait_until,
)


def make_node(robot: str, cfg: TeamnetConfig, clock: Clock | None = None) -> TeamNode:
    return TeamNode.from_config(
        cfg,
        team=TEAM,
        robot=robot,
        roster=ROSTER,
        base_dir=ETC_DIR,
        clock=clock or MonotonicClock(),
    )


@asynccontextmanager
async def running(node: TeamNode) -> AsyncIterator[TeamNode]:
    async with node:
        task = asyncio.create_task(node.run(), name=f"teamnet-{node.robot}")
        try:
            yield node
        finally:
            task.cancel()
            with pytest.raises(asyncio.CancelledError):
                await task


@asynccontextmanager
async def raw_session(user: str, connect: str) -> AsyncIterator[zenoh.Session]:
    """A bare zenoh session with the team's credentials (to play a misbehaving sender)."""
    cfg = net_config([], [connect])
    zc = zenoh_config(cfg, team=TEAM, user=user, roster=ROSTER, base_dir=ETC_DIR)
    session = await asyncio.to_thread(zenoh.open, zc)
    try:
        yield session
    finally:
        await asyncio.to_thread(session.close)


UTIL = Utilities({"active": -1.5, "strategic": -3.0, "support": -2.0}, "support", "active")


async def test_two_nodes_exchange_observations_utilities_and_presence() -> None:
    port = free_port()
    a_cfg = net_config([loopback(port)])
    b_cfg = net_config([loopback(free_port())], [loopback(port)])
    clock = MonotonicClock()
    async with running(make_node("alpha", a_cfg, clock)) as a:
        joins = a.presence_events()
        async with running(make_node("bravo", b_cfg, clock)) as b:
            async with asyncio.timeout(WAIT_S):
                join = await joins.get()
            assert (join.robot, join.joined) == ("bravo", True)

            def exchanged() -> bool:
                t = clock.now_s()
                a.publish_observation(observation("alpha", t, x_m=-1.25))
                a.publish_utilities(UTIL)
                mate = b.teammates().get("alpha")
                return mate is not None and mate.observation is not None and mate.util is not None

            await wait_until(exchanged)
            mate = b.teammates()["alpha"]
            assert mate.observation is not None
            assert mate.observation.robot == "alpha"
            assert mate.observation.pose.pose.x_m == -1.25
            assert mate.util == UTIL
            assert mate.obs_age_s is not None
            assert 0.0 <= mate.obs_age_s <= b_cfg.stale_after_s
            assert mate.link.present
            assert mate.link.received >= 2
            assert b.present() == {"alpha"}
            # Our own data never comes back to us as a teammate's.
            assert "bravo" not in b.teammates()
            assert b.status()["dropped"] == {}
        async with asyncio.timeout(WAIT_S):
            leave = await joins.get()
        assert (leave.robot, leave.joined) == ("bravo", False)
        assert a.present() == frozenset()


async def test_stale_data_is_absent_and_ages_follow_the_clock() -> None:
    port = free_port()
    clock = VirtualClock(1000.0)
    a_cfg = net_config([loopback(port)])
    b_cfg = net_config([loopback(free_port())], [loopback(port)], stale_after_s=0.5)
    async with (
        running(make_node("alpha", a_cfg)) as a,
        running(make_node("bravo", b_cfg, clock)) as b,
    ):

        def received() -> bool:
            a.publish_utilities(UTIL)
            return "alpha" in b.teammates()

        await wait_until(received)
        await asyncio.sleep(0.05)  # let in-flight duplicates land before the clock moves
        clock.advance(0.3)
        mate = b.teammates()["alpha"]
        assert mate.util_age_s == pytest.approx(0.3, abs=0.06)
        assert mate.observation is None  # alpha sent no observation: none is invented
        clock.advance(0.25)
        assert b.teammates() == {}  # 0.55 s > stale_after_s: absent, not "current"
        assert b.status()["teammates"]["alpha"]["received"] >= 1


def _util(active: float) -> Utilities:
    return Utilities({**UTIL.utilities, "active": active}, UTIL.held, UTIL.wanted)


async def test_data_are_stamped_with_the_drain_before_so_ages_are_never_too_young() -> None:
    port = free_port()
    clock = VirtualClock(1000.0)
    a_cfg = net_config([loopback(port)])
    b_cfg = net_config([loopback(free_port())], [loopback(port)], stale_after_s=2.0)
    # bravo without run(): only its reads take data out of zenoh's ring.
    async with running(make_node("alpha", a_cfg)) as a, make_node("bravo", b_cfg, clock) as b:

        def received() -> bool:
            a.publish_utilities(_util(0.0))
            return "alpha" in b.teammates()

        await wait_until(received)  # bravo last drained at 1000.0
        await asyncio.sleep(0.05)  # in-flight duplicates land...
        b.teammates()  # ...and go
        clock.advance(0.3)
        a.publish_utilities(_util(7.0))
        await asyncio.sleep(0.2)  # it lands in the ring (virtual time stands still)
        reads = 0

        def arrived() -> bool:
            nonlocal reads
            reads += 1
            mate = b.teammates()["alpha"]
            return mate.util is not None and mate.util.utilities["active"] == 7.0

        await wait_until(arrived)
        age = b.teammates()["alpha"].util_age_s
        # Taken out by the first read at 1000.3: it came after the drain at 1000.0, which
        # is its stamp (age 0.3 where its true age is at most 0.3). By a later read: it
        # came after the first read's drain at 1000.3.
        assert age == pytest.approx(0.3 if reads == 1 else 0.0, abs=1e-9)
        clock.advance(0.2)
        assert b.teammates()["alpha"].util_age_s == pytest.approx(age + 0.2, abs=1e-9)


async def test_unread_data_are_bounded_by_the_ring_and_the_newest_wins() -> None:
    port = free_port()
    a_cfg = net_config([loopback(port)])
    b_cfg = net_config([loopback(free_port())], [loopback(port)], inbox_size=4)
    async with running(make_node("alpha", a_cfg)) as a, make_node("bravo", b_cfg) as b:

        def received() -> bool:
            a.publish_utilities(_util(0.0))
            return "alpha" in b.teammates()

        await wait_until(received)
        await asyncio.sleep(0.05)
        b.teammates()
        before = b.status()["teammates"]["alpha"]
        for i in range(1, 21):
            a.publish_utilities(_util(float(i)))
        await asyncio.sleep(0.3)  # nobody reads: the ring keeps the 4 newest
        b.teammates()
        first = b.status()["teammates"]["alpha"]
        assert first["received"] - before["received"] <= 4

        def newest() -> bool:
            mate = b.teammates()["alpha"]
            return mate.util is not None and mate.util.utilities["active"] == 20.0

        await wait_until(newest)
        after = b.status()["teammates"]["alpha"]
    # Every one of the 20 is either received or counted lost (a gap in the sequence).
    got = after["received"] - before["received"]
    assert got + after["lost"] - before["lost"] == 20
    assert got < 20


async def test_status_queryable_answers_with_the_provider_snapshot() -> None:
    port = free_port()
    async with running(make_node("alpha", net_config([loopback(port)]))) as a:
        a.set_status_provider(lambda: {"state": "playing", "overruns": 0})
        async with raw_session("watch", loopback(port)) as s:

            def ask() -> list[Any]:
                replies = s.get(keys.topic_key(TEAM, "alpha", "status"), timeout=WAIT_S)
                return [r.ok.payload.to_bytes() for r in replies if r.ok is not None]

            async with asyncio.timeout(WAIT_S):
                got: list[Any] = []
                while not got:  # the first query may go out before the link is up
                    got = await asyncio.to_thread(ask)
        msg = decode(got[0])
        assert isinstance(msg, StatusMessage)
        assert msg.header.sender == "alpha"
        assert msg.status == {"state": "playing", "overruns": 0}
        assert a.status()["queries_served"] >= 1


async def test_bad_traffic_is_dropped_and_counted_while_good_traffic_goes_on() -> None:
    port = free_port()
    b_cfg = net_config([loopback(port)], max_message_bytes=1024)
    async with running(make_node("bravo", b_cfg)) as b, raw_session("charlie", loopback(port)) as s:
        t = 50.0
        seq = 0

        def good(n: int) -> bytes:
            return encode(ObsMessage(Header("charlie", n, t), observation("charlie", t, x_m=n)))

        def charlie_seq() -> int:
            return int(b.status()["teammates"]["charlie"]["received"])

        def probe() -> bool:
            s.put(keys.topic_key(TEAM, "charlie", "obs"), good(seq))
            return charlie_seq() > 0

        await wait_until(probe)
        await asyncio.sleep(0.05)  # let the probe's repeats land (dropped: repeats of seq 0)
        before = charlie_seq()
        repeats = b.status()["dropped"].get("out_of_order", 0)
        obs_key = keys.topic_key(TEAM, "charlie", "obs")
        util = encode(UtilMessage(Header("charlie", 0, t), UTIL))
        bad: list[tuple[str, bytes]] = [
            (obs_key, b"\x00\x01garbage"),  # not msgpack
            (obs_key, msgpack.packb({"v": 9, "k": "obs"})),  # unknown version
            (obs_key, msgpack.packb({"v": 1, "k": "obs", "src": "charlie"})),  # fields missing
            (obs_key, b"\x90" * 2000),  # oversized (1024 allowed)
            (obs_key, util),  # a util message on the obs key
            (obs_key, encode(ObsMessage(Header("alpha", 1, t), observation("alpha", t)))),  # forged
            ("csf/csf/zulu/obs", encode(ObsMessage(Header("zulu", 1, t), observation("zulu", t)))),
            ("csf/csf/charlie/cmd", good(99)),  # not a team topic
            (
                "csf/csf/bravo/obs",
                encode(ObsMessage(Header("bravo", 1, t), observation("bravo", t))),
            ),
        ]
        for key, payload in bad:
            s.put(key, payload)
        s.put(obs_key, good(10))  # good traffic goes on ...
        s.put(obs_key, good(5))  # ... but an older sequence number is not news
        s.put(obs_key, good(11))
        await wait_until(lambda: charlie_seq() == before + 2)
        dropped = b.status()["dropped"]
        assert dropped == {
            "not_msgpack": 1,
            "version": 1,
            "missing": 1,
            "oversized": 1,
            "kind_mismatch": 1,
            "forged": 2,  # alpha's message on charlie's key; a message under bravo's own name
            "intruder": 1,
            "bad_key": 1,
            "out_of_order": 1 + repeats,
        }
        mate = b.teammates()["charlie"]
        assert mate.observation is not None
        assert mate.observation.pose.pose.x_m == 11.0
        assert mate.link.lost == 9  # seq 0 -> 10: nine missing (loss is seen in the sequence)


def test_inbox_is_bounded_keeps_the_newest_and_never_blocks_the_producer() -> None:
    loop = asyncio.new_event_loop()
    try:
        wake = asyncio.Event()
        inbox: _Inbox[int] = _Inbox(loop, wake, 8)
        done = threading.Event()

        def produce() -> None:
            for i in range(1000):
                inbox.push(i)
            done.set()

        thread = threading.Thread(target=produce)
        thread.start()
        assert done.wait(WAIT_S)  # nobody consumed, and the producer still finished
        thread.join(WAIT_S)
        assert inbox.drain() == list(range(992, 1000))
        assert inbox.overflowed == 992
        loop.run_until_complete(asyncio.wait_for(wake.wait(), WAIT_S))  # one wake-up came
        assert inbox.drain() == []
    finally:
        loop.close()


async def test_a_failing_status_provider_gets_an_error_reply_and_the_node_goes_on() -> None:
    port = free_port()

    def broken() -> dict[str, Any]:
        raise KeyError("no such thing")

    async with running(make_node("alpha", net_config([loopback(port)]))) as a:
        a.set_status_provider(broken)
        async with raw_session("watch", loopback(port)) as s:

            def ask() -> list[str]:
                replies = s.get(keys.topic_key(TEAM, "alpha", "status"), timeout=WAIT_S)
                return [r.err.payload.to_string() for r in replies if r.err is not None]

            async with asyncio.timeout(WAIT_S):
                errors: list[str] = []
                while not errors:
                    errors = await asyncio.to_thread(ask)
        assert "status provider failed" in errors[0]
        a.set_status_provider(lambda: {"state": "ok"})
        assert a.status()["open"]


async def test_an_unsendable_value_is_counted_and_the_loop_goes_on() -> None:
    port = free_port()
    async with (
        running(make_node("alpha", net_config([loopback(port)]))) as a,
        running(make_node("bravo", net_config([loopback(free_port())], [loopback(port)]))) as b,
    ):
        bad = observation("alpha", 1.0, x_m=float("nan"))
        a.publish_observation(bad)
        a.publish_utilities(Utilities({"striker": 1.0}, None, None))
        assert a.status()["unsendable"] == {"obs": 1, "util": 1}

        def good_arrives() -> bool:
            a.publish_observation(observation("alpha", 1.0, x_m=2.0))
            mate = b.teammates().get("alpha")
            return mate is not None and mate.observation is not None

        await wait_until(good_arrives)
        assert b.status()["dropped"] == {}

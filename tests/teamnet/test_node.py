"""TeamNode with real zenoh sessions on loopback (one process; see test_processes for more)."""

from __future__ import annotations

import asyncio
import dataclasses
import threading
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from typing import Any, TypeVar

import msgpack
import pytest
import zenoh

from csfd.clock import MonotonicClock, VirtualClock
from csfd.model.reports import UtilityReport
from teamnet import keys
from teamnet.messages import (
    SCHEMA_VERSION,
    Header,
    ObsMessage,
    StatusMessage,
    UtilMessage,
    decode,
    encode,
)
from teamnet.node import TeamNode
from teamnet.zbus import _Inbox
from teamnet.zconfig import zenoh_config
from tests.teamnet.helpers import (
    ETC_DIR,
    ROSTER,
    TEAM,
    WAIT_S,
    free_port,
    loopback,
    make_node,
    net_config,
    observation,
    running,
    session,
    wait_until,
)


@asynccontextmanager
async def raw_session(user: str, connect: str) -> AsyncIterator[zenoh.Session]:
    """A bare zenoh session with the team's credentials (to play a misbehaving sender)."""
    cfg = net_config([], [connect])
    zc = zenoh_config(cfg, team=TEAM, user=user, roster=ROSTER, base_dir=ETC_DIR)
    async with session(zc) as s:
        yield s


STATUS_KEY = keys.topic_key(TEAM, "alpha", "status")
T = TypeVar("T")


async def ask_until_answered(
    s: zenoh.Session, key: str, answer: Callable[[zenoh.Reply], T | None]
) -> list[T]:
    """Query `key` until some reply has an `answer` (the first query may go out before the
    link is up); those answers."""

    def ask() -> list[T]:
        return [a for r in s.get(key, timeout=WAIT_S) if (a := answer(r)) is not None]

    async with asyncio.timeout(WAIT_S):
        got: list[T] = []
        while not got:
            got = await asyncio.to_thread(ask)
    return got


UTIL = UtilityReport(
    "alpha", {"active": -1.5, "strategic": -3.0, "support": -2.0}, "support", "active", 0.0
)


def _util(active: float, robot: str = "alpha") -> UtilityReport:
    return dataclasses.replace(UTIL, robot=robot, utilities={**UTIL.utilities, "active": active})


def _active(node: TeamNode, robot: str = "alpha") -> float | None:
    mate = node.teammates().get(robot)
    return None if mate is None or mate.util is None else mate.util.utilities["active"]


async def _settle(a: TeamNode, b: TeamNode) -> None:
    """Wait until everything `a` sent `b` so far has landed: one marker after the rest (a
    zenoh link keeps the order), waited for."""
    a.publish_utilities(_util(-99.0))
    await wait_until(lambda: _active(b) == -99.0)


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
            assert mate.util is not None
            assert dataclasses.replace(mate.util, stamp_s=0.0) == UTIL  # stamped on arrival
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
        await _settle(a, b)  # no duplicate of the first still in flight when the clock moves
        clock.advance(0.3)
        mate = b.teammates()["alpha"]
        assert mate.util_age_s == pytest.approx(0.3, abs=0.06)
        assert mate.observation is None  # alpha sent no observation: none is invented
        clock.advance(0.25)
        assert b.teammates() == {}  # 0.55 s > stale_after_s: absent, not "current"
        assert b.status()["teammates"]["alpha"]["received"] >= 1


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

        await wait_until(received)
        await _settle(a, b)  # bravo last drained at 1000.0, nothing more on the way
        clock.advance(0.3)
        a.publish_utilities(_util(7.0))
        # Not a synchronisation (both outcomes are checked below): time for it to land in
        # the ring before the first read makes the first outcome the usual one.
        await asyncio.sleep(0.2)
        reads = 0

        def arrived() -> bool:
            nonlocal reads
            reads += 1
            mate = b.teammates()["alpha"]
            return mate.util is not None and mate.util.utilities["active"] == 7.0

        await wait_until(arrived)
        age = b.teammates()["alpha"].util_age_s
        assert age is not None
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
        await _settle(a, b)
        before = b.status()["teammates"]["alpha"]
        for i in range(1, 21):
            a.publish_utilities(_util(float(i)))
        # Not a synchronisation (the bound below holds whenever the read comes): time for
        # the 20 to land makes the ring overflow before the first read, the usual case.
        await asyncio.sleep(0.3)
        b.teammates()
        first = b.status()["teammates"]["alpha"]
        assert first["received_by_kind"]["util"] - before["received_by_kind"]["util"] <= 4

        def newest() -> bool:
            mate = b.teammates()["alpha"]
            return mate.util is not None and mate.util.utilities["active"] == 20.0

        await wait_until(newest)
        after = b.status()["teammates"]["alpha"]
    # Every one of the 20 is either received or counted lost (a gap in the sequence).
    got = after["received_by_kind"]["util"] - before["received_by_kind"]["util"]
    lost = after["lost_by_kind"].get("util", 0) - before["lost_by_kind"].get("util", 0)
    assert got + lost == 20


async def test_status_queryable_answers_with_the_provider_snapshot() -> None:
    port = free_port()
    async with running(make_node("alpha", net_config([loopback(port)]))) as a:
        a.set_status_provider(lambda: {"state": "playing", "overruns": 0})
        async with raw_session("watch", loopback(port)) as s:
            got = await ask_until_answered(
                s, STATUS_KEY, lambda r: None if r.ok is None else r.ok.payload.to_bytes()
            )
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

        def charlie_x() -> float | None:
            mate = b.teammates().get("charlie")
            obs = None if mate is None else mate.observation
            return None if obs is None else obs.pose.pose.x_m

        def probe() -> bool:
            s.put(keys.topic_key(TEAM, "charlie", "obs"), good(seq))
            return charlie_seq() > 0

        await wait_until(probe)
        # The probe's repeats (dropped: repeats of seq 0) have landed once a later message
        # from the same session has (one link keeps the order).
        s.put(keys.topic_key(TEAM, "charlie", "obs"), good(1))
        await wait_until(lambda: charlie_x() == 1.0)
        before = charlie_seq()
        repeats = b.status()["dropped"].get("out_of_order", 0)
        obs_key = keys.topic_key(TEAM, "charlie", "obs")
        util = encode(UtilMessage(Header("charlie", 0, t), _util(-1.5, "charlie")))
        bad: list[tuple[str, bytes]] = [
            (obs_key, b"\x00\x01garbage"),  # not msgpack
            (obs_key, msgpack.packb({"v": 9, "k": "obs"})),  # unknown version
            (
                obs_key,
                msgpack.packb({"v": SCHEMA_VERSION, "k": "obs", "src": "charlie"}),
            ),  # fields missing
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
        assert mate.link.lost == 8  # seq 1 -> 10: eight missing (loss is seen in the sequence)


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
            errors = await ask_until_answered(
                s, STATUS_KEY, lambda r: None if r.err is None else r.err.payload.to_string()
            )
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
        a.publish_utilities(UtilityReport("alpha", {"striker": 1.0}, None, None, 1.0))
        assert a.status()["unsendable"] == {"obs": 1, "util": 1}

        def good_arrives() -> bool:
            a.publish_observation(observation("alpha", 1.0, x_m=2.0))
            mate = b.teammates().get("alpha")
            return mate is not None and mate.observation is not None

        await wait_until(good_arrives)
        assert b.status()["dropped"] == {}


def _obs_x(node: TeamNode, robot: str) -> float | None:
    mate = node.teammates().get(robot)
    obs = None if mate is None else mate.observation
    return None if obs is None else obs.pose.pose.x_m


def _out_of_order(node: TeamNode) -> int:
    return int(node.status()["dropped"].get("out_of_order", 0))


async def test_a_forged_jump_ahead_silences_a_teammate_for_one_message_at_most() -> None:
    """Issue 17.2: one packet on alpha's key with seq = last + 999 (and alpha's epoch,
    copied from alpha's traffic) made every teammate drop alpha's genuine messages as
    out_of_order for ~100 s. Now alpha's second genuine message after it is taken."""
    port = free_port()
    a_cfg = net_config([loopback(port)])
    b_cfg = net_config([loopback(free_port())], [loopback(port)])
    obs_key = keys.topic_key(TEAM, "alpha", "obs")
    async with (
        running(make_node("alpha", a_cfg)) as a,
        running(make_node("bravo", b_cfg)) as b,
        raw_session("charlie", loopback(port)) as s,
    ):
        sniff = s.declare_subscriber(obs_key, zenoh.handlers.RingChannel(64))
        t = MonotonicClock().now_s()

        def heard() -> bool:
            a.publish_observation(observation("alpha", t, x_m=0.5))
            return _obs_x(b, "alpha") == 0.5

        await wait_until(heard)
        captured: list[bytes] = []

        def sniffed() -> bool:
            a.publish_observation(observation("alpha", t, x_m=0.5))
            while (sample := sniff.try_recv()) is not None:
                captured.append(sample.payload.to_bytes())
            return bool(captured)

        await wait_until(sniffed)
        forged = msgpack.unpackb(captured[-1])
        forged["seq"] += 999
        forged["pose"]["x_m"] = 9.5
        s.put(obs_key, msgpack.packb(forged, use_single_float=True))
        await wait_until(lambda: _obs_x(b, "alpha") == 9.5)  # taken: it is news

        # alpha goes on with its real sequence, one message at a time, each waited for.
        def handled(x_m: float, dropped_before: int) -> Callable[[], bool]:
            return lambda: _obs_x(b, "alpha") == x_m or _out_of_order(b) > dropped_before

        sent = 0
        for i in range(1, 4):
            dropped = _out_of_order(b)
            a.publish_observation(observation("alpha", t, x_m=float(i)))
            sent = i
            await wait_until(handled(float(i), dropped))
            if _obs_x(b, "alpha") == i:
                break
        assert sent <= 2  # the first one dropped at most, the second taken
        assert b.status()["teammates"]["alpha"]["resyncs"] == (sent == 2)


# 100 k junk messages in 10 s on one key lost 55-75 % of the genuine teammates' messages
# (issue 17.4); here as fast as one thread sends them, for FLOOD_CYCLES control cycles, at
# most FLOOD_MESSAGES.
FLOOD_MESSAGES = 300_000
FLOOD_CYCLES = 20
FLOOD_CYCLE_S = 0.1


@pytest.mark.parametrize("flooded", ["zulu/obs", "alpha/util"])
async def test_a_flood_on_one_key_does_not_push_the_teammates_data_out(flooded: str) -> None:
    """Issue 17.4: junk on one key (an intruder's, or one of a teammate's topics) must not
    starve the other keys: each teammate's topic has its own queue."""
    port = free_port()
    cfgs = {
        "bravo": net_config([loopback(port)]),
        "alpha": net_config([loopback(free_port())], [loopback(port)]),
        "charlie": net_config([loopback(free_port())], [loopback(port)]),
    }
    flood_key = f"csf/{TEAM}/{flooded}"
    async with (
        running(make_node("bravo", cfgs["bravo"])) as b,
        running(make_node("alpha", cfgs["alpha"])) as a,
        running(make_node("charlie", cfgs["charlie"])) as c,
        raw_session("goalie", loopback(port)) as s,
    ):
        t = MonotonicClock().now_s()

        def publish(x_m: float) -> None:
            for node in (a, c):
                node.publish_observation(observation(node.robot, t, x_m=x_m))

        def both_heard() -> bool:
            publish(0.25)
            return _obs_x(b, "alpha") == 0.25 and _obs_x(b, "charlie") == 0.25

        await wait_until(both_heard)
        publish(0.5)  # a marker after the rest: once it is in, nothing older is on the way
        await wait_until(lambda: _obs_x(b, "alpha") == 0.5 and _obs_x(b, "charlie") == 0.5)
        before = b.status()["teammates"]

        stop = threading.Event()
        flooded_n = 0

        def flood() -> None:
            nonlocal flooded_n
            junk = b"\x93junk"
            while flooded_n < FLOOD_MESSAGES and not stop.is_set():
                s.put(flood_key, junk)
                flooded_n += 1

        flooding = asyncio.create_task(asyncio.to_thread(flood))
        try:
            for cycle in range(FLOOD_CYCLES):  # the control loop: publish, read the team
                publish(1.0 + cycle)
                b.teammates()
                await asyncio.sleep(FLOOD_CYCLE_S)  # the cycle's period (not a synchronisation)
        finally:
            stop.set()
            await flooding
        publish(0.75)  # the marker again: every genuine message sent has landed
        await wait_until(lambda: _obs_x(b, "alpha") == 0.75 and _obs_x(b, "charlie") == 0.75)
        after = b.status()["teammates"]
    sent = FLOOD_CYCLES + 1  # the cycles' messages and the last marker
    assert flooded_n > 10 * sent  # a flood: far more junk than data
    for robot in ("alpha", "charlie"):
        got = after[robot]["received_by_kind"]["obs"] - before[robot]["received_by_kind"]["obs"]
        # None lost to the flood's key: each key has its queue (before: 7 and 18 of 21).
        # One is allowed to the machine: a loaded receiver may make a sender's congested
        # link drop (CongestionControl.DROP), which no queue of ours can help. Whether a
        # read during the flood finds a teammate's data fresh depends on the machine too
        # (a late loop sees old data as absent, as it should), so that is not checked here.
        assert got >= sent - 1, (robot, got, sent, flooded_n)

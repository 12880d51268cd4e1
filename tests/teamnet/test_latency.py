"""Each teammate's one-way latency from round trips (echoes in util), and the fused
ball moved back by it: on the in-memory bus in virtual time, and over zenoh on loopback."""

from __future__ import annotations

import asyncio
import json
import math
from collections.abc import AsyncIterator, Callable, Sequence
from contextlib import AsyncExitStack, asynccontextmanager
from pathlib import Path

import msgpack
import pytest

from csfd.clock import MonotonicClock, VirtualClock
from csfd.commands.team import format_table
from csfd.model.geometry import Point, Pose2D
from csfd.model.reports import UtilityReport
from csfd.model.world import BallEstimate, Observation, PoseEstimate
from csfd.modeling import fusion
from csfd.modeling.ball import roll
from teamnet import keys
from teamnet.errors import MessageError, TeamnetError
from teamnet.membus import LinkModel, MemoryNetwork
from teamnet.messages import (
    MAX_ECHOES,
    MAX_SEQ,
    MAX_T_MS,
    ROLES,
    Echo,
    Header,
    ObsMessage,
    StatusMessage,
    UtilMessage,
    decode,
    encode,
)
from teamnet.node import TeamNode
from teamnet.policy import MAX_HELD_MS, TeamTable, latency_from_round_trips
from tests.teamnet.helpers import (
    ROSTER,
    TEAM,
    base_config,
    free_port,
    loopback,
    make_node,
    net_config,
    observation,
    publish_forever,
    running,
    team_watch_once,
    wait_until,
)

PERIOD_S = 0.1
# A loopback latency estimate's bound, loaded machine included (see its test).
LOOPBACK_BOUND_S = 0.5
LATENCY_S, JITTER_S = 0.080, 0.010
# The estimate is half a low quantile of the round trips: within the jitter of the mean.
BOUND_S = JITTER_S
DECEL = fusion.DEFAULT_FUSION.rolling_decel_m_s2
ROLL_FROM_S = 3.0  # the ball lies still while the estimate forms, then rolls at 2 m/s


def util(robot: str, t: float) -> UtilityReport:
    return UtilityReport(robot, {"active": -1.0}, None, None, t)


START_S = 50.0


def true_ball(t: float) -> tuple[float, float, float, float]:
    return roll(-1.0, 0.5, 2.0, 0.0, max(0.0, t - START_S - ROLL_FROM_S), DECEL)


def sees_ball(robot: str, t: float) -> Observation:
    x, y, vx, vy = true_ball(t)
    ball = BallEstimate(Point(x, y), vx, vy, 0.02, t)
    return Observation(robot, PoseEstimate(Pose2D(0.0, 0.0, 0.0), 0.05, 0.02, t), ball, (), t)


@asynccontextmanager
async def pair(net: MemoryNetwork) -> AsyncIterator[tuple[TeamNode, TeamNode]]:
    cfg = base_config()
    async with AsyncExitStack() as stack:
        nodes = []
        for r in ("alpha", "bravo"):
            node = TeamNode.on_bus(net.bus(cfg.max_message_bytes), cfg, team=TEAM, robot=r,
                                   roster=ROSTER, clock=net.clock)  # fmt: skip
            nodes.append(await stack.enter_async_context(node))
        yield nodes[0], nodes[1]


def cycle(clock: VirtualClock, nodes: Sequence[TeamNode], bravo_sees: bool = False) -> None:
    now = clock.now_s()
    for node in nodes:
        obs = sees_ball(node.robot, now) if bravo_sees and node.robot == "bravo" else None
        node.publish_observation(obs or observation(node.robot, now))
        node.publish_utilities(util(node.robot, now))
    clock.advance(PERIOD_S)
    for node in nodes:
        node.service()


async def test_the_latency_estimate_finds_the_links_latency_and_places_a_rolling_ball() -> None:
    clock = VirtualClock(START_S)
    net = MemoryNetwork(clock, seed=3, link=LinkModel(latency_s=LATENCY_S, jitter_s=JITTER_S))
    async with pair(net) as (alpha, bravo):
        cycle(clock, (alpha, bravo))
        assert alpha.teammates()["bravo"].link.latency is None  # no round trip yet
        errors_measured: list[float] = []
        errors_stated: list[float] = []
        while clock.now_s() < START_S + ROLL_FROM_S + 1.0:
            cycle(clock, (alpha, bravo), bravo_sees=True)
            mate = alpha.teammates()["bravo"]
            latency = mate.link.latency
            if clock.now_s() < START_S + 2.0:
                continue
            # After two seconds of virtual time both ends know the link, and the status says so.
            assert latency is not None
            assert abs(latency.one_way_s - LATENCY_S) <= BOUND_S
            assert 0.0 < latency.sigma_s <= 2 * JITTER_S
            back = bravo.teammates()["alpha"].link.latency
            assert back is not None
            assert abs(back.one_way_s - LATENCY_S) <= BOUND_S
            if clock.now_s() < START_S + ROLL_FROM_S + 0.3:
                continue
            assert mate.observation is not None
            assert mate.observation.ball is not None
            balls = [("bravo", mate.observation.ball)]
            now = clock.now_s()
            flight = fusion.Flight(latency.one_way_s, latency.sigma_s)
            measured = fusion.step("alpha", None, balls, now, flights={"bravo": flight})
            stated = fusion.step("alpha", None, balls, now)
            x, y, _, _ = true_ball(now)
            for fused, errors in ((measured, errors_measured), (stated, errors_stated)):
                assert fused is not None
                p = fused.ball.position
                errors.append(math.hypot(p.x_m - x, p.y_m - y))
        status = alpha.status()["teammates"]
    assert abs(status["bravo"]["latency_ms"] - 1000 * LATENCY_S) <= 1000 * BOUND_S
    assert status["bravo"]["latency_sigma_ms"] > 0
    # The ball, rolling at about 2 m/s, 80 ms old on arrival: moved back by the measured
    # latency it is where it is; by the stated 30 ms it lags 50 ms of its roll (~9 cm).
    assert len(errors_measured) >= 5
    assert max(errors_measured) <= 0.03
    assert min(errors_stated) >= 0.06


# Three links of different latencies (each pair symmetric): each estimate is its own link's.
LINKS_S = {("alpha", "bravo"): 0.040, ("alpha", "charlie"): 0.120, ("bravo", "charlie"): 0.200}


async def test_each_teammates_estimate_lands_on_its_own_links_latency() -> None:
    clock = VirtualClock(START_S)
    links = {
        pair: LinkModel(latency_s=latency, jitter_s=JITTER_S)
        for (a, b), latency in LINKS_S.items()
        for pair in ((a, b), (b, a))
    }
    net = MemoryNetwork(clock, seed=5, link=LinkModel(latency_s=LATENCY_S, jitter_s=JITTER_S),
                        links=links)  # fmt: skip
    cfg = base_config()
    async with AsyncExitStack() as stack:
        nodes = [
            await stack.enter_async_context(
                TeamNode.on_bus(
                    net.bus(cfg.max_message_bytes, name=r),
                    cfg,
                    team=TEAM,
                    robot=r,
                    roster=ROSTER,
                    clock=clock,
                )
            )
            for r in ("alpha", "bravo", "charlie")
        ]
        while clock.now_s() < START_S + 3.0:
            cycle(clock, nodes)
        estimates = {
            (node.robot, mate): m.link.latency
            for node in nodes
            for mate, m in node.teammates().items()
        }
    assert len(estimates) == 6  # every node hears both others
    for (me, mate), latency in estimates.items():
        true_s = LINKS_S.get((me, mate)) or LINKS_S[(mate, me)]
        assert latency is not None, (me, mate)
        assert abs(latency.one_way_s - true_s) <= BOUND_S, (me, mate, latency)


def test_a_links_pair_must_be_two_buses_and_a_buses_name_unique() -> None:
    clock = VirtualClock()
    with pytest.raises(TeamnetError, match="two buses"):
        MemoryNetwork(clock, seed=1, links={("alpha", "alpha"): LinkModel()})
    net = MemoryNetwork(clock, seed=1)
    net.bus(600, name="alpha")
    with pytest.raises(TeamnetError, match="already"):
        net.bus(600, name="alpha")


async def test_forged_and_absurd_echoes_are_dropped_or_outvoted_and_the_message_kept() -> None:
    clock = VirtualClock(10.0)
    net = MemoryNetwork(clock, seed=4, link=LinkModel(latency_s=LATENCY_S, jitter_s=JITTER_S))
    async with pair(net) as (alpha, bravo):
        for _ in range(25):
            cycle(clock, (alpha, bravo))
        before = alpha.teammates()["bravo"].link.latency
        assert before is not None
        assert abs(before.one_way_s - LATENCY_S) <= BOUND_S
        forger = net.bus(4096)
        await forger.open()
        key = keys.topic_key(TEAM, "bravo", "util")
        bravo_epoch = bravo.status()["epoch"]
        now_ms = int(round(1000 * clock.now_s()))
        last_ms, older_ms = now_ms - 100, now_ms - 200  # alpha's last two cycles' t_ms
        arrives_ms = now_ms + 80  # about when the forger's messages reach alpha

        def faking(t_ms: int, round_trip_ms: int) -> int:
            """The held_ms that makes an echo of `t_ms` a round trip of `round_trip_ms`."""
            return arrives_ms - t_ms - round_trip_ms

        forged = [
            Echo("alpha", last_ms, -5),  # held < 0
            Echo("alpha", last_ms, MAX_HELD_MS + 1),  # held too long
            Echo("alpha", 123, 0),  # a stamp alpha never sent
            Echo("alpha", last_ms, faking(last_ms, -150)),  # a round trip < 0
            # Plausible but false: a round trip of 20 ms (the truth is 160 ms).
            Echo("alpha", older_ms, faking(older_ms, 20)),
        ]
        seq = MAX_SEQ - 10  # far ahead of bravo's: taken as news
        for echo in forged:
            header = Header("bravo", seq, clock.now_s(), bravo_epoch, (echo,))
            forger.publish(key, encode(UtilMessage(header, util("bravo", clock.now_s()))))
            seq += 1
        cycle(clock, (alpha, bravo))
        for _ in range(2):  # two more lies, a cycle apart: four of the 32 round trips kept
            now_ms = int(round(1000 * clock.now_s()))
            arrives_ms, older_ms = now_ms + 80, now_ms - 200
            lie = Echo("alpha", older_ms, faking(older_ms, 20))
            header = Header("bravo", seq, clock.now_s(), bravo_epoch, (lie,))
            forger.publish(key, encode(UtilMessage(header, util("bravo", clock.now_s()))))
            seq += 1
            cycle(clock, (alpha, bravo))
        for _ in range(3):
            cycle(clock, (alpha, bravo))
        st = alpha.status()
        after = alpha.teammates()["bravo"].link.latency
    assert st["echo_dropped"]["negative_held"] == 1
    assert st["echo_dropped"]["held_too_long"] == 1
    assert st["echo_dropped"]["not_our_stamp"] == 1
    assert st["echo_dropped"]["negative_round_trip"] == 1
    # The messages the absurd echoes came with were taken (their util is news).
    assert st["teammates"]["bravo"]["received_by_kind"]["util"] >= 25 + len(forged)
    assert after is not None
    assert abs(after.one_way_s - LATENCY_S) <= BOUND_S


def test_the_widest_echoes_fit_a_util_and_an_obs_carries_none() -> None:
    # A 32-character name, the widest utilities, and an echo for each of a roster's others
    # with 32-character names and stamps and holds as wide as the wire's.
    name = "r" * 32
    t = 2.0**40
    report = UtilityReport(name, dict.fromkeys(ROLES, -1000000.0), ROLES[0], ROLES[1], t)
    echoes = tuple(Echo(f"{i}" * 32, MAX_T_MS, MAX_T_MS) for i in range(MAX_ECHOES))
    data = encode(UtilMessage(Header(name, MAX_SEQ, t, 2**32 - 1, echoes), report))
    assert decode(data).header.echoes == echoes
    assert len(data) <= 600
    # Without echoes nothing is added to the wire (older messages keep their bytes).
    plain = encode(UtilMessage(Header("alpha", 1, 5.0), util("alpha", 5.0)))
    assert "echo" not in msgpack.unpackb(plain)
    with pytest.raises(MessageError, match="no echoes"):
        encode(ObsMessage(Header(name, 1, t, 1, echoes[:1]), sees_ball(name, t)))


def test_the_estimate_is_half_a_low_quantile_and_needs_a_few_round_trips() -> None:
    assert latency_from_round_trips([0.1] * 7) is None
    est = latency_from_round_trips([0.100] * 24 + [0.0] * 2 + [0.5] * 6)
    assert est is not None
    assert est.one_way_s == 0.050  # two lucky (or forged) and six queued do not move it
    assert est.samples == 32


async def test_two_zenoh_nodes_on_loopback_estimate_a_small_latency() -> None:
    port = free_port()
    a_cfg = net_config([loopback(port)])
    b_cfg = net_config([loopback(free_port())], [loopback(port)])
    clock = MonotonicClock()
    async with (
        running(make_node("alpha", a_cfg, clock)) as a,
        running(make_node("bravo", b_cfg, clock)) as b,
    ):
        # At the daemon's rate (wait_until polls every 10 ms): a node remembers its last
        # SENT_STAMPS_KEPT stamps, 6.4 s of a daemon's but only 0.64 s at 100 Hz, too
        # short for a round trip on a loaded machine.
        last_sent_s = -math.inf

        def both_estimate() -> bool:
            nonlocal last_sent_s
            if clock.now_s() - last_sent_s >= PERIOD_S:
                last_sent_s = clock.now_s()
                for node in (a, b):
                    node.publish_observation(observation(node.robot, clock.now_s()))
                    node.publish_utilities(util(node.robot, clock.now_s()))
            return all(
                (m := n.teammates().get(other)) is not None and m.link.latency is not None
                for n, other in ((a, "bravo"), (b, "alpha"))
            )

        await wait_until(both_estimate)
        for node, other in ((a, "bravo"), (b, "alpha")):
            latency = node.teammates()[other].link.latency
            assert latency is not None
            # Never negative, and loopback's flight plus the event loops' delays: on a loaded
            # machine those reach tens of ms, so the bound is LOOPBACK_BOUND_S (a mix-up of
            # the two clocks' stamps would be seconds off). The estimate's precision is
            # checked on the in-memory bus above.
            assert 0.0 <= latency.one_way_s <= LOOPBACK_BOUND_S
            assert node.status()["echo_dropped"] == {}


async def test_team_watch_shows_each_robots_latency_as_its_teammates_measure_it(
    tmp_path: Path,
) -> None:
    port = free_port()
    clock = MonotonicClock()
    a = make_node("alpha", net_config([loopback(free_port())], [loopback(port)],
                                      status_period_s=0.1), clock)  # fmt: skip
    b = make_node("bravo", net_config([loopback(port)], status_period_s=0.1), clock)
    # alpha's periodic status carries its link table, as the daemon's does.
    a.set_status_provider(lambda: {"devices": {"teamnet": a.status()}})

    def utils(node: TeamNode) -> Callable[[], None]:
        return lambda: node.publish_utilities(util(node.robot, clock.now_s()))

    async with a, b:
        tasks = [asyncio.create_task(n.run(), name=f"teamnet-{n.robot}") for n in (a, b)] + [
            asyncio.create_task(publish_forever(n, clock, 1.0, utils(n)), name="publish")
            for n in (a, b)
        ]
        try:
            await wait_until(lambda: "bravo" in a.teammates()
                             and a.teammates()["bravo"].link.latency is not None)  # fmt: skip
        except BaseException:
            for t in tasks:
                t.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
            raise
        code, out, err = await team_watch_once(tmp_path, [loopback(port)], tasks)
    assert code == 0, err.decode()
    snap = json.loads(out.splitlines()[-1])
    latency = snap["robots"]["bravo"]["latency_ms"]
    assert isinstance(latency, float)
    assert 0.0 <= latency <= LOOPBACK_BOUND_S * 1000.0  # as on loopback above
    assert snap["robots"]["alpha"]["latency_ms"] is None  # bravo's status does not say
    assert "lat ms" in format_table(snap).splitlines()[0]


def test_ring_stamps_time_round_trips_by_the_take_and_lead_the_data_delay() -> None:
    # The zenoh ring stamps a sample with the take before (a lower bound on its arrival):
    # round trips are timed by the take itself (never below the flight), and the data's
    # delay is the latency less the stamps' mean lead (half the interval between takes).
    table = TeamTable(team=TEAM, robot="alpha", roster=ROSTER, max_bytes=4096,
                      stale_after_s=1.0)  # fmt: skip
    key = keys.topic_key(TEAM, "bravo", "util")
    flight_s, take_every_s = 0.040, 0.100
    t = 100.0
    for seq in range(40):
        table.sent(t)  # ours at t, at bravo at t + flight, echoed by its next util at once
        bravo_t = 7.0 + seq * take_every_s  # bravo's clock: unrelated to ours
        echo = Echo("alpha", int(round(1000 * t)), 0)
        payload = encode(UtilMessage(Header("bravo", seq, bravo_t, 1, (echo,)), util("bravo", 0)))
        taken = t + 2 * flight_s + 0.03  # in the ring 30 ms before our take
        assert table.receive(key, payload, taken - take_every_s, taken) is not None
        t += take_every_s
    latency = table.peers["bravo"].latency
    assert latency is not None
    assert abs(latency.one_way_s - (flight_s + 0.015)) <= 0.001  # the take's wait, halved
    assert abs(latency.stamp_lead_s - take_every_s / 2) <= 1e-6
    assert abs(latency.data_delay_s - (flight_s + 0.015 - take_every_s / 2)) <= 0.001
    assert table.echo_dropped == {}


def test_an_echo_names_the_teammates_last_util_or_obs_not_its_status() -> None:
    """A teammate remembers the stamps of its obs and util, not of its status snapshots
    (which it sends a few ms after a util, once a second): an echo of the status's stamp
    would be dropped as not its own. Seen over loopback on a loaded machine."""
    table = TeamTable(team=TEAM, robot="alpha", roster=ROSTER, max_bytes=4096,
                      stale_after_s=1.0)  # fmt: skip
    util_at_s, status_at_s = 7.000, 7.006  # bravo's clock
    util_msg = UtilMessage(Header("bravo", 1, util_at_s, 1), util("bravo", util_at_s))
    status_msg = StatusMessage(Header("bravo", 1, status_at_s, 1), {"robot": "bravo"})
    assert table.receive(keys.topic_key(TEAM, "bravo", "util"), encode(util_msg), 100.0)
    assert table.receive(keys.topic_key(TEAM, "bravo", "status"), encode(status_msg), 100.01)
    (echo,) = table.echoes(100.05, MAX_ECHOES)
    assert echo.t_ms == 7000
    assert echo.held_ms == 50


def test_the_fast_path_decides_like_the_validators_on_every_change_of_an_echo() -> None:
    from tests.teamnet.test_messages import (
        _BOUND_VALUES,
        _DELETE,
        _paths,
        fast_path_decides_like_the_validators,
    )

    echoes = (Echo("bravo", 123456, 12), Echo("charlie", 99, 0))
    template = msgpack.unpackb(encode(UtilMessage(Header("alpha", 7, 5.0, 5, echoes),
                                                  util("alpha", 5.0))))  # fmt: skip
    values: list[object] = [*_BOUND_VALUES, -(2**63), None, True, "alpha", "x" * 40, [], {}]
    paths = [p for p in _paths(template) if p[0] == "echo"]
    assert len(paths) == 1 + 3 + 3 * len(echoes)  # the part, its columns, their cells
    for path in paths:
        for value in [*values, _DELETE]:
            fast_path_decides_like_the_validators(template, path, value)

"""The drivers and their simulators on one virtual clock, over in-memory lines.

The P2OS and LMS200 clients talk to their simulators through memory:// byte streams
(csfd.sim.device_hosts.MemoryHost) with the shipped timeouts; a VirtualClock with autojump moves
time whenever the event loop is idle. So every figure here is exact (no wall clock is read),
and the timeouts that must fire (a SIP timeout, a laser stall) fire in virtual time.
Every wait is bounded in virtual time (BOUND_S): a hang fails instead of blocking.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import itertools
import math
from collections.abc import AsyncIterator, Callable, Coroutine
from typing import Any, TypeVar

import pytest

from csfd.clock import VirtualClock
from csfd.sim.device_hosts import Faults, FaultySim, MemoryHost
from drivers.clock import sleep
from drivers.lms200.client import LinkState, Lms200Client
from drivers.lms200.codec import (
    AVAILABILITY_REALTIME_INDICES,
    Command,
    Mode,
    line_time_s,
    request,
)
from drivers.lms200.sim import FixedRanges, SimulatedLms200
from drivers.p2os.client import (
    ENABLE_TIMEOUT_S,
    MOTORS_OFF_WARN_S,
    PioneerClient,
)
from drivers.p2os.sim import FreeBody, PioneerSim, PioneerSimSettings
from drivers.simlink import DeviceSim
from tests.drivers.lms200.test_client import shipped_laser_config
from tests.drivers.p2os.test_client import config as pioneer_config

T = TypeVar("T")

# Virtual seconds any one wait may take before the test fails.
BOUND_S = 60.0


async def until(clock: VirtualClock, pred: Callable[[], bool], what: str) -> None:
    try:
        async with clock.timeout_at(clock.now_s() + BOUND_S):
            while not pred():
                await sleep(clock, 0.01)
    except TimeoutError:
        raise AssertionError(f"no {what} within {BOUND_S} virtual s") from None


@contextlib.asynccontextmanager
async def running(*coros: Coroutine[Any, Any, None]) -> AsyncIterator[list[asyncio.Task[None]]]:
    """The coroutines as tasks of one TaskGroup, cancelled one by one in reverse order when the
    block ends (a client shuts its device down while the simulator still answers)."""
    async with asyncio.TaskGroup() as tg:
        tasks = [tg.create_task(c) for c in coros]
        try:
            yield tasks
        finally:
            for t in reversed(tasks):
                t.cancel()
                await asyncio.wait([t])


def collect(items: AsyncIterator[T]) -> tuple[list[T], Coroutine[Any, Any, None]]:
    """A list that fills with `items`, and the coroutine that fills it (run it as a task)."""
    out: list[T] = []

    async def drain() -> None:
        async for item in items:
            out.append(item)

    return out, drain()


def laser_on_memory(clock: VirtualClock, device: DeviceSim) -> Lms200Client:
    """An LMS200 client with the shipped [laser] settings, on `device` over memory://."""
    host = MemoryHost(device)
    host.start()
    return Lms200Client(shipped_laser_config(), url=host.port_url, clock=clock)


async def test_pioneer_drives_by_virtual_time_and_its_sip_timeout_fires_in_it() -> None:
    clock = VirtualClock(1000.0, autojump=True)
    sim = PioneerSim(FreeBody(), PioneerSimSettings(), clock=clock)
    host = MemoryHost(sim)
    host.start()
    cfg = pioneer_config(host.port_url)
    client = PioneerClient(cfg, clock=clock)
    odometry, record = collect(client.odometry())
    async with running(sim.run(), client.run(), record) as (sim_task, _, _):
        await until(clock, lambda: client.connected, "connection")
        await until(clock, lambda: bool(client.latest and client.latest.motors_enabled), "motors")
        start_s = clock.now_s()
        while clock.now_s() < start_s + 10.0:
            client.set_velocity(0.3, 0.0)
            await sleep(clock, 0.1)
        await client.stop()
        await until(clock, lambda: client.latest is not None and not client.latest.moving, "stop")
        truth = sim.pose()
        latest = client.latest
        assert latest is not None
        # 10 s at 0.3 m/s; the ramps (2 m/s^2) lose 2.25 cm at the start and win them back
        # at the end; commands reach the robot within one 100 ms cycle.
        assert truth.x_m == pytest.approx(3.0, abs=0.05), truth
        assert latest.x_m == pytest.approx(truth.x_m, abs=0.002)
        # Every SIP in order, one per 100 ms cycle of virtual time, stamped on arrival.
        seqs = [o.seq for o in odometry]
        assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
        gaps = {round(b.stamp_s - a.stamp_s, 6) for a, b in itertools.pairwise(odometry)}
        assert gaps == {0.1}, gaps
        assert all(o.stamp_s >= 1000.0 for o in odometry)

        sim_task.cancel()  # the robot falls silent
        silent_s = clock.now_s()
        await until(clock, lambda: client.counters["sip_timeouts"] == 1, "SIP timeout")
        waited_s = clock.now_s() - silent_s
        # Judged on two passes of the writer (one keepalive apart), within the 10 ms poll.
        assert cfg.sip_timeout_s <= waited_s <= cfg.sip_timeout_s + 2 * cfg.keepalive_s + 0.011
        assert not client.connected


async def test_lms200_streams_in_virtual_time_and_a_stall_fires_in_it() -> None:
    clock = VirtualClock(autojump=True)
    config = shipped_laser_config()
    sim = SimulatedLms200(FixedRanges(2.0), range_noise_m=0.0, clock=clock)
    client = laser_on_memory(clock, sim)
    scans, record = collect(client.scans())
    async with running(sim.run(), client.run(), record):
        await until(clock, lambda: client.state == LinkState.STREAMING, "streaming")
        # The probe found it at 9600 and it now runs at the configured rate.
        assert sim.baud == config.baud == 500_000
        await until(clock, lambda: len(scans) >= 2, "two scans")
        first = len(scans)
        start_s = clock.now_s()
        await sleep(clock, 10.0)
        got = len(scans) - first
        period_s = sim.variant.scan_period_s
        # None lost, counted by sequence: one scan per period of virtual time.
        assert abs(got - 10.0 / period_s) <= 1, (got, 10.0 / period_s)
        counters = [s.scan_counter for s in scans]
        assert counters == list(range(1, len(scans) + 1))
        assert sim.counters.scans_lost_line_busy == 0
        # Stamps: the telegram's arrival minus its line time, one period apart.
        gaps = [b.stamp_s - a.stamp_s for a, b in itertools.pairwise(scans[first:])]
        assert all(abs(g - period_s) < 1e-6 for g in gaps), set(gaps)
        assert scans[-1].stamp_s <= clock.now_s()
        assert scans[-1].stamp_s >= start_s + 10.0 - period_s - line_time_s(732, 500_000)

        sim.hang(1.0)  # silent and deaf for a second of virtual time
        hung_at = clock.now_s()
        await until(clock, lambda: client.counters["stalls"] == 1, "stall")
        # Judged from the last scan's arrival (before the hang), within the 10 ms poll above.
        stall_s = max(config.stall_periods * client.expected_interval_s(), config.stall_min_s)
        waited_s = clock.now_s() - hung_at
        assert stall_s - period_s <= waited_s <= stall_s + 0.011, waited_s
        await until(clock, lambda: client.counters["initialisations"] == 2, "re-initialisation")
        before = len(scans)
        await until(clock, lambda: len(scans) > before + 10, "scans after the stall")
        assert client.counters["stalls"] == 1
    assert client.state == LinkState.STOPPED
    assert (sim.baud, sim.mode) == (9600, Mode.ON_REQUEST)  # shut down cleanly, back at 9600


async def test_a_square_in_virtual_time_has_equal_sides() -> None:
    # The pty version of this drive (tests/drivers/p2os/test_client.py) depends on how long
    # the loop really drove; here the commands last exactly as long in every run.
    clock = VirtualClock(autojump=True)
    body = FreeBody()
    sim = PioneerSim(body, PioneerSimSettings(), clock=clock)
    host = MemoryHost(sim)
    host.start()
    client = PioneerClient(pioneer_config(host.port_url), clock=clock)

    async def drive(v_m_s: float, omega_rad_s: float, seconds: float) -> None:
        end_s = clock.now_s() + seconds
        while clock.now_s() < end_s:
            client.set_velocity(v_m_s, omega_rad_s)
            await sleep(clock, 0.05)

    async with running(sim.run(), client.run()):
        await until(clock, lambda: bool(client.latest and client.latest.motors_enabled), "motors")
        corners = []
        for _ in range(4):
            await drive(0.8, 0.0, 0.6)
            await drive(0.0, 2.6, 0.6)
            await drive(0.0, 0.0, 0.3)  # settle: the next SIP shows the corner at rest
            assert client.latest is not None
            corners.append((client.latest.x_m, client.latest.y_m))
        truth = body.pose()
    # From corner to corner (each reached by the same straight, the same braking arc into the
    # turn and the same turn), the sides are equal; the first side, from a standing start at
    # the origin, has no arc before it.
    sides = [math.dist(a, b) for a, b in itertools.pairwise(corners)]
    assert max(sides) - min(sides) < 0.002, sides
    assert min(sides) > 0.3, sides
    assert (client.latest.x_m, client.latest.y_m) == pytest.approx(  # type: ignore[union-attr]
        (truth.x_m, truth.y_m), abs=0.002
    )


async def test_lms200_copes_with_the_readme_faults_byte_at_a_time() -> None:
    # Issue 18.8: `csfd sim-device lms200 --bit-flip-prob 1e-4 --garbage-prob 0.2
    # --byte-at-a-time` never gave a scan: bytes came 1.04 ms apart whatever the line's
    # rate, so at 500 kbaud the laser's output queued up without end behind the answers.
    clock = VirtualClock(autojump=True)
    sim = SimulatedLms200(FixedRanges(2.0), clock=clock)
    faults = Faults(bit_flip_prob=1e-4, garbage_burst_prob=0.2, byte_at_a_time=True, seed=7)
    faulty = FaultySim(sim, faults, clock)
    client = laser_on_memory(clock, faulty)
    scans, record = collect(client.scans())
    async with running(sim.run(), client.run(), record):
        await until(clock, lambda: client.state == LinkState.STREAMING, "streaming")
        before = len(scans)
        await sleep(clock, 2.0)
        got = len(scans) - before
        # Every B0 that the flips and the garbage spared: most of the 75 scans.
        assert got > 0.8 * 2.0 / sim.variant.scan_period_s, got
        assert faulty.injected["garbage"] > 0
        assert client.status()["framer"]["dropped_bytes"] > 0
    await faulty.close()
    assert client.counters["init_failures"] == 0
    assert (sim.baud, sim.mode) == (9600, Mode.ON_REQUEST)  # the stop got through too


def streaming_rig(clock: VirtualClock, **sim_options: Any) -> tuple[SimulatedLms200, Lms200Client]:
    sim = SimulatedLms200(FixedRanges(2.0), range_noise_m=0.0, clock=clock, **sim_options)
    raw = bytearray(sim.config.raw)
    raw[4] |= AVAILABILITY_REALTIME_INDICES  # the LMS numbers its scans: losses show
    sim.config = dataclasses.replace(sim.config, raw=bytes(raw))
    return sim, laser_on_memory(clock, sim)


async def test_a_b0_cut_by_a_request_costs_the_driver_at_most_the_next_scan() -> None:
    # Issue 17.11: a request mid-stream cuts the B0 on the line (the manual's behaviour, the
    # simulator's default). Here another host's 31h lands in the middle of a scan: the cut
    # telegram's false length swallows ACK, B1 and the start of the next B0, and the CRC
    # check then finds the telegrams inside it: the driver is back within one telegram.
    clock = VirtualClock(autojump=True)
    sim, client = streaming_rig(clock)
    scans, record = collect(client.scans())
    async with running(sim.run(), client.run(), record):
        await until(clock, lambda: len(scans) >= 5, "five scans")
        for _ in range(5):
            # Half way through the next B0 (14.6 ms on the line at 500 kbaud).
            assert sim.next_scan_at_s is not None
            await clock.sleep_until(sim.next_scan_at_s + 0.007)
            sim.feed(request(Command.STATUS).to_bytes())
            await sleep(clock, 0.2)
        assert sim.counters.scans_truncated == 5
        indices = [s.device_scan_index for s in scans]
        gaps = [(b - a) % 256 for a, b in itertools.pairwise(indices)]  # type: ignore[operator]
        # Each cut loses the cut scan, and only it: the next B0 is decoded.
        assert sorted(gaps) == [1] * (len(gaps) - 5) + [2] * 5, gaps
        assert client.counters["stalls"] == 0
        assert client.counters["initialisations"] == 1


@pytest.mark.parametrize("interrupt", [True, False])
async def test_stopping_mid_scan_gets_its_answer_either_way(interrupt: bool) -> None:
    # The driver's own 20 25h on shutdown lands mid-B0: cut (the manual) or finished first
    # (the option); either way the answer is found without a retry.
    clock = VirtualClock(autojump=True)
    sim, client = streaming_rig(clock, interrupt_on_request=interrupt)
    async with running(sim.run(), client.run()) as (_, client_task):
        await until(clock, lambda: client.counters["scans"] >= 3, "three scans")
        assert sim.next_scan_at_s is not None
        await clock.sleep_until(sim.next_scan_at_s + 0.007)  # half way through its B0
        client_task.cancel()
        await asyncio.wait([client_task])
    assert (sim.baud, sim.mode) == (9600, Mode.ON_REQUEST)
    assert client.counters["retries"] == client.counters["timeouts"] == 0
    assert sim.counters.scans_truncated == (1 if interrupt else 0)


@pytest.mark.parametrize("seed", range(6))
async def test_p2os_syncs_at_once_through_garbage_bursts(seed: int) -> None:
    # Issue 17.14: with `--garbage-prob 0.3` (bursts that start with FA FB, both ways) the
    # link did not sync in 40 s for some seeds: a false header held the one packet a sync
    # step waits for, on either side, until the next attempt sent more bytes.
    clock = VirtualClock(autojump=True)
    sim = PioneerSim(FreeBody(), PioneerSimSettings(), clock=clock)
    faults = Faults(garbage_burst_prob=0.3, garbage_prefix=b"\xfa\xfb", seed=seed)
    faulty = FaultySim(sim, faults, clock)
    host = MemoryHost(faulty)
    host.start()
    client = PioneerClient(pioneer_config(host.port_url), clock=clock)
    async with running(sim.run(), client.run()):
        await until(clock, lambda: client.connected, "connection")
        connected_s = clock.now_s()
        await sleep(clock, 5.0)
        assert client.motors_on
        assert client.counters["motors_off_warnings"] == 0  # they came on: no false alarm
    await faulty.close()
    assert connected_s < 2.0, connected_s
    assert faulty.injected["garbage"] > 0
    assert client.counters["connects"] == 1


async def test_motors_that_stay_off_are_reported_once(caplog: pytest.LogCaptureFixture) -> None:
    clock = VirtualClock(autojump=True)
    sim = PioneerSim(FreeBody(), PioneerSimSettings(motor_switch_on=False), clock=clock)
    host = MemoryHost(sim)
    host.start()
    client = PioneerClient(pioneer_config(host.port_url), clock=clock)
    async with running(sim.run(), client.run()):
        await until(clock, lambda: client.connected, "connection")
        # Connected once the handshake has tried ENABLE for ENABLE_TIMEOUT_S.
        enabled_s = clock.now_s() - ENABLE_TIMEOUT_S
        await clock.sleep_until(enabled_s + MOTORS_OFF_WARN_S - 0.2)
        assert client.counters["motors_off_warnings"] == 0  # not yet: SIPs may be lost
        await clock.sleep_until(enabled_s + MOTORS_OFF_WARN_S + 5.0)
        assert client.counters["motors_off_warnings"] == 1  # once, not every cycle
        assert not client.motors_on
    warnings = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert len([w for w in warnings if "motors still off" in w]) == 1, warnings

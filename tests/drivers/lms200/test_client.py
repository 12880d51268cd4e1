"""The LMS200 client against the simulated LMS200 over real pseudo-terminals (pyserial-asyncio)
and TCP: probing, baud switching, configuration, scans, stalls, power cycles, line faults,
unplugging, and the clean shutdown back to 9600 baud."""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import itertools
import math
import time
import tomllib
from collections.abc import AsyncIterator, Callable
from pathlib import Path

import numpy as np
import pytest

from csfd.config import build_section
from csfd.sim.device_hosts import Faults, FaultySim, PtyHost, TcpHost
from drivers.lms200.client import LinkState, Lms200Client
from drivers.lms200.codec import (
    AVAILABILITY_REALTIME_INDICES,
    Mode,
    Units,
    Variant,
    select_mode,
    set_baud,
)
from drivers.lms200.config import LaserConfig
from drivers.lms200.scan import Scan
from drivers.lms200.sim import FixedRanges, SimulatedLms200
from drivers.transport import PortUrlError
from tests.conftest import ETC
from tests.drivers.threaded import device_in_another_thread

# Every wait in these tests is bounded by this (a hang fails the test instead of blocking it).
WAIT_S = 10.0
RANGE_M = 2.0


def shipped_laser_config() -> LaserConfig:
    """The [laser] section of etc/defaults.toml (built alone: other sections are not ours)."""
    path = ETC / "defaults.toml"
    section = tomllib.loads(path.read_text())["laser"]
    config: LaserConfig = build_section(LaserConfig, section, str(path))
    return config


@pytest.fixture
def config() -> LaserConfig:
    """The shipped [laser] defaults, with timeouts shortened for a local pty."""
    return dataclasses.replace(
        shipped_laser_config(),
        probe_timeout_s=0.1,
        reply_timeout_s=0.3,
        mode_timeout_s=0.5,
        baud_settle_s=0.005,
        stall_min_s=0.1,
        reconnect_initial_s=0.02,
        reconnect_max_s=0.2,
        shutdown_timeout_s=0.3,
    )


def make_sim(**kw: object) -> SimulatedLms200:
    return SimulatedLms200(FixedRanges(RANGE_M), **kw)  # type: ignore[arg-type]


async def until(pred: Callable[[], bool], what: str, timeout_s: float = WAIT_S) -> None:
    try:
        async with asyncio.timeout(timeout_s):
            while not pred():  # noqa: ASYNC110 - counters have no events to await
                await asyncio.sleep(0.01)
    except TimeoutError:
        raise AssertionError(f"timed out waiting for {what}") from None


async def take(client: Lms200Client, n: int) -> list[Scan]:
    out: list[Scan] = []
    async with asyncio.timeout(WAIT_S):
        async for scan in client.scans():
            out.append(scan)
            if len(out) == n:
                break
    return out


@contextlib.asynccontextmanager
async def sim_task(sim: SimulatedLms200) -> AsyncIterator[None]:
    task = asyncio.create_task(sim.run(), name="sim-lms200")
    try:
        yield
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task


@contextlib.asynccontextmanager
async def client_task(config: LaserConfig, url: str) -> AsyncIterator[Lms200Client]:
    client = Lms200Client(config, url=url)
    task = asyncio.create_task(client.run(), name="lms200")
    try:
        yield client
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            async with asyncio.timeout(WAIT_S):
                await task
    # Not in `finally`: a failure inside the block must not be masked by this one.
    assert client.state == LinkState.STOPPED


@contextlib.asynccontextmanager
async def on_pty(
    sim: SimulatedLms200, faults: Faults | None = None
) -> AsyncIterator[tuple[PtyHost, FaultySim | None]]:
    faulty = FaultySim(sim, faults) if faults is not None else None
    try:
        async with PtyHost(faulty or sim) as host, sim_task(sim):
            yield host, faulty
    finally:
        if faulty is not None:
            await faulty.close()


def assert_good_scan(scan: Scan) -> None:
    assert len(scan.range_m) == 361
    assert scan.variant == Variant(180, 50)
    assert scan.units == Units.MM
    assert scan.angle_rad[0] == pytest.approx(-math.pi / 2)
    assert scan.angle_rad[180] == pytest.approx(0.0)
    assert np.nanmedian(scan.range_m) == pytest.approx(RANGE_M, abs=0.01)
    assert scan.status == 0x10


@pytest.mark.parametrize("start_baud", [9600, 19200, 38400, 500000])
async def test_initialises_from_each_starting_rate_and_shuts_down_to_9600(
    config: LaserConfig, start_baud: int
) -> None:
    sim = make_sim()
    async with on_pty(sim) as (host, _):
        sim.baud = start_baud  # left there by an earlier run, not power-cycled since
        async with client_task(config, host.port_url) as client:
            scans = await take(client, 5)
            for s in scans:
                assert_good_scan(s)
            assert [s.scan_counter for s in scans] == [1, 2, 3, 4, 5]
            assert client.info is not None
            assert client.info.found_baud == start_baud
            assert sim.baud == 500000
            assert sim.mode == Mode.CONTINUOUS_ALL
            status = client.status()
            assert status["state"] == "streaming"
            assert status["baud"] == 500000
            assert status["device"]["type"] == "LMS200;30106"
            assert status["power_cycles_detected"] == 0
        # Shut down: output stopped and the laser back at its power-on rate.
        assert sim.baud == 9600
        assert sim.mode == Mode.ON_REQUEST
        sent = sim.counters.scans_sent
        await asyncio.sleep(0.1)
        assert sim.counters.scans_sent == sent


async def test_sets_variant_and_units_and_writes_eeprom_only_when_it_differs(
    config: LaserConfig,
) -> None:
    sim = make_sim(power_on_variant=Variant(100, 100), units=Units.CM)
    async with on_pty(sim) as (host, _):
        async with client_task(config, host.port_url) as client:
            assert_good_scan((await take(client, 2))[-1])
            assert client.info is not None
            assert client.info.eeprom_written
        assert sim.variant == Variant(180, 50)
        assert sim.config.units == Units.MM
        assert sim.counters.eeprom_writes == 1
        # The next start finds the block right: no second EEPROM write.
        async with client_task(config, host.port_url) as client:
            assert_good_scan((await take(client, 2))[-1])
            assert client.info is not None
            assert not client.info.eeprom_written
        assert sim.counters.eeprom_writes == 1


async def test_every_scan_arrives_at_37_5_per_second(config: LaserConfig) -> None:
    sim = make_sim()
    raw = bytearray(sim.config.raw)
    raw[4] |= AVAILABILITY_REALTIME_INDICES  # the LMS numbers its scans: losses would show
    sim.config = dataclasses.replace(sim.config, raw=bytes(raw))
    async with on_pty(sim) as (host, _), client_task(config, host.port_url) as client:
        await take(client, 1)
        scans = await take(client, 60)
    indices = [s.device_scan_index for s in scans]
    assert all(i is not None for i in indices)
    gaps = {(b - a) % 256 for a, b in zip(indices, indices[1:], strict=False)}  # type: ignore[operator]
    assert gaps == {1}, "a scan was lost"
    assert sim.counters.scans_lost_line_busy == 0
    assert client.counters["decode_errors"] == 0
    assert client.status()["framer"]["crc_errors"] == 0
    # Counted by sequence, not by wall-clock stamps (a loaded machine delays the stamps, not
    # the scans); the rate itself is exact in virtual time (tests/drivers/test_virtual_time.py).
    stamps = [s.stamp_s for s in scans]
    assert stamps == sorted(stamps)


async def test_a_slow_rate_carries_fewer_scans(config: LaserConfig) -> None:
    slow = dataclasses.replace(config, baud=38400)
    sim = make_sim()
    async with on_pty(sim) as (host, _), client_task(slow, host.port_url) as client:
        await take(client, 5)
        assert sim.baud == 38400
        assert client.expected_interval_s() == pytest.approx(8 / 37.5)
        # A B0 takes 7.1 scan periods at 38400 baud: the simulator, on its own schedule of
        # scan times (not the event loop's), carries one scan in 8 and loses the other 7.
        c = sim.counters
        assert c.scans_sent >= 5
        assert abs(c.scans_lost_line_busy - 7 * c.scans_sent) <= 7, (c.scans_lost_line_busy, c)


async def test_power_cycle_mid_stream_is_detected_and_recovered(config: LaserConfig) -> None:
    sim = make_sim()
    async with on_pty(sim) as (host, _), client_task(config, host.port_url) as client:
        await take(client, 3)
        sim.power_cycle(off_s=0.05)
        await until(lambda: client.counters["initialisations"] == 2, "re-initialisation")
        scans = await take(client, 3)
        assert_good_scan(scans[-1])
        assert client.counters["power_cycles_detected"] == 1
        assert client.info is not None
        assert client.info.found_baud == 9600
        assert sim.baud == 500000


async def test_long_power_cycle_backs_off_and_recovers(config: LaserConfig) -> None:
    sim = make_sim()
    async with on_pty(sim) as (host, _), client_task(config, host.port_url) as client:
        await take(client, 2)
        sim.power_cycle(off_s=0.3, boot_s=0.4)  # silent longer than a whole probe round
        await until(lambda: client.counters["initialisations"] == 2, "re-initialisation")
        assert client.counters["init_failures"] >= 1
        assert_good_scan((await take(client, 2))[-1])


async def test_stall_is_detected_and_the_laser_reinitialised(config: LaserConfig) -> None:
    sim = make_sim()
    async with on_pty(sim) as (host, _), client_task(config, host.port_url) as client:
        await take(client, 3)
        sim.hang(0.25)
        await until(lambda: client.counters["initialisations"] == 2, "re-initialisation")
        assert_good_scan((await take(client, 2))[-1])
        assert client.counters["stalls"] == 1
        assert client.counters["power_cycles_detected"] == 0
        assert client.info is not None
        assert client.info.found_baud == 500000  # it never lost its rate


async def test_garbage_and_crc_errors_are_counted_and_survived(config: LaserConfig) -> None:
    faults = Faults(bit_flip_prob=2e-4, garbage_burst_prob=0.3, to_device=False, seed=4)
    sim = make_sim()
    async with on_pty(sim, faults) as (host, faulty), client_task(config, host.port_url) as client:
        scans = await take(client, 40)
        for s in scans:
            assert_good_scan(s)
        framer = client.status()["framer"]
        assert faulty is not None
        assert faulty.injected["flipped"] > 0
        assert faulty.injected["garbage"] > 0
        assert framer["crc_errors"] > 0
        assert framer["dropped_bytes"] > 0


async def test_corrupted_requests_are_nakked_and_resent(config: LaserConfig) -> None:
    faults = Faults(bit_flip_prob=0.03, to_client=False, seed=1)
    sim = make_sim(power_on_variant=Variant(100, 100), units=Units.CM)  # more requests
    many = dataclasses.replace(config, retries=8, reply_timeout_s=0.1, mode_timeout_s=0.1)
    async with on_pty(sim, faults) as (host, _), client_task(many, host.port_url) as client:
        assert_good_scan((await take(client, 2))[-1])
        assert sim.counters.naks > 0
        assert client.counters["naks"] > 0
        assert client.counters["retries"] > 0


async def test_scans_delivered_one_byte_at_a_time(config: LaserConfig) -> None:
    # The README's example (issue 18.8): one byte per os.write, each one byte time of the
    # line's current rate after the last (1.04 ms at 9600 baud, 20 us at 500 kbaud), with
    # flipped bits and garbage bursts; it used to pace every rate at 9600 and fall behind.
    faults = Faults(bit_flip_prob=1e-4, garbage_burst_prob=0.2, byte_at_a_time=True, seed=2)
    sim = make_sim()
    async with on_pty(sim, faults) as (host, _), client_task(config, host.port_url) as client:
        for s in await take(client, 3):
            assert_good_scan(s)
        assert client.counters["init_failures"] == 0


async def test_unplugged_device_is_reconnected(config: LaserConfig) -> None:
    sim = make_sim()
    async with on_pty(sim) as (host, _), client_task(config, host.port_url) as client:
        await take(client, 2)
        host.unplug()
        await until(lambda: client.counters["disconnects"] == 1, "the disconnect")
        await until(lambda: client.counters["connect_failures"] >= 2, "reconnect attempts")
        assert client.status()["state"] in ("connecting", "backoff")
        host.replug()
        await until(lambda: client.counters["initialisations"] == 2, "re-initialisation")
        assert_good_scan((await take(client, 2))[-1])
        # The laser kept its rate (only the cable went): found at 500k, no power cycle.
        assert client.info is not None
        assert client.info.found_baud == 500000
        assert client.counters["power_cycles_detected"] == 0


async def test_device_absent_at_start_is_waited_for(config: LaserConfig, tmp_path: Path) -> None:
    sim = make_sim()
    host = PtyHost(sim, link_path=tmp_path / "lms200")
    async with client_task(config, host.port_url) as client:
        await until(lambda: client.counters["connect_failures"] >= 2, "connect attempts")
        assert client.latest is None
        async with host, sim_task(sim):
            assert_good_scan((await take(client, 2))[-1])


async def test_over_tcp(config: LaserConfig) -> None:
    sim = make_sim()
    async with TcpHost(sim) as host, sim_task(sim), client_task(config, host.port_url) as client:
        scans = await take(client, 5)
        assert_good_scan(scans[-1])
        assert client.latest is scans[-1]


async def test_wrong_password_is_reported_and_retried_without_crashing(
    config: LaserConfig,
) -> None:
    bad = dataclasses.replace(config, password="NOT_SICK")
    sim = make_sim(power_on_variant=Variant(100, 100))  # needs installation mode
    async with on_pty(sim) as (host, _), client_task(bad, host.port_url) as client:
        await until(lambda: client.counters["init_failures"] >= 2, "two failed attempts")
        assert "WRONG_PASSWORD" in client.last_error
        assert client.latest is None
        assert sim.variant == Variant(100, 100)


async def test_slow_consumer_loses_the_oldest_scans_counted(config: LaserConfig) -> None:
    sim = make_sim()
    async with on_pty(sim) as (host, _), client_task(config, host.port_url) as client:
        scans = client.scans()
        first = await anext(scans)
        await until(lambda: client.counters["scans"] >= first.scan_counter + 20, "20 scans")
        nxt = await anext(scans)
        await scans.aclose()
        assert nxt.scan_counter > first.scan_counter + 1
        assert client.counters["scans_dropped_slow_consumer"] > 0


async def test_shutdown_mid_scan_at_9600_survives_the_truncated_telegram(
    config: LaserConfig,
) -> None:
    slow = dataclasses.replace(config, baud=9600)  # 763 ms per B0: the stop lands mid-scan
    sim = make_sim()
    async with on_pty(sim) as (host, _):
        async with client_task(slow, host.port_url) as client:
            await take(client, 1)
            await asyncio.sleep(0.2)
        assert sim.counters.scans_truncated >= 1
        assert client.counters["partials_abandoned"] >= 1
        assert sim.mode == Mode.ON_REQUEST
        assert sim.baud == 9600


@pytest.mark.parametrize("baud", [9600, 500000])
async def test_laser_still_streaming_when_the_driver_starts(config: LaserConfig, baud: int) -> None:
    # A previous driver died without stopping it (protocols.md 7.2 item 2): B0s arrive during
    # probing (garbled at the wrong rates) and configuration.
    sim = make_sim()
    async with on_pty(sim) as (host, _):
        await until(lambda: sim.ready, "the laser booted")
        sim.line_settings_changed(None)
        if baud != 9600:
            sim.feed(set_baud(baud).to_bytes())
        sim.feed(select_mode(Mode.CONTINUOUS_ALL).to_bytes())
        await until(lambda: sim.counters.scans_sent > 0, "the laser streaming")
        async with client_task(config, host.port_url) as client:
            assert_good_scan((await take(client, 3))[-1])
            assert client.info is not None
            assert client.info.found_baud == baud


def test_a_bad_port_url_is_refused_at_construction(config: LaserConfig) -> None:
    with pytest.raises(PortUrlError):
        Lms200Client(config)  # the shipped default port is empty: set per robot
    with pytest.raises(PortUrlError):
        Lms200Client(config, url="tcp:nowhere")


async def test_scans_iteration_ends_when_the_client_stops(config: LaserConfig) -> None:
    sim = make_sim()
    async with on_pty(sim) as (host, _):
        client = Lms200Client(config, url=host.port_url)
        task = asyncio.create_task(client.run(), name="lms200")
        seen: list[Scan] = []

        async def consume() -> None:
            async for scan in client.scans():
                seen.append(scan)

        consumer = asyncio.create_task(consume(), name="consumer")
        await until(lambda: len(seen) >= 2, "two scans")
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            async with asyncio.timeout(WAIT_S):
                await task
        async with asyncio.timeout(WAIT_S):
            await consumer  # ended by itself
        assert [s async for s in client.scans()] == []


async def test_a_late_event_loop_is_not_taken_for_a_stalled_laser(
    config: LaserConfig, tmp_path: Path
) -> None:
    # Issue 17.8: on a loaded machine the daemon's own loop runs late; the scans meanwhile
    # wait on the port. Five times the loop is held for 0.4 s (stall threshold: 0.1 s).
    with device_in_another_thread(make_sim, tmp_path / "tty"):
        async with client_task(config, str(tmp_path / "tty")) as client:
            scans = await take(client, 3)
            for _ in range(5):
                time.sleep(0.4)  # noqa: ASYNC251 - the point: this task holds the event loop
                scans += await take(client, 3)
            assert client.counters["stalls"] == 0
            assert client.counters["initialisations"] == 1
    # Scans read together after a hold are not stamped alike: the port gives one arrival
    # stamp per chunk, and the client spaces the telegrams of a chunk back by their line
    # times, never before the scan ahead of them: the stamps stay in order.
    gaps = [b.stamp_s - a.stamp_s for a, b in itertools.pairwise(scans)]
    assert min(gaps) > 0, gaps


async def test_an_absent_laser_is_logged_at_once_and_once(
    config: LaserConfig, caplog: pytest.LogCaptureFixture
) -> None:
    absent = dataclasses.replace(config, reconnect_initial_s=0.01, reconnect_max_s=0.05)
    client = Lms200Client(absent, url="/nonexistent/tty")
    with caplog.at_level("DEBUG", logger="drivers.lms200.client"):
        async with asyncio.TaskGroup() as tg:
            task = tg.create_task(client.run())
            async with asyncio.timeout(WAIT_S):
                while client.status()["connect_failures"] < 4:  # noqa: ASYNC110
                    await asyncio.sleep(0.02)
            task.cancel()
    warnings = [r for r in caplog.records if r.levelname == "WARNING"]
    assert len(warnings) == 1
    assert "cannot open" in warnings[0].getMessage()

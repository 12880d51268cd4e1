"""The real client against the simulated Pioneer over a real pty (pyserial-asyncio) and TCP."""

from __future__ import annotations

import asyncio
import dataclasses
import itertools
import math
import time
import tomllib
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

import pytest

from csfd.sim.device_hosts import Faults, FaultySim, PtyHost, TcpHost
from drivers.errors import DeviceUnavailable
from drivers.p2os.client import LinkState, Odometry, PioneerClient
from drivers.p2os.codec import Identity
from drivers.p2os.config import PioneerConfig, PioneerSimConfig
from drivers.p2os.models import params_for
from drivers.p2os.sim import FreeBody, PioneerSim, PioneerSimSettings, SimPose, SimState
from drivers.simlink import DeviceSim
from tests.drivers.clocks import OffsetClock
from tests.drivers.threaded import device_in_another_thread

VECTORS = Path(__file__).resolve().parents[2] / "vectors" / "p2os.toml"
CONNECT_S = 5.0  # bound on waiting for a connection in these tests
STEP_S = 5.0  # bound on any other single wait


def config(port: str = "", **changes: Any) -> PioneerConfig:
    base = PioneerConfig(
        port=port, model="p2dx", baudrate=9600, max_v_m_s=1.0, max_omega_rad_s=3.0,
        accel_m_s2=2.0, decel_m_s2=2.0, rot_accel_rad_s2=10.0, rot_decel_rad_s2=10.0,
        kicker_bit=2, kick_pulse_s=0.25, flipper_bit=3, ball_sensor_bit=0,
        ball_sensor_active_low=True, command_timeout_s=2.0, keepalive_s=0.1,
        sip_timeout_s=1.0, reconnect_initial_s=0.05, reconnect_max_s=0.4,
        counter_unwrap="mod4096",
        sim=PioneerSimConfig(sip_cycle_s=0.1, watchdog_s=2.0, counter_modulus=32768,
                             battery_v=12.5, start_open=False),
    )  # fmt: skip
    return dataclasses.replace(base, **changes)


DEFAULT = PioneerSimSettings()


class Rig:
    def __init__(
        self,
        sim: PioneerSim,
        host: PtyHost | TcpHost,
        client: PioneerClient,
        run_task: asyncio.Task[None],
    ) -> None:
        self.sim, self.host, self.client = sim, host, client
        self._run_task = run_task

    async def stop_client(self) -> None:
        """Cancel the client's run() (its shutdown path) and wait, bounded, until it ends."""
        self._run_task.cancel()
        async with asyncio.timeout(STEP_S):
            await asyncio.wait([self._run_task])


@asynccontextmanager
async def rig(
    settings: PioneerSimSettings = DEFAULT,
    wrap: Callable[[PioneerSim], DeviceSim] = lambda s: s,
    body: FreeBody | None = None,
    host_type: type[PtyHost] | type[TcpHost] = PtyHost,
    **cfg: Any,
) -> AsyncIterator[Rig]:
    sim = PioneerSim(body or FreeBody(SimPose(1.0, -0.5, 0.0)), settings)
    device = wrap(sim)
    async with host_type(device) as host:
        async with asyncio.TaskGroup() as tg:
            client = PioneerClient(config(host.port_url, **cfg))
            sim_task = tg.create_task(sim.run(), name="sim")
            run_task = tg.create_task(client.run(), name="client")
            rig = Rig(sim, host, client, run_task)
            try:
                yield rig
            finally:
                await rig.stop_client()
                sim_task.cancel()
        if isinstance(device, FaultySim):
            await device.close()  # what is still in flight (a paced byte) goes with it


async def until(pred: Callable[[], bool], what: str, timeout_s: float = STEP_S) -> None:
    """Wait (bounded) for a condition the simulator or client reaches on its own."""
    try:
        async with asyncio.timeout(timeout_s):
            # The simulator's state has no events to wait on: poll it (bounded above).
            while not pred():  # noqa: ASYNC110
                await asyncio.sleep(0.02)
    except TimeoutError:
        raise AssertionError(f"timed out waiting for: {what}") from None


async def drive(client: PioneerClient, v: float, w: float, seconds: float) -> None:
    loop = asyncio.get_running_loop()
    end = loop.time() + seconds
    while loop.time() < end:
        client.set_velocity(v, w)
        await asyncio.sleep(0.05)


async def test_connect_reads_identity_and_enables_motors() -> None:
    ident_settings = PioneerSimSettings()
    async with rig(ident_settings) as r:
        await r.client.wait_connected(CONNECT_S)
        st = r.client.status()
        assert st["state"] == "connected"
        assert st["identity"] == {"name": "csfd-sim", "class": "Pioneer", "subclass": "p2dx"}
        assert r.sim.state is SimState.OPEN
        assert r.sim.motors_enabled
        # The configured limits reached the robot.
        assert r.sim.max_vel_mm_s == 1000.0
        assert r.sim.accel_mm_s2 == 2000.0
        await until(lambda: r.client.latest is not None, "first odometry")
        assert r.client.latest is not None
        assert r.client.latest.motors_enabled
        assert r.client.latest.battery_v == pytest.approx(12.5)
        assert st["resyncs"] == 0


async def test_drive_a_square_odometry_matches_ground_truth() -> None:
    async with rig() as r:
        await r.client.wait_connected(CONNECT_S)
        start = r.sim.pose()
        corners, true_corners = [], []
        for _ in range(4):
            await drive(r.client, 0.8, 0.0, 0.6)
            await drive(r.client, 0.0, 2.6, 0.6)  # about a quarter turn with the ramps
            latest = r.client.latest
            assert latest is not None
            corners.append((latest.x_m, latest.y_m))
            # The robot where that SIP was made (the turn on the spot does not move it).
            here = r.sim.pose()
            true_corners.append((here.x_m - start.x_m, here.y_m - start.y_m))
        await r.client.stop()
        await until(lambda: r.sim.velocity == (0.0, 0.0), "robot stopped")
        await asyncio.sleep(0.25)  # two more SIPs after the stop
        odo = r.client.latest
        assert odo is not None
        assert not odo.moving
        truth = r.sim.pose()
        # The odometry frame starts at (0, 0, 0) where the robot stood (heading 0 in both).
        assert odo.x_m == pytest.approx(truth.x_m - start.x_m, abs=0.005)
        assert odo.y_m == pytest.approx(truth.y_m - start.y_m, abs=0.005)
        assert odo.theta_rad == pytest.approx(truth.theta_rad, abs=0.005)

        # Each leg as odometry saw it is the leg the robot drove. How long a leg is depends on
        # how long this loop really drove (wall clock, slower on a loaded machine), so it is
        # not judged here; tests/drivers/test_virtual_time.py drives an exact square.
        def legs(points: list[tuple[float, float]]) -> list[float]:
            return [math.dist(a, b) for a, b in itertools.pairwise([(0.0, 0.0), *points])]

        assert legs(corners) == pytest.approx(legs(true_corners), abs=0.01)
        assert all(leg > 0.05 for leg in legs(corners))
        assert r.sim.odo.x_m == pytest.approx(odo.x_m, abs=0.005)


async def test_odometry_stream_is_stamped_with_the_injected_clock() -> None:
    clock = OffsetClock(1000.0)
    before = time.monotonic()
    sim = PioneerSim(FreeBody(), PioneerSimSettings(), clock=clock)
    async with PtyHost(sim) as host, asyncio.TaskGroup() as tg:
        client = PioneerClient(config(host.port_url), clock=clock)
        sim_task = tg.create_task(sim.run())
        run_task = tg.create_task(client.run())
        got: list[Odometry] = []
        async with asyncio.timeout(STEP_S):
            async for odo in client.odometry():
                got.append(odo)
                if len(got) == 3:
                    break
        run_task.cancel()
        sim_task.cancel()
    stamps = [o.stamp_s for o in got]
    assert stamps == sorted(stamps)
    assert all(s >= 1000.0 + before for s in stamps)
    assert [o.seq for o in got] == list(range(got[0].seq, got[0].seq + 3))


async def test_robot_left_open_is_closed_and_resynced() -> None:
    async with rig(PioneerSimSettings(start_open=True)) as r:
        await r.client.wait_connected(CONNECT_S)
        assert r.client.status()["resyncs"] >= 1
        assert r.sim.state is SimState.OPEN
        assert r.sim.motors_enabled


async def test_unplug_and_replug_refuses_motion_meanwhile_and_reconnects() -> None:
    async with rig() as r:
        await r.client.wait_connected(CONNECT_S)
        r.client.set_velocity(0.2, 0.0)
        r.host.unplug()
        await until(lambda: not r.client.connected, "client notices the unplug")
        with pytest.raises(DeviceUnavailable):
            r.client.set_velocity(0.2, 0.0)
        with pytest.raises(DeviceUnavailable):
            r.client.kick()
        await r.client.stop()  # never refused
        # The robot, left without packets, stops on its watchdog.
        await until(lambda: r.sim.watchdog_tripped, "robot watchdog", 4.0)
        await asyncio.sleep(0.5)  # a few failed reopen attempts with backoff
        assert r.client.state is LinkState.DISCONNECTED
        r.host.replug()
        await r.client.wait_connected(CONNECT_S)
        st = r.client.status()
        assert st["reconnects"] == 1
        assert st["connect_failures"] >= 1
        assert st["resyncs"] >= 1  # the robot was still open
        # Reconnected: zero velocity first, so the old setpoint does not come back.
        assert r.sim.setpoints == (0.0, 0.0)
        r.client.set_velocity(0.3, 0.0)
        await until(lambda: r.sim.velocity[0] > 0.25, "drives again")


async def test_watchdog_stop_is_detected_and_zero_goes_out_first() -> None:
    faulty: FaultySim | None = None

    def wrap(sim: PioneerSim) -> DeviceSim:
        nonlocal faulty
        # While enabled, every byte towards the robot is lost (a one-way link failure).
        faulty = FaultySim(sim, Faults(loss_prob=1.0, to_client=False))
        faulty.enabled = False
        return faulty

    settings = PioneerSimSettings(watchdog_s=0.3)
    async with rig(settings, wrap=wrap, command_timeout_s=5.0, sip_timeout_s=3.0) as r:
        assert faulty is not None
        await r.client.wait_connected(CONNECT_S)
        r.client.set_velocity(0.3, 0.0)
        await until(lambda: r.sim.velocity[0] > 0.25, "driving")
        faulty.enabled = True
        await until(lambda: r.sim.watchdog_tripped, "robot watchdog")
        await until(lambda: r.client.status()["watchdog_stops"] == 1, "client notices")
        assert r.client.status()["setpoint"] == {"v_mm_s": 0, "rv_deg_s": 0}
        faulty.enabled = False
        await until(lambda: not r.sim.watchdog_tripped, "robot revived")
        # The robot's setpoint was replaced by zero before it could resume.
        assert r.sim.setpoints == (0.0, 0.0)
        await asyncio.sleep(0.3)
        assert r.sim.velocity == (0.0, 0.0)
        assert r.client.connected


async def test_setpoints_expire_without_renewal() -> None:
    async with rig(command_timeout_s=0.3) as r:
        await r.client.wait_connected(CONNECT_S)
        r.client.set_velocity(0.4, 0.5)
        await until(
            lambda: r.sim.setpoints == (400.0, float(round(math.degrees(0.5)))), "commanded"
        )
        await until(lambda: r.sim.setpoints == (0.0, 0.0), "expired")
        assert r.client.status()["expired_setpoints"] == 1


async def test_velocity_is_clamped_to_the_configured_limits() -> None:
    async with rig(max_v_m_s=0.5, max_omega_rad_s=1.0) as r:
        await r.client.wait_connected(CONNECT_S)
        r.client.set_velocity(3.0, -9.0)
        # VEL and RVEL go out 5 ms apart: wait for both, not for the first.
        clamped = (500.0, -float(round(math.degrees(1.0))))
        await until(lambda: r.sim.setpoints == clamped, "both setpoints, clamped")
        assert r.client.status()["setpoint"] == {"v_mm_s": 500, "rv_deg_s": -57}
        with pytest.raises(ValueError, match="finite"):
            r.client.set_velocity(math.nan, 0.0)


async def test_kick_pulses_the_configured_output_bit() -> None:
    async with rig() as r:
        await r.client.wait_connected(CONNECT_S)
        seen: list[int] = []
        r.client.kick()
        async with asyncio.timeout(STEP_S):
            async for odo in r.client.odometry():
                seen.append(odo.digout)
                if 0x04 in seen and seen[-1] == 0:
                    break
        assert set(seen) <= {0x00, 0x04}
        assert r.client.status()["kicks"] == 1


async def test_the_flippers_have_their_own_output_bit_and_start_open() -> None:
    async with rig(settings=dataclasses.replace(DEFAULT, start_open=False)) as r:
        r.client.set_flippers(closed=True)  # before connecting: sent on connecting
        await r.client.wait_connected(CONNECT_S)
        flipper, kicker = 1 << 3, 1 << 2
        await until(lambda: r.sim.digout & flipper == flipper, "flippers closed")
        r.client.kick()
        await until(lambda: r.client.status()["kicks"] == 1, "the kick sent")
        await until(lambda: r.sim.digout & kicker == 0, "the kick's pulse over")
        assert r.sim.digout & flipper == flipper  # the kick left the flippers alone
        r.client.set_flippers(closed=False)
        await until(lambda: r.sim.digout == 0, "flippers open")
        assert r.client.status()["flipper_commands"] >= 2
        await r.stop_client()
        assert r.sim.digout == 0


async def test_bit_flips_and_garbage_are_counted_and_survived() -> None:
    faults = Faults(
        bit_flip_prob=0.003, garbage_burst_prob=0.05, garbage_prefix=b"\xfa\xfb", seed=7
    )
    faulty: FaultySim | None = None

    def wrap(sim: PioneerSim) -> DeviceSim:
        nonlocal faulty
        faulty = FaultySim(sim, faults)
        return faulty

    async with rig(wrap=wrap) as r:
        await r.client.wait_connected(CONNECT_S)
        await drive(r.client, 0.3, 0.0, 3.0)
        st = r.client.status()
        assert faulty is not None
        assert faulty.injected["flipped"] > 0
        assert st["bad_checksums"] + st["bad_counts"] > 0
        assert st["dropped_bytes"] > 0
        assert st["sips"] > 20
        assert r.client.connected
        assert r.sim.framer_counters["bad_checksums"] + r.sim.framer_counters["bad_counts"] > 0
        assert r.sim.velocity[0] > 0.2


async def test_byte_at_a_time_delivery() -> None:
    def wrap(sim: PioneerSim) -> DeviceSim:
        return FaultySim(sim, Faults(byte_at_a_time=True))

    async with rig(wrap=wrap) as r:
        await r.client.wait_connected(CONNECT_S)
        await until(lambda: r.client.status()["sips"] >= 3, "SIPs")
        assert r.client.status()["bad_checksums"] == 0


async def test_shutdown_stops_disables_and_closes_the_robot() -> None:
    async with rig(body=FreeBody()) as r:
        sim, client = r.sim, r.client
        await client.wait_connected(CONNECT_S)
        client.set_velocity(0.3, 0.2)
        await until(lambda: sim.velocity[0] > 0.1, "driving")
        await r.stop_client()
        await until(lambda: sim.state is SimState.WAIT, "robot closed")
        assert not sim.motors_enabled
        assert sim.setpoints == (0.0, 0.0)
        assert sim.velocity == (0.0, 0.0)
        assert client.state is LinkState.CLOSED
        assert sim.counters.commands.get("ENABLE", 0) >= 2  # on, then off


async def test_refused_before_connect_and_reconnect_backoff_when_absent() -> None:
    client = PioneerClient(config("/nonexistent/tty", reconnect_max_s=0.1))
    with pytest.raises(DeviceUnavailable):
        client.set_velocity(0.1, 0.0)
    async with asyncio.TaskGroup() as tg:
        task = tg.create_task(client.run())
        await until(lambda: client.status()["connect_failures"] >= 3, "retries")
        assert client.state in (LinkState.DISCONNECTED, LinkState.CONNECTING)
        assert "cannot open" in (client.last_error or "")
        task.cancel()


async def test_over_tcp() -> None:
    async with rig(body=FreeBody(), host_type=TcpHost) as r:
        await r.client.wait_connected(CONNECT_S)
        r.client.set_velocity(0.2, 0.0)
        await until(lambda: r.sim.velocity[0] > 0.15, "driving")
        await r.stop_client()
        await until(lambda: r.sim.state is SimState.WAIT, "robot closed")


def pinned_factors() -> dict[str, dict[str, Any]]:
    """The per-model factors of tests/vectors/p2os.toml (from the reference, not models.py)."""
    with VECTORS.open("rb") as f:
        return {m["name"]: m for m in tomllib.load(f)["model"]}


@pytest.mark.parametrize("model", ["p2de", "p2at", "pion1m"])
async def test_conversion_factors_end_to_end(model: str) -> None:
    """The simulator encodes with a model's factors and the client decodes with them, both
    from drivers/p2os/models.py; so each side is judged on its own: the client's odometry
    against the ground truth (metres, no factor involved), the simulator's raw counters
    against the truth with the factors pinned in tests/vectors/p2os.toml."""
    pinned = pinned_factors()[model]
    settings = PioneerSimSettings(identity=Identity("m", "Pioneer", model))
    body = FreeBody(SimPose(0.0, 0.0, 0.0))
    async with rig(settings, body=body, model=model) as r:
        await r.client.wait_connected(CONNECT_S)
        await drive(r.client, 0.3, 0.5, 0.8)
        await r.client.stop()
        await until(lambda: r.sim.velocity == (0.0, 0.0), "stopped")
        await asyncio.sleep(0.25)
        odo = r.client.latest
        assert odo is not None
        truth = body.pose()
        unit_m = pinned["dist_conv_mm"] / 1000.0
        angle_unit_rad = 2 * math.pi / pinned["angle_units_per_rev"]
        assert truth.x_m > 0.1
        # The client: within a counter unit (and its rounding) of where the robot really is.
        assert odo.x_m == pytest.approx(truth.x_m, abs=1.5 * unit_m)
        assert odo.y_m == pytest.approx(truth.y_m, abs=1.5 * unit_m)
        assert odo.theta_rad == pytest.approx(truth.theta_rad, abs=1.5 * angle_unit_rad)
        # The simulator: its raw counters times the pinned factors give the truth.
        raw = r.sim.sip()
        assert raw.xpos * pinned["dist_conv_mm"] / 1000.0 == pytest.approx(truth.x_m, abs=unit_m)
        assert raw.thpos * angle_unit_rad == pytest.approx(truth.theta_rad, abs=angle_unit_rad)
        assert r.client.identity == Identity("m", "Pioneer", model)


def test_model_table_matches_the_pinned_factors() -> None:
    for name, pinned in pinned_factors().items():
        p = params_for(name)
        assert p.dist_conv_mm == pinned["dist_conv_mm"], name
        assert p.vel_conv_mm_s == pinned["vel_conv_mm_s"], name
        assert p.angle_units_per_rev == pinned["angle_units_per_rev"], name
        assert p.angle_conv_rad == pytest.approx(2 * math.pi / pinned["angle_units_per_rev"])


async def test_baud_mismatch_is_found_by_probing() -> None:
    # The robot was left at 9600 baud; we are configured for 38400 (protocols.md 7.1.4).
    async with rig(PioneerSimSettings(line_baud=9600), baudrate=38400) as r:
        await r.client.wait_connected(CONNECT_S)
        st = r.client.status()
        assert st["baudrate"] == 9600
        assert st["sync_retries"] == 2  # 38400 twice, then 9600
        assert r.sim.counters.bytes_dropped_wrong_baud > 0


async def test_a_late_event_loop_is_not_taken_for_a_silent_robot(tmp_path: Path) -> None:
    # Issue 17.8 for the base: the daemon's loop held for 1.5 s, longer than the 1 s SIP
    # timeout, while the robot goes on sending its SIPs (they wait on the port).
    def make() -> PioneerSim:
        return PioneerSim(FreeBody(), PioneerSimSettings())

    with device_in_another_thread(make, tmp_path / "tty"):
        client = PioneerClient(config(str(tmp_path / "tty")))
        stamps: list[float] = []

        async def record() -> None:
            async for odo in client.odometry():
                stamps.append(odo.stamp_s)

        async with asyncio.TaskGroup() as tg:
            task = tg.create_task(client.run())
            recorder = tg.create_task(record())
            try:
                await client.wait_connected(CONNECT_S)
                for _ in range(3):
                    time.sleep(1.5)  # noqa: ASYNC251 - the point: this task holds the loop
                    seq = client.counters["sips"]
                    await until(lambda s=seq: client.counters["sips"] > s + 2, "more SIPs")  # type: ignore[misc]
                assert client.counters["sip_timeouts"] == 0
                assert client.counters["connects"] == 1
            finally:
                recorder.cancel()
                task.cancel()
    # The SIPs that waited on the port are read together but stamped apart, in order.
    assert len(stamps) > 10
    assert all(b > a for a, b in itertools.pairwise(stamps)), stamps


async def test_an_absent_base_is_logged_once_not_at_every_retry(
    caplog: pytest.LogCaptureFixture,
) -> None:
    client = PioneerClient(config("/nonexistent/tty", reconnect_max_s=0.05))
    with caplog.at_level("DEBUG", logger="drivers.p2os.client"):
        async with asyncio.TaskGroup() as tg:
            task = tg.create_task(client.run())
            await until(lambda: client.status()["connect_failures"] >= 4, "retries")
            task.cancel()
    warnings = [r for r in caplog.records if r.levelname == "WARNING"]
    assert len(warnings) == 1
    assert "cannot connect" in warnings[0].getMessage()
    assert sum("cannot connect" in r.getMessage() for r in caplog.records) >= 4  # at debug

"""drivers.transport and csfd.sim.device_hosts over real ptys and real TCP sockets."""

from __future__ import annotations

import asyncio

import pytest

from csfd.clock import VirtualClock
from csfd.sim.device_hosts import Faults, FaultySim, MemoryHost, PtyHost, TcpHost
from drivers.errors import DeviceUnavailable
from drivers.simlink import SimLink
from drivers.transport import ByteStream, PortUrlError, arrival_ends, open_stream, parse_port_url

STEP_S = 2.0  # bound on every single await in these tests


class EchoSim:
    """Echoes every byte; records the line speeds it was told about."""

    def __init__(self) -> None:
        self.link: SimLink | None = None
        self.received = bytearray()
        self.bauds: list[int | None] = []
        self.fed = asyncio.Event()

    def attach(self, link: SimLink) -> None:
        self.link = link

    def feed(self, data: bytes) -> None:
        self.received += data
        self.fed.set()
        assert self.link is not None
        self.link.write(data)

    def line_settings_changed(self, baud: int | None) -> None:
        self.bauds.append(baud)


async def read_exactly(stream: ByteStream, n: int) -> bytes:
    out = bytearray()
    async with asyncio.timeout(STEP_S):
        while len(out) < n:
            out += await stream.read()
    return bytes(out)


def test_parse_port_urls() -> None:
    assert parse_port_url("/dev/ttyUSB0").kind == "serial"
    u = parse_port_url("serial:///dev/ttyS1?baud=38400")
    assert (u.kind, u.path_or_host, u.baudrate) == ("serial", "/dev/ttyS1", 38400)
    t = parse_port_url("socket://127.0.0.1:8101")
    assert (t.kind, t.path_or_host, t.port) == ("tcp", "127.0.0.1", 8101)
    assert str(t) == "socket://127.0.0.1:8101"
    for bad in (
        "",
        "ttyUSB0",
        "serial://dev?baud=x",
        "socket://host",
        "http://x:1",
        "serial:///dev/x?speed=9600",
        "serial:///dev/x?baud=-5",
        "socket://h:99999",
    ):
        with pytest.raises(PortUrlError):
            parse_port_url(bad)


async def test_pty_echo_baud_change_and_unplug_replug() -> None:
    sim = EchoSim()
    async with PtyHost(sim) as host:
        stream = await open_stream(host.port_url, baudrate=9600)
        assert stream.is_serial
        assert stream.baudrate == 9600
        stream.write(b"hello")
        assert await read_exactly(stream, 5) == b"hello"
        stream.set_baudrate(500_000)
        stream.write(b"x")
        assert await read_exactly(stream, 1) == b"x"
        # The simulator heard about the change before the byte sent at the new rate.
        assert sim.bauds[-1] == 500_000
        assert host.line_baud() == 500_000
        assert bytes(sim.received) == b"hellox"

        # Unplug: the client's pending read fails with DeviceUnavailable, not a hang.
        reader = asyncio.create_task(stream.read())
        await asyncio.sleep(0)
        host.unplug()
        with pytest.raises(DeviceUnavailable):
            async with asyncio.timeout(STEP_S):
                await reader
        with pytest.raises(DeviceUnavailable):
            stream.write(b"y")
        with pytest.raises(DeviceUnavailable):
            await open_stream(host.port_url)
        await stream.close()

        host.replug()
        again = await open_stream(f"serial://{host.port_url}?baud=19200")
        assert again.baudrate == 19200
        again.write(b"back")
        assert await read_exactly(again, 4) == b"back"
        await again.close()
        assert not again.is_open


async def test_pty_port_is_exclusive() -> None:
    async with PtyHost(EchoSim()) as host:
        first = await open_stream(host.port_url)
        with pytest.raises(DeviceUnavailable):
            await open_stream(host.port_url)
        await first.close()


async def test_tcp_echo_one_client_and_unplug() -> None:
    async with TcpHost(EchoSim()) as host:
        stream = await open_stream(host.port_url)
        assert (stream.is_serial, stream.baudrate) == (False, None)
        stream.set_baudrate(500_000)  # recorded, harmless
        assert stream.baudrate == 500_000
        stream.write(b"ping")
        assert await read_exactly(stream, 4) == b"ping"
        second = await open_stream(host.port_url)
        with pytest.raises(DeviceUnavailable):
            await read_exactly(second, 1)
        assert host.clients_refused == 1
        await second.close()
        await host.unplug()
        with pytest.raises(DeviceUnavailable):
            await read_exactly(stream, 1)
        with pytest.raises(DeviceUnavailable):
            await open_stream(host.port_url)
        await stream.close()
        await host.replug()
        again = await open_stream(host.port_url)
        again.write(b"b")
        assert await read_exactly(again, 1) == b"b"
        await again.close()


async def test_faults_byte_at_a_time_and_delay_keep_bytes_in_order() -> None:
    sim = EchoSim()
    faulty = FaultySim(sim, Faults(byte_at_a_time=True, byte_gap_s=0.0005, delay_s=0.01))
    async with PtyHost(faulty) as host:
        stream = await open_stream(host.port_url)
        payload = bytes(range(40))
        stream.write(payload)
        chunks: list[bytes] = []
        async with asyncio.timeout(STEP_S):
            while sum(map(len, chunks)) < len(payload):
                chunks.append(await stream.read())
        assert b"".join(chunks) == payload
        # How many reads the client needed depends on how fast it reads (a loaded machine
        # coalesces bytes); the single-byte delivery itself is pinned in virtual time below.
        await stream.close()


async def test_byte_at_a_time_arrives_one_byte_per_gap_in_virtual_time() -> None:
    clock = VirtualClock(autojump=True)
    sim = EchoSim()
    gap_s, delay_s = 0.0005, 0.01
    faulty = FaultySim(sim, Faults(byte_at_a_time=True, byte_gap_s=gap_s, delay_s=delay_s), clock)
    host = MemoryHost(faulty)
    host.start()
    stream = await open_stream(host.port_url, clock=clock)
    payload = bytes(range(40))
    sent_s = clock.now_s()
    stream.write(payload)
    chunks: list[bytes] = []
    stamps: list[float] = []
    async with clock.timeout_at(sent_s + 10.0):
        while sum(map(len, chunks)) < len(payload):
            chunks.append(await stream.read())
            assert stream.last_arrival_s is not None
            stamps.append(stream.last_arrival_s)
    assert chunks == [bytes([b]) for b in payload]
    # Held delay_s on the way in and on the way out, then one byte every gap_s.
    expected = [sent_s + 2 * delay_s + (i + 1) * gap_s for i in range(len(payload))]
    assert stamps == pytest.approx(expected, abs=1e-9)
    await stream.close()
    await faulty.close()
    host.close()


async def test_faults_loss_and_flips_are_counted() -> None:
    sim = EchoSim()
    faulty = FaultySim(sim, Faults(loss_prob=0.2, bit_flip_prob=0.2, to_client=False, seed=3))
    async with PtyHost(faulty) as host:
        stream = await open_stream(host.port_url)
        payload = bytes(200)
        stream.write(payload)
        async with asyncio.timeout(STEP_S):
            while len(sim.received) < 200 - faulty.injected["lost"] or not sim.received:
                sim.fed.clear()
                await sim.fed.wait()
        got = bytes(sim.received)
        assert len(got) == 200 - faulty.injected["lost"]
        assert faulty.injected["lost"] > 0
        assert sum(1 for b in got if b) == faulty.injected["flipped"] > 0
        await stream.close()


async def test_memory_line_carries_bytes_and_baud_and_unplugs_like_a_pty() -> None:
    sim = EchoSim()
    host = MemoryHost(sim, name="echo-test")
    assert host.port_url == "memory://echo-test"
    assert parse_port_url(host.port_url).kind == "memory"
    with pytest.raises(DeviceUnavailable):
        await open_stream(host.port_url)  # not plugged in yet
    host.start()
    stream = await open_stream(host.port_url, baudrate=9600)
    assert stream.is_serial  # a line with a speed: the simulator hears the rate
    stream.write(b"ping")
    assert await read_exactly(stream, 4) == b"ping"
    stream.set_baudrate(500_000)
    assert sim.bauds == [9600, 500_000]
    assert host.line_baud() == 500_000
    second = await open_stream(host.port_url)
    with pytest.raises(DeviceUnavailable):
        await read_exactly(second, 1)  # one client at a time
    assert host.clients_refused == 1
    await second.close()
    host.unplug()
    with pytest.raises(DeviceUnavailable):
        await read_exactly(stream, 1)
    with pytest.raises(DeviceUnavailable):
        await open_stream(host.port_url)
    await stream.close()
    host.replug()
    again = await open_stream(host.port_url)
    again.write(b"b")
    assert await read_exactly(again, 1) == b"b"
    await again.close()
    host.close()


def test_frames_read_together_are_spaced_back_by_their_line_times() -> None:
    b0_s = 732 * 10 / 500_000  # one B0 on a 500 kbaud line: 14.64 ms
    # Three B0s in one chunk that arrived at t = 1: each ended one line time before the next.
    assert arrival_ends(1.0, [732, 732, 732], 500_000) == pytest.approx(
        [1.0 - 2 * b0_s, 1.0 - b0_s, 1.0]
    )
    # None before the frame ahead of it (from the chunk before) plus its own line time.
    ends = arrival_ends(1.0, [732, 732], 500_000, after_s=0.975)
    assert ends == pytest.approx([0.975 + b0_s, 1.0])
    # An earlier estimate that was too late: order still holds, by a microsecond.
    late = arrival_ends(1.0, [732, 732], 500_000, after_s=0.999)
    assert late[0] > 0.999
    assert late[1] > late[0]
    assert late[1] - 1.0 < 1e-5
    assert arrival_ends(1.0, [], 9600) == []

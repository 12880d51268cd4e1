"""Hosting a device simulator on a pseudo-terminal or a TCP port, with fault injection.

A device simulator (the Pioneer's P2OS side, the LMS200's side) is plain sans-IO logic: it is
given bytes and it writes bytes. A host connects it to the outside world so that the real
driver client, through its real pyserial-asyncio path, talks to it:

* `PtyHost`: a pseudo-terminal (os.openpty, raw mode). The client opens `host.port_url`,
  a stable symlink to the slave side (`/dev/pts/N`), exactly as it would open
  `/dev/serial/by-id/...` on a robot. `unplug()` closes the pty and removes the symlink:
  the client's reads fail at once ("device disconnected"), as when the USB cable is pulled;
  `replug()` makes a new pty and points the symlink at it, as udev would.
* `TcpHost`: an asyncio server on 127.0.0.1 (one client at a time; a second one is refused by
  closing it). `port_url` is `socket://127.0.0.1:PORT`. `unplug()` drops the client and stops
  listening; `replug()` listens again on the same port.
* `MemoryHost`: an in-process line, `memory://NAME` (drivers.transport opens it): bytes go
  each way on the next event-loop turn, the client's line speed reaches the simulator at once,
  and no kernel or thread is involved, so a virtual clock drives client and simulator
  together (a fast simulated match). `unplug()` drops the client and the name, as a pty's.

The simulator side is two small Protocols:

    class SimLink(Protocol):          # what the host gives the simulator
        def write(self, data: bytes) -> None      # to the client; dropped while unplugged
        def line_baud(self) -> int | None         # the rate the client set, None if unknown
        @property
        def connected(self) -> bool               # False while unplugged

    class DeviceSim(Protocol):        # what a simulator implements
        def attach(self, link: SimLink) -> None   # once, before any bytes
        def feed(self, data: bytes) -> None       # bytes from the client, in arbitrary chunks
        def line_settings_changed(self, baud: int | None) -> None

Line speed on a pty: a pty carries bytes at any rate, but the client's `tcsetattr` lands in
the pty's termios, which `termios.tcgetattr` on the master reads back (standard rates as
B-constants; a non-standard rate shows as BOTHER, reported here as None). Before every chunk
it hands to `feed`, the PtyHost compares the line speed with the last one and calls
`line_settings_changed(baud)` first if it changed. A new pty starts at the kernel's default
(B38400 on Linux) without a notification: `link.line_baud()` always gives the current rate.
So a simulator that must be talked to at a given rate (the LMS200 after a baud-change
telegram) knows the rate every chunk was "sent" at, and can drop bytes sent at the wrong
rate; when it writes, `link.line_baud()` tells it whether to garble or drop its own output.
TcpHost reports None (no line) and never calls `line_settings_changed`.

Fault injection lives in a wrapper, never in the simulators: `FaultySim(sim, Faults(...))`
is itself a DeviceSim that applies the faults to the bytes in both directions (byte-at-a-time
delivery, loss, bit flips, garbage bursts, delay) and forwards everything else. Unplugging is
the host's job (above). Random faults use their own seeded `random.Random`, so a failing test
replays. Delays and byte gaps are timed on the injected clock (drivers.clock), as is the
unplug drill.

The simulator's own timing (a SIP every 100 ms, a scan every 26.6 ms) is the simulator's
business: it runs its own `async def run()` task beside the host, on the same clock.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import heapq
import itertools
import logging
import os
import random
import tempfile
import termios
import tty
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Protocol, Self

from drivers.clock import SYSTEM_CLOCK, Clock, sleep
from drivers.transport import LineTransport, register_memory_device, unregister_memory_device

_LOGGER = logging.getLogger(__name__)

# Bytes the simulator writes while the pty's buffer is full (no client reading) are dropped,
# as a real UART drops them with nobody listening. os.read chunk size on the master side:
READ_CHUNK = 4096
# Byte-at-a-time delivery paces bytes at the line rate: 8N1 is 10 bits per byte, and a line
# without a rate (TCP) counts as 9600 baud.
BITS_PER_BYTE = 10
DEFAULT_LINE_BAUD = 9600


class SimLink(Protocol):
    """The simulator's side of the link (implemented by the hosts and the fault wrapper)."""

    def write(self, data: bytes) -> None: ...

    def line_baud(self) -> int | None: ...

    @property
    def connected(self) -> bool: ...


class DeviceSim(Protocol):
    """A device simulator as the hosts see it."""

    def attach(self, link: SimLink) -> None: ...

    def feed(self, data: bytes) -> None: ...

    def line_settings_changed(self, baud: int | None) -> None: ...


def _speed_table() -> dict[int, int]:
    table: dict[int, int] = {}
    for name in dir(termios):
        if name.startswith("B") and name[1:].isdigit():
            table[getattr(termios, name)] = int(name[1:])
    return table


_SPEEDS = _speed_table()


def termios_baud(fd: int) -> int | None:
    """The output speed set on a tty, in baud (None for a non-standard rate or an error)."""
    try:
        attrs = termios.tcgetattr(fd)
    except termios.error:
        return None
    return _SPEEDS.get(attrs[5])


# ---------------------------------------------------------------------------------------------
# Pseudo-terminal


class PtyHost:
    """Hosts a DeviceSim on a pseudo-terminal behind a stable symlink (see the module doc)."""

    def __init__(self, sim: DeviceSim, link_path: Path | None = None) -> None:
        self._sim = sim
        self._tmpdir: tempfile.TemporaryDirectory[str] | None = None
        if link_path is None:
            self._tmpdir = tempfile.TemporaryDirectory(prefix="csfd-pty-")
            link_path = Path(self._tmpdir.name) / "tty"
        self.link_path = link_path
        self._master: int | None = None
        self._slave: int | None = None
        self._baud: int | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self.bytes_in = 0
        self.bytes_out = 0
        self.bytes_dropped_out = 0
        self.plug_count = 0
        sim.attach(self)

    @property
    def port_url(self) -> str:
        """What the client opens: the stable symlink to the current pty slave."""
        return str(self.link_path)

    @property
    def slave_path(self) -> str | None:
        return os.ttyname(self._slave) if self._slave is not None else None

    @property
    def connected(self) -> bool:
        return self._master is not None

    def line_baud(self) -> int | None:
        return self._baud

    async def __aenter__(self) -> Self:
        self.start()
        return self

    async def __aexit__(
        self, et: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def start(self) -> None:
        """Create the pty and the symlink (the device appears)."""
        self._loop = asyncio.get_running_loop()
        self.replug()

    def replug(self) -> None:
        if self._master is not None:
            return
        if self._loop is None:
            raise RuntimeError("PtyHost.start() first")
        master, slave = os.openpty()
        # Raw at once: otherwise the line discipline echoes our own output back to us.
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self._baud = termios_baud(master)
        tmp = self.link_path.with_name(self.link_path.name + ".new")
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        tmp.symlink_to(os.ttyname(slave))
        tmp.replace(self.link_path)  # atomic, as udev renames
        self._loop.add_reader(master, self._on_readable)
        self.plug_count += 1
        _LOGGER.info("pty device at %s -> %s", self.link_path, os.ttyname(slave))

    def unplug(self) -> None:
        """The device vanishes: symlink removed, pty closed; the client's reads fail."""
        if self._master is None:
            return
        with contextlib.suppress(FileNotFoundError):
            self.link_path.unlink()
        assert self._loop is not None
        self._loop.remove_reader(self._master)
        os.close(self._master)
        if self._slave is not None:
            os.close(self._slave)
        self._master = self._slave = None
        _LOGGER.info("pty device at %s unplugged", self.link_path)

    def close(self) -> None:
        self.unplug()
        if self._tmpdir is not None:
            self._tmpdir.cleanup()
            self._tmpdir = None

    def _on_readable(self) -> None:
        master = self._master
        if master is None:
            return
        try:
            data = os.read(master, READ_CHUNK)
        except BlockingIOError:
            return
        except OSError as e:
            # EIO: no process has the slave open (we keep it open, so this is unexpected).
            _LOGGER.debug("pty read failed: %s", e)
            return
        if not data:
            return
        baud = termios_baud(master)
        if baud != self._baud:
            self._baud = baud
            self._sim.line_settings_changed(baud)
        self.bytes_in += len(data)
        self._sim.feed(data)

    def write(self, data: bytes) -> None:
        master = self._master
        if master is None or not data:
            return
        try:
            n = os.write(master, data)
        except BlockingIOError:
            n = 0
        except OSError as e:
            if e.errno != errno.EIO:
                raise
            n = 0
        self.bytes_out += n
        self.bytes_dropped_out += len(data) - n


# ---------------------------------------------------------------------------------------------
# TCP


class _TcpConn(asyncio.Protocol):
    def __init__(self, host: TcpHost) -> None:
        self._host = host
        self.transport: asyncio.Transport | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        self.transport = transport
        self._host._client_arrived(self)

    def data_received(self, data: bytes) -> None:
        self._host._client_data(self, data)

    def connection_lost(self, exc: Exception | None) -> None:
        self._host._client_left(self)


class TcpHost:
    """Hosts a DeviceSim on a TCP port of 127.0.0.1 (or `host`), one client at a time."""

    def __init__(self, sim: DeviceSim, port: int = 0, host: str = "127.0.0.1") -> None:
        self._sim = sim
        self._host = host
        self._port = port
        self._server: asyncio.Server | None = None
        self._client: _TcpConn | None = None
        self.bytes_in = 0
        self.bytes_out = 0
        self.clients_refused = 0
        sim.attach(self)

    @property
    def port(self) -> int:
        return self._port

    @property
    def port_url(self) -> str:
        return f"socket://{self._host}:{self._port}"

    @property
    def connected(self) -> bool:
        return self._server is not None

    def line_baud(self) -> int | None:
        return None

    async def __aenter__(self) -> Self:
        await self.start()
        return self

    async def __aexit__(
        self, et: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None
    ) -> None:
        await self.close()

    async def start(self) -> None:
        await self.replug()

    async def replug(self) -> None:
        if self._server is not None:
            return
        loop = asyncio.get_running_loop()
        self._server = await loop.create_server(
            lambda: _TcpConn(self), self._host, self._port, reuse_address=True
        )
        self._port = self._server.sockets[0].getsockname()[1]
        _LOGGER.info("tcp device at %s", self.port_url)

    async def unplug(self) -> None:
        server, self._server = self._server, None
        if server is None:
            return
        server.close()
        if self._client is not None and self._client.transport is not None:
            self._client.transport.abort()
        self._client = None
        await server.wait_closed()

    async def close(self) -> None:
        await self.unplug()

    def _client_arrived(self, conn: _TcpConn) -> None:
        if self._client is not None or self._server is None:
            self.clients_refused += 1
            assert conn.transport is not None
            conn.transport.close()
            return
        self._client = conn

    def _client_data(self, conn: _TcpConn, data: bytes) -> None:
        if conn is self._client:
            self.bytes_in += len(data)
            self._sim.feed(data)

    def _client_left(self, conn: _TcpConn) -> None:
        if conn is self._client:
            self._client = None

    def write(self, data: bytes) -> None:
        c = self._client
        if c is None or c.transport is None or c.transport.is_closing():
            return
        c.transport.write(data)
        self.bytes_out += len(data)


# ---------------------------------------------------------------------------------------------
# In memory

_MEMORY_NAMES = itertools.count(1)


class _MemoryLine(LineTransport):
    """The client's end of a MemoryHost line."""

    def __init__(self, host: MemoryHost, protocol: asyncio.Protocol) -> None:
        super().__init__()
        self._host = host
        self.protocol = protocol
        self._closing = False
        self._loop = asyncio.get_running_loop()

    def write(self, data: bytes | bytearray | memoryview) -> None:
        if self._closing or not data:
            return
        self._loop.call_soon(self._host._client_data, self, bytes(data))

    def set_baudrate(self, baudrate: int) -> None:
        self._host._client_baud(self, baudrate)

    def is_closing(self) -> bool:
        return self._closing

    def close(self) -> None:
        self._lose(None)

    def abort(self) -> None:
        self._lose(None)

    def get_extra_info(self, name: str, default: Any = None) -> Any:
        return default

    def _lose(self, exc: Exception | None) -> None:
        if self._closing:
            return
        self._closing = True
        self._host._client_left(self)
        self._loop.call_soon(self.protocol.connection_lost, exc)


class MemoryHost:
    """Hosts a DeviceSim on an in-process line `memory://NAME` (see the module doc)."""

    def __init__(self, sim: DeviceSim, name: str | None = None) -> None:
        self._sim = sim
        self.name = name if name is not None else f"sim-{os.getpid()}-{next(_MEMORY_NAMES)}"
        self._client: _MemoryLine | None = None
        self._baud: int | None = None
        self._plugged = False
        self.bytes_in = 0
        self.bytes_out = 0
        self.clients_refused = 0
        sim.attach(self)

    @property
    def port_url(self) -> str:
        return f"memory://{self.name}"

    @property
    def connected(self) -> bool:
        return self._plugged

    def line_baud(self) -> int | None:
        return self._baud

    def start(self) -> None:
        self.replug()

    def replug(self) -> None:
        if not self._plugged:
            register_memory_device(self.name, self._connect)
            self._plugged = True

    def unplug(self) -> None:
        if not self._plugged:
            return
        unregister_memory_device(self.name)
        self._plugged = False
        if self._client is not None:
            self._client._lose(DeviceGone(f"{self.port_url} unplugged"))
        self._client = None

    def close(self) -> None:
        self.unplug()

    def _connect(self, protocol: asyncio.Protocol) -> LineTransport:
        line = _MemoryLine(self, protocol)
        if self._client is not None:
            # One client at a time, as a serial port opened exclusively.
            self.clients_refused += 1
            line._lose(DeviceGone(f"{self.port_url} is busy"))
            return line
        self._client = line
        return line

    def _client_baud(self, line: _MemoryLine, baud: int) -> None:
        if line is self._client and baud != self._baud:
            self._baud = baud
            self._sim.line_settings_changed(baud)

    def _client_data(self, line: _MemoryLine, data: bytes) -> None:
        if line is self._client:
            self.bytes_in += len(data)
            self._sim.feed(data)

    def _client_left(self, line: _MemoryLine) -> None:
        if line is self._client:
            self._client = None

    def write(self, data: bytes) -> None:
        c = self._client
        if c is None or c.is_closing() or not data:
            return
        self.bytes_out += len(data)
        c._loop.call_soon(c.protocol.data_received, bytes(data))


class DeviceGone(ConnectionError):
    """Why an in-memory line was lost (the client sees it as DeviceUnavailable)."""


# ---------------------------------------------------------------------------------------------
# Fault injection


@dataclass(frozen=True, slots=True)
class Faults:
    """What to do to the bytes between client and simulator. Probabilities are per byte
    (per chunk for garbage bursts); `to_device`/`to_client` choose the directions."""

    loss_prob: float = 0.0
    bit_flip_prob: float = 0.0
    garbage_burst_prob: float = 0.0
    garbage_burst_len: int = 8
    # Garbage bursts start with these bytes (b"\xfa\xfb" makes them look like P2OS headers).
    garbage_prefix: bytes = b""
    # Deliver to the client one byte at a time, `byte_gap_s` apart (each its own write, so the
    # client's reads see single bytes), and feed the simulator one byte per call. None: one
    # byte time at the line's current rate (10 bits per byte, 8N1; 9600 baud on a line that
    # has no rate), as a UART that hands over each byte as it lands: a fixed gap longer than
    # that would fall ever further behind a device that fills its line (a laser at 500 kbaud).
    byte_at_a_time: bool = False
    byte_gap_s: float | None = None
    # Hold every chunk this long before delivering it (both directions).
    delay_s: float = 0.0
    to_device: bool = True
    to_client: bool = True
    seed: int = 0


class FaultySim:
    """A DeviceSim wrapper applying `Faults` to both directions (see the module doc).
    Counts what it did in `injected` (bytes lost, bits flipped, garbage bytes)."""

    def __init__(self, inner: DeviceSim, faults: Faults, clock: Clock = SYSTEM_CLOCK) -> None:
        self._inner = inner
        self.faults = faults
        self._clock = clock
        self._rng = random.Random(faults.seed)
        self._link: SimLink | None = None
        self.injected = {"lost": 0, "flipped": 0, "garbage": 0}
        self.enabled = True
        self._out_next_t = 0.0
        # (due_s, order, deliver, bytes), released by one task on the clock.
        self._timed: list[tuple[float, int, Callable[[bytes], None], bytes]] = []
        self._order = itertools.count()
        self._pump: asyncio.Task[None] | None = None

    # DeviceSim, towards the host
    def attach(self, link: SimLink) -> None:
        self._link = link
        self._inner.attach(_FaultyLink(self, link))

    def feed(self, data: bytes) -> None:
        if not (self.enabled and self.faults.to_device):
            self._inner.feed(data)
            return
        self._later(self._mangle(data), self._deliver_in)

    def line_settings_changed(self, baud: int | None) -> None:
        self._inner.line_settings_changed(baud)

    # internals
    def _deliver_in(self, data: bytes) -> None:
        if self.faults.byte_at_a_time:
            for i in range(len(data)):
                self._inner.feed(data[i : i + 1])
        elif data:
            self._inner.feed(data)

    def _deliver_out(self, data: bytes) -> None:
        assert self._link is not None
        link = self._link
        if self.faults.byte_at_a_time:
            gap_s = self.faults.byte_gap_s
            if gap_s is None:
                gap_s = BITS_PER_BYTE / (link.line_baud() or DEFAULT_LINE_BAUD)
            t = max(self._clock.now_s(), self._out_next_t)
            for i in range(len(data)):
                t += gap_s
                self._at(t, link.write, data[i : i + 1])
            self._out_next_t = t
        elif data:
            link.write(data)

    def _write_out(self, data: bytes) -> None:
        if not (self.enabled and self.faults.to_client):
            assert self._link is not None
            self._link.write(data)
            return
        self._later(self._mangle(data), self._deliver_out)

    def _later(self, data: bytes, deliver: Callable[[bytes], None]) -> None:
        if self.faults.delay_s > 0:
            self._at(self._clock.now_s() + self.faults.delay_s, deliver, data)
        else:
            deliver(data)

    def _at(self, due_s: float, deliver: Callable[[bytes], None], data: bytes) -> None:
        """Deliver `data` at `due_s` on the clock (entries due at once keep their order)."""
        heapq.heappush(self._timed, (due_s, next(self._order), deliver, data))
        if self._pump is None or self._pump.done():
            self._pump = asyncio.get_running_loop().create_task(self._release(), name="faults")

    async def _release(self) -> None:
        timed = self._timed
        while timed:
            await self._clock.sleep_until(timed[0][0])
            now = self._clock.now_s()
            # One call per entry, so that single bytes stay single writes.
            while timed and timed[0][0] <= now:
                _, _, deliver, data = heapq.heappop(timed)
                deliver(data)

    async def close(self) -> None:
        """Forget what is still in flight (the device is going away)."""
        self._timed.clear()
        pump, self._pump = self._pump, None
        if pump is not None and not pump.done():
            pump.cancel()
            await asyncio.wait([pump])

    def _mangle(self, data: bytes) -> bytes:
        f, rng = self.faults, self._rng
        out = bytearray()
        if f.garbage_burst_prob > 0 and rng.random() < f.garbage_burst_prob:
            burst = f.garbage_prefix + rng.randbytes(f.garbage_burst_len)
            out += burst
            self.injected["garbage"] += len(burst)
        for b in data:
            if f.loss_prob > 0 and rng.random() < f.loss_prob:
                self.injected["lost"] += 1
                continue
            if f.bit_flip_prob > 0 and rng.random() < f.bit_flip_prob:
                b ^= 1 << rng.randrange(8)
                self.injected["flipped"] += 1
            out.append(b)
        return bytes(out)


class _FaultyLink:
    def __init__(self, owner: FaultySim, link: SimLink) -> None:
        self._owner = owner
        self._link = link

    def write(self, data: bytes) -> None:
        self._owner._write_out(data)

    def line_baud(self) -> int | None:
        return self._link.line_baud()

    @property
    def connected(self) -> bool:
        return self._link.connected


class ServedDevice:
    """What every simulated device shares: its simulator served on a pty (on TCP when
    `tcp_port` is given, in memory when `memory` is set), optionally behind FaultySim, with
    an unplug/replug drill timed on `clock`.

    PtyHost and MemoryHost work synchronously and TcpHost needs the loop for its server; this
    class gives them one async face, so that composing code needs no `isinstance` of its own.
    """

    def __init__(
        self,
        sim: DeviceSim,
        *,
        faults: Faults | None = None,
        tcp_port: int | None = None,
        link_path: Path | None = None,
        memory: bool = False,
        clock: Clock = SYSTEM_CLOCK,
    ) -> None:
        self.clock = clock
        self.faulty = FaultySim(sim, faults, clock) if faults is not None else None
        device: DeviceSim = self.faulty if self.faulty is not None else sim
        self.host: PtyHost | TcpHost | MemoryHost
        if memory:
            self.host = MemoryHost(device)
        elif tcp_port is not None:
            self.host = TcpHost(device, tcp_port)
        else:
            self.host = PtyHost(device, link_path)
        self.vanished = 0
        self._started = False

    @property
    def port_url(self) -> str:
        return self.host.port_url

    @property
    def connected(self) -> bool:
        return self.host.connected

    async def start(self) -> None:
        """Make the device appear (the pty and its symlink, the TCP listener, the memory
        name). Idempotent. OSError if the TCP port cannot be bound."""
        if self._started:
            return
        if isinstance(self.host, TcpHost):
            await self.host.start()
        else:
            self.host.start()
        self._started = True

    async def close(self) -> None:
        if self.faulty is not None:
            await self.faulty.close()
        if isinstance(self.host, TcpHost):
            await self.host.close()
        else:
            self.host.close()

    async def unplug(self) -> None:
        if isinstance(self.host, TcpHost):
            await self.host.unplug()
        else:
            self.host.unplug()
        self.vanished += 1

    async def replug(self) -> None:
        if isinstance(self.host, TcpHost):
            await self.host.replug()
        else:
            self.host.replug()

    async def vanish_every(self, every_s: float, for_s: float) -> None:
        """The device disappears every `every_s` seconds of presence for `for_s` seconds
        (the USB cable pulled and plugged back in), until cancelled."""
        while True:
            await sleep(self.clock, every_s)
            await self.unplug()
            await sleep(self.clock, for_s)
            await self.replug()


class ServedSimDevice:
    """Base of a simulated device a daemon supervises: it serves its simulator through
    `self.served` (a ServedDevice, set by the subclass) and forwards what supervisors use."""

    served: ServedDevice

    @property
    def host(self) -> PtyHost | TcpHost | MemoryHost:
        return self.served.host

    @property
    def faulty(self) -> FaultySim | None:
        return self.served.faulty

    @property
    def port_url(self) -> str:
        """Known at once: a stable symlink, or socket://127.0.0.1:PORT once started (TCP)."""
        return self.served.port_url

    @property
    def vanished(self) -> int:
        return self.served.vanished

    async def start(self) -> None:
        """Make the device appear (the pty and its symlink, or the TCP listener). Idempotent;
        `run()` calls it. OSError if the TCP port cannot be bound."""
        await self.served.start()

"""Byte streams to devices, opened from a port URL.

Every driver client talks to its device through a `ByteStream`, whatever the link:

* a device path, `/dev/ttyUSB0` or `/dev/pts/3` (also a symlink such as
  `/dev/serial/by-id/...`): a serial port through pyserial-asyncio, 8N1, no flow control,
  opened with `exclusive=True` (an advisory flock, so two daemons cannot share a port);
* `serial:///dev/ttyUSB0?baud=38400`: the same, with the baud rate in the URL (the URL's rate
  wins over the caller's default);
* `socket://host:port`: a TCP connection (a simulator's TCP port, or a serial-to-TCP server).
  A baud rate means nothing here: `set_baudrate` only records the value;
* `memory://NAME`: an in-process link to a device simulator registered under NAME (a
  csfd.sim.device_hosts.MemoryHost): no kernel, no threads, so a virtual clock can drive both ends.
  It behaves as a serial line: the rate the client sets reaches the simulator.

The stream is a small asyncio.Protocol with a byte buffer: `read()` returns whatever has
arrived (at least one byte), `write()` queues bytes, `drain()` waits for the kernel to take
them, `discard_input()` forgets everything received so far (the equivalent of tcflush before
a handshake), `set_baudrate(n)` changes the line speed of an open serial port at once (the
LMS200 client goes 9600 -> 500000 baud without reopening), and `close()` closes the port.
When the device vanishes (USB unplugged, the simulator's pty closed, TCP reset) every pending
and later `read()`/`write()` raises `DeviceUnavailable`, so a client's reconnect loop catches
one exception type. Every chunk received is stamped on arrival with the stream's clock
(`last_arrival_s`), so that a client judges the device by when its bytes came, not by when
its own task got round to looking.

    stream = await open_stream("serial:///dev/ttyUSB0?baud=9600")
    stream.write(b"...")
    data = await stream.read()
    stream.set_baudrate(500_000)
    await stream.close()
"""

from __future__ import annotations

import asyncio
import logging
import termios
import urllib.parse
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import serial
import serial_asyncio

from drivers.clock import SYSTEM_CLOCK, Clock, timeout
from drivers.errors import DeviceTimeout, DeviceUnavailable, DriverError

_LOGGER = logging.getLogger(__name__)

# Opening a TCP connection to a simulator or a serial server on the LAN: a SYN that gets no
# answer within this time means the host is down; retrying later is the reconnect loop's job.
OPEN_TIMEOUT_S = 3.0
# Flushing the last bytes (a CLOSE packet, a stop telegram) before closing: at 9600 baud a
# 200-byte packet takes 0.21 s; anything longer means the line is stuck.
CLOSE_DRAIN_TIMEOUT_S = 1.0

DEFAULT_BAUDRATE = 9600


class PortUrlError(DriverError, ValueError):
    """A port URL that names no link we can open."""


@dataclass(frozen=True, slots=True)
class PortUrl:
    """A parsed port URL."""

    kind: Literal["serial", "tcp", "memory"]
    # Serial: the device path. TCP: the host name. Memory: the registered name.
    path_or_host: str
    # TCP only.
    port: int | None
    # Serial only: the rate the URL asks for (None: the caller's default).
    baudrate: int | None

    def __str__(self) -> str:
        if self.kind == "tcp":
            return f"socket://{self.path_or_host}:{self.port}"
        if self.kind == "memory":
            return f"memory://{self.path_or_host}"
        q = f"?baud={self.baudrate}" if self.baudrate is not None else ""
        return f"serial://{self.path_or_host}{q}"


def parse_port_url(url: str) -> PortUrl:
    """Parse a device path, `serial://PATH[?baud=N]` or `socket://HOST:PORT`."""
    if not url:
        raise PortUrlError("empty port URL")
    if url.startswith("/"):
        return PortUrl("serial", url, None, None)
    parts = urllib.parse.urlsplit(url)
    if parts.scheme == "serial":
        path = parts.netloc + parts.path
        if not path.startswith("/"):
            raise PortUrlError(f"{url!r}: a serial URL needs an absolute device path")
        query = urllib.parse.parse_qs(parts.query, strict_parsing=False)
        unknown = set(query) - {"baud"}
        if unknown:
            raise PortUrlError(f"{url!r}: unknown option(s) {sorted(unknown)} (known: baud)")
        baud: int | None = None
        if "baud" in query:
            try:
                baud = int(query["baud"][-1])
            except ValueError:
                raise PortUrlError(f"{url!r}: baud must be an integer") from None
            if baud <= 0:
                raise PortUrlError(f"{url!r}: baud must be positive")
        return PortUrl("serial", path, None, baud)
    if parts.scheme == "socket":
        try:
            host, port = parts.hostname, parts.port
        except ValueError:
            raise PortUrlError(f"{url!r}: the port must be a number in 0..65535") from None
        if not host or port is None:
            raise PortUrlError(f"{url!r}: expected socket://HOST:PORT")
        return PortUrl("tcp", host, port, None)
    if parts.scheme == "memory":
        name = parts.netloc + parts.path
        if not name:
            raise PortUrlError(f"{url!r}: expected memory://NAME")
        return PortUrl("memory", name, None, None)
    raise PortUrlError(
        f"{url!r}: expected a device path, serial:///dev/...?baud=N or socket://HOST:PORT"
    )


# 8N1: a start bit, 8 data bits, a stop bit.
BITS_PER_BYTE = 10
# Frames' end times stay strictly in order by at least this much.
ORDER_EPS_S = 1e-6


def arrival_ends(
    arrival_s: float, sizes: list[int], baud: int, after_s: float = -float("inf")
) -> list[float]:
    """When each of several frames read in one chunk ended on the line.

    The port stamps only the chunk (`arrival_s`, its last byte); frames read together (the
    reader was late) are spaced back from it by the line time of the frames that followed
    each, and none ends before `after_s` (the end of the frame ahead of them, from an earlier
    chunk) plus its own line time, nor after `arrival_s` (unless order needs ORDER_EPS_S
    more). `sizes` are the frames' lengths in bytes, in order."""
    lines = [n * BITS_PER_BYTE / baud for n in sizes]
    ends = [arrival_s] * len(sizes)
    t = arrival_s
    for i in range(len(sizes) - 1, -1, -1):
        ends[i] = t
        t -= lines[i]
    floor = after_s
    for i, line_s in enumerate(lines):
        # If an earlier estimate was too late, order still wins (by a microsecond).
        ends[i] = max(min(arrival_s, max(ends[i], floor + line_s)), floor + ORDER_EPS_S)
        floor = ends[i]
    return ends


class LineTransport(asyncio.Transport):
    """An in-process transport whose line speed can be set (a MemoryHost's client side)."""

    def set_baudrate(self, baudrate: int) -> None:
        raise NotImplementedError


# memory://NAME -> what connects a client's protocol to the simulator registered there.
MemoryConnect = Callable[[asyncio.Protocol], LineTransport]
_MEMORY_DEVICES: dict[str, MemoryConnect] = {}


def register_memory_device(name: str, connect: MemoryConnect) -> None:
    """Make `memory://name` openable (a device appears); ValueError if the name is taken."""
    if name in _MEMORY_DEVICES:
        raise ValueError(f"memory://{name} is already registered")
    _MEMORY_DEVICES[name] = connect


def unregister_memory_device(name: str) -> None:
    """The device vanishes: `memory://name` can no longer be opened."""
    _MEMORY_DEVICES.pop(name, None)


class _StreamProtocol(asyncio.Protocol):
    """Collects received bytes; wakes one reader; remembers why the link was lost."""

    def __init__(self, clock: Clock) -> None:
        self._clock = clock
        self.transport: asyncio.BaseTransport | None = None
        self.buffer = bytearray()
        self.last_arrival_s: float | None = None
        self.data_ready = asyncio.Event()
        self.lost: BaseException | None = None
        self.is_lost = False
        self._can_write = asyncio.Event()
        self._can_write.set()

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport

    def data_received(self, data: bytes) -> None:
        self.last_arrival_s = self._clock.now_s()
        self.buffer += data
        self.data_ready.set()

    def connection_lost(self, exc: Exception | None) -> None:
        self.is_lost = True
        self.lost = exc
        self.data_ready.set()
        self._can_write.set()

    def pause_writing(self) -> None:
        self._can_write.clear()

    def resume_writing(self) -> None:
        self._can_write.set()

    async def wait_writable(self) -> None:
        await self._can_write.wait()


class ByteStream:
    """A uniform byte stream over a serial port or a TCP connection (see the module doc)."""

    def __init__(
        self,
        url: PortUrl,
        transport: asyncio.Transport,
        protocol: _StreamProtocol,
        baudrate: int | None,
        clock: Clock = SYSTEM_CLOCK,
    ) -> None:
        self.url = url
        self.clock = clock
        self._transport = transport
        self._protocol = protocol
        self._baudrate = baudrate
        self.bytes_in = 0
        self.bytes_out = 0

    @property
    def is_serial(self) -> bool:
        """A line with a speed (a serial port, or an in-memory line to a simulator)."""
        return self.url.kind in ("serial", "memory")

    @property
    def last_arrival_s(self) -> float | None:
        """When the newest received bytes arrived (clock time; None before any)."""
        return self._protocol.last_arrival_s

    @property
    def buffered(self) -> int:
        """Bytes received and not yet read."""
        return len(self._protocol.buffer)

    @property
    def baudrate(self) -> int | None:
        """The line speed (None on TCP until someone sets one)."""
        return self._baudrate

    @property
    def is_open(self) -> bool:
        return not self._protocol.is_lost and not self._transport.is_closing()

    def _unavailable(self) -> DeviceUnavailable:
        why = self._protocol.lost
        return DeviceUnavailable(f"{self.url}: link lost" + (f" ({why})" if why else ""))

    async def read(self) -> bytes:
        """Every byte received so far (waiting for at least one). Raises DeviceUnavailable
        once the link is gone and the buffer is empty."""
        p = self._protocol
        while not p.buffer:
            if p.is_lost:
                raise self._unavailable()
            p.data_ready.clear()
            await p.data_ready.wait()
        data = bytes(p.buffer)
        p.buffer.clear()
        self.bytes_in += len(data)
        return data

    def write(self, data: bytes) -> None:
        """Queue bytes for the device. Raises DeviceUnavailable when the link is gone."""
        if not self.is_open:
            raise self._unavailable()
        self._transport.write(data)
        self.bytes_out += len(data)

    async def drain(self) -> None:
        """Wait until the transport's write buffer is below its high-water mark."""
        if not self.is_open:
            raise self._unavailable()
        await self._protocol.wait_writable()
        if self._protocol.is_lost:
            raise self._unavailable()

    def discard_input(self) -> None:
        """Forget every byte received and not yet read (also the OS buffer of a serial port)."""
        self._protocol.buffer.clear()
        port = self._serial()
        if port is not None:
            try:
                port.reset_input_buffer()
            except (serial.SerialException, OSError, termios.error) as e:
                # termios.error (not an OSError): tcflush on a pty whose master is gone (EIO);
                # the next read() reports the lost link.
                _LOGGER.debug("%s: reset_input_buffer failed: %s", self.url, e)

    def _serial(self) -> serial.Serial | None:
        if not self.is_serial or self._transport.is_closing():
            return None
        port: serial.Serial | None = getattr(self._transport, "serial", None)
        return port

    def set_baudrate(self, baudrate: int) -> None:
        """Change the line speed of the open port at once (only recorded on TCP)."""
        if baudrate <= 0:
            raise ValueError(f"baud rate must be positive, got {baudrate}")
        port = self._serial()
        if port is not None:
            try:
                port.baudrate = baudrate
            except (serial.SerialException, OSError, ValueError) as e:
                raise DeviceUnavailable(f"{self.url}: cannot set {baudrate} baud: {e}") from e
        elif isinstance(self._transport, LineTransport) and self.is_open:
            self._transport.set_baudrate(baudrate)
        self._baudrate = baudrate
        _LOGGER.debug("%s: line speed now %d baud", self.url, baudrate)

    async def close(self) -> None:
        """Flush what is queued (bounded by CLOSE_DRAIN_TIMEOUT_S) and close the link."""
        if self._protocol.is_lost:
            return
        if not self._transport.is_closing():
            self._transport.close()
        try:
            async with timeout(self.clock, CLOSE_DRAIN_TIMEOUT_S):
                while not self._protocol.is_lost:
                    self._protocol.data_ready.clear()
                    await self._protocol.data_ready.wait()
        except TimeoutError:
            _LOGGER.warning("%s: close did not finish in %.1f s", self.url, CLOSE_DRAIN_TIMEOUT_S)
            self._transport.abort()
            # abort() schedules connection_lost; give it one loop turn.
            await asyncio.sleep(0)


async def open_stream(
    url: str,
    *,
    baudrate: int = DEFAULT_BAUDRATE,
    timeout_s: float = OPEN_TIMEOUT_S,
    clock: Clock = SYSTEM_CLOCK,
) -> ByteStream:
    """Open the link a port URL names. Raises DeviceUnavailable if the device is not there
    (missing path, busy port, refused connection), DeviceTimeout if TCP does not connect in
    `timeout_s`, and PortUrlError for a malformed URL. `clock` stamps arrivals and bounds
    the waits."""
    parsed = parse_port_url(url)
    loop = asyncio.get_running_loop()
    protocol = _StreamProtocol(clock)
    transport: Any
    if parsed.kind == "memory":
        connect = _MEMORY_DEVICES.get(parsed.path_or_host)
        if connect is None:
            raise DeviceUnavailable(f"{parsed}: no such device")
        rate = parsed.baudrate or baudrate
        line = connect(protocol)
        protocol.connection_made(line)
        line.set_baudrate(rate)
        return ByteStream(parsed, line, protocol, rate, clock)
    if parsed.kind == "serial":
        rate = parsed.baudrate or baudrate
        try:
            # pyserial opens with O_NONBLOCK, so this returns at once even for a dead device.
            transport, _ = await serial_asyncio.create_serial_connection(
                loop,
                lambda: protocol,
                parsed.path_or_host,
                baudrate=rate,
                bytesize=serial.EIGHTBITS,
                parity=serial.PARITY_NONE,
                stopbits=serial.STOPBITS_ONE,
                xonxoff=False,
                rtscts=False,
                exclusive=True,
            )
        except (serial.SerialException, OSError, ValueError) as e:
            raise DeviceUnavailable(f"{parsed}: cannot open: {e}") from e
        # connection_made is scheduled with call_soon; wait for it so the stream is usable.
        await asyncio.sleep(0)
        return ByteStream(parsed, transport, protocol, rate, clock)
    assert parsed.port is not None
    try:
        async with timeout(clock, timeout_s):
            transport, _ = await loop.create_connection(
                lambda: protocol, parsed.path_or_host, parsed.port
            )
    except TimeoutError:
        raise DeviceTimeout(f"{parsed}: no TCP connection within {timeout_s} s") from None
    except OSError as e:
        raise DeviceUnavailable(f"{parsed}: cannot connect: {e}") from e
    return ByteStream(parsed, transport, protocol, None, clock)

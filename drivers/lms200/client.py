"""The asyncio LMS200 client: find the laser's rate, bring it to 500 kbaud continuous output,
stream stamped scans, and keep doing so through stalls, power cycles and unplugged cables.

    client = Lms200Client(config.laser, clock=clock)
    async with asyncio.TaskGroup() as tg:
        tg.create_task(client.run(), name="lms200")
        async for scan in client.scans():
            ...

`run()` never returns on its own: it opens the port, probes 9600/19200/38400/500000 baud with
`20 25h`, switches to the configured rate, sets the variant and the units (through installation
mode, and writing the EEPROM only when the F4h block differs), starts `20 24h` and decodes B0h
telegrams. No scan for `stall_periods` expected intervals, or a 90h power-on telegram, and it
re-initialises on the open port (a power-cycled laser is back at 9600); a vanished device is
reopened with capped, doubling backoff. Cancelling `run()` stops the output (`20 25h`) and sends
the laser back to 9600 (`20 42h`) so the next start is clean (7.1 of protocols.md).

One task reads the port, and requests are issued from that same task, in sequence; so there is
no response routing, and every wait has a named timeout from the config. Stamps and waits are
on the injected `clock` (drivers.clock; the daemon's, real or virtual). A stall is judged by
when the laser's bytes arrived on the port (stamped on arrival), never by when this task got
round to looking, so a late event loop on a loaded machine does not reset a healthy laser.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import enum
import logging
import math
from collections.abc import AsyncIterator
from dataclasses import dataclass
from typing import Any

from drivers.clock import SYSTEM_CLOCK, Clock, sleep, timeout
from drivers.errors import DeviceTimeout, DeviceUnavailable, DriverError, FrameError
from drivers.lms200.codec import (
    BAUD_RATES,
    POWER_ON_BAUD,
    Command,
    ConfigBlock,
    LaserStatus,
    MeasuringMode,
    Mode,
    ModeStatus,
    Response,
    Telegram,
    Variant,
    line_time_s,
    parse_config_reply,
    parse_mode_reply,
    parse_status_reply,
    parse_type,
    parse_variant_reply,
    parse_write_config_reply,
    read_config,
    request,
    select_mode,
    set_baud,
    set_variant,
    write_config,
)
from drivers.lms200.codec import warm_up as warm_up_codec
from drivers.lms200.config import LaserConfig
from drivers.lms200.framer import Event, Framer, Signal
from drivers.lms200.scan import Scan, decode_scan
from drivers.transport import ByteStream, arrival_ends, open_stream, parse_port_url

_LOGGER = logging.getLogger(__name__)

# After a NAK the host must wait at least 30 ms before sending again (SICK-TL p.24, 5.2).
NAK_RETRY_DELAY_S = 0.03
# The LMS leaves at most 14 ms between the bytes of its own telegram (SICK-TL p.24); a USB
# adapter may hold bytes up to its 16 ms latency timer. Silence longer than this inside a
# telegram means it was cut short (a request interrupts a B0, 6.6): give it up and rescan.
PARTIAL_TELEGRAM_TIMEOUT_S = 0.05
# Bytes that keep arriving without one decodable scan among them (a line at the wrong rate)
# count as a stall after this many stall times.
GARBAGE_STALL_FACTOR = 10
# Scans kept for a consumer of scans() that falls behind; older ones are dropped (and counted).
SCAN_QUEUE_SIZE = 8
# A B0h telegram's bytes besides its data: STX, address, length (2), command, status, CRC (2)
# (the data: the count word and two bytes per value).
_B0_OVERHEAD_BYTES = 8
# The scan rate in status() is measured over this many recent scans.
RATE_WINDOW_SCANS = 40


class Lms200Error(DriverError):
    """The laser answered, but not as a usable LMS200 would (rejected variant, password...)."""


class LinkState(enum.Enum):
    CONNECTING = "connecting"
    PROBING = "probing"
    CONFIGURING = "configuring"
    STREAMING = "streaming"
    BACKOFF = "backoff"
    STOPPING = "stopping"
    STOPPED = "stopped"


class _Reinit(Exception):
    """The stream must be re-initialised on the open port (stall or power cycle)."""


@dataclass(frozen=True, slots=True)
class DeviceInfo:
    """What the laser said about itself during the last initialisation."""

    type_string: str
    status: LaserStatus
    config: ConfigBlock
    found_baud: int
    baud: int
    variant: Variant
    eeprom_written: bool

    def as_dict(self) -> dict[str, Any]:
        return {
            "type": self.type_string.strip(),
            "software_version": self.status.software_version.strip(),
            "found_baud": self.found_baud,
            "baud": self.baud,
            "angle_deg": self.variant.angle_deg,
            "resolution_cdeg": self.variant.resolution_cdeg,
            "units": self.config.units.name.lower(),
            "measuring_mode": int(self.config.measuring_mode),
            "operating_mode": self.status.operating_mode,
            "status": self.status.status,
            "eeprom_written": self.eeprom_written,
        }


class Lms200Client:
    """One LMS200 on one port URL (see the module doc)."""

    def __init__(
        self,
        config: LaserConfig,
        *,
        url: str | None = None,
        clock: Clock = SYSTEM_CLOCK,
        name: str = "lms200",
    ) -> None:
        self.name = name  # the daemon's task and status name
        self.config = config
        self.url = url or config.port
        parse_port_url(self.url)  # a bad URL is a configuration error, raised here, not later
        warm_up_codec()  # the compiled CRC and value decoding load now, not in the first scan
        self._clock = clock
        self._variant = config.variant
        self._stream: ByteStream | None = None
        self._failing_since_s: float | None = None  # since when opening fails (for the log)
        self._framer = Framer(from_device=True, address=config.address)
        self._events: collections.deque[Event] = collections.deque()
        self._subscribers: set[asyncio.Queue[Scan | None]] = set()
        self._arrivals: collections.deque[float] = collections.deque(maxlen=RATE_WINDOW_SCANS)
        self._streaming = asyncio.Event()
        self._streaming_baud: int | None = None
        self._found_baud: int | None = None  # the laser answered on this open port
        self._mode = MeasuringMode.MM8_FIELDS_DAZZLE
        self._initialised_since_backoff = False
        self._last_end_s = -math.inf  # when the last telegram read ended (stamping)
        self.state = LinkState.CONNECTING  # until run() has ended: STOPPED
        self.latest: Scan | None = None
        self.info: DeviceInfo | None = None
        self.last_error = ""
        self.counters: dict[str, int] = dict.fromkeys(
            (
                "scans",
                "decode_errors",
                "naks",
                "acks",
                "not_acknowledged",
                "retries",
                "timeouts",
                "stalls",
                "power_cycles_detected",
                "initialisations",
                "init_failures",
                "disconnects",
                "connect_failures",
                "eeprom_writes",
                "scans_dropped_slow_consumer",
                "partials_abandoned",
                "bytes_in",
                "bytes_out",
            ),
            0,
        )

    # -- what the daemon uses ------------------------------------------------------------------

    async def scans(self) -> AsyncIterator[Scan]:
        """Every scan from now on (a slow consumer loses the oldest, counted); the iteration
        ends when run() has ended."""
        if self.state == LinkState.STOPPED:
            return
        q: asyncio.Queue[Scan | None] = asyncio.Queue(maxsize=SCAN_QUEUE_SIZE)
        self._subscribers.add(q)
        try:
            while (scan := await q.get()) is not None:
                yield scan
        finally:
            self._subscribers.discard(q)

    async def wait_streaming(self) -> None:
        """Return once continuous output runs (bound it with asyncio.timeout)."""
        await self._streaming.wait()

    def scan_rate_hz(self) -> float:
        a = self._arrivals
        if len(a) < 2 or a[-1] <= a[0]:
            return 0.0
        return (len(a) - 1) / (a[-1] - a[0])

    def status(self) -> dict[str, Any]:
        now = self._clock.now_s()
        latest = self.latest
        framer = self._framer.counters.as_dict()
        return {
            "state": self.state.value,
            "url": self.url,
            "baud": self._stream.baudrate if self._stream is not None else None,
            "scan_rate_hz": round(self.scan_rate_hz(), 2),
            "last_scan_age_s": None if latest is None else round(now - latest.stamp_s, 4),
            "scan_counter": 0 if latest is None else latest.scan_counter,
            "device": None if self.info is None else self.info.as_dict(),
            "last_error": self.last_error,
            **self.counters,
            "framer": framer,
        }

    async def run(self) -> None:
        """Keep the laser streaming until cancelled; then stop it and return it to 9600."""
        backoff = self.config.reconnect_initial_s
        try:
            while True:
                self.state = LinkState.CONNECTING
                try:
                    self._stream = await open_stream(
                        self.url, baudrate=POWER_ON_BAUD, clock=self._clock
                    )
                except (DeviceUnavailable, DeviceTimeout) as e:
                    # The first failure of a run of them is the news; the retries are not.
                    self.counters["connect_failures"] += 1
                    self.last_error = str(e)
                    log = _LOGGER.warning if self._failing_since_s is None else _LOGGER.debug
                    log("lms200 at %s: cannot open: %s (retrying)", self.url, e)
                    if self._failing_since_s is None:
                        self._failing_since_s = self._clock.now_s()
                else:
                    try:
                        await self._serve()
                    except DeviceUnavailable as e:
                        self.counters["disconnects"] += 1
                        self.last_error = str(e)
                        _LOGGER.warning("lms200 at %s vanished: %s", self.url, e)
                    except (DeviceTimeout, Lms200Error, FrameError) as e:
                        self.counters["init_failures"] += 1
                        self.last_error = str(e)
                        _LOGGER.warning("lms200 at %s: initialisation failed: %s", self.url, e)
                    finally:
                        self._streaming.clear()
                    if self._initialised_since_backoff:
                        backoff = self.config.reconnect_initial_s
                    await self._close()
                self.state = LinkState.BACKOFF
                await sleep(self._clock, backoff)
                backoff = min(2.0 * backoff, self.config.reconnect_max_s)
        except asyncio.CancelledError:
            await self._shutdown()
            raise
        finally:
            self._streaming.clear()
            self.state = LinkState.STOPPED
            for q in self._subscribers:  # end every scans() iteration
                if q.full():
                    q.get_nowait()
                q.put_nowait(None)

    # -- one open port -------------------------------------------------------------------------

    async def _serve(self) -> None:
        self._initialised_since_backoff = False
        while True:
            found = await self._probe()
            await self._configure(found)
            self._initialised_since_backoff = True
            try:
                await self._stream_scans()
            except _Reinit:
                self._streaming.clear()
                continue

    async def _probe(self) -> int:
        """Find the laser's rate by asking `20 25h` (stop streaming; harmless) at each (6.2)."""
        self.state = LinkState.PROBING
        stream = self._require_stream()
        for baud in BAUD_RATES:
            stream.set_baudrate(baud)
            try:
                self._flush()
                reply = await self._transact(
                    select_mode(Mode.ON_REQUEST, address=self.config.address),
                    Response.MODE,
                    self.config.probe_timeout_s,
                    tries=1,
                )
            except DeviceTimeout:
                continue
            if parse_mode_reply(reply) != ModeStatus.OK:
                raise Lms200Error(f"20 25h answered {reply.data.hex()}")
            if self._streaming_baud is not None and baud != self._streaming_baud:
                # It was streaming at another rate and is back at the power-on rate.
                self.counters["power_cycles_detected"] += 1
                _LOGGER.warning(
                    "lms200 found at %d baud after streaming at %d: power cycle",
                    baud,
                    self._streaming_baud,
                )
            self._streaming_baud = None
            self._found_baud = baud
            _LOGGER.info("lms200 at %s answers at %d baud", self.url, baud)
            if self._failing_since_s is not None:
                _LOGGER.info(
                    "lms200 at %s: found after %.1f s of retrying",
                    self.url, self._clock.now_s() - self._failing_since_s,
                )  # fmt: skip
                self._failing_since_s = None
            return baud
        raise DeviceTimeout(f"{self.url}: no LMS200 answer at {BAUD_RATES} baud")

    async def _configure(self, found_baud: int) -> None:
        self.state = LinkState.CONFIGURING
        cfg = self.config
        stream = self._require_stream()
        if found_baud != cfg.baud:
            mode = parse_mode_reply(
                await self._transact(
                    set_baud(cfg.baud, cfg.address), Response.MODE, cfg.mode_timeout_s
                )
            )
            if mode != ModeStatus.OK:
                raise Lms200Error(f"baud change to {cfg.baud} refused ({mode.name})")
            # The answer came at the old rate; now switch the host (6.1).
            stream.set_baudrate(cfg.baud)
            await sleep(self._clock, cfg.baud_settle_s)
            self._flush()
        type_string = parse_type(
            await self._transact(request(Command.TYPE, b"", cfg.address), Response.TYPE)
        )
        status = parse_status_reply(
            await self._transact(request(Command.STATUS, b"", cfg.address), Response.STATUS)
        )
        block = parse_config_reply(await self._transact(read_config(cfg.address), Response.CONFIG))
        want_variant = cfg.variant
        need_variant = status.variant != want_variant
        need_units = block.units != cfg.unit
        written = False
        if need_variant or need_units:
            password = cfg.password.encode("ascii")
            answer = parse_mode_reply(
                await self._transact(
                    select_mode(Mode.INSTALLATION, password, cfg.address),
                    Response.MODE,
                    cfg.mode_timeout_s,
                )
            )
            if answer != ModeStatus.OK:
                raise Lms200Error(f"installation mode refused: {answer.name}")
        if need_variant:
            v = parse_variant_reply(
                await self._transact(set_variant(want_variant, cfg.address), Response.VARIANT)
            )
            if not v.accepted or v.variant != want_variant:
                raise Lms200Error(f"variant {want_variant} refused (LMS keeps {v.variant})")
        if need_units:
            # EEPROM: written only because F4h differed (7.2 item 7).
            ok, block = parse_write_config_reply(
                await self._transact(
                    write_config(block.with_units(cfg.unit), cfg.address),
                    Response.WRITE_CONFIG,
                    cfg.mode_timeout_s,
                )
            )
            if not ok or block.units != cfg.unit:
                raise Lms200Error("configuration block (units) refused")
            self.counters["eeprom_writes"] += 1
            written = True
        self._variant = want_variant
        self._mode = block.measuring_mode
        start = parse_mode_reply(
            await self._transact(
                select_mode(Mode.CONTINUOUS_ALL, address=cfg.address),
                Response.MODE,
                cfg.mode_timeout_s,
            )
        )
        if start != ModeStatus.OK:
            raise Lms200Error(f"continuous output refused: {start.name}")
        self.info = DeviceInfo(
            type_string, status, block, found_baud, cfg.baud, want_variant, written
        )
        self.counters["initialisations"] += 1
        self._streaming_baud = cfg.baud
        _LOGGER.info(
            "lms200 %s streaming at %d baud, %d deg / %.2f deg, %s",
            type_string.strip(),
            cfg.baud,
            want_variant.angle_deg,
            want_variant.resolution_cdeg / 100,
            block.units.name.lower(),
        )

    def expected_interval_s(self) -> float:
        """Time between scans the line can carry at the configured rate (6.6)."""
        v = self._variant
        period = v.scan_period_s
        tx = line_time_s(_B0_OVERHEAD_BYTES + 2 + 2 * v.value_count, self.config.baud)
        return period * max(1, math.ceil(tx / period))

    async def _stream_scans(self) -> None:
        self.state = LinkState.STREAMING
        self._streaming.set()
        cfg = self.config
        stall_s = max(cfg.stall_periods * self.expected_interval_s(), cfg.stall_min_s)
        baud = cfg.baud
        stream = self._require_stream()
        last_scan = self._clock.now_s()
        self._last_end_s = -math.inf
        while True:
            # A stall is a port that fell silent: no scan and no byte for stall_s (stamped on
            # arrival). Bytes that waited unread while this task was late (a loaded machine),
            # even bytes garbled by the overrun, are not a stall; only a line that carries no
            # decodable scan for GARBAGE_STALL_FACTOR times as long is.
            arrived = stream.last_arrival_s
            heard = last_scan if arrived is None else max(last_scan, arrived)
            stall_at = min(heard + stall_s, last_scan + GARBAGE_STALL_FACTOR * stall_s)
            remaining = stall_at - self._clock.now_s()
            events = await self._read_events(max(remaining, 0.0))
            arrival = stream.last_arrival_s
            if remaining <= 0 and not events and arrival == arrived:
                # _read_events has looked at the port once more: nothing came.
                self.counters["stalls"] += 1
                _LOGGER.warning("lms200: no scan for %.3f s: re-initialising", stall_s)
                raise _Reinit
            ends = self._telegram_ends(events, self._clock.now_s() if arrival is None else arrival)
            for ev, arrived in zip(events, ends, strict=True):
                if not isinstance(ev, Telegram):
                    continue
                if ev.command == Response.VALUES:
                    # The B0's last byte arrived at `arrived`; the scan itself was complete
                    # one line time before that.
                    line_s = line_time_s(len(ev.data) + _B0_OVERHEAD_BYTES, baud)
                    try:
                        scan = decode_scan(
                            ev, self._mode, arrived - line_s, self.counters["scans"] + 1
                        )
                    except FrameError as e:
                        self.counters["decode_errors"] += 1
                        _LOGGER.debug("lms200: undecodable B0h: %s", e)
                        continue
                    self.counters["scans"] += 1
                    last_scan = max(last_scan, arrived)
                    self._arrivals.append(arrived)
                    self._publish(scan)
                elif ev.command == Response.POWER_ON:
                    self.counters["power_cycles_detected"] += 1
                    self._streaming_baud = None
                    _LOGGER.warning("lms200 sent its power-on telegram: re-initialising")
                    raise _Reinit

    def _telegram_ends(self, events: list[Event], arrival_s: float) -> list[float]:
        """When each event's last byte arrived (transport.arrival_ends: events read together
        are spaced back from the chunk's arrival by line times, in order)."""
        sizes = [
            len(ev.data) + _B0_OVERHEAD_BYTES if isinstance(ev, Telegram) else 1 for ev in events
        ]
        ends = arrival_ends(arrival_s, sizes, self.config.baud, self._last_end_s)
        if ends:
            self._last_end_s = ends[-1]
        return ends

    def _publish(self, scan: Scan) -> None:
        self.latest = scan
        for q in self._subscribers:
            if q.full():
                q.get_nowait()
                self.counters["scans_dropped_slow_consumer"] += 1
            q.put_nowait(scan)

    # -- requests ------------------------------------------------------------------------------

    def _require_stream(self) -> ByteStream:
        if self._stream is None:
            raise DeviceUnavailable(f"{self.url}: not open")
        return self._stream

    def _flush(self) -> None:
        """Forget everything received (stale replies, a B0 cut short): tcflush before a send."""
        self._require_stream().discard_input()
        self._framer.reset()
        self._events.clear()

    async def _read_events(self, timeout_s: float) -> list[Event]:
        """Buffered events, or the events of the next bytes; [] when `timeout_s` passes.

        While the framer holds an incomplete telegram, a silence of PARTIAL_TELEGRAM_TIMEOUT_S
        abandons it (and yields what its false length had swallowed)."""
        if self._events:
            out = list(self._events)
            self._events.clear()
            return out
        stream = self._require_stream()
        clock = self._clock
        deadline = clock.now_s() + timeout_s
        while True:
            wait = deadline - clock.now_s()
            partial = self._framer.pending_bytes > 0
            if partial:
                wait = min(wait, PARTIAL_TELEGRAM_TIMEOUT_S)
            try:
                async with timeout(clock, max(wait, 0.0)):
                    data = await stream.read()
            except TimeoutError:
                data = await self._look_again(stream)
            if not data:
                if partial:
                    self.counters["partials_abandoned"] += 1
                    events = self._framer.abandon_partial()
                    if events or clock.now_s() >= deadline:
                        return events
                    continue
                return []
            self.counters["bytes_in"] += len(data)
            return self._framer.feed(data)

    async def _look_again(self, stream: ByteStream) -> bytes:
        """After a timeout: what arrived meanwhile, b"" if nothing did. On a loaded machine
        this task can run late, before the event loop has read the bytes waiting in the OS, so
        give the loop one more turn at the port before calling it a silence."""
        if not stream.buffered:
            with contextlib.suppress(TimeoutError):
                async with timeout(self._clock, 0.0):
                    return await stream.read()
        return await stream.read() if stream.buffered else b""

    async def _transact(
        self,
        telegram: Telegram,
        expect: int,
        timeout_s: float | None = None,
        *,
        tries: int | None = None,
    ) -> Telegram:
        """Send a request and wait for the response code `expect`, skipping B0h telegrams a
        still-streaming laser sends; resend after a NAK (30 ms later) or a timeout."""
        timeout = self.config.reply_timeout_s if timeout_s is None else timeout_s
        attempts = self.config.retries if tries is None else tries
        raw = telegram.to_bytes()
        stream = self._require_stream()
        for attempt in range(attempts):
            if attempt:
                self.counters["retries"] += 1
            # One write() for the whole telegram: the LMS ignores a telegram with a gap > 6 ms
            # between bytes (6.6), so it must never be split across an await.
            stream.write(raw)
            self.counters["bytes_out"] += len(raw)
            await stream.drain()
            deadline = self._clock.now_s() + timeout
            nak = False
            while not nak:
                remaining = deadline - self._clock.now_s()
                if remaining <= 0:
                    break
                for i, ev in enumerate(events := await self._read_events(remaining)):
                    if ev is Signal.NAK:
                        self.counters["naks"] += 1
                        nak = True
                        self._events.extend(events[i + 1 :])
                        break
                    if ev is Signal.ACK:
                        self.counters["acks"] += 1
                        continue
                    if not isinstance(ev, Telegram):
                        continue
                    if ev.command == expect:
                        self._events.extend(events[i + 1 :])
                        return ev
                    if ev.command == Response.NOT_ACKNOWLEDGED:
                        self.counters["not_acknowledged"] += 1
                        raise Lms200Error(f"the LMS rejected {telegram.describe()} (92h)")
                    if ev.command == Response.POWER_ON:
                        _LOGGER.info("lms200 power-on telegram: %s", parse_type(ev).strip())
            if nak:
                await sleep(self._clock, NAK_RETRY_DELAY_S)
                self._flush()
            else:
                self.counters["timeouts"] += 1
        raise DeviceTimeout(f"{self.url}: no {expect:02X}h answer to {telegram.describe()}")

    # -- closing -------------------------------------------------------------------------------

    async def _close(self) -> None:
        stream, self._stream = self._stream, None
        self._found_baud = None
        if stream is not None:
            await stream.close()

    async def _shutdown(self) -> None:
        """Stop continuous output and return the laser to 9600 (STB Uninitialize), bounded."""
        self.state = LinkState.STOPPING
        stream = self._stream
        if stream is not None and stream.is_open and self._found_baud is not None:
            cfg = self.config
            try:
                async with timeout(self._clock, cfg.shutdown_timeout_s * 3):
                    self._flush()
                    await self._transact(
                        select_mode(Mode.ON_REQUEST, address=cfg.address),
                        Response.MODE,
                        cfg.shutdown_timeout_s,
                        tries=2,
                    )
                    if stream.baudrate != POWER_ON_BAUD:
                        await self._transact(
                            set_baud(POWER_ON_BAUD, cfg.address),
                            Response.MODE,
                            cfg.shutdown_timeout_s,
                            tries=2,
                        )
                        stream.set_baudrate(POWER_ON_BAUD)
                _LOGGER.info("lms200: output stopped, back at %d baud", POWER_ON_BAUD)
            except (DriverError, TimeoutError) as e:
                _LOGGER.warning("lms200: clean shutdown failed: %s", e)
        await self._close()

"""A simulated SICK LMS200: the device's side of the same codec, byte for byte.

It implements the `DeviceSim` protocol (drivers.simlink) (attach/feed/line_settings_changed), so a
`PtyHost` or `TcpHost` puts it behind a pseudo-terminal or a TCP port, and it runs its own
`run()` task for the scan timing. Everything it does follows protocols.md section 8:

* power-on: silent for `power_on_delay_s`, then the 90h telegram at 9600 baud; mode 25h;
* every telegram with our address and a good CRC gets the raw ACK 06h and then its response
  (status 10h); a bad CRC gets only NAK 15h; another address gets nothing; a logically wrong
  request gets ACK and 92h;
* 20h mode changes with the installation password check (A0 00 / A0 01), the baud changes
  answered at the old rate and applied after the answer, 3Bh variants (BB 01 / BB 00), 74h/77h
  the configuration block (77h only in installation mode, short blocks update only the bytes
  present, every accepted write counted as an EEPROM write), 31h status, 3Ah type, 30h values
  on request, 10h reset (91h, then 90h after the reboot);
* baud emulation: it knows the rate the client set on the line (`line_settings_changed`) and
  drops every byte sent at another rate; its own output while the rates disagree reaches the
  client as garbage, as on a real line;
* a request cuts short the B0 on the line (6.6); `interrupt_on_request=False` finishes it
  first and answers right behind it (what some host libraries expect);
* 20 24h: a B0 telegram per scan period of the variant (26.7 ms at 0.5 degree: 37.5 scans/s),
  each leaving when its last byte would have left the UART; a scan that completes while the
  previous telegram still occupies the line is lost, so slow rates carry fewer scans (6.6);
* ranges from an injected `RangeSource` (csfd's ground-truth world), with Gaussian noise like
  the real sensor's (about 1 cm accuracy), rounded to the unit; nothing within range gives
  the no-echo code 0x1FFF, a range beyond the distance bits 0x1FF7;
* `power_cycle()`: silence, then the power-on state (9600, mode 25h) and the 90h telegram.

Time comes from the injected `clock` (drivers.clock; the daemon's clock, real or virtual), and
`run()` sleeps on it; every decision is reproducible in unit tests that call `tick(now_s)`
directly.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import math
import random
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from drivers.clock import SYSTEM_CLOCK, Clock, Wakeup
from drivers.lms200.codec import (
    ACK,
    BAUD_MODES,
    DEFAULT_PASSWORD,
    HEALTHY_STATUS,
    MEAN_SCANS_MAX,
    MEAN_SCANS_MIN,
    MIRROR_PERIOD_S,
    NAK,
    POWER_ON_BAUD,
    VARIANT_180_HALF,
    Command,
    ConfigBlock,
    LaserStatus,
    MeanValues,
    MeasuredValues,
    MeasuringMode,
    Mode,
    ModeStatus,
    Response,
    SubrangeValues,
    Telegram,
    Units,
    Variant,
    encode_ranges,
    fits_one_telegram,
    line_time_s,
    reply,
)
from drivers.lms200.codec import warm_up as warm_up_codec
from drivers.lms200.framer import CrcFault, Framer, Signal
from drivers.lms200.scan import scan_angles

_LOGGER = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]

DEFAULT_TYPE_STRING = "LMS200;30106 "  # STB matches "LMS200;30106" (6.1)
SOFTWARE_VERSION = "V02.10 "
BOOT_PROM_VERSION = "V01.00 "
# How long the LMS takes to answer a request (ACK within 60 ms, 5.2): we answer at once; the
# line time of the answer is still accounted for.
_BAUD_BY_MODE = {mode: baud for baud, mode in BAUD_MODES.items()}
# Modes the simulator streams or holds; any other monitoring mode is refused with 92h.
_SUPPORTED_MODES = {Mode.CONTINUOUS_ALL, Mode.ON_REQUEST, Mode.DIAGNOSTIC, Mode.PARTIAL_SCANS}
# Modes that send measured values by themselves, and the telegrams they send them in.
_STREAMING_MODES = {
    Mode.CONTINUOUS_ALL,
    Mode.MEAN_CONTINUOUS,
    Mode.SUBRANGE_CONTINUOUS,
    Mode.PARTIAL_SCANS,
}
_SCAN_RESPONSES = {Response.VALUES, Response.MEAN_VALUES, Response.SUBRANGE_VALUES}
# Sleep at most this long in run() so that a clock jump or a new deadline is noticed.
_RUN_MAX_SLEEP_S = 0.05


class RangeSource(Protocol):
    """What the simulated laser sees: true distances along laser-frame directions.

    `angles_rad` are relative to the laser's forward axis, counter-clockwise; the result holds
    the distance in metres to the first surface along each ray, inf where nothing is in range.
    """

    def ranges_m(self, angles_rad: FloatArray) -> FloatArray: ...


class FixedRanges:
    """A RangeSource of constant distances (a round room), for tests and `csfd sim-device`."""

    def __init__(self, range_m: float) -> None:
        self.range_m = range_m

    def ranges_m(self, angles_rad: FloatArray) -> FloatArray:
        return np.full(np.shape(angles_rad), self.range_m)


class _Link(Protocol):
    def write(self, data: bytes) -> None: ...

    def line_baud(self) -> int | None: ...

    @property
    def connected(self) -> bool: ...


@dataclass(slots=True)
class SimCounters:
    telegrams: int = 0
    acks: int = 0
    naks: int = 0
    not_acknowledged: int = 0  # 92h answers
    foreign_address: int = 0
    bytes_dropped_wrong_baud: int = 0
    bytes_garbled_out: int = 0
    bytes_dropped_powered_off: int = 0
    bytes_dropped_hung: int = 0
    scans_lost_hung: int = 0
    hangs: int = 0
    scans_sent: int = 0
    scans_lost_line_busy: int = 0
    scans_truncated: int = 0  # cut short by a host request
    indices_dropped: int = 0  # real-time indices left out: they would not fit (812 bytes)
    eeprom_writes: int = 0
    power_cycles: int = 0
    resets: int = 0

    def as_dict(self) -> dict[str, int]:
        return dataclasses.asdict(self)


@dataclass(frozen=True, slots=True)
class _Pending:
    at_s: float
    data: bytes
    baud: int  # the device's rate when the bytes were sent


class SimulatedLms200:
    """The simulated device. Attach it to a host, then run `run()` as a task beside it."""

    def __init__(
        self,
        source: RangeSource,
        *,
        address: int = 0,
        type_string: str = DEFAULT_TYPE_STRING,
        power_on_variant: Variant = VARIANT_180_HALF,
        units: Units = Units.MM,
        measuring_mode: MeasuringMode = MeasuringMode.MM8_FIELDS_DAZZLE,
        power_on_delay_s: float = 0.0,
        reset_delay_s: float = 0.05,
        interrupt_on_request: bool = True,
        range_noise_m: float = 0.005,
        dropout_prob: float = 0.0,
        seed: int = 0,
        clock: Clock = SYSTEM_CLOCK,
    ) -> None:
        warm_up_codec()  # the compiled CRC and value encoding load now, not in the first scan
        self.source = source
        self.address = address
        self.type_string = type_string
        self.power_on_variant = power_on_variant
        self.power_on_delay_s = power_on_delay_s
        self.reset_delay_s = reset_delay_s
        # True (the manual, 6.6): a host request cuts short the B0 on the line. False: the B0
        # is finished and ACK and answer follow it, as some host libraries expect.
        self.interrupt_on_request = interrupt_on_request
        self.range_noise_m = range_noise_m
        self.dropout_prob = dropout_prob
        self.password = DEFAULT_PASSWORD
        self.counters = SimCounters()
        self._rng = np.random.default_rng(seed)
        self._garble = random.Random(seed + 1)
        self.clock = clock
        self._link: _Link | None = None
        self._framer = Framer(from_device=False, address=address)
        self._host_baud: int | None = None
        self._pending: list[_Pending] = []
        self._outbox = bytearray()  # ACK and answer being assembled
        self._wake = Wakeup(clock)  # host bytes, a fault: the run loop looks again at once
        # Set whenever a host telegram has been handled (for whoever awaits a state change).
        self.telegram_handled = asyncio.Event()
        # EEPROM: survives power cycles.
        self.config = ConfigBlock.factory(units).with_measuring_mode(measuring_mode)
        self.permanent_baud = False
        # Volatile state, reset by every boot.
        self.baud = POWER_ON_BAUD
        self.mode = Mode.ON_REQUEST
        self.variant = power_on_variant
        self.powered = True
        self._ready_at_s = 0.0
        self._line_free_at_s = 0.0
        self._next_scan_at_s: float | None = None
        self._scan_index = 0
        self._revolution = 0  # mirror turns since partial scans began (mode 2Ah)
        self._mean_scans = MEAN_SCANS_MIN  # mode 26h
        self._mean_sum: FloatArray | None = None
        self._mean_count = 0
        self._subrange = (1, 1)  # mode 27h: first and last value, 1-based
        self._booted = False
        self._hung_until_s = -math.inf

    # -- drivers.simlink DeviceSim ------------------------------------------------------------

    def attach(self, link: _Link) -> None:
        self._link = link
        self._host_baud = link.line_baud()
        self._boot(self.now(), self.power_on_delay_s)

    def line_settings_changed(self, baud: int | None) -> None:
        self._host_baud = baud

    def feed(self, data: bytes) -> None:
        self.receive(data, self.now())

    # -- time --------------------------------------------------------------------------------

    @property
    def ready(self) -> bool:
        """Booted: it has sent (or queued) its 90h telegram and listens."""
        return self._booted

    @property
    def next_scan_at_s(self) -> float | None:
        """When the scan being measured completes (and its B0 starts), None when not streaming."""
        return self._next_scan_at_s

    @property
    def line_free_at_s(self) -> float:
        """When everything sent so far has left the (emulated) UART."""
        return self._line_free_at_s

    def now(self) -> float:
        return self.clock.now_s()

    async def run(self) -> None:
        """Emit scheduled output (scans, power-on telegrams) at its time; runs until cancelled."""
        while True:
            now = self.now()
            self.tick(now)
            deadline = self.next_deadline_s()
            delay = _RUN_MAX_SLEEP_S if deadline is None else min(_RUN_MAX_SLEEP_S, deadline - now)
            if delay > 0:
                await self._wake.wait_until(now + delay)

    def next_deadline_s(self) -> float | None:
        times = [p.at_s for p in self._pending]
        if self._next_scan_at_s is not None:
            times.append(self._next_scan_at_s)
        if not self._booted:
            times.append(self._ready_at_s)
        return min(times) if times else None

    def tick(self, now_s: float) -> None:
        """Do everything due by `now_s`: boot, complete scans, release pending output."""
        if not self._booted and now_s >= self._ready_at_s:
            self._booted = True
            self.powered = True
            power_on = reply(Response.POWER_ON, self._type_bytes(), self.address)
            self._queue(self._ready_at_s, power_on)
        while self._next_scan_at_s is not None and self._next_scan_at_s <= now_s:
            self._complete_scan(self._next_scan_at_s)
            self._next_scan_at_s += self._output_period_s()
        due = [p for p in self._pending if p.at_s <= now_s]
        if due:
            self._pending = [p for p in self._pending if p.at_s > now_s]
            for p in sorted(due, key=lambda p: p.at_s):
                self._write(p.data, p.baud)

    # -- faults --------------------------------------------------------------------------------

    def power_cycle(self, off_s: float = 0.1, boot_s: float | None = None) -> None:
        """Switch the power off for `off_s`, then boot (90h after `boot_s`, default the
        power-on delay). Streaming, mode and rate are lost; the EEPROM config is kept."""
        self.counters.power_cycles += 1
        now = self.now()
        self.powered = False
        self._pending.clear()
        self._next_scan_at_s = None
        self._framer.reset()
        self._boot(now, off_s + (self.power_on_delay_s if boot_s is None else boot_s))
        self._wake.wake()

    def hang(self, duration_s: float) -> None:
        """Fault: the laser goes silent and deaf for `duration_s` (no scans, no answers), then
        carries on in the same mode and rate, as a firmware hiccup would look to the host."""
        self.counters.hangs += 1
        self._hung_until_s = self.now() + duration_s
        self._wake.wake()

    def _boot(self, now_s: float, delay_s: float) -> None:
        if not self.permanent_baud:
            self.baud = POWER_ON_BAUD
        self.mode = Mode.ON_REQUEST
        self.variant = self.power_on_variant
        self._next_scan_at_s = None
        self._booted = False
        self._ready_at_s = now_s + delay_s
        self._line_free_at_s = now_s

    # -- input -----------------------------------------------------------------------------

    def receive(self, data: bytes, now_s: float) -> None:
        """Bytes from the host, sent at the line rate last reported."""
        if not self._booted:
            self.counters.bytes_dropped_powered_off += len(data)
            return
        if now_s < self._hung_until_s:
            self.counters.bytes_dropped_hung += len(data)
            return
        if self._host_baud is not None and self._host_baud != self.baud:
            self.counters.bytes_dropped_wrong_baud += len(data)
            return
        for event in self._framer.feed(data):
            if isinstance(event, CrcFault):
                if event.address in (self.address, 0):
                    self.counters.naks += 1
                    self._send_raw(now_s, bytes((NAK,)))
            elif isinstance(event, Telegram):
                if event.address not in (self.address, 0):
                    self.counters.foreign_address += 1
                    continue
                if self.interrupt_on_request:
                    self._interrupt_scan(now_s)
                self.counters.telegrams += 1
                self.counters.acks += 1
                # The raw ACK, then the answer right behind it, in one piece.
                self._outbox += bytes((ACK,))
                self._handle(event, now_s)
                self._flush_outbox(now_s)
                self.telegram_handled.set()
            elif isinstance(event, Signal):  # pragma: no cover - device-side framer has none
                pass
        self.tick(now_s)  # answers leave at once
        self._wake.wake()

    def _handle(self, t: Telegram, now_s: float) -> None:
        cmd = t.command
        if cmd == Command.SELECT_MODE and t.data:
            self._select_mode(t.data, now_s)
        elif cmd == Command.STATUS:
            self._answer(now_s, Response.STATUS, self.status().to_data())
        elif cmd == Command.ERRORS:
            self._answer(now_s, Response.ERRORS, b"")
        elif cmd == Command.TYPE:
            self._answer(now_s, Response.TYPE, self._type_bytes())
        elif cmd == Command.READ_CONFIG:
            self._answer(now_s, Response.CONFIG, self.config.raw)
        elif cmd == Command.WRITE_CONFIG:
            self._write_config(t.data, now_s)
        elif cmd == Command.VARIANT and len(t.data) == 4:
            requested = Variant(t.data[0] | t.data[1] << 8, t.data[2] | t.data[3] << 8)
            # 100/0.25 with real-time indices would need an 814-byte B0: refused (BB 00).
            ok = requested.valid and fits_one_telegram(requested, self.config.realtime_indices)
            if ok:
                self.variant = requested
                if self._next_scan_at_s is not None:
                    self._next_scan_at_s = now_s + self._output_period_s()
            self._answer(now_s, Response.VARIANT, bytes((int(ok),)) + t.data)
        elif cmd == Command.REQUEST_VALUES and t.data == b"\x01":
            self._answer(now_s, Response.VALUES, self._measure().to_data())
        elif cmd == Command.PERMANENT_BAUD and len(t.data) == 1 and t.data[0] in (0, 1):
            self.permanent_baud = t.data[0] == 1
            self._answer(now_s, Response.PERMANENT_BAUD, t.data)
        elif cmd == Command.INIT:
            self._reset(now_s)
        else:
            self.counters.not_acknowledged += 1
            self._answer(now_s, Response.NOT_ACKNOWLEDGED, b"")

    def _select_mode(self, data: bytes, now_s: float) -> None:
        try:
            mode = Mode(data[0])
        except ValueError:
            mode = None
        if mode in (Mode.INSTALLATION, Mode.TEST_PASSWORD) and len(data) == 9:
            good = data[1:] == self.password
            if good and mode == Mode.INSTALLATION:
                self._set_mode(Mode.INSTALLATION, now_s)
            status = ModeStatus.OK if good else ModeStatus.WRONG_PASSWORD
            self._answer(now_s, Response.MODE, bytes((status,)))
        elif mode in _BAUD_BY_MODE and len(data) == 1:
            assert mode is not None
            # The answer leaves at the old rate; then the UART switches (6.1).
            self._answer(now_s, Response.MODE, bytes((ModeStatus.OK,)))
            self._flush_outbox(now_s)
            self.baud = _BAUD_BY_MODE[mode]
            self._framer.reset()
        elif mode in _SUPPORTED_MODES and len(data) == 1:
            assert mode is not None
            self._set_mode(mode, now_s)
            self._answer(now_s, Response.MODE, bytes((ModeStatus.OK,)))
        elif (
            mode == Mode.MEAN_CONTINUOUS
            and len(data) == 2
            and MEAN_SCANS_MIN <= data[1] <= MEAN_SCANS_MAX
        ):
            self._mean_scans = data[1]
            self._set_mode(Mode.MEAN_CONTINUOUS, now_s)
            self._answer(now_s, Response.MODE, bytes((ModeStatus.OK,)))
        elif mode == Mode.SUBRANGE_CONTINUOUS and len(data) == 5 and self._subrange_ok(data):
            self._subrange = (data[1] | data[2] << 8, data[3] | data[4] << 8)
            self._set_mode(Mode.SUBRANGE_CONTINUOUS, now_s)
            self._answer(now_s, Response.MODE, bytes((ModeStatus.OK,)))
        else:
            self.counters.not_acknowledged += 1
            self._answer(now_s, Response.NOT_ACKNOWLEDGED, b"")

    def _subrange_ok(self, data: bytes) -> bool:
        first, last = data[1] | data[2] << 8, data[3] | data[4] << 8
        return 1 <= first <= last <= self.variant.value_count

    def _set_mode(self, mode: Mode, now_s: float) -> None:
        streaming_before = self.mode in _STREAMING_MODES and self._next_scan_at_s is not None
        self.mode = mode
        self._mean_sum = None
        self._mean_count = 0
        if mode in _STREAMING_MODES:
            if not streaming_before:
                self._next_scan_at_s = now_s + self._output_period_s()
                self._revolution = 0
        else:
            self._next_scan_at_s = None

    def _output_period_s(self) -> float:
        """A partial scan leaves after every mirror revolution (6.6); anything else once per
        whole scan of the variant."""
        if self.mode == Mode.PARTIAL_SCANS:
            return MIRROR_PERIOD_S
        return self.variant.scan_period_s

    def _write_config(self, data: bytes, now_s: float) -> None:
        ok = self.mode == Mode.INSTALLATION and 7 <= len(data) <= len(self.config.raw)
        if ok:
            candidate = self.config.merged(data)
            try:
                candidate.units  # noqa: B018 - validates the units byte
                candidate.measuring_mode  # noqa: B018
            except ValueError:
                ok = False
            if ok and not fits_one_telegram(self.variant, candidate.realtime_indices):
                ok = False  # indices on a 401-value scan: no telegram could carry it
            if ok:
                self.config = candidate
                self.counters.eeprom_writes += 1
        self._answer(now_s, Response.WRITE_CONFIG, bytes((int(ok),)) + self.config.raw)

    def _reset(self, now_s: float) -> None:
        self.counters.resets += 1
        self._answer(now_s, Response.RESET_ACK, b"")
        self._flush_outbox(now_s)
        self._framer.reset()
        # 91h leaves at the current rate; then the unit reboots into 9600 / mode 25h.
        self._boot(self._line_free_at_s, self.reset_delay_s)

    # -- output ------------------------------------------------------------------------------

    def status(self) -> LaserStatus:
        return LaserStatus(
            software_version=SOFTWARE_VERSION,
            operating_mode=int(self.mode),
            status=0,
            variant_type=0,
            measuring_mode=int(self.config.measuring_mode),
            variant=self.variant,
            baud_word=0,
            permanent_baud=self.permanent_baud,
            address=self.address,
            units=int(self.config.units),
            laser_on=True,
            boot_prom_version=BOOT_PROM_VERSION,
        )

    def _type_bytes(self) -> bytes:
        return self.type_string.encode("ascii")

    def _answer(self, now_s: float, command: int, data: bytes) -> None:
        self._outbox += reply(command, data, self.address, HEALTHY_STATUS).to_bytes()

    def _flush_outbox(self, now_s: float) -> None:
        if self._outbox:
            self._send_raw(now_s, bytes(self._outbox))
            self._outbox.clear()

    def _send_raw(self, now_s: float, data: bytes) -> None:
        """Queue bytes behind whatever occupies the line; they leave when their last byte does."""
        start = max(now_s, self._line_free_at_s)
        self._line_free_at_s = start + line_time_s(len(data), self.baud)
        self._queue_bytes(self._line_free_at_s if self._pace_replies else start, data)

    # Replies leave at once (the pty is instantaneous and the host would wait otherwise);
    # only scans are held until their last byte would have left.
    _pace_replies = False

    def _queue(self, at_s: float, t: Telegram) -> None:
        self._queue_bytes(at_s, t.to_bytes())

    def _queue_bytes(self, at_s: float, data: bytes) -> None:
        self._pending.append(_Pending(at_s, data, self.baud))

    def _interrupt_scan(self, now_s: float) -> None:
        """A host request cuts short a B0 still on the line (6.6): the bytes already sent
        arrive, the rest never does, and the line is free for the answer."""
        keep: list[_Pending] = []
        for p in self._pending:
            is_scan = len(p.data) > 4 and p.data[4] in _SCAN_RESPONSES
            start_s = p.at_s - line_time_s(len(p.data), p.baud)
            if is_scan and p.at_s > now_s:
                sent = int((now_s - start_s) / line_time_s(1, p.baud)) if now_s > start_s else 0
                if sent > 0:
                    self._write(p.data[:sent], p.baud)
                self.counters.scans_truncated += 1
                self.counters.scans_sent -= 1
                self._line_free_at_s = now_s
            else:
                keep.append(p)
        self._pending = keep

    def _complete_scan(self, at_s: float) -> None:
        """A scan has just been measured: send it if the line is free, else it is lost."""
        if at_s < self._hung_until_s:
            self.counters.scans_lost_hung += 1
            return
        if self._line_free_at_s > at_s + 1e-9:
            self.counters.scans_lost_line_busy += 1
            return
        out = self._scan_output()
        if out is None:
            return  # a mean still collecting its scans
        raw = reply(out[0], out[1], self.address).to_bytes()
        self._line_free_at_s = at_s + line_time_s(len(raw), self.baud)
        self._queue_bytes(self._line_free_at_s, raw)
        self.counters.scans_sent += 1

    def _scan_output(self) -> tuple[int, bytes] | None:
        """The telegram (response code, data) the current mode sends for the scan just
        measured; None while a mean still collects scans."""
        if self.mode == Mode.MEAN_CONTINUOUS:
            return self._mean_output()
        values = self._measure()
        if self.mode == Mode.SUBRANGE_CONTINUOUS:
            first, last = self._subrange
            sub = dataclasses.replace(values, values=values.values[first - 1 : last])
            return Response.SUBRANGE_VALUES, SubrangeValues(first, last, sub).to_data()
        if self.mode == Mode.PARTIAL_SCANS:
            # Revolution k of a scan measures every revolutions-th value from the k-th: the
            # partial index counts quarter degrees (00 = x.00, 01 = x.25, 10 = x.50, 6.4).
            revolutions = self.variant.revolutions
            k = self._revolution % revolutions
            self._revolution += 1
            quarter = k * self.variant.resolution_cdeg // 25
            part = dataclasses.replace(
                values, values=values.values[k::revolutions], partial=True, partial_index=quarter
            )
            return Response.VALUES, part.to_data()
        return Response.VALUES, values.to_data()

    def _mean_output(self) -> tuple[int, bytes] | None:
        ranges = self._true_noisy_ranges()
        self._mean_sum = ranges if self._mean_sum is None else self._mean_sum + ranges
        self._mean_count += 1
        if self._mean_count < self._mean_scans:
            return None
        mean = self._mean_sum / self._mean_count
        self._mean_sum, self._mean_count = None, 0
        values = self._encode(mean)
        return Response.MEAN_VALUES, MeanValues(self._mean_scans, values).to_data()

    def _true_noisy_ranges(self) -> FloatArray:
        angles = scan_angles(self.variant)
        truth = np.asarray(self.source.ranges_m(angles), dtype=np.float64)
        noisy = truth + self._rng.normal(0.0, self.range_noise_m, truth.shape)
        if self.dropout_prob > 0:
            noisy[self._rng.random(truth.shape) < self.dropout_prob] = math.inf
        noisy[~np.isfinite(truth)] = math.inf
        return noisy

    def _measure(self) -> MeasuredValues:
        return self._encode(self._true_noisy_ranges())

    def _encode(self, noisy: FloatArray) -> MeasuredValues:
        units = self.config.units
        words = encode_ranges(noisy, units, self.config.measuring_mode)
        self._scan_index = (self._scan_index + 1) & 0xFF
        realtime = self.config.realtime_indices
        if realtime and not fits_one_telegram(self.variant, realtime):
            # Set behind the protocol's back (the refusals above keep the LMS's own paths out
            # of this state): send the scan without its indices rather than die.
            if not self.counters.indices_dropped:
                _LOGGER.warning("sim lms200: 401 values leave no room for real-time indices")
            self.counters.indices_dropped += 1
            realtime = False
        return MeasuredValues(
            values=tuple(words.tolist()),
            units=units,
            scan_index=self._scan_index if realtime else None,
            telegram_index=self._scan_index if realtime else None,
        )

    def _write(self, data: bytes, baud: int) -> None:
        link = self._link
        if link is None or not link.connected:
            return
        host = link.line_baud()
        if host is not None and host != baud:
            # Sent at another rate than the receiver's: the host's UART sees garbage.
            self.counters.bytes_garbled_out += len(data)
            data = self._garble.randbytes(len(data))
        link.write(data)

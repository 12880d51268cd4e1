"""Fault injection between a client and a device simulator, in a wrapper, never in the simulators.

`FaultySim(sim, Faults(...))` is itself a DeviceSim that applies the faults to the bytes in
both directions (byte-at-a-time delivery, loss, bit flips, garbage bursts, delay) and
forwards everything else. Unplugging is the host's job. Random faults use their own seeded
`random.Random`, so a failing test replays. Delays and byte gaps are timed on the injected
clock (drivers.clock).
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
import random
from collections.abc import Callable
from dataclasses import dataclass

from drivers.clock import SYSTEM_CLOCK, Clock
from drivers.simlink import DeviceSim, SimLink

# Byte-at-a-time delivery paces bytes at the line rate: 8N1 is 10 bits per byte, and a line
# without a rate (TCP) counts as 9600 baud.
BITS_PER_BYTE = 10
DEFAULT_LINE_BAUD = 9600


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

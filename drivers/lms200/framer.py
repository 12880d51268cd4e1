"""Incremental LMS200 framer: bytes in any fragmentation -> telegrams, ACK/NAK, CRC faults.

The telegram has no end marker and its data may contain STX, so the framer looks for STX
followed by an acceptable address byte, reads the length, waits for the whole telegram and
checks the CRC (5.1). On a bad CRC it resumes at the byte after that STX (not after the whole
false span: a real telegram may start inside it). It never raises on garbage; it counts what it
dropped. Pure: no asyncio, no serial.

The host side (`from_device=True`) also sees the single raw ACK (06h) and NAK (15h) bytes the
LMS sends between telegrams (5.2). The device side (`from_device=False`) reports telegrams
whose CRC failed, because the LMS answers them with NAK when the address is its own.
"""

from __future__ import annotations

import enum
import re
from dataclasses import dataclass

from drivers.lms200.codec import (
    ACK,
    FRAME_OVERHEAD_BYTES,
    MAX_LENGTH_FIELD,
    NAK,
    REPLY_ADDRESS_BIT,
    STX,
    Telegram,
    crc16,
)


class Signal(enum.Enum):
    """The single raw bytes of 5.2."""

    ACK = ACK
    NAK = NAK


@dataclass(frozen=True, slots=True)
class CrcFault:
    """A well-framed candidate whose CRC did not match (the device answers NAK to its address)."""

    address: int
    length: int


Event = Telegram | Signal | CrcFault

_HEADER_BYTES = 4  # STX, address, length low, length high


@dataclass(slots=True)
class FramerCounters:
    telegrams: int = 0
    dropped_bytes: int = 0  # bytes that belonged to no telegram, ACK or NAK
    crc_errors: int = 0  # candidates that were framed but failed the CRC
    signals: int = 0  # ACK and NAK bytes
    abandoned: int = 0  # incomplete candidates given up after silence

    def as_dict(self) -> dict[str, int]:
        return {
            "telegrams": self.telegrams,
            "dropped_bytes": self.dropped_bytes,
            "crc_errors": self.crc_errors,
            "signals": self.signals,
            "abandoned": self.abandoned,
        }


class Framer:
    """Feed bytes, get events. `address` is the LMS address (0 by default)."""

    def __init__(self, *, from_device: bool, address: int = 0) -> None:
        self.from_device = from_device
        self.address = address
        self.counters = FramerCounters()
        self._buf = bytearray()
        if from_device:
            # From the LMS: the reply address, and the raw ACK/NAK bytes between telegrams.
            self._start = re.compile(b"[" + bytes((STX, ACK, NAK)) + b"]")
            self._min_length = 2  # command and status byte
        else:
            self._start = re.compile(bytes((STX,)))
            self._min_length = 1  # a command byte
        self._reply_address = address | REPLY_ADDRESS_BIT

    @property
    def pending_bytes(self) -> int:
        """Bytes held while a telegram is incomplete."""
        return len(self._buf)

    def reset(self) -> None:
        """Forget a partial telegram (after a baud change, the old bytes mean nothing)."""
        self.counters.dropped_bytes += len(self._buf)
        self._buf.clear()

    def abandon_partial(self) -> list[Event]:
        """The line has been silent for longer than the LMS ever pauses inside a telegram: the
        incomplete candidate at the head is dead (a B0 cut short by a request, or garbage that
        looked like a header). Drop its STX and rescan what followed, which may hold the
        answer the false length had swallowed; repeat until nothing is pending."""
        out: list[Event] = []
        while self._buf:
            del self._buf[0]
            self.counters.dropped_bytes += 1
            self.counters.abandoned += 1
            out += self.feed(b"")
        return out

    def _address_ok(self, a: int) -> bool:
        if self.from_device:
            return a == self._reply_address
        return a < REPLY_ADDRESS_BIT

    def feed(self, data: bytes) -> list[Event]:
        buf = self._buf
        buf += data
        out: list[Event] = []
        pos = 0
        n = len(buf)
        counters = self.counters
        while pos < n:
            b = buf[pos]
            if b != STX:
                if self.from_device and b in (ACK, NAK):
                    out.append(Signal(b))
                    counters.signals += 1
                    pos += 1
                    continue
                m = self._start.search(buf, pos)
                nxt = n if m is None else m.start()
                counters.dropped_bytes += nxt - pos
                pos = nxt
                continue
            if n - pos < 2:
                break
            if not self._address_ok(buf[pos + 1]):
                counters.dropped_bytes += 1
                pos += 1
                continue
            if n - pos < _HEADER_BYTES:
                break
            length = buf[pos + 2] | buf[pos + 3] << 8
            if not self._min_length <= length <= MAX_LENGTH_FIELD:
                counters.dropped_bytes += 1
                pos += 1
                continue
            total = FRAME_OVERHEAD_BYTES + length
            if n - pos < total:
                break
            end = pos + total
            crc = buf[end - 2] | buf[end - 1] << 8
            if crc != crc16(bytes(buf[pos : end - 2])):
                counters.crc_errors += 1
                counters.dropped_bytes += 1
                if not self.from_device:
                    out.append(CrcFault(buf[pos + 1], length))
                pos += 1
                continue
            out.append(Telegram.from_checked_bytes(bytes(buf[pos:end])))
            counters.telegrams += 1
            pos = end
        del buf[:pos]
        return out

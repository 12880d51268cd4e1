"""An incremental P2OS framer: bytes in (any chunking), packet bodies out. Never raises.

It slides to FA FB, checks the count byte at once (3..200, else it is not a header), waits
for the whole packet, and verifies the checksum. A packet that fails resumes the scan at the
byte after its FA rather than skipping the whole span (protocols.md 7.1): FA FB can occur
inside data (XPOS = 0xFBFA), and a truncated packet must not swallow the next good one.
Counts: `packets` good, `bad_checksums`, `bad_counts` (an FA FB followed by an impossible
count), `dropped_bytes` (bytes that were not part of any good packet), and `abandoned`
(candidates given up by `abandon_partial()` after a silence).
"""

from __future__ import annotations

from drivers.p2os.codec import HEADER, MAX_COUNT, MIN_COUNT, checksum


class Framer:
    def __init__(self) -> None:
        self._buf = bytearray()
        self.packets = 0
        self.bad_checksums = 0
        self.bad_counts = 0
        self.dropped_bytes = 0
        self.abandoned = 0

    @property
    def pending(self) -> int:
        """Bytes held waiting for the rest of a packet."""
        return len(self._buf)

    def reset(self) -> None:
        """Forget a partial packet (after a reconnect); its bytes count as dropped."""
        self.dropped_bytes += len(self._buf)
        self._buf.clear()

    def counters(self) -> dict[str, int]:
        return {
            "packets": self.packets,
            "bad_checksums": self.bad_checksums,
            "bad_counts": self.bad_counts,
            "dropped_bytes": self.dropped_bytes,
            "abandoned": self.abandoned,
        }

    def abandon_partial(self) -> list[bytes]:
        """The line has been silent for longer than a robot pauses inside a packet: the
        incomplete candidate at the head is dead (garbage that looked like a header, with a
        count that swallowed the real packet behind it). Drop its FA and rescan what followed,
        which may hold that packet; repeat until nothing is pending."""
        out: list[bytes] = []
        while self._buf:
            del self._buf[0]
            self.dropped_bytes += 1
            self.abandoned += 1
            out += self.feed(b"")
        return out

    def feed(self, data: bytes) -> list[bytes]:
        """Add bytes; return the bodies of every packet completed by them."""
        buf = self._buf
        buf += data
        out: list[bytes] = []
        pos = 0
        n = len(buf)
        while True:
            start = buf.find(HEADER, pos)
            if start < 0:
                # Keep a trailing FA: it may be the first half of a header.
                keep = n - 1 if n > pos and buf[n - 1] == HEADER[0] else n
                self.dropped_bytes += keep - pos
                pos = keep
                break
            self.dropped_bytes += start - pos
            pos = start
            if n - pos < 3:
                break  # need the count byte
            count = buf[pos + 2]
            if not MIN_COUNT <= count <= MAX_COUNT:
                self.bad_counts += 1
                self.dropped_bytes += 1
                pos += 1
                continue
            end = pos + 3 + count
            if end > n:
                break  # wait for the rest
            body = bytes(buf[pos + 3 : end - 2])
            if checksum(body) == (buf[end - 2] << 8 | buf[end - 1]):
                out.append(body)
                self.packets += 1
                pos = end
            else:
                self.bad_checksums += 1
                self.dropped_bytes += 1
                pos += 1
        del buf[:pos]
        return out

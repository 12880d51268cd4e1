"""The incremental framer: whole, byte by byte, wrapped in garbage, random bytes and chunks."""

from __future__ import annotations

import random

from hypothesis import given
from hypothesis import strategies as st

from drivers.lms200 import codec
from drivers.lms200.codec import MeasuredValues, Telegram, Units
from drivers.lms200.framer import CrcFault, Event, Framer, Signal

B0 = codec.reply(
    codec.Response.VALUES, MeasuredValues(tuple(range(0, 3610, 10)), Units.MM).to_data()
)
# Replies with STX (02h) and the reply address (80h) inside their data, as the listing warns.
TRICKY = codec.reply(codec.Response.TYPE, b"\x02\x80\x02\x80\x06\x15")
REPLIES: list[Telegram] = [
    codec.reply(codec.Response.MODE, b"\x00"),
    B0,
    TRICKY,
    codec.reply(codec.Response.VARIANT, bytes.fromhex("01 B4 00 32 00")),
]
# What the host receives: each reply preceded by its raw ACK.
STREAM = b"".join(bytes((codec.ACK,)) + t.to_bytes() for t in REPLIES)
EXPECTED: list[Event] = [e for t in REPLIES for e in (Signal.ACK, t)]


def feed_all(f: Framer, chunks: list[bytes]) -> list[Event]:
    out: list[Event] = []
    for c in chunks:
        out += f.feed(c)
    return out


def test_whole_stream() -> None:
    f = Framer(from_device=True)
    assert f.feed(STREAM) == EXPECTED
    assert f.counters.as_dict() == {
        "telegrams": 4,
        "dropped_bytes": 0,
        "crc_errors": 0,
        "signals": 4,
        "abandoned": 0,
    }
    assert f.pending_bytes == 0


def test_byte_by_byte() -> None:
    f = Framer(from_device=True)
    assert feed_all(f, [STREAM[i : i + 1] for i in range(len(STREAM))]) == EXPECTED
    assert f.counters.dropped_bytes == 0


def test_wrapped_in_garbage_resynchronises_and_counts() -> None:
    # Garbage with false starts: STX + wrong address, STX + right address + absurd length.
    garbage = b"\x11\x02\x81\x33\x02\x80\xff\xff\x44"
    f = Framer(from_device=True)
    assert f.feed(garbage + STREAM + garbage + STREAM) == EXPECTED + EXPECTED
    assert f.counters.dropped_bytes == 2 * len(garbage)
    assert f.counters.telegrams == 8


def test_nak_and_ack_between_telegrams() -> None:
    f = Framer(from_device=True)
    assert f.feed(b"\x15\x06" + REPLIES[0].to_bytes()) == [Signal.NAK, Signal.ACK, REPLIES[0]]


def test_truncated_b0_does_not_swallow_the_next_reply() -> None:
    # A host request cuts a B0 short (protocols.md 6.6); the A0 reply right after it must be
    # found inside the span the false length claimed.
    truncated = B0.to_bytes()[:300]
    answer = codec.reply(codec.Response.MODE, b"\x00").to_bytes()
    f = Framer(from_device=True)
    out = f.feed(truncated + b"\x06" + answer + B0.to_bytes())
    telegrams = [e for e in out if isinstance(e, Telegram)]
    assert telegrams[:1] == [REPLIES[0]]
    assert telegrams[-1] == B0
    assert f.counters.crc_errors >= 1
    assert f.pending_bytes == 0


def test_bad_crc_is_dropped_and_counted_and_the_next_telegram_survives() -> None:
    bad = bytearray(REPLIES[0].to_bytes())
    bad[-1] ^= 0xFF
    f = Framer(from_device=True)
    assert f.feed(bytes(bad) + REPLIES[3].to_bytes()) == [REPLIES[3]]
    assert f.counters.crc_errors == 1


def test_header_split_across_chunks() -> None:
    raw = REPLIES[0].to_bytes()
    f = Framer(from_device=True)
    assert f.feed(b"\x99" + raw[:1]) == []
    assert f.feed(raw[1:3]) == []
    assert f.feed(raw[3:]) == [REPLIES[0]]
    assert f.counters.dropped_bytes == 1


def test_device_side_reports_bad_crc_with_address_for_nak() -> None:
    req = codec.set_baud(500000).to_bytes()
    bad = req[:-1] + bytes((req[-1] ^ 1,))
    f = Framer(from_device=False)
    out = f.feed(bad + req + codec.request(codec.Command.TYPE, address=5).to_bytes())
    assert out[0] == CrcFault(address=0, length=2)
    assert out[1] == Telegram.from_bytes(req)
    assert isinstance(out[2], Telegram)
    assert out[2].address == 5
    # Replies (address >= 80h) are no requests: a device ignores them.
    assert f.feed(REPLIES[0].to_bytes()) == []


def test_reset_forgets_a_partial_telegram() -> None:
    f = Framer(from_device=True)
    f.feed(B0.to_bytes()[:100])
    assert f.pending_bytes == 100
    f.reset()
    assert f.pending_bytes == 0
    assert f.counters.dropped_bytes == 100
    assert f.feed(REPLIES[0].to_bytes()) == [REPLIES[0]]


@given(st.lists(st.integers(1, 64), min_size=1, max_size=200))
def test_any_chunking_gives_the_same_events(sizes: list[int]) -> None:
    chunks, i = [], 0
    while i < len(STREAM):
        n = sizes[len(chunks) % len(sizes)]
        chunks.append(STREAM[i : i + n])
        i += n
    assert feed_all(Framer(from_device=True), chunks) == EXPECTED


@given(st.binary(max_size=3000), st.booleans())
def test_random_bytes_never_raise(data: bytes, from_device: bool) -> None:
    f = Framer(from_device=from_device)
    f.feed(data)
    c = f.counters
    # Every byte is accounted for: dropped, a signal, in a telegram, or still pending.
    assert c.dropped_bytes + c.signals + f.pending_bytes <= len(data)


@given(st.integers(0, 2**32), st.integers(0, 40))
def test_garbage_then_stream_recovers_every_telegram(seed: int, garbage_len: int) -> None:
    rng = random.Random(seed)
    garbage = bytes(rng.choice(b"\x02\x80\x00\x11\xff") for _ in range(garbage_len))
    f = Framer(from_device=True)
    # A whole B0 after the garbage flushes any false start the garbage left pending.
    out = f.feed(garbage + STREAM + B0.to_bytes())
    telegrams = [e for e in out if isinstance(e, Telegram)]
    assert telegrams[-5:] == [*REPLIES, B0]


def test_abandoning_a_dead_partial_yields_the_swallowed_answer() -> None:
    # A B0 cut short by a request, then the ACK and the answer, then silence: the B0's length
    # swallows the answer until the partial is given up.
    answer = codec.reply(codec.Response.MODE, b"\x00")
    f = Framer(from_device=True)
    assert f.feed(B0.to_bytes()[:200] + b"\x06" + answer.to_bytes()) == []
    assert f.abandon_partial() == [Signal.ACK, answer]
    assert f.pending_bytes == 0
    assert f.counters.abandoned >= 1
    assert f.counters.dropped_bytes == 200

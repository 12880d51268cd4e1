"""The incremental framer: whole, byte by byte, wrapped in garbage, random bytes."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from drivers.p2os.codec import RawSip, encode_packet, encode_sip
from drivers.p2os.framer import Framer

SIP = encode_sip(RawSip(0x33, 1000, 500, 1024, 100, 100, 125, 0, 1024, 1, 0, ((0, 2000),)))
BODIES = [b"\x00", b"\x01", b"\x02", SIP, b"\x04\x3b\x01\x00", bytes([0x0B, 0x3B, 0xFA, 0xFB])]
STREAM = b"".join(encode_packet(b) for b in BODIES)


def test_whole_stream() -> None:
    f = Framer()
    assert f.feed(STREAM) == BODIES
    assert f.counters() == {
        "packets": 6,
        "bad_checksums": 0,
        "bad_counts": 0,
        "dropped_bytes": 0,
        "abandoned": 0,
    }
    assert f.pending == 0


def test_byte_by_byte() -> None:
    f = Framer()
    out: list[bytes] = []
    for i in range(len(STREAM)):
        out += f.feed(STREAM[i : i + 1])
    assert out == BODIES
    assert f.dropped_bytes == 0


def test_wrapped_in_garbage_resynchronises_and_counts() -> None:
    garbage = b"\x11\xfa\x22\xfa\xfb\x01\xfa\xfb\xff\x33"
    f = Framer()
    assert f.feed(garbage + STREAM + garbage + STREAM) == BODIES + BODIES
    # "FA FB 01" and "FA FB FF" carry impossible counts.
    assert f.bad_counts == 4
    # The trailing garbage before the 2nd copy: dropped; nothing of the packets was.
    assert f.dropped_bytes == 2 * len(garbage)


def test_bad_checksum_rescans_inside_the_failed_packet() -> None:
    # A truncated SIP whose count swallows the next good packet: the good one must survive.
    truncated = encode_packet(SIP)[:12]
    good = encode_packet(b"\x04\x3b\x01\x00")
    f = Framer()
    out = f.feed(truncated + good + encode_packet(SIP))
    assert b"\x04\x3b\x01\x00" in out
    assert out[-1] == SIP
    assert f.bad_checksums >= 1


def test_header_split_across_chunks() -> None:
    pkt = encode_packet(b"\x0b\x3b\xc8\x00")
    f = Framer()
    assert f.feed(b"\x99" + pkt[:1]) == []
    assert f.feed(pkt[1:2]) == []
    assert f.feed(pkt[2:]) == [b"\x0b\x3b\xc8\x00"]
    assert f.dropped_bytes == 1


def test_flipped_bit_is_a_bad_checksum_not_a_crash() -> None:
    pkt = bytearray(encode_packet(SIP))
    pkt[10] ^= 0x04
    f = Framer()
    assert f.feed(bytes(pkt) + encode_packet(b"\x00")) == [b"\x00"]
    assert f.bad_checksums == 1


@given(st.binary(max_size=600), st.lists(st.integers(1, 50), max_size=30))
def test_random_bytes_never_raise_and_bytes_are_accounted(data: bytes, cuts: list[int]) -> None:
    f = Framer()
    pos, got = 0, 0
    for c in cuts:
        got += sum(len(b) + 5 for b in f.feed(data[pos : pos + c]))
        pos += c
    got += sum(len(b) + 5 for b in f.feed(data[pos:]))
    assert got + f.dropped_bytes + f.pending == len(data)


@given(
    st.lists(st.binary(min_size=1, max_size=60), min_size=1, max_size=8),
    st.lists(st.binary(max_size=30), min_size=9, max_size=9),
    st.integers(1, 17),
)
def test_packets_survive_any_garbage_between_them(
    bodies: list[bytes], garbage: list[bytes], chunk: int
) -> None:
    # Garbage without FA cannot start a false header, so every packet must come out.
    clean = [g.replace(b"\xfa", b"") for g in garbage]
    stream = b"".join(g + encode_packet(b) for g, b in zip(clean, bodies, strict=False))
    f = Framer()
    out: list[bytes] = []
    for i in range(0, len(stream), chunk):
        out += f.feed(stream[i : i + chunk])
    assert out == bodies


def test_a_false_header_is_abandoned_and_the_packet_behind_it_found() -> None:
    # Garbage "FA FB 40 ..." claims 64 more bytes and swallows the SYNC0 echo behind it; in a
    # handshake nothing follows, so only abandoning the candidate finds the echo.
    f = Framer()
    echo = encode_packet(b"\x00")
    assert f.feed(b"\xfa\xfb\x40\x11\x22" + echo) == []
    assert f.pending > 0
    assert f.abandon_partial() == [b"\x00"]
    assert f.pending == 0
    assert f.counters()["abandoned"] >= 1
    assert f.abandon_partial() == []  # nothing pending: nothing to do

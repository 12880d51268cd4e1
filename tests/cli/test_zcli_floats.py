"""The zenoh CLI plugin prints float32 fields as the decimals they were sent as."""

from __future__ import annotations

import json
import math
import struct

import msgpack
from hypothesis import given
from hypothesis import strategies as st

from teamnet.zcli import decode_msgpack, shortest_float32


def _as_float32(value: float) -> float:
    single: float = struct.unpack("<f", struct.pack("<f", value))[0]
    return single


def test_float32_payload_prints_without_noise() -> None:
    payload = msgpack.packb({"pose": [-4.2, 1.35, 0.1]}, use_single_float=True)
    assert _as_float32(-4.2) == -4.199999809265137  # the noise this removes
    assert json.loads(decode_msgpack("csf/x", payload)) == {"pose": [-4.2, 1.35, 0.1]}


def test_float64_payload_keeps_its_digits() -> None:
    payload = msgpack.packb({"t_s": 0.1 + 0.2, "big": 1e300})
    assert json.loads(decode_msgpack("csf/x", payload)) == {"t_s": 0.1 + 0.2, "big": 1e300}


@given(st.floats(width=32, allow_nan=False))
def test_shortest_float32_reads_back_to_the_same_float32(value: float) -> None:
    short = shortest_float32(value)
    assert _as_float32(short) == value
    assert len(repr(short)) <= len(repr(value))


def test_non_finite_values_pass_through() -> None:
    assert shortest_float32(math.inf) == math.inf
    assert math.isnan(shortest_float32(math.nan))

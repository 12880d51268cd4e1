"""Codec plugins for the `zenoh` command of PyPI's zenoh-cli (installed with csfd).

    zenoh --connect tcp/127.0.0.1:7452 --cfg scouting/multicast/enabled:false \
        subscribe -k 'csf/**' --decoder csf --line '{key} {value}'

Entry points (pyproject.toml): decoders `csf` (a team message as one JSON line, or why it
would be dropped) and `msgpack` (any msgpack payload as JSON); encoder `msgpack` (JSON text
to msgpack, for `zenoh put --encoder msgpack`).
"""

from __future__ import annotations

import json
import struct
from typing import Any

import msgpack

from teamnet.errors import MessageError
from teamnet.messages import decode, to_jsonable

# Significant digits that always round-trip a float32 (FLT_DECIMAL_DIG).
_FLOAT32_MAX_DIGITS = 9


def shortest_float32(value: float) -> float:
    """A float that is exactly a float32 (as msgpack's float32 fields decode) as the shortest
    decimal that reads back to the same float32: -4.199999809265137 -> -4.2. Any other float
    (a float64 that no float32 equals) is returned unchanged."""
    if _as_float32(value) != value:
        return value
    for digits in range(1, _FLOAT32_MAX_DIGITS + 1):
        short = float(f"{value:.{digits}g}")
        if _as_float32(short) == value:
            return short
    return value


def _as_float32(value: float) -> float | None:
    """The float32 nearest `value`, or None beyond float32's range."""
    try:
        single: float = struct.unpack("<f", struct.pack("<f", value))[0]
    except OverflowError:
        return None
    return single


def _without_float32_noise(value: Any) -> Any:
    if isinstance(value, float):
        return shortest_float32(value)
    if isinstance(value, dict):
        return {k: _without_float32_noise(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_without_float32_noise(v) for v in value]
    return value


def _dumps(value: Any) -> str:
    return json.dumps(_without_float32_noise(value), separators=(",", ":"), ensure_ascii=False)


def decode_msgpack(key: str, payload: bytes) -> str:
    """Any msgpack payload as one line of JSON (bytes as hex)."""
    try:
        return _dumps(to_jsonable(payload))
    except (ValueError, TypeError, msgpack.UnpackException) as e:
        return _dumps({"error": f"not msgpack: {e}", "hex": payload.hex()})


def decode_csf(key: str, payload: bytes) -> str:
    """A team message as one line of JSON; one the team would drop says why."""
    try:
        decode(payload)
    except MessageError as e:
        try:
            raw = to_jsonable(payload)
        except (ValueError, TypeError, msgpack.UnpackException):
            raw = {"hex": payload.hex()}
        return _dumps({"dropped": e.reason.value, "detail": e.detail, "raw": raw})
    return _dumps(to_jsonable(payload))


def encode_msgpack(key: str, value: str) -> bytes:
    """JSON text (from the command line) as msgpack."""
    data: bytes = msgpack.packb(json.loads(value))
    return data

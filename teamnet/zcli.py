"""Codec plugins for the `zenoh` command of PyPI's zenoh-cli (installed with csfd).

    zenoh --connect tcp/127.0.0.1:7452 --cfg scouting/multicast/enabled:false \
        subscribe -k 'csf/**' --decoder csf --line '{key} {value}'

Entry points (pyproject.toml): decoders `csf` (a team message as one JSON line, or why it
would be dropped) and `msgpack` (any msgpack payload as JSON); encoder `msgpack` (JSON text
to msgpack, for `zenoh put --encoder msgpack`).
"""

from __future__ import annotations

import json
from typing import Any

import msgpack

from teamnet.errors import MessageError
from teamnet.messages import decode, to_jsonable


def _dumps(value: Any) -> str:
    return json.dumps(value, separators=(",", ":"), ensure_ascii=False)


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

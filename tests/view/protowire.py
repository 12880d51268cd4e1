"""A protobuf wire-format reader for the tests (no protobuf package is installed): enough to
read a foxglove.SceneUpdate back by field numbers (foxglove/schemas SceneUpdate.proto,
SceneEntity.proto, TextPrimitive.proto)."""

from __future__ import annotations

from collections import defaultdict
from typing import Final

Fields = dict[int, list[int | bytes]]

# foxglove.SceneUpdate: 1 deletions, 2 entities. foxglove.SceneEntity: 2 frame_id, 3 id,
# 7 arrows, 8 cubes, 9 spheres, 10 cylinders, 11 lines, 13 texts. TextPrimitive: 6 text.
UPDATE_DELETIONS: Final = 1
UPDATE_ENTITIES: Final = 2
ENTITY_FRAME_ID: Final = 2
ENTITY_ID: Final = 3
ENTITY_ARROWS: Final = 7
ENTITY_CUBES: Final = 8
ENTITY_SPHERES: Final = 9
ENTITY_CYLINDERS: Final = 10
ENTITY_LINES: Final = 11
ENTITY_TEXTS: Final = 13
TEXT_TEXT: Final = 6
DELETION_ID: Final = 3


def _varint(data: bytes, i: int) -> tuple[int, int]:
    shift = value = 0
    while True:
        b = data[i]
        i += 1
        value |= (b & 0x7F) << shift
        if not b & 0x80:
            return value, i
        shift += 7


def parse(data: bytes) -> Fields:
    """Field number -> values (varints as int, length-delimited and fixed as bytes)."""
    out: Fields = defaultdict(list)
    i = 0
    while i < len(data):
        tag, i = _varint(data, i)
        number, wire = tag >> 3, tag & 7
        if wire == 0:
            value, i = _varint(data, i)
            out[number].append(value)
        elif wire == 2:
            n, i = _varint(data, i)
            out[number].append(data[i : i + n])
            i += n
        elif wire in (1, 5):
            n = 8 if wire == 1 else 4
            out[number].append(data[i : i + n])
            i += n
        else:
            raise ValueError(f"wire type {wire} at byte {i}")
    return dict(out)


def text(fields: Fields, number: int) -> str:
    value = fields.get(number, [b""])[0]
    assert isinstance(value, bytes)
    return value.decode()


def entities(update: bytes) -> dict[str, Fields]:
    """A SceneUpdate's entities by id."""
    out = {}
    for raw in parse(update).get(UPDATE_ENTITIES, []):
        assert isinstance(raw, bytes)
        e = parse(raw)
        out[text(e, ENTITY_ID)] = e
    return out


def texts(entity: Fields) -> list[str]:
    return [text(parse(t), TEXT_TEXT) for t in entity.get(ENTITY_TEXTS, []) if isinstance(t, bytes)]


def deletions(update: bytes) -> list[str]:
    return [text(parse(d), DELETION_ID) for d in parse(update).get(UPDATE_DELETIONS, [])
            if isinstance(d, bytes)]  # fmt: skip

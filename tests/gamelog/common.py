"""Game logs written by the tests themselves, with the recorder's own writer and encoding
(a known history in, the report's figures out)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from mcap.reader import make_reader

from csfd.gamelog.channels import robot_channels, robot_topic, world_channels
from csfd.gamelog.recorder import WORLD_STEM
from csfd.gamelog.records import encode
from csfd.gamelog.writer import CHUNK_BYTES, RotatingMcap

MAX_BYTES = 1 << 30
# Log times in ns since an epoch well before the records (their t_s may be negative).
EPOCH_S = 1000.0


def write_robot_log(
    directory: Path,
    robot: str,
    records: Sequence[tuple[str, Mapping[str, Any]]],
    chunk_bytes: int = CHUNK_BYTES,
) -> None:
    """`records`: (channel, JSON record with its `t_s`) in time order."""
    mcap = RotatingMcap(directory, robot, robot_channels(robot), max_bytes=MAX_BYTES,
                        metadata={"log": {"writer": "robot", "robot": robot}},
                        chunk_bytes=chunk_bytes)  # fmt: skip
    for channel, body in records:
        mcap.write(robot_topic(robot, channel), round((body["t_s"] + EPOCH_S) * 1e9), encode(body))
    mcap.close()


def write_world_log(directory: Path, records: Sequence[tuple[str, Mapping[str, Any]]]) -> None:
    mcap = RotatingMcap(directory, WORLD_STEM, world_channels(), max_bytes=MAX_BYTES,
                        metadata={"log": {"writer": "world"}})  # fmt: skip
    for channel, body in records:
        mcap.write(f"/world/{channel}", round((body["t_s"] + EPOCH_S) * 1e9), encode(body))
    mcap.close()


def channels_of(path: Path) -> dict[str, tuple[str, str, str]]:
    """topic -> (schema name, schema encoding, message encoding) of one MCAP file."""
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None, f"{path} has no summary"
    return {
        c.topic: (
            summary.schemas[c.schema_id].name,
            summary.schemas[c.schema_id].encoding,
            c.message_encoding,
        )
        for c in summary.channels.values()
    }


def message_counts(path: Path) -> dict[str, int]:
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    assert summary.statistics is not None
    return {
        summary.channels[i].topic: n for i, n in summary.statistics.channel_message_counts.items()
    }

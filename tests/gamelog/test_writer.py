"""Rotating MCAP files: every file stands on its own, and a failing directory is counted,
never raised, and written again once it is back."""

from __future__ import annotations

import json
import os
import secrets
from pathlib import Path

from mcap.reader import make_reader

from csfd.gamelog.channels import FIELD_TOPIC, robot_channels, robot_topic
from csfd.gamelog.writer import RotatingMcap, log_files
from tests.gamelog.common import channels_of

SMALL_BYTES = 64 * 1024


def _preamble(t_ns: int) -> list[tuple[str, int, bytes]]:
    return [(FIELD_TOPIC, t_ns, b"field")]


def _payload(i: int) -> bytes:
    # Incompressible: rotation must come from the compressed size.
    return json.dumps({"t_s": i / 10, "cycle": i, "noise": secrets.token_hex(100)}).encode()


def test_files_rotate_by_size_and_each_holds_every_channel(tmp_path: Path) -> None:
    channels = robot_channels("alpha")
    mcap = RotatingMcap(tmp_path, "alpha", channels, max_bytes=SMALL_BYTES,
                        metadata={"run": {"seed": "3"}}, preamble=_preamble)  # fmt: skip
    topic = robot_topic("alpha", "loop")
    for i in range(3000):
        mcap.write(topic, 1_000_000_000 + i * 100_000_000, _payload(i))
    mcap.close()
    files = log_files(tmp_path, "alpha")
    assert len(files) >= 5
    assert [p.name for p in files[:2]] == ["alpha-000.mcap", "alpha-001.mcap"]
    assert mcap.counters.files == len(files)
    assert mcap.counters.write_errors == mcap.counters.lost == 0
    # A file overshoots by at most the chunk that crossed the bound and its summary (which
    # repeats the schemas, as the file's start has them).
    empty = RotatingMcap(tmp_path / "empty", "alpha", channels, max_bytes=SMALL_BYTES)
    empty.write(topic, 0, b"{}")
    empty.close()
    overhead = log_files(tmp_path / "empty", "alpha")[0].stat().st_size
    cycles = []
    for p in files:
        assert p.stat().st_size < SMALL_BYTES + mcap.chunk_bytes + 2 * overhead
        assert set(channels_of(p)) == {c.topic for c in channels}
        with p.open("rb") as f:
            reader = make_reader(f)
            assert {m.name: m.metadata for m in reader.iter_metadata()} == {"run": {"seed": "3"}}
            messages = list(reader.iter_messages())
        assert messages[0][1].topic == FIELD_TOPIC  # every file begins with the field
        cycles += [json.loads(m.data)["cycle"] for _, c, m in messages if c.topic == topic]
    assert cycles == list(range(3000))  # nothing lost, nothing twice, in order


def test_a_directory_gone_mid_run_is_counted_and_written_again_once_back(
    tmp_path: Path,
) -> None:
    logs = tmp_path / "logs"
    mcap = RotatingMcap(logs, "alpha", robot_channels("alpha"), max_bytes=SMALL_BYTES,
                        retry_s=0.0)  # fmt: skip
    topic = robot_topic("alpha", "loop")
    i = 0

    def write(n: int) -> None:
        nonlocal i
        for _ in range(n):
            mcap.write(topic, i * 100_000_000, _payload(i))
            i += 1

    write(200)
    assert mcap.counters.write_errors == 0
    # The directory goes away and a plain file takes its place: the open file is written on
    # (its descriptor stays valid), the next one cannot be opened.
    os.rename(logs, tmp_path / "away")
    logs.write_text("not a directory")
    write(2000)
    assert mcap.counters.write_errors >= 1
    assert mcap.counters.lost > 0
    assert "opening a log file" in mcap.last_error
    # Back: the next write opens a new file in it.
    logs.unlink()
    os.rename(tmp_path / "away", logs)
    written = mcap.counters.messages
    write(10)
    mcap.close()
    assert mcap.counters.messages == written + 10
    assert mcap.counters.messages + mcap.counters.lost == i
    assert all(channels_of(p) for p in log_files(logs, "alpha"))

"""Rotating MCAP files: `<stem>-<NNN>.mcap` in one directory, the next one begun once a file
has grown past `max_bytes`; a failing disk is counted and retried, never raised.

Used from one thread only (the recorder's writer thread, csfd.gamelog.recorder). Each file
stands on its own: every channel with its schema, the metadata records and the preamble
messages (the field) are written into every file, and `finish()` writes the summary and the
index. Chunks are zstd-compressed and at most `CHUNK_BYTES` (uncompressed) long, so a crash
loses at most the last chunk.

A write that fails (a full disk, a directory gone or unwritable, an I/O error) closes the
file as far as it can, counts one `write_errors`, logs one line, and the writer tries a new
file after `RETRY_S`; the messages meanwhile are counted as `lost`. A daemon that starts
again in the same directory goes on with the next number, it never overwrites a file.
"""

from __future__ import annotations

import contextlib
import logging
import re
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from mcap.writer import CompressionType, Writer

from csfd.gamelog.channels import ChannelSpec

_LOGGER = logging.getLogger(__name__)

# Chunk size (uncompressed): what a crash may lose, and the granularity of rotation.
CHUNK_BYTES = 256 * 1024
# After a failed write, the next file is tried this much later.
RETRY_S = 5.0
LIBRARY = "csfd"
SUFFIX = ".mcap"
_MAX_TIME_NS = 2**64 - 1

# (topic, log time in ns since the epoch, encoded message)
Message = tuple[str, int, bytes]
Preamble = Callable[[int], Sequence[Message]]


@dataclass(slots=True)
class WriterCounters:
    """What the writer did (read from other threads: plain ints, written by one thread)."""

    messages: int = 0  # handed to the MCAP writer
    lost: int = 0  # dropped while no file could be written
    write_errors: int = 0  # failures (each closes a file or fails to open one)
    files: int = 0  # files begun
    bytes_closed: int = 0  # the size of the files finished so far

    def as_dict(self) -> dict[str, int]:
        return {
            "messages": self.messages,
            "lost": self.lost,
            "write_errors": self.write_errors,
            "files": self.files,
            "bytes_closed": self.bytes_closed,
        }


def log_files(directory: Path, stem: str) -> list[Path]:
    """The files of `stem` in `directory`, in their order."""
    pattern = re.compile(rf"{re.escape(stem)}-(\d+){re.escape(SUFFIX)}")
    numbered = []
    for p in directory.glob(f"{stem}-*{SUFFIX}"):
        m = pattern.fullmatch(p.name)
        if m is not None:
            numbered.append((int(m[1]), p))
    return [p for _, p in sorted(numbered)]


class RotatingMcap:
    """See the module doc. `metadata` maps a metadata record's name to its string pairs;
    `preamble(log_time_ns)` gives the messages every file begins with."""

    def __init__(
        self,
        directory: Path,
        stem: str,
        channels: Sequence[ChannelSpec],
        *,
        max_bytes: int,
        metadata: Mapping[str, Mapping[str, str]] | None = None,
        preamble: Preamble | None = None,
        chunk_bytes: int = CHUNK_BYTES,
        retry_s: float = RETRY_S,
        monotonic: Callable[[], float] = time.monotonic,
    ) -> None:
        self.directory = directory
        self.stem = stem
        self.channels = tuple(channels)
        self.max_bytes = max_bytes
        self.metadata = dict(metadata or {})
        self.preamble = preamble
        self.chunk_bytes = max(4096, min(chunk_bytes, max_bytes // 4))
        self.retry_s = retry_s
        self._monotonic = monotonic
        self.counters = WriterCounters()
        self.path: Path | None = None  # the file being written
        self.last_error = ""
        self._stream: BinaryIO | None = None
        self._writer: Writer | None = None
        self._ids: dict[str, int] = {}
        self._retry_at = -float("inf")
        self._failing = False

    @property
    def failing(self) -> bool:
        """Whether the last write (or open) failed and no file has been begun since."""
        return self._failing

    # -- the file ----------------------------------------------------------------------------

    def _next_path(self) -> Path:
        existing = log_files(self.directory, self.stem)
        number = 0
        if existing:
            number = int(existing[-1].name[len(self.stem) + 1 : -len(SUFFIX)]) + 1
        return self.directory / f"{self.stem}-{number:03d}{SUFFIX}"

    def _open(self, log_time_ns: int) -> None:
        self.directory.mkdir(parents=True, exist_ok=True)
        path = self._next_path()
        stream: BinaryIO = path.open("xb")  # never over an existing file
        self._stream, self.path = stream, path
        writer = Writer(stream, chunk_size=self.chunk_bytes, compression=CompressionType.ZSTD)
        writer.start(profile="", library=LIBRARY)
        schema_ids: dict[str, int] = {}
        self._ids = {}
        for c in self.channels:
            if c.schema_name not in schema_ids:
                schema_ids[c.schema_name] = writer.register_schema(
                    c.schema_name, c.schema_encoding, c.schema_data
                )
            if c.topic not in self._ids:
                self._ids[c.topic] = writer.register_channel(
                    c.topic, c.message_encoding, schema_ids[c.schema_name]
                )
        for name, data in self.metadata.items():
            writer.add_metadata(name, dict(data))
        self._writer = writer
        self.counters.files += 1
        for topic, t_ns, message in self.preamble(log_time_ns) if self.preamble else ():
            writer.add_message(self._ids[topic], t_ns, message, t_ns)
        if self._failing:
            _LOGGER.info("game log: writing again, to %s", path)
            self._failing = False

    def _fail(self, e: Exception, what: str) -> None:
        self.counters.write_errors += 1
        self.last_error = f"{what}: {e}"
        if not self._failing:
            _LOGGER.warning(
                "game log: %s failed (%s); the robot goes on, next try in %.0f s",
                what, e, self.retry_s,
            )  # fmt: skip
        self._failing = True
        self._drop_file()
        self._retry_at = self._monotonic() + self.retry_s

    def _drop_file(self) -> None:
        stream, self._stream, self._writer = self._stream, None, None
        if stream is not None:
            with contextlib.suppress(OSError, ValueError):
                stream.close()

    def _finish(self) -> None:
        writer, stream = self._writer, self._stream
        if writer is None or stream is None:
            return
        writer.finish()  # type: ignore[no-untyped-call]
        stream.flush()
        self.counters.bytes_closed += stream.tell()
        stream.close()
        self._stream, self._writer = None, None

    # -- writing -----------------------------------------------------------------------------

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """Add one message (to the current file, a new one, or to the lost count)."""
        log_time_ns = min(max(log_time_ns, 0), _MAX_TIME_NS)  # MCAP times are uint64
        if self._writer is None:
            if self._monotonic() < self._retry_at:
                self.counters.lost += 1
                return
            try:
                self._open(log_time_ns)
            except (OSError, ValueError) as e:
                self._fail(e, f"opening a log file in {self.directory}")
                self.counters.lost += 1
                return
        assert self._writer is not None
        assert self._stream is not None
        try:
            self._writer.add_message(self._ids[topic], log_time_ns, data, log_time_ns)
            self.counters.messages += 1
            if self._stream.tell() >= self.max_bytes:
                self._finish()
        except (OSError, ValueError) as e:
            self._fail(e, f"writing {self.path}")

    def close(self) -> None:
        """Finish the current file (its summary and index); a failure is counted."""
        try:
            self._finish()
        except (OSError, ValueError) as e:
            self._fail(e, f"finishing {self.path}")

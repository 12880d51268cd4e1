"""The writer thread behind a recorder: everything submitted is written, in order, once; a
full queue drops and counts without blocking; stopping does not wait out the drain period."""

from __future__ import annotations

import json
from pathlib import Path

from mcap.reader import make_reader

from csfd.gamelog.channels import robot_channels, robot_topic
from csfd.gamelog.recorder import FINISH_TIMEOUT_S, BackgroundWriter
from csfd.gamelog.writer import Message, RotatingMcap, log_files

TOPIC = robot_topic("alpha", "loop")
# Longer than any test: the writer wakes only because it is stopped.
NEVER_S = 3600.0


def _writer(
    directory: Path, *, drain_period_s: float, queue_records: int = 1000
) -> BackgroundWriter[int]:
    mcap = RotatingMcap(directory, "alpha", robot_channels("alpha"), max_bytes=1 << 30)

    def expand(cycle: int) -> list[Message]:
        if cycle < 0:
            raise ValueError("a record that cannot be encoded")
        return [(TOPIC, 1_000_000_000 + cycle, json.dumps({"cycle": cycle}).encode())]

    return BackgroundWriter(
        mcap, expand, name="gamelog-test", queue_records=queue_records,
        drain_period_s=drain_period_s,
    )  # fmt: skip


def _cycles_written(directory: Path) -> list[int]:
    cycles = []
    for path in log_files(directory, "alpha"):
        with path.open("rb") as f:
            for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
                assert channel.topic == TOPIC
                cycles.append(json.loads(message.data)["cycle"])
    return cycles


def test_every_record_is_written_once_in_order(tmp_path: Path) -> None:
    writer = _writer(tmp_path, drain_period_s=0.01)
    writer.start()
    for cycle in range(500):
        writer.submit(cycle)
    writer.submit(-1)  # counted, and the records after it are written all the same
    for cycle in range(500, 600):
        writer.submit(cycle)
    assert writer.stop()
    assert _cycles_written(tmp_path) == list(range(600))
    counters = writer.counters()
    assert (counters["submitted"], counters["dropped"], counters["encode_errors"]) == (601, 0, 1)
    assert (counters["queued"], counters["messages"]) == (0, 600)


def test_a_full_queue_drops_and_counts_the_rest(tmp_path: Path) -> None:
    writer = _writer(tmp_path, queue_records=3, drain_period_s=NEVER_S)
    for cycle in range(5):  # before the thread runs: nothing is taken off the queue
        writer.submit(cycle)
    assert (writer.submitted, writer.dropped, writer.queued()) == (3, 2, 3)
    writer.start()
    assert writer.stop()
    assert _cycles_written(tmp_path) == [0, 1, 2]


def test_stopping_writes_what_is_queued_without_waiting_for_the_period(tmp_path: Path) -> None:
    writer = _writer(tmp_path, drain_period_s=NEVER_S)
    writer.start()
    for cycle in range(10):
        writer.submit(cycle)
    # stop() gives the thread FINISH_TIMEOUT_S, far less than the period: it ends because
    # stopping wakes it.
    assert NEVER_S > 100 * FINISH_TIMEOUT_S
    assert writer.stop()
    assert _cycles_written(tmp_path) == list(range(10))

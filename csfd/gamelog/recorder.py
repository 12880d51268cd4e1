"""The recorders: what the control loop (or the world host) hands over is queued, and one
writer thread encodes it and writes it into rotating MCAP files (csfd.gamelog.writer).

The loop's share is one deque append of a record that references the cycle's own frozen
values (the writer thread takes what is queued every DRAIN_PERIOD_S); a full queue (a writer
that cannot keep up, a disk that hangs) drops the record and counts it, it never blocks the
loop. Encoding errors are counted and logged once,
they never end the thread. `csfd status` shows the counters under the `gamelog` device.

    recorder = RobotRecorder(config, clock, daemon.board.snapshot)   # a daemon component
    robot.record = recorder.submit                                    # csfd.robot's seam
"""

from __future__ import annotations

import asyncio
import logging
import os
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, Generic, TypeVar

from csfd.clock import Clock
from csfd.config import Config, config_digest
from csfd.gamelog.channels import robot_channels, world_channels
from csfd.gamelog.records import (
    HealthSample,
    RobotMessages,
    encode,
    field_scene,
    ns,
    point,
    truth_record,
    world_topic,
)
from csfd.gamelog.writer import Message, RotatingMcap
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Pose2D
from csfd.robot import CycleRecord
from csfd.runinfo import SEED_ENV, RunInfo, run_info

if TYPE_CHECKING:
    from csfd.sim.referee import RefereeState
    from csfd.sim.world import WorldSnapshot

_LOGGER = logging.getLogger(__name__)

T = TypeVar("T")

# Records waiting for the writer thread: 100 s of a robot's cycles at 10 Hz.
QUEUE_RECORDS = 1000
# The writer thread takes what is queued this often, all of it at once. Waking it per record
# cost the loop thread more than the records themselves: each put woke the thread (a futex
# wake), and each wake-up took the GIL from the busy loop thread (a forced switch: futex
# waits and wakes; in a VM, interrupts between processors), about 0.3-0.5 ms per cycle of
# loop-thread CPU for one robot (docs/logs.md). Once per period is a few hand-overs per
# period, and the put is a deque's append that wakes nobody.
DRAIN_PERIOD_S = 0.5
# At shutdown the writer thread gets this long to write what is queued and finish the file
# (its summary and index); past it the thread is left behind (it is a daemon thread).
FINISH_TIMEOUT_S = 3.0
# The daemon's health (status snapshot) goes into the log this often.
HEALTH_PERIOD_S = 1.0
# The world host's files: <dir>/world-000.mcap, ...
WORLD_STEM = "world"


def clock_offset_s(clock: Clock) -> float:
    """The epoch offset of `clock`: wall time = clock time + this."""
    return time.time() - clock.now_s()


class BackgroundWriter(Generic[T]):
    """A bounded queue of records to one writer thread, which every `drain_period_s` turns
    all that is queued into messages (`expand`) and writes them (`mcap`)."""

    def __init__(
        self,
        mcap: RotatingMcap,
        expand: Callable[[T], Iterable[Message]],
        *,
        name: str,
        queue_records: int = QUEUE_RECORDS,
        drain_period_s: float = DRAIN_PERIOD_S,
    ) -> None:
        self.mcap = mcap
        self.expand = expand
        self.name = name
        self.capacity = queue_records
        self.drain_period_s = drain_period_s
        # Appended by the loop, taken by the writer: a deque's append and popleft are atomic.
        self._pending: deque[T] = deque()
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        self.submitted = 0
        self.dropped = 0
        self.encode_errors = 0

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
        self._thread.start()

    def submit(self, record: T) -> None:
        """Queue `record` (never blocks, wakes nobody): dropped and counted when full. One
        thread submits (the loop's), so the length only shrinks between check and append."""
        if len(self._pending) >= self.capacity:
            self.dropped += 1
            return
        self._pending.append(record)
        self.submitted += 1

    def _run(self) -> None:
        while True:
            stopping = self._stopping.wait(self.drain_period_s)
            while self._pending:
                self._write(self._pending.popleft())
            if stopping:
                break
        self.mcap.close()

    def _write(self, item: T) -> None:
        try:
            messages = list(self.expand(item))
        except Exception:  # noqa: BLE001 (one bad record must not end the log)
            self.encode_errors += 1
            if self.encode_errors == 1:
                _LOGGER.exception("game log: a record could not be encoded (counted)")
            return
        for topic, t_ns, data in messages:
            self.mcap.write(topic, t_ns, data)

    def stop(self, timeout_s: float = FINISH_TIMEOUT_S) -> bool:
        """Write what is queued, finish the file; False if the thread did not end in time."""
        thread = self._thread
        if thread is None:
            return True
        self._stopping.set()
        thread.join(timeout_s)
        if thread.is_alive():
            _LOGGER.warning(
                "game log: the writer did not finish within %.1f s; its last records are lost",
                timeout_s,
            )
            return False
        return True

    def queued(self) -> int:
        """Records waiting for the writer thread now."""
        return len(self._pending)

    def counters(self) -> dict[str, int]:
        return {
            "queued": self.queued(),
            "submitted": self.submitted,
            "dropped": self.dropped,
            "encode_errors": self.encode_errors,
            **self.mcap.counters.as_dict(),
        }


def metadata(info: RunInfo, **extra: str) -> dict[str, dict[str, str]]:
    """The MCAP metadata records of a log: `run` (csfd.runinfo) and `log` (who wrote it)."""
    return {"run": info.as_strings(), "log": dict(extra)}


def seed_from_env(environ: Mapping[str, str]) -> int | None:
    raw = environ.get(SEED_ENV, "")
    try:
        return int(raw) if raw else None
    except ValueError:
        return None


class RobotRecorder:
    """The daemon's game log (a component: `run` owns the writer thread)."""

    name = "gamelog"

    def __init__(
        self,
        config: Config,
        clock: Clock,
        snapshot: Callable[[], Mapping[str, Any]],
        *,
        seed: int | None = None,
    ) -> None:
        self.clock = clock
        self.snapshot = snapshot
        robot = config.robot.name
        offset = clock_offset_s(clock)
        self.directory = Path(config.log.mcap_dir)
        if seed is None:
            seed = seed_from_env(os.environ)
        info = run_info(seed=seed, config_digest=config_digest(config))
        mount = config.laser.mount
        mcap = RotatingMcap(
            self.directory, robot, robot_channels(robot),
            max_bytes=config.log.mcap_max_bytes,
            metadata=metadata(info, writer="robot", robot=robot, team=config.team.name,
                              clock_offset_s=repr(offset)),
            preamble=field_scene(config.field),
        )  # fmt: skip
        expand = RobotMessages(
            robot, Pose2D(mount.x_m, mount.y_m, mount.theta_rad),
            scan_every=config.log.mcap_scan_every, clock_offset_s=offset,
        )  # fmt: skip
        self.writer: BackgroundWriter[CycleRecord | HealthSample] = BackgroundWriter(
            mcap, expand, name=f"gamelog-{robot}"
        )

    def submit(self, record: CycleRecord) -> None:
        """The robot's record sink (the control loop's thread: one queue put)."""
        self.writer.submit(record)

    async def run(self) -> None:
        self.writer.start()
        try:
            while True:
                await self.clock.sleep_until(self.clock.now_s() + HEALTH_PERIOD_S)
                sample = HealthSample(self.clock.now_s(), self.snapshot(), self.writer.counters())
                self.writer.submit(sample)
        finally:
            await asyncio.to_thread(self.writer.stop)
            c = self.writer.counters()
            _LOGGER.info(
                "game log: %d messages in %d file(s) in %s; dropped %d, lost %d, write errors "
                "%d, encode errors %d", c["messages"], c["files"], self.directory, c["dropped"],
                c["lost"], c["write_errors"], c["encode_errors"], extra={"gamelog": c},
            )  # fmt: skip

    def status(self) -> dict[str, Any]:
        mcap = self.writer.mcap
        c = self.writer.counters()
        lost = c["dropped"] + c["lost"]
        state = "recording" if mcap.path is not None else "starting"
        if mcap.failing:
            state = f"failing ({c['write_errors']} write errors, {lost} records lost)"
        elif lost:
            state = f"recording ({lost} records lost)"
        return {
            "state": state,
            "directory": str(self.directory),
            "file": None if mcap.path is None else str(mcap.path),
            **c,
            "last_error": mcap.last_error,
        }


class WorldRecorder:
    """The match world's game log: the ground truth every control period, the referee's
    events, the host's status and its summary (`/world/*`, docs/logs.md). Synchronous to
    call (each call is one queue put); `start()` and `close()` own the writer thread."""

    def __init__(
        self,
        directory: Path,
        field: FieldGeometry,
        clock: Clock,
        *,
        seed: int,
        config_digest: str,
        max_bytes: int,
        opponents: str = "",
    ) -> None:
        self.clock = clock
        self.offset_s = clock_offset_s(clock)
        info = run_info(seed=seed, config_digest=config_digest)
        mcap = RotatingMcap(
            directory, WORLD_STEM, world_channels(), max_bytes=max_bytes,
            metadata=metadata(info, writer="world", opponents=opponents,
                              clock_offset_s=repr(self.offset_s)),
            preamble=field_scene(field),
        )  # fmt: skip
        self.writer: BackgroundWriter[_Record] = BackgroundWriter(
            mcap, _encoded, name="gamelog-world"
        )

    def start(self) -> None:
        self.writer.start()

    def _put(self, channel: str, t_s: float, body: Mapping[str, Any]) -> None:
        # Encoded on the writer thread: the body is a fresh value nobody changes.
        self.writer.submit((world_topic(channel), ns(t_s, self.offset_s), body))

    def control(self, snapshot: WorldSnapshot, referee: RefereeState | None) -> None:
        """One control period: the ground truth, and the referee's new events."""
        now = self.clock.now_s()
        phase = "waiting" if referee is None else referee.phase.value
        played = 0.0 if referee is None else referee.played_s
        robots = [(b.name, b.team, b.pose) for b in snapshot.robots]
        self._put(
            "truth", now, truth_record(now, snapshot.time_s, played, phase, snapshot.ball, robots)
        )
        for e in () if referee is None else referee.new_events:
            self._put("referee", now, {
                "t_s": now, "world_s": e.t_s, "played_s": played, "kind": str(e.kind.value),
                "team": None if e.team is None else e.team.value, "detail": e.detail,
                "spot": None if e.spot is None else point(e.spot),
            })  # fmt: skip

    def status(self, status: Mapping[str, Any]) -> None:
        now = self.clock.now_s()
        self._put("status", now, {"t_s": now, **status})

    def summary(self, summary: Mapping[str, Any]) -> None:
        now = self.clock.now_s()
        self._put("summary", now, {"t_s": now, **summary})

    def close(self) -> bool:
        """Write what is queued and finish the file (blocking, bounded)."""
        return self.writer.stop()


# (topic, log time in ns, JSON record)
_Record = tuple[str, int, Mapping[str, Any]]


def _encoded(record: _Record) -> Iterable[Message]:
    topic, t_ns, body = record
    return ((topic, t_ns, encode(body)),)

"""What `csfd bench gamelog` measures with, apart from what it runs: thread-CPU stopwatches
wrapped around a fast match's daemons (their steps, record sinks and health samples) and its
world host's recorder, the garbage collector's time by thread (gc.callbacks), and the CPU of
the game log's writer threads. Wrappers around the real calls: nothing of the daemon is
replaced."""

from __future__ import annotations

import gc
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from csfd.loop import Cycle
    from csfd.sim.fast import FastMatch


class GcTimes:
    """The collector's thread CPU time (gc.callbacks), on the loop thread and elsewhere."""

    def __init__(self) -> None:
        self.loop_thread = threading.get_ident()
        self.loop_s = 0.0
        self.other_s = 0.0
        self.loop_collections = [0, 0, 0]
        self._started: dict[int, float] = {}

    def __call__(self, phase: str, info: Mapping[str, Any]) -> None:
        ident = threading.get_ident()
        now = time.thread_time()
        if phase == "start":
            self._started[ident] = now
            return
        spent = now - self._started.pop(ident, now)
        if ident == self.loop_thread:
            self.loop_s += spent
            self.loop_collections[int(info["generation"])] += 1
        else:
            self.other_s += spent


@contextmanager
def gc_timed() -> Iterator[GcTimes]:
    times = GcTimes()
    gc.callbacks.append(times)
    try:
        yield times
    finally:
        gc.callbacks.remove(times)


class Probe:
    """Thread-CPU stopwatches around the daemons' steps, their record sinks and their health
    samples (wrappers around the real calls: nothing of the daemon is replaced). Steps are
    kept by (robot, cycle): the fast match is deterministic, so the runs pair cycle by
    cycle."""

    def __init__(self) -> None:
        self.step_s: dict[tuple[str, int], float] = {}
        self.step_wall_s: list[float] = []
        self.sink_s: list[float] = []
        self.health_s = 0.0
        self.world_s = 0.0
        self.queue_max = 0

    def stopwatch(self, robot: str) -> tuple[Callable[[Cycle], Any], Callable[[Cycle], Any]]:
        """The first and the last step of `robot`'s cycle."""
        started = [0.0, 0.0]

        async def tic(_cycle: Cycle) -> None:
            started[:] = time.thread_time(), time.perf_counter()

        async def toc(cycle: Cycle) -> None:
            self.step_s[robot, cycle.index] = time.thread_time() - started[0]
            self.step_wall_s.append(time.perf_counter() - started[1])

        return tic, toc

    def timed_sink(
        self, sink: Callable[[Any], None], queued: Callable[[], int]
    ) -> Callable[[Any], None]:
        def timed(record: Any) -> None:
            t0 = time.thread_time()
            sink(record)
            self.sink_s.append(time.thread_time() - t0)
            self.queue_max = max(self.queue_max, queued())

        return timed

    def timed_world(self, control: Callable[..., None]) -> Callable[..., None]:
        def timed(*args: Any) -> None:
            t0 = time.thread_time()
            control(*args)
            self.world_s += time.thread_time() - t0

        return timed

    def timed_snapshot(
        self, snapshot: Callable[[], Mapping[str, Any]]
    ) -> Callable[[], Mapping[str, Any]]:
        def timed() -> Mapping[str, Any]:
            t0 = time.thread_time()
            try:
                return snapshot()
            finally:
                self.health_s += time.thread_time() - t0

        return timed


def writer_cpu_s() -> float:
    """The CPU time of every game-log writer thread alive now."""
    total = 0.0
    for t in threading.enumerate():
        if t.name.startswith("gamelog-") and t.ident is not None:
            try:
                total += time.clock_gettime(time.pthread_getcpuclockid(t.ident))
            except (OSError, ProcessLookupError):
                pass
    return total


def instrumented(match: FastMatch) -> Probe:
    """A probe wired into `match`: a stopwatch around each daemon's steps, and where a robot
    records, around its record sink and its health snapshot; around the world host's
    recorder too."""
    from csfd.gamelog.recorder import RobotRecorder

    probe = Probe()
    for name, d in match.daemons.items():
        tic, toc = probe.stopwatch(name)
        d.daemon.steps.insert(0, tic)
        d.daemon.steps.append(toc)
        for c in d.daemon.components:
            if isinstance(c, RobotRecorder):
                c.snapshot = probe.timed_snapshot(c.snapshot)
                assert d.robot.record is not None
                d.robot.record = probe.timed_sink(d.robot.record, c.writer.queued)
    if match.play.on_control is not None:
        match.play.on_control = probe.timed_world(match.play.on_control)
    return probe

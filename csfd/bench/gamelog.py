"""The game log's cost: the same fast match (csfd.sim.fast: our four daemons and the world on
one virtual clock, so both runs play the same cycles) unrecorded and recorded, same seed.

Per control cycle, on the loop thread (thread CPU time, time.thread_time): the robot's step
in both runs (medians and their ratio), and the recording's own share in the recorded run:
the record sink (CycleRecord built, one queue put), and the 1 Hz health sample (the status
snapshot) spread over its ten cycles. Off the loop: the writer threads' CPU per cycle. And
the size: the compressed bytes written, scaled to a 10-minute match of four robots and the
world. The targets (issue 16): <= 0.3 ms per cycle on the loop thread, <= 50 MB.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import statistics
import tempfile
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from csfd.cliargs import add_config_dir, positive_float
from csfd.loop import Cycle

MATCH_S = 600.0  # the size target's match: 10 minutes of playing time
LOOP_TARGET_MS = 0.3
SIZE_TARGET_BYTES = 50_000_000


@dataclass(frozen=True, slots=True)
class Run:
    recorded: bool
    cycles: int  # robot cycles measured (all robots)
    world_s: float
    wall_s: float
    step_median_ms: float  # the robot's step, loop-thread CPU
    step_p99_ms: float
    sink_median_ms: float  # recorded: the record sink's call
    health_ms_per_cycle: float  # recorded: the health samples' CPU over the cycles
    writer_ms_per_cycle: float  # recorded: the writer threads' CPU over the cycles
    bytes_written: int
    files: int


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--seconds", type=positive_float, default=30.0, help="playing time of each match"
    )
    p.add_argument("--seed", type=int, default=1, help="the matches' seed")
    add_config_dir(p)


class _Probe:
    """Thread-CPU stopwatches around a daemon's step, its record sink and its health sample
    (wrappers around the real calls: nothing of the daemon is replaced)."""

    def __init__(self) -> None:
        self.step_s: list[float] = []
        self.sink_s: list[float] = []
        self.health_s = 0.0
        self._t0 = 0.0

    async def tic(self, _cycle: Cycle) -> None:
        self._t0 = time.thread_time()

    async def toc(self, _cycle: Cycle) -> None:
        self.step_s.append(time.thread_time() - self._t0)

    def timed_sink(self, sink: Callable[[Any], None]) -> Callable[[Any], None]:
        def timed(record: Any) -> None:
            t0 = time.thread_time()
            sink(record)
            self.sink_s.append(time.thread_time() - t0)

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


def _writer_cpu_s() -> float:
    """The CPU time of every game-log writer thread alive now."""
    total = 0.0
    for t in threading.enumerate():
        if t.name.startswith("gamelog-") and t.ident is not None:
            try:
                total += time.clock_gettime(time.pthread_getcpuclockid(t.ident))
            except (OSError, ProcessLookupError):
                pass
    return total


async def _play(args: argparse.Namespace, mcap_dir: Path | None) -> Run:
    from csfd.gamelog.recorder import RobotRecorder
    from csfd.sim.fast import FastMatch, FastOptions, match_logging

    options = FastOptions(args.config_dir, duration_s=args.seconds, seed=args.seed,
                          mcap_dir=mcap_dir)  # fmt: skip
    match = FastMatch(options)
    probe = _Probe()
    writer_s = 0.0
    for d in match.daemons.values():
        step = d.daemon.steps
        step.insert(0, probe.tic)
        step.append(probe.toc)
        for c in d.daemon.components:
            if isinstance(c, RobotRecorder):
                c.snapshot = probe.timed_snapshot(c.snapshot)
                assert d.robot.record is not None
                d.robot.record = probe.timed_sink(d.robot.record)
    # The writer threads end with the match: sample their CPU while they live.
    stop = asyncio.Event()

    async def sample_writers() -> None:
        nonlocal writer_s
        while not stop.is_set():
            writer_s = max(writer_s, _writer_cpu_s())
            await asyncio.sleep(0)
            await match.clock.sleep_until(match.clock.now_s() + 1.0)

    t0 = time.perf_counter()
    sampler = asyncio.ensure_future(sample_writers())
    try:
        with match_logging(match.clock):
            summary = await match.run()
    finally:
        stop.set()
        sampler.cancel()
    wall = time.perf_counter() - t0
    steps = probe.step_s
    cycles = len(steps)
    return Run(
        recorded=mcap_dir is not None,
        cycles=cycles,
        world_s=float(summary["world_s"]),
        wall_s=wall,
        step_median_ms=statistics.median(steps) * 1e3 if steps else float("nan"),
        step_p99_ms=sorted(steps)[int(0.99 * (cycles - 1))] * 1e3 if steps else float("nan"),
        sink_median_ms=statistics.median(probe.sink_s) * 1e3 if probe.sink_s else 0.0,
        health_ms_per_cycle=probe.health_s / max(cycles, 1) * 1e3,
        writer_ms_per_cycle=writer_s / max(cycles, 1) * 1e3,
        bytes_written=0,
        files=0,
    )


def _written(run: Run, mcap_dir: Path | None) -> Run:
    files = sorted(mcap_dir.glob("*.mcap")) if mcap_dir is not None else []
    return dataclasses.replace(
        run, bytes_written=sum(p.stat().st_size for p in files), files=len(files)
    )


def run(args: argparse.Namespace) -> int:
    from csfd.runinfo import run_info
    from csfd.sim.fast import fast_loop

    info = run_info(seed=args.seed)
    runs = []
    with tempfile.TemporaryDirectory(prefix="csfd-bench-gamelog-") as tmp:
        for mcap_dir in (None, Path(tmp) / "mcap"):
            loop = fast_loop()
            try:
                runs.append(_written(loop.run_until_complete(_play(args, mcap_dir)), mcap_dir))
            finally:
                loop.run_until_complete(loop.shutdown_asyncgens())
                loop.close()
    plain, recorded = runs
    loop_ms = recorded.sink_median_ms + recorded.health_ms_per_cycle
    # Everything the recorded run wrote (four robots and the world), per second of its world.
    per_match = recorded.bytes_written / recorded.world_s * MATCH_S if recorded.world_s else 0.0
    result = {
        "runs": [asdict(r) for r in runs],
        "step_median_ratio": recorded.step_median_ms / plain.step_median_ms,
        "step_median_difference_ms": recorded.step_median_ms - plain.step_median_ms,
        "recording_loop_ms_per_cycle": loop_ms,
        "loop_target_ms": LOOP_TARGET_MS,
        "bytes_per_10_min_match": round(per_match),
        "size_target_bytes": SIZE_TARGET_BYTES,
        "run": info.as_dict(),
    }
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"the same fast match ({args.seconds:g} s of play, seed {args.seed}) twice")
    for r in runs:
        print(
            f"  {'recorded' if r.recorded else 'unrecorded':10} {r.cycles} robot cycles in "
            f"{r.wall_s:.0f} s: step median {r.step_median_ms:.3f} ms, p99 "
            f"{r.step_p99_ms:.3f} ms (loop-thread CPU)"
        )
    print(
        f"step median ratio recorded / unrecorded: {result['step_median_ratio']:.3f} "
        f"({result['step_median_difference_ms']:+.3f} ms)"
    )
    print(
        f"recording on the loop thread: {loop_ms:.4f} ms per cycle (sink median "
        f"{recorded.sink_median_ms:.4f} ms, health {recorded.health_ms_per_cycle:.4f} ms); "
        f"target {LOOP_TARGET_MS} ms"
    )
    print(f"writer threads: {recorded.writer_ms_per_cycle:.3f} ms CPU per cycle (off the loop)")
    print(
        f"written: {recorded.bytes_written / 1e6:.2f} MB in {recorded.files} files for "
        f"{recorded.world_s:.0f} s of world; a 10-minute match: {per_match / 1e6:.1f} MB "
        f"(target {SIZE_TARGET_BYTES / 1e6:.0f} MB)"
    )
    return 0

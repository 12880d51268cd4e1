"""The game log's cost: the same fast match (csfd.sim.fast: our daemons and the world on one
virtual clock, so every run plays the same cycles) unrecorded and recorded, same seed,
interleaved and in turns first and second (A B, B A, A B, ..., `--repeats N` pairs) so that
a change of the machine's load, or running after the other, hits both alike; `--robots N`
plays with the first N members of the team only (N = 1: one daemon, its writer thread
competing with that daemon alone, as on a robot).

Per control cycle, on the loop thread (thread CPU time, time.thread_time): the robot's step
(median and mean), the loop thread's whole CPU over the match per robot cycle, and the
garbage collector's share of it (gc.callbacks), in every run; the recorded run's own calls:
the record sink (one queue put) and the 1 Hz health sample (the status snapshot) spread
over its ten cycles. The A/B figures are the differences recorded - unrecorded of each pair,
their median over the repeats and their range. Off the loop: the writer threads' CPU per
cycle and the deepest the queue got. And the size: the compressed bytes written, scaled to
a 10-minute match. The targets (issue 16): <= 0.3 ms per cycle on the loop thread, <= 50 MB.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import gc
import json
import math
import re
import shutil
import statistics
import tempfile
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from csfd.bench.gamelog_probe import gc_timed, instrumented, writer_cpu_s
from csfd.cliargs import add_config_dir, positive_float, positive_int

MATCH_S = 600.0  # the size target's match: 10 minutes of playing time
LOOP_TARGET_MS = 0.3
SIZE_TARGET_BYTES = 50_000_000
# The A/B differences reported (Run fields, recorded - unrecorded).
COMPARED = (
    "step_median_ms", "step_mean_ms", "step_wall_median_ms", "loop_cpu_ms_per_cycle",
    "daemons_loop_cpu_ms_per_cycle", "gc_loop_ms_per_cycle",
)  # fmt: skip
# A run's step CPU times by (robot, cycle index).
StepTimes = Mapping[tuple[str, int], float]


@dataclass(frozen=True, slots=True)
class Run:
    recorded: bool
    repeat: int
    cycles: int  # robot cycles measured (all robots)
    world_s: float
    wall_s: float
    step_median_ms: float  # the robot's step, loop-thread CPU
    step_mean_ms: float
    step_p99_ms: float
    step_wall_median_ms: float  # the step's wall time (the CPU and any wait for the GIL)
    loop_cpu_ms_per_cycle: float  # the loop thread's CPU over the whole match, per robot cycle
    gc_loop_ms_per_cycle: float  # the collector's time on the loop thread, per robot cycle
    gc_loop_collections: tuple[int, int, int]  # on the loop thread, by generation
    gc_other_ms_per_cycle: float  # the collector's time on other threads (the writers)
    sink_median_ms: float  # recorded: the record sink's call
    health_ms_per_cycle: float  # recorded: the health samples' CPU over the cycles
    writer_ms_per_cycle: float  # recorded: the writer threads' CPU over the cycles
    # recorded: the world host's recorder on the same loop thread (the ground truth each
    # control period; a real match's world host is a process of its own), per robot cycle
    world_recording_ms_per_cycle: float
    queue_max: int  # recorded: the most records a robot's queue held after a put
    bytes_written: int = 0
    files: int = 0

    @property
    def daemons_loop_cpu_ms_per_cycle(self) -> float:
        """The loop thread's CPU per cycle without the world host's recorder: the daemons'."""
        return self.loop_cpu_ms_per_cycle - self.world_recording_ms_per_cycle


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--seconds", type=positive_float, default=30.0, help="playing time of each match"
    )
    p.add_argument("--seed", type=int, default=1, help="the matches' seed")
    p.add_argument(
        "--repeats", type=positive_int, default=3,
        help="pairs of matches, unrecorded and recorded, interleaved A B, B A, ... (default 3)",
    )  # fmt: skip
    p.add_argument(
        "--robots", type=positive_int, default=None, metavar="N",
        help="play with the first N members of the team only (1: one daemon and its writer)",
    )  # fmt: skip
    add_config_dir(p)


async def _play(
    config_dir: Path, args: argparse.Namespace, mcap_dir: Path | None, repeat: int
) -> tuple[Run, StepTimes]:
    from csfd.sim.fast import FastMatch, FastOptions, match_logging

    options = FastOptions(config_dir, duration_s=args.seconds, seed=args.seed,
                          mcap_dir=mcap_dir)  # fmt: skip
    match = FastMatch(options)
    probe = instrumented(match)
    writer_s = 0.0
    # The writer threads end with the match: sample their CPU while they live.
    stop = asyncio.Event()

    async def sample_writers() -> None:
        nonlocal writer_s
        while not stop.is_set():
            writer_s = max(writer_s, writer_cpu_s())
            await asyncio.sleep(0)
            await match.clock.sleep_until(match.clock.now_s() + 1.0)

    # Both runs start from a collected heap: what one run left does not burden the next.
    gc.collect()
    t0, cpu0 = time.perf_counter(), time.thread_time()
    sampler = asyncio.ensure_future(sample_writers())
    try:
        with match_logging(match.clock), gc_timed() as gc_times:
            summary = await match.run()
    finally:
        stop.set()
        sampler.cancel()
    loop_cpu_s = time.thread_time() - cpu0
    wall = time.perf_counter() - t0
    steps = list(probe.step_s.values())
    per_cycle_ms = 1e3 / max(len(steps), 1)
    walls = probe.step_wall_s
    return Run(
        recorded=mcap_dir is not None,
        repeat=repeat,
        cycles=len(steps),
        world_s=float(summary["world_s"]),
        wall_s=wall,
        step_median_ms=statistics.median(steps) * 1e3 if steps else math.nan,
        step_mean_ms=statistics.fmean(steps) * 1e3 if steps else math.nan,
        step_p99_ms=sorted(steps)[int(0.99 * (len(steps) - 1))] * 1e3 if steps else math.nan,
        step_wall_median_ms=statistics.median(walls) * 1e3 if walls else math.nan,
        loop_cpu_ms_per_cycle=loop_cpu_s * per_cycle_ms,
        gc_loop_ms_per_cycle=gc_times.loop_s * per_cycle_ms,
        gc_loop_collections=(
            gc_times.loop_collections[0],
            gc_times.loop_collections[1],
            gc_times.loop_collections[2],
        ),  # fmt: skip
        gc_other_ms_per_cycle=gc_times.other_s * per_cycle_ms,
        sink_median_ms=statistics.median(probe.sink_s) * 1e3 if probe.sink_s else 0.0,
        health_ms_per_cycle=probe.health_s * per_cycle_ms,
        writer_ms_per_cycle=writer_s * per_cycle_ms,
        world_recording_ms_per_cycle=probe.world_s * per_cycle_ms,
        queue_max=probe.queue_max,
    ), probe.step_s


def _written(run: Run, mcap_dir: Path | None) -> Run:
    files = sorted(mcap_dir.glob("*.mcap")) if mcap_dir is not None else []
    return dataclasses.replace(
        run, bytes_written=sum(p.stat().st_size for p in files), files=len(files)
    )


_MEMBERS = re.compile(r"^members\s*=\s*\[[^\]]*\]", re.MULTILINE)


def team_of_first(config_dir: Path, robots: int, into: Path) -> Path:
    """A copy of `config_dir` in `into` whose team is the first `robots` members."""
    from csfd.config import load_team
    from csfd.errors import CsfdError

    members = list(load_team(config_dir))
    if robots > len(members):
        raise CsfdError(f"--robots {robots}: the team has {len(members)} members")
    copy = into / "etc"
    shutil.copytree(config_dir, copy)
    team = copy / "team.toml"
    text, found = _MEMBERS.subn(f"members = {json.dumps(members[:robots])}", team.read_text())
    if found != 1:
        raise CsfdError(f"{config_dir / 'team.toml'}: no one `members = [...]` line to narrow")
    team.write_text(text)
    return copy


def _spread(values: Sequence[float]) -> dict[str, float]:
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def paired_median_ms(plain: StepTimes, recorded: StepTimes) -> float:
    """The median over the cycles both runs played of recorded - unrecorded step time: the
    same cycle's work in both, so the cycles' own spread drops out."""
    both = plain.keys() & recorded.keys()
    return statistics.median(recorded[k] - plain[k] for k in both) * 1e3 if both else math.nan


def compare(runs: Sequence[Run], steps: Mapping[tuple[bool, int], StepTimes]) -> dict[str, Any]:
    """The A/B figures of interleaved runs: per pair, recorded - unrecorded, and their
    median and range over the pairs. `steps`: each run's step times by (recorded, repeat)."""
    plain = {r.repeat: r for r in runs if not r.recorded}
    recorded = {r.repeat: r for r in runs if r.recorded}
    pairs = [
        {name: getattr(recorded[k], name) - getattr(plain[k], name) for name in COMPARED}
        | {"step_paired_median_ms": paired_median_ms(steps[False, k], steps[True, k])}
        for k in sorted(plain.keys() & recorded.keys())
    ]
    own = [r.sink_median_ms + r.health_ms_per_cycle for r in recorded.values()]
    return {
        "differences": pairs,
        "difference_ms": {name: _spread([p[name] for p in pairs]) for name in pairs[0]},
        "recording_loop_ms_per_cycle": _spread(own),
        "step_median_ratio": statistics.median(
            recorded[k].step_median_ms / plain[k].step_median_ms
            for k in plain.keys() & recorded.keys()
        ),
    }


def run(args: argparse.Namespace) -> int:
    from csfd.runinfo import run_info
    from csfd.sim.fast import fast_loop

    info = run_info(seed=args.seed)
    runs: list[Run] = []
    steps: dict[tuple[bool, int], StepTimes] = {}
    with tempfile.TemporaryDirectory(prefix="csfd-bench-gamelog-") as tmp:
        config_dir = args.config_dir
        if args.robots is not None:
            config_dir = team_of_first(config_dir, args.robots, Path(tmp))
        for repeat in range(args.repeats):
            pair: tuple[Path | None, Path | None] = (None, Path(tmp) / f"mcap-{repeat}")
            # A B, B A, A B, ...: whatever running first or second does cancels out.
            for mcap_dir in pair if repeat % 2 == 0 else pair[::-1]:
                loop = fast_loop()
                try:
                    played, steps[mcap_dir is not None, repeat] = loop.run_until_complete(
                        _play(config_dir, args, mcap_dir, repeat)
                    )
                    runs.append(_written(played, mcap_dir))
                finally:
                    loop.run_until_complete(loop.shutdown_asyncgens())
                    loop.close()
    recorded = [r for r in runs if r.recorded]
    # Everything a recorded run wrote (its robots and the world), per second of its world.
    per_match = statistics.median(
        r.bytes_written / r.world_s * MATCH_S for r in recorded if r.world_s
    ) if any(r.world_s for r in recorded) else 0.0  # fmt: skip
    result = {
        "runs": [asdict(r) for r in runs],
        **compare(runs, steps),
        "loop_target_ms": LOOP_TARGET_MS,
        "bytes_per_10_min_match": round(per_match),
        "size_target_bytes": SIZE_TARGET_BYTES,
        "robots": args.robots,
        "run": info.as_dict(),
    }
    if args.json:
        print(json.dumps(result))
        return 0
    _print(args, runs, result, per_match)
    return 0


def _print(
    args: argparse.Namespace, runs: Sequence[Run], result: Mapping[str, Any], per_match: float
) -> None:
    team = "the team" if args.robots is None else f"the first {args.robots} robot(s)"
    print(
        f"the same fast match ({args.seconds:g} s of play, seed {args.seed}, {team}), "
        f"unrecorded and recorded, {args.repeats} pair(s) interleaved (A B, B A, ...)"
    )
    for r in runs:
        print(
            f"  {r.repeat} {'recorded' if r.recorded else 'unrecorded':10} {r.cycles} robot "
            f"cycles in {r.wall_s:.0f} s: step median {r.step_median_ms:.3f} ms, mean "
            f"{r.step_mean_ms:.3f}, p99 {r.step_p99_ms:.3f}; loop thread "
            f"{r.loop_cpu_ms_per_cycle:.3f} ms per cycle, gc {r.gc_loop_ms_per_cycle:.3f} ms "
            f"({'/'.join(map(str, r.gc_loop_collections))} collections)"
        )
    for name, s in result["difference_ms"].items():
        print(
            f"recorded - unrecorded, {name}: median {s['median']:+.3f} ms "
            f"(range {s['min']:+.3f} .. {s['max']:+.3f})"
        )
    own = result["recording_loop_ms_per_cycle"]
    print(
        f"recording's own calls on the loop thread: {own['median']:.4f} ms per cycle "
        f"(range {own['min']:.4f} .. {own['max']:.4f}); target {LOOP_TARGET_MS} ms"
    )
    world = statistics.median(r.world_recording_ms_per_cycle for r in runs if r.recorded)
    print(f"the world host's recorder on the same thread: {world:.4f} ms per robot cycle")
    writers = statistics.median(r.writer_ms_per_cycle for r in runs if r.recorded)
    queue_max = max(r.queue_max for r in runs if r.recorded)
    print(
        f"writer threads: {writers:.3f} ms CPU per cycle (off the loop); queue at most "
        f"{queue_max} record(s)"
    )
    print(
        f"written: a 10-minute match: {per_match / 1e6:.1f} MB "
        f"(target {SIZE_TARGET_BYTES / 1e6:.0f} MB)"
    )

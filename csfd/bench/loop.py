"""Control-loop timing: lateness and compute time per cycle under a synthetic load.

Runs csfd's deadline-scheduled ControlLoop for N seconds on the real monotonic clock, each
cycle burning `--load-ms` of CPU, then two baselines for the same time: the same loop with a
plain `asyncio.sleep` to the deadline (no short yield-spin before it: the selector's 1 ms
rounding shows), and a naive loop that sleeps one period after each cycle, whose lateness
against the ideal grid t0 + k * period grows without bound (drift). Prints p50/p99/max
lateness, median compute time, overruns, and csfd's p99 lateness as a ratio of each.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

from csfd.cliargs import non_negative_float, positive_float
from csfd.clock import MonotonicClock

if TYPE_CHECKING:
    from csfd.loop import Cycle


@dataclass(frozen=True, slots=True)
class LoopRun:
    name: str
    cycles: int
    lateness_p50_ms: float
    lateness_p99_ms: float
    lateness_max_ms: float
    compute_p50_ms: float
    overruns: int
    skipped_ticks: int


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seconds", type=positive_float, default=10.0, help="run time of each loop")
    p.add_argument("--period-s", type=positive_float, default=0.1, help="control period")
    p.add_argument("--load-ms", type=non_negative_float, default=5.0, help="CPU burnt per cycle")
    p.add_argument("--no-baseline", action="store_true", help="skip the naive baseline loop")


def _burn(load_s: float) -> None:
    import numpy as np  # here, not at the top: a bad option answers before numpy loads

    end = time.perf_counter() + load_s
    a = np.ones((32, 32))
    while time.perf_counter() < end:
        a = a @ a / 32.0  # keeps the CPU busy in numpy, as perception would


async def _deadline_loop(
    seconds: float, period_s: float, load_s: float, clock: MonotonicClock
) -> LoopRun:
    from csfd.loop import ControlLoop, LoopStats

    stats = LoopStats(window=int(seconds / period_s) + 10)

    async def cycle(_c: Cycle) -> None:
        _burn(load_s)

    loop = ControlLoop(clock, period_s, cycle, stats=stats)
    await loop.run(max_cycles=int(seconds / period_s))
    f = stats.figures()
    return LoopRun(
        "deadline loop (csfd)" if clock.spin_s > 0 else "deadline loop, plain sleep (baseline)",
        f.cycles,
        f.lateness_p50_s * 1e3,
        f.lateness_p99_s * 1e3,
        f.lateness_max_s * 1e3,
        f.compute_p50_s * 1e3,
        f.overruns,
        f.skipped_ticks,
    )


async def _naive_loop(seconds: float, period_s: float, load_s: float) -> LoopRun:
    import numpy as np

    n = int(seconds / period_s)
    t0 = time.monotonic()
    lateness, compute = [], []
    for k in range(n):
        start = time.monotonic()
        lateness.append(start - (t0 + k * period_s))
        _burn(load_s)
        compute.append(time.monotonic() - start)
        await asyncio.sleep(period_s)
    lat = np.array(lateness) * 1e3
    return LoopRun(
        "naive sleep(period) loop (baseline)",
        n,
        float(np.percentile(lat, 50)),
        float(np.percentile(lat, 99)),
        float(lat.max()),
        float(np.median(compute) * 1e3),
        int(sum(c > period_s for c in compute)),
        0,
    )


def run(args: argparse.Namespace) -> int:
    load_s = args.load_ms / 1e3
    runs = [asyncio.run(_deadline_loop(args.seconds, args.period_s, load_s, MonotonicClock()))]
    if not args.no_baseline:
        plain = MonotonicClock(spin_s=0.0)
        runs.append(asyncio.run(_deadline_loop(args.seconds, args.period_s, load_s, plain)))
        runs.append(asyncio.run(_naive_loop(args.seconds, args.period_s, load_s)))
    ratios = {r.name: runs[0].lateness_p99_ms / r.lateness_p99_ms for r in runs[1:]}
    if args.json:
        print(json.dumps({"runs": [dataclasses.asdict(r) for r in runs], "p99_ratios": ratios}))
        return 0
    print(
        f"{args.seconds:g} s per loop, period {args.period_s * 1e3:g} ms, "
        f"load {args.load_ms:g} ms/cycle"
    )
    print(
        f"{'loop':<42}{'cycles':>7}{'late p50':>13}{'p99':>13}{'max':>13}{'compute p50':>13}"
        f"{'overruns':>10}{'skipped':>9}"
    )
    for r in runs:
        print(
            f"{r.name:<42}{r.cycles:>7}{r.lateness_p50_ms:>11.3f}ms{r.lateness_p99_ms:>11.3f}ms"
            f"{r.lateness_max_ms:>11.3f}ms{r.compute_p50_ms:>11.3f}ms{r.overruns:>10}"
            f"{r.skipped_ticks:>9}"
        )
    for name, ratio in ratios.items():
        print(f"p99 lateness ratio, csfd / {name}: {ratio:.3g}")
    return 0

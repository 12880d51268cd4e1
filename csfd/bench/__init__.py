"""Benchmarks behind `csfd bench`: each prints medians and a ratio against a baseline
measured in the same run (the machines are shared and noisy; absolute times mean little)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any


def median_us(fn: Callable[[], Any], repeat: int) -> float:
    """The median wall time of `repeat` calls of `fn`, in microseconds."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e6
